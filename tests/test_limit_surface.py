"""The limit-surface sliding model: the physical facts docs/model.md names,
the single-state fast path, the parameters, and the SE(2) helpers."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pydrake.common.yaml import yaml_load_typed

from vib2move_drake import limit_surface as ls
from vib2move_drake import se2
from vib2move_drake.limit_surface import LimitSurfaceParams

PARAMS = LimitSurfaceParams()
STEP = 1e-3  # m


def random_states(n, seed=0):
    rng = np.random.default_rng(seed)
    q_r = np.column_stack([rng.uniform(-0.04, 0.04, n),
                           rng.uniform(-0.06, 0.06, n),
                           rng.uniform(-1.0, 1.0, n)])
    theta = rng.uniform(-1.2, 1.5, n)
    return q_r, theta


def test_load_wrench_in_plane_axes_is_gravity_about_the_pressure_centre():
    # Finger 30 mm left of the centre of mass, gripper level: d = +30 mm.
    w = ls.load_wrench([-0.03, 0.0, 0.0], 0.0, PARAMS)
    np.testing.assert_allclose(w, [0.0, -1.0, -0.03], atol=1e-15)
    # Gripper turned by 90 deg: gravity is along +x of the contact frame.
    w = ls.load_wrench([0.0, 0.05, math.pi / 2], math.pi / 2, PARAMS)
    np.testing.assert_allclose(w[:2], [-1.0, 0.0], atol=1e-15)


def test_mu_normal_force_and_mass_drop_out():
    """Scaling the load (m g) or the whole limit surface (mu N) changes
    nothing: the twist direction is invariant to both."""
    q_r, theta = random_states(50)
    base = ls.twist_direction(q_r, theta, PARAMS)
    w = ls.load_wrench(q_r, theta, PARAMS)
    torsion = PARAMS.torsion_radius
    for load_scale, surface_scale in [(2.5, 1.0), (1.0, 7.0), (0.3, 0.2)]:
        # A = diag(1, 1, 1/(rc)^2) / (mu N)^2; the load is m g times w.
        a_diag = np.array([1.0, 1.0, 1.0 / torsion ** 2]) / surface_scale ** 2
        aw = a_diag * (load_scale * w)
        length = np.array([1.0, 1.0, PARAMS.norm_length])
        direction = aw / np.linalg.norm(aw * length, axis=1, keepdims=True)
        np.testing.assert_allclose(direction, base, rtol=1e-12, atol=1e-15)
    # And the mass never enters the step: the same q_r, theta, delta give
    # the same step whatever the plate (the model has no mass parameter).
    assert "mass" not in {f.name for f in dataclasses.fields(LimitSurfaceParams)}


def test_hanging_plate_translates_straight_down_and_stays_so():
    # Finger 50 mm above the centre of mass (d = 0), gripper level.
    path = ls.predict_path([0.0, 0.05, 0.0], 0.0, PARAMS, STEP, 40)
    np.testing.assert_allclose(path[:, 0], 0.0, atol=1e-15)   # no sideways
    np.testing.assert_allclose(path[:, 2], 0.0, atol=1e-15)   # no rotation
    # The plate slides down, so the finger climbs in the plate frame by
    # exactly one step each time (k = 1 for a pure force).
    np.testing.assert_allclose(np.diff(path[:, 1]), STEP, rtol=1e-12)


def test_hanging_plate_with_a_tilted_gripper_still_falls_along_gravity():
    theta = 0.7
    q_e = np.array([0.1, 0.2, theta])
    q_r = ls.finger_in_object(q_e, [0.1, 0.15, theta])  # CoM 50 mm below
    q_r_next = ls.step(q_r, theta, PARAMS, STEP)
    moved = ls.object_pose(q_e, q_r_next) - ls.object_pose(q_e, q_r)
    np.testing.assert_allclose(moved, [0.0, -STEP, 0.0], atol=1e-15)


def test_plate_above_the_finger_is_unstable_a_small_offset_grows():
    # Centre of mass 50 mm above the finger and 0.5 mm to its left.
    path = ls.predict_path([0.0005, -0.05, 0.0], 0.0, PARAMS, STEP, 30)
    q_e = np.zeros(3)
    d = ls.object_pose(q_e, path)[:, 0]          # x_o - x_C, C at origin
    assert d[0] == pytest.approx(-0.0005)
    assert np.all(np.diff(np.abs(d)) > 0)
    assert abs(d[-1]) > 5 * abs(d[0])


@pytest.mark.parametrize("d", [0.03, -0.03, 0.012])
def test_instantaneous_centre_lies_rc_squared_over_d_away_from_the_com(d):
    params = LimitSurfaceParams(pad_radius=0.015, c=0.6)
    # Finger on the plate's horizontal axis, gripper level: x_o - x_C = d.
    centre = ls.instantaneous_centre([-d, 0.0, 0.0], 0.0, params)
    expected = (params.pad_radius * params.c) ** 2 / abs(d)
    assert abs(np.hypot(*centre) - expected) < 1e-9
    assert np.sign(centre[0]) == -np.sign(d)       # away from the CoM
    assert abs(centre[1]) < 1e-12
    if d == 0.03:
        assert abs(np.hypot(*centre) - 0.0027) < 1e-9


def test_instantaneous_centre_follows_an_offset_pressure_centre():
    params = LimitSurfaceParams(pressure_centre=(0.002, 0.0))
    # CoM 30 mm right of C (C is 2 mm right of the finger).
    centre = ls.instantaneous_centre([-0.032, 0.0, 0.0], 0.0, params)
    assert abs(centre[0] - (0.002 - 0.0027)) < 1e-9


def test_plate_with_com_right_of_finger_turns_clockwise_like_a_pendulum():
    path = ls.predict_path([-0.03, 0.0, 0.0], 0.0, PARAMS, STEP, 20)
    theta_o = ls.object_pose(np.zeros(3), path)[:, 2]
    assert np.all(np.diff(theta_o) < 0)              # clockwise
    left = ls.predict_path([0.03, 0.0, 0.0], 0.0, PARAMS, STEP, 20)
    assert np.all(np.diff(ls.object_pose(np.zeros(3), left)[:, 2]) > 0)


def test_modified_update_shrinks_the_step_as_rotation_dominates():
    plain = dataclasses.replace(PARAMS, modified=False)
    offsets = np.array([0.0, 0.005, 0.01, 0.02, 0.04])
    q_r = np.column_stack([-offsets, np.zeros(5), np.zeros(5)])
    length = np.array([1.0, 1.0, PARAMS.norm_length])

    def step_size(params):
        xi = ls.step_twist(q_r, np.zeros(5), params, STEP)
        return np.linalg.norm(xi * length, axis=1)

    modified_sizes, plain_sizes = step_size(PARAMS), step_size(plain)
    np.testing.assert_allclose(plain_sizes, STEP, rtol=1e-12)
    assert modified_sizes[0] == pytest.approx(STEP, rel=1e-12)
    assert np.all(np.diff(modified_sizes) < 0)
    k = 1.0 / (1.0 + (offsets / PARAMS.torsion_radius) ** 2)
    np.testing.assert_allclose(modified_sizes, STEP * k, rtol=1e-12)


def test_load_proportional_limit_slides_a_fixed_step_and_turns_with_torque():
    # The plain update with the torque row out of the normalisation: the
    # finger translates the step length whatever the torque, and the plate
    # turns by the torque over (r c)^2 per metre -- what the physics plant
    # does (docs/model.md); the limit surface trades one for the other.
    linear = dataclasses.replace(PARAMS, modified=False, norm_length=1e-6)
    offsets = np.array([0.0, 0.005, 0.01, 0.02, 0.04])
    q_r = np.column_stack([-offsets, np.zeros(5), np.zeros(5)])
    xi = ls.step_twist(q_r, np.zeros(5), linear, STEP)
    np.testing.assert_allclose(np.hypot(xi[:, 0], xi[:, 1]), STEP,
                               rtol=1e-6)
    np.testing.assert_allclose(np.abs(xi[:, 2]),
                               offsets * STEP / PARAMS.torsion_radius ** 2,
                               rtol=1e-6)
    surface = ls.step_twist(q_r, np.zeros(5), PARAMS, STEP)
    assert np.all(np.diff(np.hypot(surface[:, 0], surface[:, 1])) < 0)


def test_step_moves_the_plate_about_the_instantaneous_centre():
    q_e = np.zeros(3)
    q_r = np.array([-0.02, 0.01, 0.3])
    centre = ls.instantaneous_centre(q_r, 0.0, PARAMS)
    before = ls.object_pose(q_e, q_r)
    after = ls.object_pose(q_e, ls.step(q_r, 0.0, PARAMS, STEP))
    # The distance from the centre of mass to the centre is preserved.
    assert np.hypot(*(before[:2] - centre)) == pytest.approx(
        np.hypot(*(after[:2] - centre)), rel=1e-9)


def test_anisotropy_turns_the_sliding_direction_and_rotates_with_the_plate():
    aniso = dataclasses.replace(PARAMS, a1=1.0, a2=0.6)
    # Hanging plate turned by 45 deg with respect to the finger: the easier
    # axis pulls the slide off the vertical.
    q_r = np.array([0.0, 0.05, 0.0])
    theta = math.pi / 4
    iso_dir = ls.twist_direction(q_r, theta, PARAMS)
    aniso_dir = ls.twist_direction(q_r, theta, aniso)
    angle = math.atan2(iso_dir[0] * aniso_dir[1] - iso_dir[1] * aniso_dir[0],
                       iso_dir[:2] @ aniso_dir[:2])
    assert abs(angle) > math.radians(5)
    # Aligned with the plate axes the slide stays along gravity.
    aligned = ls.twist_direction(q_r, 0.0, aniso)
    assert abs(aligned[0]) < 1e-15


def test_batch_equals_a_loop_over_single_states():
    q_r, theta = random_states(200, seed=3)
    delta = np.linspace(0.5e-3, 2e-3, 200)
    batch = ls.step(q_r, theta, PARAMS, delta)
    single = np.array([ls.step(q, t, PARAMS, d)
                       for q, t, d in zip(q_r, theta, delta)])
    np.testing.assert_allclose(batch, single, rtol=0, atol=1e-15)
    for function in (ls.load_wrench, ls.twist_direction):
        batch = function(q_r, theta, PARAMS)
        single = np.array([function(q, t, PARAMS) for q, t in zip(q_r, theta)])
        np.testing.assert_allclose(batch, single, rtol=0, atol=1e-12)
    paths = ls.predict_path(q_r[:5], theta[:5], PARAMS, STEP, 10)
    for i in range(5):
        np.testing.assert_allclose(
            paths[i], ls.predict_path(q_r[i], theta[i], PARAMS, STEP, 10),
            rtol=0, atol=1e-15)


def test_predict_path_stop_condition_freezes_the_state():
    def below(batch):
        return batch[:, 1] > 0.0555

    path = ls.predict_path([0.0, 0.05, 0.0], 0.0, PARAMS, STEP, 20, stop=below)
    first = int(np.argmax(path[:, 1] > 0.0555))
    assert first == 6
    np.testing.assert_array_equal(path[first:], np.tile(path[first], (15, 1)))


def test_object_pose_and_finger_in_object_are_inverse():
    q_r, theta = random_states(20, seed=5)
    q_e = np.column_stack([np.full(20, 0.1), np.full(20, -0.2), theta])
    np.testing.assert_allclose(
        ls.finger_in_object(q_e, ls.object_pose(q_e, q_r)), q_r, atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(x=st.floats(-0.04, 0.04), y=st.floats(-0.07, 0.07),
       phi=st.floats(-3, 3), theta=st.floats(-1.2, 1.5))
def test_a_step_never_raises_the_centre_of_mass(x, y, phi, theta):
    """Maximum dissipation: gravity does positive work on every step."""
    q_e = np.array([0.0, 0.0, theta])
    q_r = np.array([x, y, phi])
    before = ls.object_pose(q_e, q_r)[1]
    after = ls.object_pose(q_e, ls.step(q_r, theta, PARAMS, STEP))[1]
    assert after <= before + 1e-15


@pytest.mark.parametrize("field, value, message", [
    ("pad_radius", -0.01, "pad_radius = -0.01 m is out of range; accepted "
                          "range is [0.0001, 0.1] m"),
    ("c", 1.5, "c = 1.5 is out of range; accepted range is [0.05, 1]"),
    ("a2", 0.0, "a2 = 0 is out of range; accepted range is [0.05, 20]"),
    ("pressure_centre", (0.02, 0.0), "pressure_centre x = 0.02 m is out of "
                                     "range; accepted range is [-0.015, "
                                     "0.015] m"),
    ("norm_length", 0.0, "norm_length = 0 m is out of range"),
])
def test_bad_parameters_name_the_field_and_range(field, value, message):
    with pytest.raises(ValueError) as error:
        LimitSurfaceParams(**{field: value}).validate()
    assert message in str(error.value)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match=r"q_r must have shape \(3,\) or "
                                         r"\(n, 3\), got \(2,\)"):
        ls.step([0.0, 0.0], 0.0, PARAMS, STEP)
    with pytest.raises(ValueError, match="steps = -1 must be >= 0"):
        ls.predict_path([0.0, 0.05, 0.0], 0.0, PARAMS, STEP, -1)


def test_params_are_mutable_yaml_loadable_and_validated_explicitly():
    params = yaml_load_typed(schema=LimitSurfaceParams, data="""
pad_radius: 0.01
pressure_centre: [0.001, -0.002]
modified: false
""", defaults=LimitSurfaceParams())
    assert params.validate() is params
    assert params.pressure_centre == [0.001, -0.002]
    assert (params.pad_radius, params.c, params.modified) == (0.01, 0.6, False)
    # A changed value takes effect at once, derived constants included.
    params.c = 0.5
    assert params.torsion_radius == pytest.approx(0.005)
    q_r = np.array([-0.02, 0.01, 0.3])
    before = ls.step(q_r, 0.2, params, STEP)
    params.pressure_centre[0] = 0.002
    after = ls.step(q_r, 0.2, params, STEP)
    np.testing.assert_array_equal(after, ls.step(
        q_r, 0.2, LimitSurfaceParams(pad_radius=0.01, c=0.5, modified=False,
                                     pressure_centre=[0.002, -0.002]), STEP))
    assert np.abs(after - before).max() > 1e-6
    params.pressure_centre = [0.0]
    with pytest.raises(ValueError, match="pressure_centre must be an"):
        params.validate()
    # No hidden defaults shared between instances.
    assert LimitSurfaceParams().pressure_centre is not \
        LimitSurfaceParams().pressure_centre


@pytest.mark.parametrize("params", [
    LimitSurfaceParams(),
    LimitSurfaceParams(a1=1.0, a2=0.6, pressure_centre=[0.002, -0.001]),
    LimitSurfaceParams(modified=False, c=0.4, norm_length=1.0),
])
def test_single_state_fast_path_equals_the_batch_path(params):
    q_r, theta = random_states(100, seed=11)
    batch = ls.predict_path(q_r, theta, params, 4e-5, 50)
    for i in range(len(q_r)):
        single = ls.predict_path(q_r[i], theta[i], params, 4e-5, 50)
        np.testing.assert_allclose(single, batch[i], rtol=0, atol=1e-12)
        floats = ls.predict_path_floats(q_r[i], theta[i], params, 4e-5, 50)
        np.testing.assert_array_equal(np.array(floats), single)
        np.testing.assert_allclose(ls.step(q_r[i], theta[i], params, 1e-3),
                                   ls.step(q_r[i:i + 1], theta[i:i + 1],
                                           params, 1e-3)[0],
                                   rtol=0, atol=1e-12)
    # With a stop predicate, too (it sees a batch of one).
    def stop(batch):
        return batch[:, 1] > 0.0

    batch = ls.predict_path(q_r, theta, params, 1e-3, 30, stop=stop)
    for i in range(len(q_r)):
        np.testing.assert_allclose(
            ls.predict_path(q_r[i], theta[i], params, 1e-3, 30, stop=stop),
            batch[i], rtol=0, atol=1e-12)


def test_a_single_state_needs_a_scalar_angle():
    with pytest.raises(ValueError, match="a single q_r needs a scalar "
                                         "theta_e"):
        ls.step([0.0, 0.05, 0.0], [0.1, 0.2], PARAMS, STEP)
    with pytest.raises(ValueError, match="a single q_r needs a scalar "
                                         "theta_e"):
        ls.predict_path([0.0, 0.05, 0.0], [0.1, 0.2], PARAMS, STEP, 3)


# --- SE(2) helpers -----------------------------------------------------------

def test_wrap_angle_is_in_minus_pi_to_pi_with_pi_mapped_to_minus_pi():
    assert se2.wrap_angle(math.pi) == -math.pi
    assert se2.wrap_angle(-math.pi) == -math.pi
    assert se2.wrap_angle(3 * math.pi) == -math.pi
    assert se2.wrap_angle(0.0) == 0.0
    assert se2.wrap_angle(2 * math.pi + 0.5) == pytest.approx(0.5)
    assert isinstance(se2.wrap_angle(np.float64(7.0)), float)
    # Just below -pi rounds onto +pi before the fix-up: still in range.
    below = np.nextafter(-math.pi, -4.0)
    assert -math.pi <= se2.wrap_angle(below) < math.pi
    angles = np.concatenate([np.random.default_rng(0).uniform(-50, 50, 10000),
                             [math.pi, -math.pi, below, 0.0, 5 * math.pi]])
    wrapped = se2.wrap_angle(angles)
    assert wrapped.shape == angles.shape
    assert np.all((-math.pi <= wrapped) & (wrapped < math.pi))
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(angles), atol=1e-12)
    np.testing.assert_array_equal(
        wrapped, [se2.wrap_angle(float(a)) for a in angles])


def test_se2_helpers_agree_with_homogeneous_matrices():
    rng = np.random.default_rng(2)
    a = rng.uniform(-1, 1, (50, 3))
    b = rng.uniform(-1, 1, (50, 3))
    point = rng.uniform(-1, 1, (50, 2))

    def pose_of(matrix):
        return np.array([matrix[0, 2], matrix[1, 2],
                         math.atan2(matrix[1, 0], matrix[0, 0])])

    def same_pose(p, q):
        np.testing.assert_allclose(p[:2], q[:2], atol=1e-12)
        assert abs(se2.wrap_angle(p[2] - q[2])) < 1e-12

    for i in range(50):
        A, B = se2.matrix(a[i]), se2.matrix(b[i])
        same_pose(se2.compose(a[i], b[i]), pose_of(A @ B))
        same_pose(se2.inverse(a[i]), pose_of(np.linalg.inv(A)))
        same_pose(se2.relative(a[i], b[i]), pose_of(np.linalg.inv(A) @ B))
        same_pose(se2.compose_inverse(a[i], b[i]),
                  pose_of(A @ np.linalg.inv(B)))
        homogeneous = np.append(point[i], 1.0)
        np.testing.assert_allclose(se2.point_in_frame(a[i], point[i]),
                                   (np.linalg.inv(A) @ homogeneous)[:2],
                                   atol=1e-12)
        np.testing.assert_allclose(se2.point_from_frame(a[i], point[i]),
                                   (A @ homogeneous)[:2], atol=1e-12)
    # A batch gives the single results row by row.
    for function in (se2.compose, se2.relative, se2.compose_inverse):
        batch = function(a, b)
        for i in range(50):
            np.testing.assert_allclose(batch[i], function(a[i], b[i]),
                                       rtol=0, atol=1e-15)
    np.testing.assert_allclose(se2.inverse(a)[7], se2.inverse(a[7]),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(se2.point_in_frame(a, point)[3],
                               se2.point_in_frame(a[3], point[3]),
                               rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match=r"a pose must have shape"):
        se2.compose([0.0, 1.0], [0.0, 0.0, 0.0])


def test_object_pose_is_the_se2_composition():
    q_r, theta = random_states(10, seed=8)
    q_e = np.column_stack([np.full(10, 0.1), np.full(10, -0.2), theta])
    np.testing.assert_allclose(
        ls.object_pose(q_e, q_r), se2.compose(q_e, se2.inverse(q_r)),
        atol=1e-15)

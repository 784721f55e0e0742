"""The physics plant (MultibodyPlant, hydroelastic pads, coin-motor vibration)
behaves as the paper describes, and agrees with the limit-surface model."""

import math

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import Simulator

from vib2move_drake import limit_surface
from vib2move_drake.limit_surface import LimitSurfaceParams
from vib2move_drake.physics import (PhysicsPlate, PhysicsPlantParams,
                                    erm_actuation, model_twist_angle,
                                    patch_moments, planar_twist, run_pulses)
from vib2move_drake.slider import LimitSurfaceSlider

#: Stated bound on the angle between a pulse's twist and the model's A w
#: (rotation weighed by 1 mm), with c from the pad's measured pressure.
TWIST_ANGLE_BOUND_DEG = 8.0


@pytest.fixture(scope="module")
def plate():
    return PhysicsPlate(1)


def _sim(plate, q_e, q_r):
    context = plate.CreateDefaultContext()
    plate.GetInputPort("gripper_pose").FixValue(context, q_e)
    vibration = plate.GetInputPort("vibration").FixValue(context, [0.0])
    plate.set_state(context, q_e, q_r)
    return context, vibration, Simulator(plate, context)


def _q_r(plate, context):
    return plate.GetOutputPort("finger_in_object").Eval(context).copy()


def test_ports_match_the_slider(plate):
    slider = LimitSurfaceSlider()
    for system in (slider, plate):
        assert [system.get_input_port(i).get_name()
                for i in range(2)] == ["gripper_pose", "vibration"]
    names = {plate.get_output_port(i).get_name()
             for i in range(plate.num_output_ports())}
    assert {"finger_in_object", "object_pose"} <= names
    context = plate.CreateDefaultContext()
    plate.GetInputPort("gripper_pose").FixValue(context, [0.01, 0.02, 0.3])
    plate.set_state(context, (0.01, 0.02, 0.3), (0.005, -0.02, 0.1))
    np.testing.assert_allclose(_q_r(plate, context), (0.005, -0.02, 0.1),
                               atol=1e-12)
    np.testing.assert_allclose(
        plate.GetOutputPort("object_pose").Eval(context),
        limit_surface.object_pose((0.01, 0.02, 0.3), (0.005, -0.02, 0.1)),
        atol=1e-12)


def test_bad_parameters_are_refused_naming_the_field():
    with pytest.raises(ValueError, match=r"grasp_force = -1 N is out of "
                                         r"range; accepted range is"):
        PhysicsPlantParams(grasp_force=-1.0).validate()
    with pytest.raises(ValueError, match=r"friction = 5 .*\[0.01, 3\]"):
        PhysicsPlantParams(friction=5.0).validate()
    with pytest.raises(ValueError, match="pad_shape"):
        PhysicsPlantParams(pad_shape="square").validate()
    with pytest.raises(ValueError, match=r"time_step = 0.002 s .*steps per"):
        PhysicsPlantParams(time_step=2e-3).validate()


def test_params_load_from_yaml_and_the_plate_validates_them():
    params = yaml_load_typed(schema=PhysicsPlantParams,
                             data="grasp_force: 3.0\npad_shape: dome\n")
    assert params.grasp_force == 3.0 and params.pad_shape == "dome"
    assert params.friction == PhysicsPlantParams().friction
    assert params.validate() is params
    bad = yaml_load_typed(schema=PhysicsPlantParams, data="friction: 5.0\n")
    with pytest.raises(ValueError, match=r"friction = 5 .*\[0.01, 3\]"):
        PhysicsPlate(1, bad, settle_time=0.0)


def test_coin_motors_spin_in_mirror_senses():
    params = PhysicsPlantParams(erm_detuning=0.0, erm_phase_offset=0.0)
    quarter = 0.25 / params.erm_frequency
    (a0, b0), (a1, b1) = (erm_actuation(t, True, params)
                          for t in (0.0, quarter))
    # First pad turns +x -> +y (CCW about E_z), second +x -> -y.
    np.testing.assert_allclose(a0, (params.erm_force, 0.0), atol=1e-9)
    np.testing.assert_allclose(a1, (0.0, params.erm_force), atol=1e-9)
    np.testing.assert_allclose(b1, (0.0, -params.erm_force), atol=1e-9)
    assert erm_actuation(quarter, False, params) == ((0.0, 0.0), (0.0, 0.0))


def test_planar_twist_inverts_the_model_step():
    params = LimitSurfaceParams()
    q_r = np.array([0.012, 0.03, 0.2])
    after = limit_surface.step(q_r, 0.3, params, 0.004)
    np.testing.assert_allclose(
        planar_twist(q_r, after),
        limit_surface.step_twist(q_r, 0.3, params, 0.004), atol=1e-12)


def test_patch_moments_of_a_uniform_disc():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-1, 1, size=(200000, 2))
    pts = pts[np.hypot(*pts.T) < 1] * 0.015
    m = patch_moments(pts, np.ones(len(pts)), np.ones(len(pts)), (0, 0))
    assert m["mean_radius"] / 0.015 == pytest.approx(2 / 3, abs=3e-3)
    assert m["gyration_radius"] / 0.015 == pytest.approx(
        math.sqrt(0.5), abs=3e-3)


@pytest.mark.parametrize("resolution, tolerance", [
    (0.003, 0.02),
    # The default mesh (7.5 mm, half the pad radius) makes the disc a
    # polygon: 4 % less area, r c 2 % short.
    (PhysicsPlantParams().pad_resolution, 0.05)])
def test_pad_patch_is_a_uniform_disc_pressed_with_the_grasp_force(
        resolution, tolerance):
    plate = PhysicsPlate(1, PhysicsPlantParams(pad_resolution=resolution),
                         settle_time=0.0)
    context, _, simulator = _sim(plate, (0, 0, 0), (0.0, 0.03, 0.0))
    simulator.AdvanceTo(0.005)
    patches = plate.pad_patches(context)
    assert len(patches) == 2
    for patch in patches:
        assert patch["solver_force"] == pytest.approx(5.0, rel=0.01)
        assert patch["area"] == pytest.approx(math.pi * 0.015 ** 2,
                                              rel=tolerance)
        assert patch["mean_radius"] / 0.015 == pytest.approx(
            2 / 3, rel=tolerance)


@pytest.mark.slow
def test_holds_still_without_vibration(plate):
    """Offset load (torque) and a tilted gripper: drift < 5 um in 1 s."""
    q_e = (0.0, 0.0, 0.35)
    context, _, simulator = _sim(plate, q_e, (0.02, 0.03, 0.1))
    simulator.AdvanceTo(0.05)
    start = _q_r(plate, context)
    simulator.AdvanceTo(1.05)
    drift = _q_r(plate, context) - start
    assert np.hypot(drift[0], drift[1]) < 5e-6
    assert abs(drift[2]) < math.radians(0.01)


@pytest.mark.slow
def test_slides_when_vibrated_and_stops_after(plate):
    context, vibration, simulator = _sim(plate, (0, 0, 0.3),
                                         (0.01, 0.03, 0.0))
    simulator.AdvanceTo(0.02)
    start = _q_r(plate, context)
    vibration.GetMutableData().set_value([1.0])
    simulator.AdvanceTo(0.12)
    moved = _q_r(plate, context)
    # Lagged contact keeps the pads pressed while they slip (SAP lifts them).
    for patch in plate.pad_patches(context):
        assert patch["solver_force"] == pytest.approx(5.0, rel=0.1)
    vibration.GetMutableData().set_value([0.0])
    simulator.AdvanceTo(0.14)
    stopped = _q_r(plate, context)
    simulator.AdvanceTo(0.34)
    still = _q_r(plate, context)
    assert np.hypot(*(moved - start)[:2]) > 5e-4          # slid > 0.5 mm
    assert np.hypot(*(still - stopped)[:2]) < 5e-6        # then < 5 um
    assert abs(still[2] - stopped[2]) < math.radians(0.01)


def test_hanging_plate_slides_straight_down(plate):
    (pulse,) = run_pulses(plate, [((0.0, 0.04, 0.0), 0.0)], 0.1)
    xi = planar_twist(pulse.q_r_before, pulse.q_r_after)
    assert xi[1] < -1e-3                       # > 1 mm down (E_y = up)
    assert abs(xi[0]) < 0.01 * abs(xi[1])
    assert abs(xi[2]) < math.radians(0.1)


@pytest.mark.slow
def test_twist_direction_agrees_with_the_model(plate):
    context, _, simulator = _sim(plate, (0, 0, 0), (0.0, 0.03, 0.0))
    simulator.AdvanceTo(0.005)
    c = plate.pad_patches(context)[0]["gyration_radius"] / 0.015
    params = LimitSurfaceParams(c=c)
    starts = [((0.02, 0.03, 0.0), 0.0), ((0.0, 0.03, 0.0), math.radians(30)),
              ((-0.015, -0.02, 0.3), math.radians(-20))]
    pulses = run_pulses(plate, starts, 0.1)
    angles = [math.degrees(model_twist_angle(p, params)) for p in pulses]
    assert max(angles) < TWIST_ANGLE_BOUND_DEG, angles
    # And the plate turns the way the model says (the sign of omega).
    for p in pulses:
        measured = planar_twist(p.q_r_before, p.q_r_after)
        model = limit_surface.twist_direction(p.q_r_before, p.theta_e,
                                              params)
        assert np.sign(measured[2]) == np.sign(model[2])


@pytest.mark.slow
def test_identified_model_fits_the_pulses_better_than_no_motion():
    from vib2move_drake.physics import identify_model
    result = identify_model(LimitSurfaceParams(), plate_ids=[5],
                            pulses_per_plate=2, c_values=(0.6, 1.0),
                            progress=False)
    assert result["c"] in (0.6, 1.0) and len(result["rows"]) == 2
    fit = result["plates"][5]
    assert 1e-3 < fit["slide_speed"] < 0.1               # m/s: it slid
    assert fit["rmse_position"] < fit["baseline"][0]
    assert result["sim_per_cpu"] > 0.0

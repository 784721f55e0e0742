"""The precise planner: the physical facts it relies on (the swept-area
rule, the zero-torque outward pulse, the identifiability of the plate's
parameters from a zig-zag), its refusals, the camera's correlated error,
and its place in the scenario and the controller."""

import dataclasses
import math

import numpy as np
import pytest

from vib2move_drake import estimation, limit_surface, precise_planner as pp
from vib2move_drake import se2
from vib2move_drake.controller import build_controller
from vib2move_drake.controller import check_goal
from vib2move_drake.planner import PlannerParams, hang_angle
from vib2move_drake.plates import get_plate
from vib2move_drake.scenario import load_scenario
from vib2move_drake.sim_station import PoseBias, PoseSensorConfig


@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.0015, -0.001)])
def test_swept_area_rule_holds_for_any_path_tilt_and_speed(offset):
    model = limit_surface.LimitSurfaceParams(pressure_centre=list(offset))
    path = [(0.01, 0.03, 0.2)]
    for theta, delta in ((0.3, 5e-5), (1.0, 2e-5), (-0.5, 8e-5),
                         (0.8, 5e-5)):
        segment = limit_surface.predict_path(path[-1], theta, model, delta,
                                             120)
        path.extend(segment[1:])
    path = np.array(path)
    area = limit_surface.swept_area(
        limit_surface.pressure_centre_path(path, model))
    turned = path[-1, 2] - path[0, 2]
    assert abs(turned) > 0.1
    assert limit_surface.swept_area_turn(area, model) == pytest.approx(
        turned, rel=0.015)


def test_zero_torque_outward_pulse_slides_along_the_ray_without_turning():
    params = pp.PrecisePlannerParams().validate()
    x = np.array([0.0012, -0.0008, 0.1, 0.0, 0.0])
    b = pp.belief(params, x)
    q = (0.006, 0.02, 0.3)
    goal = (0.0, 0.0, 0.3)
    # The centre of mass straight below the pressure centre: no torque.
    theta = hang_angle(q, b.model.pressure_centre)
    end = pp.roll(q, theta, 0.1, b, params)
    assert end[2] == pytest.approx(q[2], abs=1e-9)
    before, after = pp.pressure_point(q, b), pp.pressure_point(end, b)
    # C moves straight out along its ray from the centre of mass ...
    cross = before[0] * after[1] - before[1] * after[0]
    assert abs(cross) < 1e-9
    assert math.hypot(*after) - math.hypot(*before) == pytest.approx(
        b.speed * 0.1, rel=0.02)
    del goal


def test_zero_torque_slide_on_an_anisotropic_plate_follows_its_flow_curve():
    # Plate 5 (PLA): a2 = 0.8.  Re-aimed at zero torque every 1 mm, the
    # pressure centre keeps its bearing in flow coordinates (the curve
    # ray_point follows) while its true bearing bends by degrees.
    params = pp.with_plate_anisotropy(pp.PrecisePlannerParams().validate(),
                                      get_plate(5))
    assert (params.model.a1, params.model.a2) == (1.0, 0.8)
    b = pp.belief(params)
    ia1, ia2 = params.model.a1 ** -2, params.model.a2 ** -2
    q = (0.004, 0.004, 0.2)

    def bearings(q):
        cx, cy = pp.pressure_point(q, b)
        return (math.atan2(cy, cx),
                math.atan2(pp.flow(cy, ia2), pp.flow(cx, ia1)))

    true0, flow0 = bearings(q)
    for _ in range(25):
        q = pp.roll(q, hang_angle(q, b.model.pressure_centre),
                    0.001 / b.speed, b, params)
    true1, flow1 = bearings(q)
    # (Between re-aims the skewed slide puts the centre of mass a little
    # off the vertical: well under a degree of turn in all.)
    assert q[2] == pytest.approx(0.2, abs=math.radians(1.0))
    assert math.hypot(*pp.pressure_point(q, b)) > 0.02
    assert abs(math.degrees(true1 - true0)) > 5.0
    assert abs(math.degrees(flow1 - flow0)) < 0.5
    # On an isotropic plate the same slide is straight, and ray_point's
    # lookahead lies on the straight ray through S's pressure point.
    iso = pp.PrecisePlannerParams().validate()
    bi = pp.belief(iso)
    target = (0.01, 0.03)
    point = pp.ray_point((0.0, 0.002, 0.2), target, bi, iso)
    tx, ty = pp.pressure_point((target[0], target[1], 0.2), bi)
    assert point[0] * ty - point[1] * tx == pytest.approx(0.0, abs=1e-12)


def test_push_point_slides_straight_at_its_target_on_an_anisotropic_plate():
    # Plate 5 (PLA): at zero torque the pressure centre slides at D r/|r|,
    # so the angle that puts the target above it sends it degrees aside;
    # pushing along D^-1 (push_point) sends it straight there.
    params = pp.with_plate_anisotropy(pp.PrecisePlannerParams().validate(),
                                      get_plate(5))
    b = pp.belief(params)
    q = (0.008, -0.007, 0.1)
    centre = b.model.pressure_centre

    def heading(point):
        theta = pp.aim_above(q, point, centre)
        before = pp.pressure_point(q, b)
        after = pp.pressure_point(pp.roll(q, theta, 0.02, b, params), b)
        moved = math.atan2(after[1] - before[1], after[0] - before[0])
        wanted = math.atan2(-before[1], -before[0])
        return abs(math.degrees(se2.wrap_angle(moved - wanted)))
    assert heading(pp.push_point(pp.pressure_point(q, b), (0.0, 0.0),
                                 params)) < 0.5
    assert heading((0.0, 0.0)) > 10.0
    # On an isotropic plate the push point is the target itself.
    iso = pp.PrecisePlannerParams().validate()
    assert pp.push_point((0.01, 0.02), (0.0, 0.0), iso) == (0.0, 0.0)


def test_joining_s_ray_turns_the_plate_by_the_area_the_lookahead_sweeps():
    # C starts h beside S's ray at radius r0 and closes on it by e^(-s/L):
    # it sweeps h (r0 + 2 L) / 2, a turn of h (r0 + 2 L) / (r c)^2.
    base = pp.PrecisePlannerParams().validate()
    rc = base.model.c * base.model.pad_radius
    turns = {}
    for lookahead in (0.01, 0.003):
        params = dataclasses.replace(base, goal_lookahead=lookahead)
        b = pp.belief(params)
        for r0, h in ((0.003, 0.001), (0.003, 0.002), (0.006, 0.001)):
            # The ray is the plate's +y axis, whose zero-torque angle at
            # phi = 0 is mid-range (0); C is h to its +x side.
            end = pp.travel_rollout((h, r0, 0.0), (0.0, 0.04), b, params,
                                    max_pulses=80)
            turned = end[2]
            assert turned < 0.0
            assert -turned == pytest.approx(h * (r0 + 2 * lookahead)
                                            / rc ** 2, rel=0.2)
            turns[lookahead, r0, h] = turned
    # The precise planner's 3 mm lookahead turns it a third as much.
    assert base.goal_lookahead == pytest.approx(0.003)
    assert -turns[0.003, 0.003, 0.002] < -0.4 * turns[0.01, 0.003, 0.002]


def test_stage_one_steers_the_plate_as_far_as_its_real_angle_allows():
    # Stage 1 steers towards phi_g only as far as keeps the angle that
    # slides the finger to the centre of mass travel_margin + zigzag_tilt
    # inside the range: on PLA that angle is the push point's, 10 deg
    # further out, so it steers about 10 deg less.
    iso = pp.PrecisePlannerParams().validate()
    pla = pp.with_plate_anisotropy(iso, get_plate(5))
    q, goal_phi = (-0.015, -0.04, 0.3), 0.9
    b = pp.belief(pla)
    phi = pp.steer_goal(q, goal_phi, b, pla)
    assert math.degrees(pp.steer_goal(q, goal_phi, pp.belief(iso), iso)
                        - phi) > 8.0
    at = (q[0], q[1], phi)
    angle = pp.push_angle(at, (0.0, 0.0), b, pla)
    assert angle == pytest.approx(
        pla.angle_max - pla.travel_margin - pla.zigzag_tilt,
        abs=math.radians(0.3))


def test_refuses_angles_the_plate_or_a_start_by_the_centre_needs():
    params = pp.PrecisePlannerParams().validate()
    # On PLA (a2 = 0.8) stage 2 from the centre of mass to this goal needs
    # -69.6 deg, outside the range itself, though the isotropic angle
    # (-56.9 deg) is inside it less its margin: on acrylic it is accepted.
    start = (0.0036, -0.01285, math.radians(-20.6))
    goal = (-0.02484, 0.03373, math.radians(-12.3))
    with pytest.raises(ValueError, match=(
            r"stage 2 \(goal point\) needs gripper angle -69\.6 deg on "
            r"this plate's friction anisotropy \(1, 0\.8\), outside the "
            r"angle range \[-68\.8, 85\.9\] deg")):
        check_goal(get_plate(5), start, goal, params)
    check_goal(get_plate(1), start, goal, params)
    # So, from its start, does stage 1's (-69.7 deg; -57.6 deg isotropic).
    start = (0.00786, -0.00717, math.radians(-10.0))
    goal = (-0.02313, 0.03969, math.radians(13.3))
    with pytest.raises(ValueError, match=(
            r"stage 1 \(centre\) at the start needs gripper angle -69\.7 "
            r"deg on this plate's friction anisotropy")):
        check_goal(get_plate(5), start, goal, params)
    check_goal(get_plate(1), start, goal, params)
    # A start 3.2 mm from the centre of mass has no stage 1: stage 2 heads
    # for its aim S from there.  On the side of the goal's ray from which
    # the way out turns the plate away from phi_g (+54 deg to go) the
    # angle is out of reach; from the other side, or the centre, it is not.
    goal = (-0.00586, 0.01797, math.radians(41.2))
    with pytest.raises(ValueError, match=(
            r"stage 2 \(goal point\) from the start needs gripper angle "
            r"-93\.1 deg")):
        check_goal(get_plate(6), (0.00302, 0.00106, math.radians(-13.0)),
                   goal, params)
    for start in ((-0.00302, -0.00106, math.radians(-13.0)),
                  (0.0, 0.0, math.radians(-13.0))):
        check_goal(get_plate(6), start, goal, params)


def test_finish_observations_average_more_images():
    params = pp.PrecisePlannerParams(frames=2, finish_frames=10).validate()
    goal = (0.0, 0.03, 0.5)
    memory = pp.PreciseMemory(stage=int(pp.Stage.ORIENTATION),
                              last_q_r=(0.0, 0.027, 0.5 - 0.01))
    assert pp.frames_needed(memory, goal, params) == 10
    turning = dataclasses.replace(memory, last_q_r=(0.0, 0.02, 0.0))
    assert pp.frames_needed(turning, goal, params) == 2
    travelling = dataclasses.replace(memory, stage=int(pp.Stage.GOAL))
    assert pp.frames_needed(travelling, goal, params) == 2


def test_zigzag_pulses_identify_the_offset_and_rc():
    params = pp.PrecisePlannerParams().validate()
    truth_x = np.array([0.0015, 0.0, math.log(1.15), math.log(0.9), 0.0])
    truth = pp.belief(params, truth_x)
    rng = np.random.default_rng(1)
    records, q, zig = [], (0.02, -0.03, 0.1), 1
    for _ in range(14):
        centre = truth.model.pressure_centre
        theta = pp.aim_above(q, (0.0, 0.0), centre) + zig * math.radians(10)
        zig = -zig
        end = estimation.pulse_end(q, theta, 0.1, truth.model, truth.speed,
                                   0.002)
        seen = tuple(np.array(end) + rng.normal(0, [3e-4, 3e-4, 0.003]))
        records.append(estimation.PulseRecord(q, theta, 0.1, seen))
        q = seen
    x = estimation.fit(records, params.model, params.slide_speed_estimate,
                       weights=pp.fit_weights(params),
                       free=[True, True, True, True, False])
    # The offset across the line to the centre of mass (horizontal in P,
    # the centre of mass being above the pad), r c and the speed.  (The
    # offset along that line has no lever here: stage 2's travel and
    # stage 3's turns, at other tilts, show it; or `probes`.)
    theta = np.mean([r.theta for r in records])

    def across(v):
        return math.cos(theta) * v[0] - math.sin(theta) * v[1]
    assert across(x) == pytest.approx(across(truth_x), abs=3e-4)
    assert math.exp(x[2]) == pytest.approx(1.15, rel=0.06)
    assert math.exp(x[3]) == pytest.approx(0.9, rel=0.03)


def test_refuses_what_it_cannot_do_and_names_the_condition():
    params = pp.PrecisePlannerParams().validate()
    plate = get_plate(1)
    with pytest.raises(ValueError, match="over the edge"):
        check_goal(plate, (0.0, -0.03, 0.0), (0.04, 0.0, 0.0), params)
    with pytest.raises(ValueError, match="lever arm"):
        check_goal(plate, (0.0, -0.03, 0.0), (0.005, 0.005, 0.5), params)
    with pytest.raises(ValueError, match="stage 2 .goal point. needs"):
        check_goal(plate, (0.0, -0.03, 0.0), (0.0, -0.04, 0.0), params)
    check_goal(plate, (0.0, -0.04, 0.0), (0.01, 0.03, 0.3), params)
    # A turn the range leaves too little tilt for: from no aim S does the
    # nominal model's turn end near the goal (plate 6, a -54 deg turn).
    with pytest.raises(ValueError, match=r"turn: the model's turn of 53\.8 "
                                         r"deg .* \(plan_tolerance 2\.0 mm\)"):
        check_goal(get_plate(6), (0.00908, -0.0144, math.radians(-12.6)),
                   (0.00304, 0.01504, math.radians(-66.41)), params)
    check_goal(get_plate(6), (0.00908, -0.0144, math.radians(-12.6)),
               (0.00304, 0.01504, math.radians(-66.41)),
               dataclasses.replace(params, plan_tolerance=0.0))
    # The paper's planner keeps its own check (no min_lever field there).
    check_goal(plate, (0.0, -0.04, 0.0), (0.01, 0.03, 0.3),
               PlannerParams().validate())
    with pytest.raises(ValueError, match="aim_position"):
        pp.PrecisePlannerParams(aim_position=0.01).validate()
    with pytest.raises(ValueError, match="frames"):
        pp.PrecisePlannerParams(frames=0).validate()
    with pytest.raises(ValueError, match="camera_bias_length"):
        pp.PrecisePlannerParams(camera_bias_length=0.0).validate()


def test_camera_bias_is_seeded_pose_dependent_and_not_averaged_away():
    config = PoseSensorConfig()
    bias = PoseBias(config, seed=3)
    poses = np.random.default_rng(0).uniform(-0.1, 0.1, (4000, 3))
    values = bias(poses)
    rms = np.sqrt(np.mean(values ** 2, axis=0))
    assert rms[:2] == pytest.approx([config.bias_position] * 2, rel=0.35)
    assert rms[2] == pytest.approx(config.bias_angle, rel=0.35)
    # The same pose: the same error (so averaging images keeps it); a
    # nearby pose a nearly equal one; another seed another field.
    q = np.array([0.01, 0.02, 0.3])
    np.testing.assert_array_equal(bias(q), bias(q))
    near = bias(q + [2e-4, 0.0, 0.0])
    assert np.abs(near - bias(q))[0] < 0.1 * config.bias_position
    assert not np.allclose(PoseBias(config, seed=4)(q), bias(q))
    off = PoseBias(PoseSensorConfig(bias_position=0.0, bias_angle=0.0), 3)
    np.testing.assert_array_equal(off(q), np.zeros(3))


def test_scenario_selects_either_planner_by_tag():
    # The precise planner is the default (it beats the paper's on the
    # bench and on the physics plant: RMSE and share within 3 mm & 1 deg).
    assert type(load_scenario().planner) is pp.PrecisePlannerParams
    assert type(load_scenario("sim_physics").planner) is \
        pp.PrecisePlannerParams
    precise = load_scenario(text="{planner: !PrecisePlannerParams {}}")
    assert isinstance(precise.planner, pp.PrecisePlannerParams)
    paper = load_scenario(text="{planner: !PlannerParams {}}").planner
    assert type(paper) is PlannerParams
    assert load_scenario("sim_physics").planner.slide_speed_estimate == \
        0.0168


def test_zigzag_stays_symmetric_near_the_range_end():
    # An unbalanced zig-zag turns the plate one way every pulse and the
    # angle to the centre runs off the range: near the range's end the
    # zig-zag shrinks on both sides instead.
    params = pp.PrecisePlannerParams().validate()
    q = (0.012, -0.024, -0.65)         # the centre needs about -1.11 rad
    aim = pp.aim_above(q, (0.0, 0.0))
    assert aim - params.zigzag_tilt < params.angle_min
    angles = []
    memory = pp.PreciseMemory(stage=1, hold_xy=(0.0, 0.0))
    for _ in range(2):
        memory = pp.decide(memory, 0.0, q, aim, get_plate(1), (0.0, 0.03,
                           -0.5), params)
        angles.append(memory.target_angle)
        memory = dataclasses.replace(memory, phase="observe")
    assert angles[0] - aim == pytest.approx(aim - angles[1], abs=1e-9)
    assert min(angles) >= params.angle_min


def test_stage_two_goes_straight_when_its_aim_needs_the_range_end():
    # The turn's start S for a big turn can need an angle at the range's
    # end, where the plate turns so that it needs a larger one (it runs
    # away): then stage 2 goes direct, towards the goal's ray; here even
    # the ray needs all of travel_margin, so it aims at the ray itself.
    params = pp.PrecisePlannerParams().validate()
    b = pp.belief(params)
    goal = (0.0171, 0.0155, math.radians(-13.0))
    q = (0.0016, 0.0028, math.radians(27.0))
    target = pp.turn_start(q[2], goal, b, params, get_plate(5))
    assert not pp.in_range(pp.travel_angle(q, target, b, params), params,
                           params.travel_margin)
    memory = pp.PreciseMemory(stage=2, hold_xy=(0.0, 0.0), probed=9)
    going = pp.decide(memory, 0.0, q, 1.3, get_plate(5), goal, params)
    assert going.direct
    assert going.target == pytest.approx(pp.approach_aim(goal, params, b))
    # ... which here needs less of the range (not all of its margin: phi
    # has drifted since the goal check; the goal check holds the start's).
    assert going.target_angle < pp.travel_angle(q, target, b, params)
    assert pp.in_range(going.target_angle, params)


def test_stage_two_aims_between_s_and_the_ray_as_far_as_its_angle_allows():
    # S needs 85.5 deg, beyond the range less travel_margin (79.9 deg), the
    # goal's ray 70.3 deg: stage 2 aims at the point between them whose
    # angle is just the margin inside the range (nearer S than the ray,
    # so the turn's sideways slide stays allowed for).
    params = pp.PrecisePlannerParams().validate()
    b = pp.belief(params)
    goal = (0.0171, 0.0155, math.radians(-13.0))
    q = (0.0025, 0.0028, math.radians(15.0))
    s = pp.travel_turn_start(q, goal, b, params, get_plate(5))
    aim = pp.approach_aim(goal, params, b)
    edge = params.angle_max - params.travel_margin
    assert pp.travel_angle(q, s, b, params) > edge > pp.travel_angle(
        q, aim, b, params) + math.radians(3.0)
    memory = pp.PreciseMemory(stage=2, hold_xy=(0.0, 0.0), probed=9)
    going = pp.decide(memory, 0.0, q, 1.3, get_plate(5), goal, params)
    assert going.direct
    target = np.array(going.target)
    share = np.dot(target - aim, np.subtract(s, aim)) / np.sum(
        np.subtract(s, aim) ** 2)
    assert 0.05 < share < 0.95
    assert np.linalg.norm(target - (aim + share * np.subtract(s, aim))) < \
        1e-6
    assert pp.travel_angle(q, going.target, b, params) == pytest.approx(
        edge, abs=math.radians(0.2))


def test_stage_two_hands_over_once_the_finger_is_as_far_out_as_its_aim():
    # The slide only goes out: once the pressure centre is as far from the
    # centre of mass as S's, S is out of reach, and sliding on carries the
    # finger past the goal (a held-out run slid 9 mm past S at the range's
    # end and ended 8.2 mm off).  Short of that radius stage 2 goes on.
    params = pp.PrecisePlannerParams().validate()
    b = pp.belief(params)
    plate = get_plate(3)
    goal = (0.014, 0.030, 0.0)
    s = pp.travel_turn_start((0.0, 0.0, 0.6), goal, b, params, plate)
    memory = pp.PreciseMemory(stage=2, hold_xy=(0.0, 0.0), probed=9)
    stages = {}
    for scale in (0.8, 1.05):
        q = (s[0] * scale + 0.002, s[1] * scale, 0.6)
        target = pp.travel_turn_start(q, goal, b, params, plate)
        assert math.hypot(q[0] - target[0], q[1] - target[1]) > \
            params.landing_tolerance
        assert pp.past_aim(q, target, b) == (scale > 1.0)
        stages[scale] = pp.decide(memory, 0.0, q, 0.5, plate, goal,
                                  params).stage
    assert stages == {0.8: pp.Stage.GOAL, 1.05: pp.Stage.ORIENTATION}


@pytest.mark.parametrize("q, goal", [
    ((0.004, 0.001, 0.3), (0.02, 0.025, -0.2)),
    ((-0.003, 0.001, 0.0), (0.015, 0.03, 0.5))])
def test_stage_two_aims_for_the_angle_its_travel_arrives_at(q, goal):
    # Stage 2's slide turns the plate on the way to S (10-14 deg here), and
    # the turn from S depends on the angle it starts at: S planned for the
    # arrival angle makes the model's travel and turn end at the aim.
    plate = get_plate(1)
    misses = []
    for iterations in (0, 2):
        params = pp.PrecisePlannerParams(
            travel_turn_iterations=iterations).validate()
        b = pp.belief(params)
        target = pp.travel_turn_start(q, goal, b, params, plate)
        arrived = pp.travel_rollout(q, target, b, params)
        assert abs(arrived[2] - q[2]) > math.radians(5.0)
        end = pp.simulate_turn(arrived, goal[2], b, params)
        aim = pp.approach_aim(goal, params, b)
        misses.append(math.hypot(end[0] - aim[0], end[1] - aim[1]))
    assert misses[0] > 3e-4
    assert misses[1] < 0.1 * misses[0]


def test_stage_two_travel_does_not_reach_for_a_target_behind():
    # The finger already farther out than S (a noisy image put it on S's
    # ray, the truth was beside it): the slide only goes out, so the
    # model's travel there ends at once, without the 40 deg that pursuing
    # S from behind turned the plate in the model.
    params = pp.PrecisePlannerParams().validate()
    b = pp.belief(params, (-0.001, 0.001, 0.0, 0.0, 0.0))
    q = (-0.0265, 0.0082, 0.1)
    assert pp.travel_rollout(q, (-0.0201, 0.0071), b, params)[2] == q[2]
    # ... while a target farther out is pursued, turning the plate.
    assert abs(pp.travel_rollout(q, (-0.034, 0.011), b, params)[2]
               - q[2]) > math.radians(1.0)


def test_no_finishing_pulse_takes_the_pad_off_the_plate():
    params = pp.PrecisePlannerParams().validate()
    b = pp.belief(params)
    plate = get_plate(6)                   # 50 mm wide: x within 10 mm
    goal = (0.0095, 0.03, 0.0)
    q = (0.0085, 0.026, 0.004)
    theta, duration, _, _ = pp.finish_pulse(q, goal, b, params, plate)
    if theta is not None:
        end = pp.roll(q, theta, duration, b, params)
        assert pp.pad_ok(end, plate, params)
    assert not pp.pad_ok((0.0125, 0.0, 0.0), plate, params)


def test_stage_one_stops_once_the_plate_spins():
    # At the range's end stage 1 no longer balances the centre of mass
    # above the finger and the plate spins: past guard_turn it stops.
    params = pp.PrecisePlannerParams().validate()
    start = (0.02, -0.03, 0.0)
    memory = pp.PreciseMemory(stage=int(pp.Stage.CENTRE), records=(
        estimation.PulseRecord(start, -1.2, 0.1, (0.02, -0.029, -0.3)),))
    goal = (0.01, 0.015, -0.5)
    spun = pp.decide(memory, 5.0, (0.019, -0.027, -1.8), -1.2,
                     get_plate(1), goal, params)
    assert spun.stage == int(pp.Stage.FAILED)
    assert spun.reason.startswith("stage 1 turned the plate -103 deg "
                                  "(guard_turn)")
    going = pp.decide(memory, 5.0, (0.019, -0.027, -1.6), -1.2,
                      get_plate(1), goal, params)
    assert going.stage == int(pp.Stage.CENTRE) and going.phase == "turn"


@pytest.mark.parametrize("params", [pp.PrecisePlannerParams(),
                                    PlannerParams()])
def test_both_controllers_export_the_same_ports(params):
    diagram = build_controller(get_plate(1), (0.01, 0.03, 0.3), params)
    outputs = {diagram.get_output_port(i).get_name()
               for i in range(diagram.num_output_ports())}
    inputs = {diagram.get_input_port(i).get_name()
              for i in range(diagram.num_input_ports())}
    assert outputs == {"gripper_pose_command", "vibration_command", "stage"}
    assert inputs == {"gripper_pose_measured", "object_pose_measured",
                      "object_pose_age", "vibration_state"}


def test_done_means_the_measured_pose_is_within_the_aims():
    params = pp.PrecisePlannerParams().validate()
    memory = pp.PreciseMemory(stage=3, hold_xy=(0.0, 0.0))
    goal = (0.0, 0.025, 0.0)
    done = pp.decide(memory, 1.0, (0.0, 0.0248, 0.001), 0.0,
                     get_plate(1), goal, params)
    assert done.stage == 4
    going = pp.decide(memory, 1.0, (0.0, 0.021, 0.0), 0.0, get_plate(1),
                      goal, params)
    assert going.stage == 3 and going.phase == "turn"
    assert going.pulse_length > 0


def test_fit_stays_in_the_plausible_box_and_weighs_recent_pulses():
    from vib2move_drake import estimation
    params = pp.PrecisePlannerParams().validate()
    weights = pp.fit_weights(params)
    # Pulses that only a 6 mm offset would explain: the fit stops at the box.
    model = estimation.estimated_model(params.model, [0.006, 0, 0, 0, 0])
    records = []
    q = (0.0, 0.02, 0.0)
    for k in range(6):
        theta = 0.2 * (-1) ** k
        end = estimation.pulse_end(q, theta, 0.1, model, 0.02, 0.005)
        records.append(estimation.PulseRecord(q, theta, 0.1, end))
        q = end
    x = estimation.fit(records, params.model, 0.02, None, weights)
    assert abs(x[0]) <= params.offset_bound + 1e-12
    assert abs(x[1]) <= params.offset_bound + 1e-12
    assert math.log(params.rc_scale_min) - 1e-12 <= x[2] <= \
        math.log(params.rc_scale_max) + 1e-12
    w = estimation.record_weights(5, weights)
    assert w[-1] == 1.0 and np.all(np.diff(w) > 0)


def test_stage_two_trim_explains_the_turn_the_model_did_not_predict():
    params = dataclasses.replace(pp.PrecisePlannerParams(),
                                 trim_gain=1.0).validate()
    nominal = pp.belief(params)
    true = pp.Belief(estimation.estimated_model(
        params.model, [0.0015, 0.0, 0.0, 0.0, 0.0]), nominal.speed)
    q, theta = (0.0, 0.015, 0.0), 0.05
    end = pp.roll(q, theta, 0.1, true, params)
    record = estimation.PulseRecord(q, theta, 0.1, end)
    trim = pp._trimmed(0.0, record, nominal, params)
    assert trim != 0.0
    # The nominal model at the angle less the trim turns as the plate did.
    again = pp.roll(q, theta - trim, 0.1, nominal, params)
    before = abs(float(pp.wrap_angle(pp.roll(q, theta, 0.1, nominal,
                                             params)[2] - end[2])))
    after = abs(float(pp.wrap_angle(again[2] - end[2])))
    assert after < 0.3 * before


def _model_turn(q, goal, params, b):
    """The model's stage-3 turn, the planner's pulses in closed loop."""
    memory = pp.PreciseMemory(stage=3, hold_xy=(0.0, 0.0))
    theta_e = 0.0
    for _ in range(20):
        if abs(pp.wrap_angle(goal[2] - q[2])) < params.finish_angle:
            break
        memory = pp._turn_pulse(memory, 0.0, q, goal, b, params, theta_e)
        theta_e = memory.target_angle
        q = pp.roll(q, theta_e, memory.pulse_length, b, params)
    return q


def test_two_pulse_turn_search_ends_nearer_the_aim():
    # One tilt for the whole turn reaches a curve of end points; a part
    # pulse or an outward pulse first reaches an area around it.
    on = pp.PrecisePlannerParams().validate()
    off = dataclasses.replace(on, turn_search=False).validate()
    b = pp.belief(on)
    goal = (-0.01, 0.03, -0.7)
    aim = pp.approach_aim(goal, on, b)
    misses = []
    for params in (off, on):
        end = _model_turn((0.0, 0.012, 0.0), goal, params, b)
        misses.append(math.hypot(end[0] - aim[0], end[1] - aim[1]))
    assert misses[1] < misses[0] - 0.001


def test_finish_charges_the_gripper_turn():
    # With the gripper far from a turn's angle, the finish takes pulses
    # whose angle is nearer the gripper's (less time turning).
    params = pp.PrecisePlannerParams().validate()
    free = dataclasses.replace(params, finish_time_weight=0.0).validate()
    b = pp.belief(params)
    goal = (0.0, 0.03, 0.0)
    q = (0.0005, 0.0285, 0.02)
    theta_e = 1.2
    charged = pp.finish_pulse(q, goal, b, params, None, theta_e)[0]
    uncharged = pp.finish_pulse(q, goal, b, free, None, theta_e)[0]
    assert charged is not None and uncharged is not None
    assert abs(charged - theta_e) <= abs(uncharged - theta_e) + 1e-9


def test_turn_that_would_take_the_pad_off_stops_the_run_instead():
    # A state a run reached on plate 1 with the gripper at the range's
    # end: the turn has no tilt left and only slides out.  Before, the
    # planner made the pulse and lost the plate; now it stops, held.
    params = pp.PrecisePlannerParams().validate()
    b = pp.belief(params)
    goal = (-0.02699, 0.00697, math.radians(20.78))
    memory = pp.PreciseMemory(stage=int(pp.Stage.ORIENTATION))
    stuck = pp._turn_pulse(memory, 1.0, (-0.0303, -0.046, math.radians(77.3)),
                           goal, b, params, 0.0, get_plate(1))
    assert stuck.stage == int(pp.Stage.FAILED)
    assert stuck.reason.startswith(
        "no turn keeps the pad on the plate: at -68.8 deg")
    # Farther in, the same turn is still made (at the range's end).
    going = pp._turn_pulse(memory, 1.0, (-0.0211, -0.0315, math.radians(76.8)),
                           goal, b, params, 0.0, get_plate(1))
    assert going.stage == int(pp.Stage.ORIENTATION)
    assert going.target_angle == pytest.approx(params.angle_min)


def test_stage_one_guard_allows_for_a_far_start():
    params = pp.PrecisePlannerParams().validate()
    b = pp.belief(params)
    record = estimation.PulseRecord((0.03, -0.04, 0.0), 0.0, 0.1,
                                    (0.03, -0.039, 0.0))
    memory = pp.PreciseMemory(records=(record,))
    # 50 mm at 2 mm per travel pulse: 25 pulses more than stage_guard.
    assert pp.centre_pulses(memory, b, params) == 25
    assert pp.centre_pulses(pp.PreciseMemory(), b, params) == 0


def test_an_ideal_plate_is_not_the_catalogued_anisotropic_one():
    from vib2move_drake.run import planner_for
    scenario = load_scenario("sim")
    scenario.planner = pp.PrecisePlannerParams()
    assert planner_for(scenario).plate_anisotropy
    scenario.station.plate.variation.enabled = False     # --ideal
    assert not planner_for(scenario).plate_anisotropy
    assert scenario.planner.plate_anisotropy              # not mutated
    paper = load_scenario("sim")
    assert planner_for(paper) is paper.planner


def test_the_finish_turns_towards_the_goal_angle_and_not_past_it():
    # At the goal point with only the angle off, the finishing pulse turns
    # the plate towards phi_g and stops there: no turn past it (which a
    # later pulse would have to undo from the hanging angle's other side).
    params = pp.PrecisePlannerParams().validate()
    b = pp.belief(params)
    plate = get_plate(1)
    goal = (0.0087, 0.022, math.radians(-15.9))
    for delta in (-2.0, -0.8, 0.8, 2.0):
        q = (goal[0], goal[1], goal[2] + math.radians(delta))
        theta, duration, _, _ = pp.finish_pulse(q, goal, b, params, plate)
        after = pp.roll(q, theta, duration, b, params)
        left = math.degrees(pp.wrap_angle(after[2] - goal[2]))
        assert abs(left) < min(abs(delta) / 5, math.degrees(
            params.aim_angle) / 2), delta
        assert math.hypot(after[0] - goal[0], after[1] - goal[1]) < 2e-4


def test_the_finish_takes_a_pulse_that_itself_brings_the_pose_nearer():
    # 2.4 mm short of the goal with the angle right (a state a bench run
    # reached): the greedy finish slides most of the way with the angle
    # kept, where the choice by whole model finishes takes a pulse that
    # leaves the pose farther (it trusts the model's later pulses).
    plate = get_plate(1)
    goal = (0.0087, 0.022, math.radians(-15.9))
    q = (0.0078, 0.0197, math.radians(-15.2))
    ends = {}
    for greedy in (True, False):
        params = pp.PrecisePlannerParams(finish_greedy=greedy).validate()
        b = pp.belief(params)
        theta, duration, _, here = pp.finish_pulse(q, goal, b, params,
                                                   plate)
        ends[greedy] = pp.goal_cost(pp.roll(q, theta, duration, b, params),
                                    goal, params)
    assert ends[True] < pp.FINISH_GAIN * here / 10
    assert ends[False] > 5 * ends[True]


def _stage_one(params, q, goal, truth_x, angles=None):
    """Stage 1's pulses on the model of ``truth_x``: the pose it hands
    over at (its gripper angles appended to ``angles``)."""
    truth = pp.belief(params, truth_x)
    memory = pp.PreciseMemory(stage=1, hold_xy=(0.0, 0.0))
    for _ in range(80):
        memory = pp.decide(memory, 0.0, q, 0.0, get_plate(1), goal, params)
        if memory.stage != 1:
            return q
        if angles is not None:
            angles.append(memory.target_angle)
        q = pp.roll(q, memory.target_angle, memory.pulse_length, truth,
                    params)
        memory = dataclasses.replace(memory, phase="observe",
                                     stage_pulses=memory.stage_pulses + 1)
    raise AssertionError("stage 1 did not end")


def _stage_one_recorded(params, q, goal, truth_x):
    """Stage 1 on the model of ``truth_x``, its pulses recorded: the pose
    it hands over at and the farthest it got from the centre of mass, m."""
    truth = pp.belief(params, truth_x)
    memory = pp.PreciseMemory(stage=int(pp.Stage.CENTRE), hold_xy=(0.0, 0.0))
    farthest = 0.0
    for _ in range(60):
        memory = pp.decide(memory, 0.0, q, 0.0, get_plate(6), goal, params)
        if memory.stage != int(pp.Stage.CENTRE):
            return q, farthest
        end = pp.roll(q, memory.target_angle, memory.pulse_length, truth,
                      params)
        memory = dataclasses.replace(
            memory, phase="observe", stage_pulses=memory.stage_pulses + 1,
            records=memory.records + (estimation.PulseRecord(
                q, memory.target_angle, memory.pulse_length, end),))
        q = end
        farthest = max(farthest, math.hypot(q[0], q[1]))
    raise AssertionError("stage 1 did not end")


def test_stage_one_hands_over_once_the_finger_has_passed_the_centre(
        monkeypatch):
    # A start 3.2 mm from the centre of mass, the pressure centre 2.8 mm
    # from the finger: stage 1's pulses carry the finger past the centre
    # of mass, where the angle that would bring it back is out of range.
    # It hands over there instead of running the finger out the far side
    # at the range's end (the narrow plate 6 lost its pad so).
    params = pp.PrecisePlannerParams().validate()
    truth_x = np.array([0.002, -0.002, 0.0, 0.0, 0.0])
    start, goal = (0.00302, 0.00106, math.radians(-13.0)), \
        (-0.0059, 0.018, math.radians(41.2))
    q, farthest = _stage_one_recorded(params, start, goal, truth_x)
    assert math.hypot(q[0], q[1]) < 2.0 * params.centre_radius
    assert farthest < 2.0 * params.centre_radius
    monkeypatch.setattr(pp, "passed_centre", lambda *args: False)
    _, farthest = _stage_one_recorded(params, start, goal, truth_x)
    assert farthest > 0.01


@pytest.mark.parametrize("start, goal", [
    ((0.02, -0.035, 0.0), (0.0, 0.03, 0.6)),
    ((-0.025, -0.03, 0.3), (0.01, 0.03, -0.2))])
def test_stage_one_turns_the_plate_to_the_goal_angle_on_its_way_in(start,
                                                                    goal):
    # By the swept-area rule, a slide aimed beside the centre of mass
    # turns the plate: stage 1 does the turn the goal needs on the way in,
    # on a plate whose pressure centre and r c differ from the model's.
    params = pp.PrecisePlannerParams().validate()
    truth_x = np.array([0.0008, -0.0005, math.log(1.1), 0.0, 0.0])
    q = _stage_one(params, start, goal, truth_x)
    straight = _stage_one(dataclasses.replace(params, steer_offset=0.0),
                          start, goal, truth_x)
    assert math.hypot(q[0], q[1]) < params.centre_radius
    left = abs(float(pp.wrap_angle(goal[2] - q[2])))
    assert left < math.radians(6.0)
    assert abs(float(pp.wrap_angle(goal[2] - straight[2]))) > 2.0 * left


def test_stage_one_zigzags_over_its_first_pulses_only():
    # The zig-zag identifies the plate in its first pulses; after them
    # stage 1 goes straight (each zig-zag pulse swings the gripper by
    # twice the tilt; a straight one by the plate's turn, as it steers).
    params = pp.PrecisePlannerParams().validate()
    angles = []
    _stage_one(params, (0.02, -0.035, 0.0), (0.0, 0.03, 0.6),
               np.zeros(estimation.SIZE), angles)
    swings = np.abs(np.diff(angles))
    n = params.zigzag_pulses
    assert len(angles) > n + 3
    assert np.all(swings[:n - 1] > 1.5 * params.zigzag_tilt)
    assert np.all(swings[n:] < 2.0 * params.zigzag_tilt / 3.0)


def _stage_three(params, q, goal, truth, pulses=7):
    """Stage 3's pulses on the model ``truth``: the angles left to phi_g
    after each (rad) and the last pose."""
    memory = pp.PreciseMemory(stage=3, hold_xy=(0.0, 0.0),
                              history=((3, 0.0, 0),))
    left = []
    for _ in range(pulses):
        memory = pp.decide(memory, 0.0, q, 0.0, get_plate(1), goal, params)
        if memory.stage != 3 or abs(pp.wrap_angle(goal[2] - q[2])) < \
                params.finish_angle:
            break
        end = pp.roll(q, memory.target_angle, memory.pulse_length, truth,
                      params)
        memory = dataclasses.replace(
            memory, phase="observe", stage_pulses=memory.stage_pulses + 1,
            pulses=memory.pulses + 1, records=memory.records + (
                estimation.PulseRecord(q, memory.target_angle,
                                       memory.pulse_length, end),))
        q = end
        left.append(float(pp.wrap_angle(goal[2] - q[2])))
    return left, q


def test_turn_pulses_shrink_after_an_overshoot(monkeypatch):
    # A plate that turns in proportion to the torque (the physics plant's
    # load-proportional behaviour, here with a smaller r c than believed)
    # overshoots phi_g; turn and counter-turn then overshoot further each
    # time while the finger slides out.  Halving the pulse after each
    # overshoot converges.
    params = pp.PrecisePlannerParams().validate()
    truth = pp.Belief(dataclasses.replace(
        params.model, modified=False, norm_length=1e-6, c=0.7),
        params.slide_speed_estimate)
    start, goal = (0.0, 0.03, 0.0), (0.0, 0.033, 0.7)
    left, q = _stage_three(params, start, goal, truth)
    assert abs(left[0]) > math.radians(10.0) and left[0] < 0   # overshot
    assert abs(left[-1]) < params.finish_angle
    assert math.hypot(q[0], q[1]) < 0.04
    monkeypatch.setattr(pp, "OVERSHOOT_SHRINK", 1.0)
    swinging, out = _stage_three(params, start, goal, truth)
    assert min(abs(v) for v in swinging) > math.radians(15.0)
    assert math.hypot(out[0], out[1]) > 0.055


def _pursuit_records(seed, truth, params, noise, step=0.002):
    """Pulses as stage 2 makes them: each angle chosen from the *measured*
    pose (a zig-zag about the hanging angle, then aiming at the goal's ray
    4 mm ahead, by the nominal model), the plate moving by ``truth``,
    every observation with white ``noise`` (m, m, rad std).  Returns the
    records and the true poses (the start's first)."""
    nominal = pp.belief(params)
    centre = nominal.model.pressure_centre
    rng = np.random.default_rng(seed)
    records, q, zig = [], (0.001, -0.004, 0.3), 1
    true_poses = [q]
    seen = tuple(np.array(q) + rng.normal(0.0, noise))
    for k in range(26):
        if k < 8:
            theta = pp.hang_angle(seen, centre) + zig * math.radians(10)
            zig = -zig
        else:
            theta = pp.aim_above(seen, (0.0, seen[1] + 0.004), centre)
        q = estimation.pulse_end(q, theta, 0.1, truth.model, truth.speed,
                                 step)
        end = tuple(np.array(q) + rng.normal(0.0, noise))
        records.append(estimation.PulseRecord(seen, theta, 0.1, end))
        true_poses.append(q)
        seen = end
    return records, np.array(true_poses)


def test_fitting_the_poses_too_removes_the_measured_starts_bias():
    # 1 mm / 0.5 deg an image, two images an observation (the bench's
    # white noise): rolled out from measured starts, the pressure-centre
    # offset comes out biased towards the angles' own noise; with the
    # poses estimated too it does not.
    params = pp.PrecisePlannerParams().validate()
    truth_x = np.array([0.0018, 0.0, math.log(0.92), 0.0, 0.0])
    truth = pp.belief(params, truth_x)
    noise = np.array([0.001, 0.001, math.radians(0.5)]) / math.sqrt(2)
    weights = pp.fit_weights(params)
    old, joint = [], []
    for seed in range(6):
        records, _ = _pursuit_records(seed, truth, params, noise)
        x = estimation.fit(records, params.model, 0.02, None, weights)
        xj, _, poses = estimation.fit_with_poses(records, params.model, 0.02,
                                              None, weights)
        old.append(math.hypot(*(x[:2] - truth_x[:2])))
        joint.append(math.hypot(*(xj[:2] - truth_x[:2])))
        assert poses.shape == (len(records) + 1, 3)
    assert np.mean(old) > 0.0006
    assert np.mean(joint) < 0.5 * np.mean(old)
    assert np.mean(joint) < 0.0005


def test_fitting_the_poses_without_noise_finds_the_plate_and_the_poses():
    params = pp.PrecisePlannerParams().validate()
    truth_x = np.array([0.0012, -0.0008, math.log(1.1), math.log(0.95),
                        0.0])
    truth = pp.belief(params, truth_x)
    # (The pulses rolled out with the fit's own time step.)
    records, _ = _pursuit_records(0, truth, params, np.zeros(3),
                                  pp.fit_weights(params).step)
    x, _, poses = estimation.fit_with_poses(
        records, params.model, params.slide_speed_estimate, None,
        pp.fit_weights(params), free=[True, True, True, True, False])
    assert x[:2] == pytest.approx(truth_x[:2], abs=1e-4)
    assert math.exp(x[2]) == pytest.approx(1.1, rel=0.02)
    assert math.exp(x[3]) == pytest.approx(0.95, rel=0.01)
    measured = [records[0].start] + [r.end for r in records]
    measured = np.array(measured)
    assert poses[:, :2] == pytest.approx(measured[:, :2], abs=5e-5)
    assert poses[:, 2] == pytest.approx(measured[:, 2], abs=3e-4)
    # Only the last pulses' poses are unknowns beyond the window.
    _, _, recent = estimation.fit_with_poses(
        records, params.model, params.slide_speed_estimate, None,
        pp.fit_weights(params), window=5)
    assert recent.shape == (6, 3)


def _camera_records(seed, truth, params):
    """Stage-2-like pulses (a zig-zag, a pursuit of the goal's ray) and
    then stage-3-like turns (60 deg tilts), each angle chosen from the
    measured pose, the plate moving by ``truth``, every observation seen
    through the simulated camera's correlated error alone (seeded
    :class:`PoseBias` on the plate's pose in P, the gripper at the origin
    at the pulse's angle).  Returns the records (with the gripper poses)
    and the true poses."""
    centre = pp.belief(params).model.pressure_centre
    bias = PoseBias(PoseSensorConfig(), seed)

    def seen(q, theta):
        gripper = (0.0, 0.0, theta)
        q_o = se2.compose_inverse(gripper, q)
        z = se2.relative(q_o + bias(q_o), gripper)
        return tuple(float(v) for v in z), gripper

    q, zig = (0.001, -0.004, 0.3), 1
    z, gripper = seen(q, hang_angle(q, centre))
    records, true_poses = [], [q]
    for k in range(30):
        if k < 8:
            theta = hang_angle(z, centre) + zig * math.radians(10)
            zig = -zig
        elif k < 22:
            theta = pp.aim_above(z, (0.0, z[1] + 0.004), centre)
        else:
            theta = hang_angle(z, centre) + math.radians(60)
        duration = 0.1 if k < 22 else 0.25
        q = estimation.pulse_end(q, theta, duration, truth.model,
                                 truth.speed, 0.002)
        end, at = seen(q, theta)
        records.append(estimation.PulseRecord(z, theta, duration, end,
                                              gripper, at))
        true_poses.append(q)
        z, gripper = end, at
    return records, np.array(true_poses)


def test_modelling_the_camera_bias_keeps_it_out_of_the_offset():
    # The camera's correlated error moves every image of a place alike:
    # taken for the finger's position, it shifts the pressure-centre
    # offset the fit infers (the offset is the pressure centre's place
    # less the finger's).  With the error an unknown of the fit, correlated
    # as the camera's is, the offset comes out nearer the truth.
    params = pp.PrecisePlannerParams().validate()
    truth_x = np.array([0.0015, 0.001, math.log(0.92), 0.0, 0.0])
    truth = pp.belief(params, truth_x)
    weights = pp.fit_weights(params)
    plain, modelled = [], []
    for seed in range(8):
        records, _ = _camera_records(seed, truth, params)
        x, _, _ = estimation.fit_with_poses(records, params.model, 0.02,
                                            None, weights)
        xb, _, _ = estimation.fit_with_poses(
            records, params.model, 0.02, None, weights,
            camera=pp.camera_belief(params))
        plain.append(math.hypot(*(x[:2] - truth_x[:2])))
        modelled.append(math.hypot(*(xb[:2] - truth_x[:2])))
    assert np.mean(plain) > 0.0003
    assert np.mean(modelled) < 0.75 * np.mean(plain)
    # Without the records' gripper poses there is no bias to model.
    bare = [dataclasses.replace(r, start_gripper=(), end_gripper=())
            for r in records]
    assert estimation.fit_with_poses(
        bare, params.model, 0.02, None, weights,
        camera=pp.camera_belief(params))[0] == pytest.approx(x)


def test_the_camera_bias_prior_correlates_nearby_poses_only():
    camera = estimation.CameraBias()
    grippers = [(0.0, 0.0, 0.2)] * 3
    # Plate poses in P 1 mm and 100 mm apart: the first two share their
    # error, the third's is its own.
    measured = [se2.relative(q_o, g) for q_o, g in zip(
        [(0.0, 0.0, 0.0), (0.001, 0.0, 0.0), (0.1, 0.0, 0.0)], grippers)]
    jacobians, precision = estimation.bias_terms(measured, grippers,
                                                 camera)
    covariance = np.linalg.inv(precision)
    sd = np.sqrt(np.diag(covariance))
    assert sd[0] == pytest.approx(camera.position, rel=1e-6)
    assert sd[2] == pytest.approx(camera.angle, rel=1e-6)
    corr = covariance / np.outer(sd, sd)
    assert corr[0, 3] > 0.95            # x at 1 mm apart
    assert abs(corr[0, 6]) < 1e-3       # x at 100 mm apart
    # q_r's angle is the gripper's less the plate's: an error of +1 on
    # the plate's angle is -1 on q_r's.
    assert jacobians[0][2, 2] == pytest.approx(-1.0)


def test_decisions_use_the_fitted_pose_which_is_nearer_the_truth():
    # The fit's estimate of the present pose combines its images with the
    # pulses before it through the model: nearer the true pose than the
    # averaged images, on stage-2-like pulses with the bench's white noise.
    params = pp.PrecisePlannerParams().validate()
    truth = pp.belief(params, [0.0018, 0.0, math.log(0.92), 0.0, 0.0])
    noise = np.array([0.001, 0.001, math.radians(0.5)]) / math.sqrt(2)
    measured_error, fitted_error = [], []
    for seed in range(6):
        records, true_poses = _pursuit_records(seed, truth, params, noise)
        memory = pp.PreciseMemory(records=tuple(records[:-1]),
                                  pending=(records[-1].start,
                                           records[-1].theta,
                                           records[-1].duration),
                                  last_q_r=records[-1].start,
                                  stage=int(pp.Stage.GOAL))
        memory = pp._observed(
            dataclasses.replace(memory, frames=(records[-1].end,)), 10.0,
            (0.0, 0.0, 0.0), get_plate(1), (0.0, 0.06, 0.3), params)
        q = memory.last_q_r   # the next pulse's recorded start: measured
        assert q == pytest.approx(records[-1].end, abs=1e-12)
        fitted = pp.decision_pose(memory, q, params)
        measured_error.append(math.dist(q[:2], true_poses[-1][:2]))
        fitted_error.append(math.dist(fitted[:2], true_poses[-1][:2]))
        off = dataclasses.replace(params, decide_on_fit=False)
        assert pp.decision_pose(memory, q, off) == q
    assert np.mean(fitted_error) < 0.6 * np.mean(measured_error)

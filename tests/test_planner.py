"""The stage planner's plain functions: geometry, stage logic, goal checks,
the mode machine's safety rules, its parameters, and the end of a run in a
Simulator."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import Simulator, SimulatorStatus

from vib2move_drake import limit_surface, ports
from vib2move_drake.limit_surface import LimitSurfaceParams
from vib2move_drake.planner import (ANGLE_COMMAND, Phase, PlannerMemory,
                                    PlannerParams, Stage, StagePlanner,
                                    aim_above, check_goal,
                                    correction_error, correction_gain,
                                    goal_target, hang_angle, min_lever_arm,
                                    orientation_angle, orientation_pulse,
                                    outcome_message, planner_step,
                                    predicted_turn, rollout, stage2_target,
                                    start_memory)
from vib2move_drake.plates import get_plate

PARAMS = PlannerParams()
PLATE = get_plate(1)


@pytest.mark.parametrize("q_r", [(0.0, -0.04, 0.0), (0.02, -0.03, 0.3),
                                 (-0.015, -0.02, -0.4)])
def test_aim_above_puts_the_centre_straight_above_and_the_plate_slides_to_it(
        q_r):
    q_r = np.array(q_r)
    theta = aim_above(q_r, (0.0, 0.0))
    q_o = limit_surface.object_pose([0.0, 0.0, theta], q_r)
    assert q_o[0] == pytest.approx(0.0, abs=1e-12)      # straight above
    assert q_o[1] > 0.0
    # One model pulse moves the finger straight towards the centre.
    after = limit_surface.predict_path(q_r, theta, PARAMS.model, 1e-4, 20)[-1]
    assert after[2] == pytest.approx(q_r[2], abs=1e-9)   # no rotation
    assert np.hypot(*after[:2]) == pytest.approx(
        np.hypot(*q_r[:2]) - 0.002, abs=1e-9)


def test_hanging_angle_is_an_equilibrium_and_a_tilt_turns_the_plate_back():
    q_r = np.array([0.01, 0.03, 0.2])
    hang = hang_angle(q_r)
    assert predicted_turn(q_r, hang, PARAMS) == pytest.approx(0.0, abs=1e-12)
    # Tilting counter-clockwise lets gravity swing the plate so phi grows,
    # by less than the tilt.
    turn = predicted_turn(q_r, hang + 0.2, PARAMS)
    assert 0.0 < turn < 0.2


def test_stage3_tilts_fully_and_sizes_the_pulse_to_the_remaining_turn():
    q_r = np.array([0.01, 0.03, 0.0])
    hang = hang_angle(q_r)
    for goal_phi in (0.05, -0.08):
        theta = orientation_angle(q_r, goal_phi, PARAMS)
        # The whole tilt, towards the goal angle ...
        assert theta - hang == pytest.approx(math.copysign(PARAMS.max_tilt,
                                                           goal_phi))
        # ... for as long as the model needs to turn the plate to phi_g.
        length = orientation_pulse(q_r, theta, goal_phi, PARAMS)
        assert PARAMS.min_pulse < length < PARAMS.pulse_duration
        end = rollout(q_r, theta, PARAMS, length)[-1]
        assert end[2] == pytest.approx(goal_phi, rel=0.1)
        # Why the large tilt: the plate turns about a point near the pad,
        # so the finger moves far less than when a small tilt (0.1 rad)
        # turns it by the same angle.
        small = hang + math.copysign(0.1, goal_phi)
        slow = rollout(q_r, small, PARAMS, orientation_pulse(
            q_r, small, goal_phi, PARAMS))[-1]
        assert slow[2] == pytest.approx(goal_phi, rel=0.1)
        assert np.hypot(*(end[:2] - q_r[:2])) < 0.3 * np.hypot(
            *(slow[:2] - q_r[:2]))
    # A turn larger than the longest pulse gives takes the longest pulse.
    theta = orientation_angle(q_r, 1.0, PARAMS)
    assert orientation_pulse(q_r, theta, 1.0, PARAMS) == PARAMS.max_turn_pulse
    # Where the angle range ends first, the tilt stops short of it.
    q_r = np.array([0.03, 0.01, 0.0])             # hangs at 71.6 deg
    theta = orientation_angle(q_r, 0.3, PARAMS)
    assert hang_angle(q_r) < theta < PARAMS.angle_max
    assert theta == pytest.approx(PARAMS.angle_max - 0.01)


def test_stage2_target_lets_the_models_stage3_end_on_the_goal_point():
    params = dataclasses.replace(PARAMS, compensate_drift=True)
    goal = (0.0, 0.03, 0.6)
    target = stage2_target(0.0, goal, PLATE, params)
    # Short of the goal, by stage 3's drift ...
    assert 0.5e-3 < math.hypot(target[0] - goal[0], target[1] - goal[1]) \
        < 15e-3
    from vib2move_drake.planner import predict_orientation_stage
    end = predict_orientation_stage((*target, 0.0), goal[2], params)
    uncompensated = predict_orientation_stage((*goal[:2], 0.0), goal[2],
                                              params)
    # ... so that the model's stage 3 ends nearer the goal point.
    assert math.hypot(end[0] - goal[0], end[1] - goal[1]) < 0.3 * math.hypot(
        uncompensated[0] - goal[0], uncompensated[1] - goal[1])
    # Off (the default): the goal point itself.
    assert stage2_target(0.0, goal, PLATE, PARAMS) == pytest.approx(goal[:2])


def test_pi_error_is_the_rotation_the_model_did_not_predict():
    q_e = np.array([0.0, 0.0, 0.3])
    before = np.array([0.0, -0.03, 0.0])
    after = np.array([0.0, -0.028, 0.02])
    # Turned 0.02 rad during a nominal 2 mm slide that the model said would
    # not turn it: the pressure centre is (r c)^2 * 0.02 / 2 mm off.
    offset = correction_error(Stage.GOAL, before, after, q_e, (0, 0.04, 0),
                              PARAMS)
    assert offset == pytest.approx(PARAMS.model.torsion_radius ** 2 * 0.02
                                   / 0.002)
    # Predicted by the model (the feedforward asked for it): no error.
    assert correction_error(Stage.GOAL, before, after, q_e, (0, 0.04, 0),
                            PARAMS, predicted=after) == 0.0
    # The gain turns metres into a tilt: 1 / h, h the centre of mass's
    # height above the finger.
    q_o = limit_surface.object_pose(q_e, after)
    assert correction_gain(Stage.GOAL, after, q_e, PARAMS) == pytest.approx(
        1.0 / (q_o[1] - q_e[1]))
    assert correction_gain(Stage.ORIENTATION, after, q_e, PARAMS) == 1.0


def test_goal_target_joins_the_ray_from_the_centre_to_the_goal():
    goal = (0.0, 0.04, 0.0)
    assert goal_target((0.003, -0.002, 0.0), goal, PARAMS) == pytest.approx(
        (0.0, PARAMS.goal_lookahead))
    assert goal_target((0.0, 0.035, 0.0), goal, PARAMS) == pytest.approx(
        goal[:2])


def test_refuses_a_pad_off_the_plate_with_the_numbers():
    with pytest.raises(ValueError, match=r"goal 40\.0,0\.0 mm puts the 30 mm "
                                         r"pad 10\.0 mm over the edge"):
        check_goal(PLATE, (0.0, -0.04, 0.0), (0.04, 0.0, 0.0), PARAMS)
    with pytest.raises(ValueError, match=r"^start .* over the edge"):
        check_goal(PLATE, (0.0, -0.07, 0.0), (0.0, 0.03, 0.0), PARAMS)


def test_refuses_angles_outside_the_range_naming_the_stage():
    # The finger above the centre: stage 1 would need the plate upside down.
    with pytest.raises(ValueError, match=r"stage 1 \(centre\) at the start "
                                         r"needs gripper angle -?180\.0 deg, "
                                         r"outside the angle range"):
        check_goal(PLATE, (0.0, 0.04, 0.0), (0.0, 0.03, 0.0), PARAMS)
    # Goal below the centre: stage 2 cannot put it above the finger.
    with pytest.raises(ValueError, match=r"stage 2 \(goal point\) needs "
                                         r"gripper angle"):
        check_goal(PLATE, (0.0, -0.04, 0.0), (0.0, -0.03, 0.0), PARAMS)
    # Stage 3 hangs the plate at phi_g: 80 deg more is beyond 75.9 deg.
    with pytest.raises(ValueError, match=r"stage 3 \(orientation\) at the "
                                         r"goal needs gripper angle 80\.0"):
        check_goal(PLATE, (0.0, -0.04, 0.0), (0.0, 0.03, math.radians(80)),
                   PARAMS)


def test_refuses_a_goal_without_lever_arm_and_accepts_it_without_a_turn():
    lever = min_lever_arm(PARAMS)
    # At the lever arm the tilted plate pivots under the pad (and not below).
    q = np.array([0.0, lever * 1.01, 0.0])
    assert limit_surface.is_near_rotation(q, hang_angle(q) + PARAMS.max_tilt,
                                          PARAMS.model)
    with pytest.raises(ValueError, match=r"lever arm: goal point 0\.0,6\.0 mm"
                                         r" is 6\.0 mm from the plate's "
                                         r"centre, less than the 10\.8 mm"):
        check_goal(PLATE, (0.0, -0.04, 0.0), (0.0, 0.006, 0.3), PARAMS)
    check_goal(PLATE, (0.0, -0.04, 0.0), (0.0, 0.006, 0.0), PARAMS)
    check_goal(PLATE, (0.0, -0.04, 0.0), (0.01, 0.03, 0.3), PARAMS)


def _memory_turned(t=1.0):
    memory = start_memory(PlannerMemory(), 0.0, [0.0, 0.0, 0.0])
    return dataclasses.replace(memory, phase="turn", phase_start=t,
                               target_angle=0.0, turn_from=0.0)


def test_never_vibrates_on_a_stale_pose_and_fails_when_it_stays_stale():
    goal = (0.01, 0.03, 0.3)
    q_e, q_o = [0.0, 0.0, 0.0], [0.0, 0.04, 0.0]
    memory = _memory_turned()
    fresh = planner_step(memory, 1.01, q_e, q_o, 0.05, 0.0, PLATE, goal,
                         PARAMS)
    assert fresh.phase == "pulse"
    stale = planner_step(memory, 1.01, q_e, q_o, 0.3, 0.0, PLATE, goal,
                         PARAMS)
    assert stale.phase == "turn"                 # holds still
    later = planner_step(stale, 1.01 + PARAMS.stale_timeout + 0.01, q_e, q_o,
                         0.3 + PARAMS.stale_timeout, 0.0, PLATE, goal,
                         PARAMS)
    assert later.stage == Stage.FAILED
    assert later.reason.startswith("plate pose stale")
    # A pulse under way stops as soon as the pose goes stale.
    pulsing = dataclasses.replace(fresh, phase_start=1.01)
    stopped = planner_step(pulsing, 1.03, q_e, q_o, 0.3, 0.0, PLATE, goal,
                           PARAMS)
    assert stopped.phase == "settle" and stopped.pulses == 1


def test_time_budget_and_lost_plate_fail_with_a_reason():
    goal = (0.01, 0.03, 0.3)
    memory = _memory_turned()
    over = planner_step(memory, PARAMS.time_budget + 0.01, [0, 0, 0],
                        [0, 0.04, 0], 0.05, 0.0, PLATE, goal, PARAMS)
    assert over.stage == Stage.FAILED and "time budget" in over.reason
    observe = dataclasses.replace(memory, phase="observe", phase_start=0.5)
    # The camera sees the finger 80 mm right of the centre of a 90 mm plate.
    lost = planner_step(observe, 1.0, [0, 0, 0], [-0.08, 0.0, 0.0], 0.05,
                        0.0, PLATE, goal, PARAMS)
    assert lost.stage == Stage.FAILED
    assert lost.reason.startswith("plate lost: the pad overhangs the "
                                  "plate's edge by 50.0 mm")


def test_a_stage_without_progress_fails_after_its_pulse_budget():
    goal = (0.01, 0.03, 0.3)
    memory = dataclasses.replace(_memory_turned(), phase="observe",
                                 phase_start=0.5,
                                 stage_pulses=PARAMS.max_stage_pulses)
    failed = planner_step(memory, 1.0, [0, 0, 0], [0.0, 0.04, 0.0], 0.05,
                          0.0, PLATE, goal, PARAMS)
    assert failed.stage == Stage.FAILED
    assert failed.reason == (f"no progress: stage centre still 40.0 mm from "
                             f"its end after {PARAMS.max_stage_pulses} pulses")


def test_correction_gain_heights_are_parameters():
    q_e = np.array([0.0, 0.0, 0.0])
    low = np.array([0.0, -0.007, 0.0])          # centre of mass 7 mm above
    assert correction_gain(Stage.CENTRE, low, q_e, PARAMS) == \
        pytest.approx(1.0 / 0.01)               # h counted as 10 mm
    params = dataclasses.replace(PARAMS, min_gain_height=0.008)
    assert correction_gain(Stage.CENTRE, low, q_e, params) == 0.0
    params = dataclasses.replace(PARAMS, gain_height_floor=0.005)
    assert correction_gain(Stage.CENTRE, low, q_e, params) == \
        pytest.approx(1.0 / 0.007)


def test_tuning_constants_are_fields_with_the_former_values():
    assert PARAMS.reaim_angle == math.radians(2.0)
    assert PARAMS.min_tilt_room == math.radians(1.0)
    assert (PARAMS.min_gain_height, PARAMS.gain_height_floor) == (0.005, 0.01)
    assert PARAMS.tilt_range_margin == 0.01
    assert PARAMS.turn_probe_steps == 8
    assert PARAMS.clamped_progress_fraction == 0.25
    assert (PARAMS.drift_angle_fraction, PARAMS.drift_max_pulses) == (0.25, 30)
    assert (PARAMS.drift_iterations, PARAMS.drift_max_compensation) == \
        (3, 0.015)
    assert PARAMS.pass_radius_factor == 2.0
    # The tilt margin is the one orientation_angle keeps from the range.
    q_r = np.array([0.03, 0.01, 0.0])
    params = dataclasses.replace(PARAMS, tilt_range_margin=0.05)
    assert orientation_angle(q_r, 0.3, params) == pytest.approx(
        PARAMS.angle_max - 0.05)
    # The probe's step count changes the rollout, not the answer's sense.
    coarse = dataclasses.replace(PARAMS, turn_probe_steps=2)
    q_r = np.array([0.01, 0.03, 0.2])
    turn = predicted_turn(q_r, hang_angle(q_r) + 0.2, coarse)
    assert 0.0 < turn < 0.2
    assert turn != predicted_turn(q_r, hang_angle(q_r) + 0.2, PARAMS)


def test_rollout_is_the_models_single_state_path():
    q_r = np.array([0.01, 0.03, 0.0])
    path = rollout(q_r, 0.4, PARAMS, 0.1)
    assert path.shape == (11, 3)
    expected = limit_surface.predict_path(
        q_r, 0.4, PARAMS.model, PARAMS.slide_speed_estimate * PARAMS.plan_step,
        10)
    np.testing.assert_array_equal(path, expected)
    q = q_r
    for row in path[1:]:
        q = limit_surface.step(q, 0.4, PARAMS.model,
                               PARAMS.slide_speed_estimate * PARAMS.plan_step)
        np.testing.assert_array_equal(row, q)


@pytest.mark.parametrize("field, value, message", [
    ("r_error", 0.0, "r_error = 0 m is out of range; accepted range is "
                     "[0.0001, 0.05] m"),
    ("reaim_angle", 1.0, "reaim_angle = 1 rad is out of range; accepted "
                         "range is [0, 0.5] rad"),
    ("min_gain_height", -0.001, "min_gain_height = -0.001 m is out of range"),
    ("turn_probe_steps", 0, "turn_probe_steps = 0 is out of range; accepted "
                            "range is [1, 1000]"),
    ("turn_probe_steps", 2.5, "turn_probe_steps must be a whole number"),
    ("clamped_progress_fraction", 1.5, "clamped_progress_fraction = 1.5 is "
                                       "out of range; accepted range is "
                                       "[0, 1]"),
    ("drift_max_pulses", 0, "drift_max_pulses = 0 is out of range"),
    ("pass_radius_factor", 0.5, "pass_radius_factor = 0.5 is out of range"),
    ("slide_speed_estimate", 0.0, "slide_speed_estimate = 0 m/s is out of "
                                  "range"),
    ("model", LimitSurfaceParams(c=2.0), "c = 2 is out of range"),
])
def test_bad_planner_parameters_name_the_field_and_range(field, value,
                                                         message):
    params = PlannerParams(**{field: value})      # no check until validate
    with pytest.raises(ValueError) as error:
        params.validate()
    assert message in str(error.value)
    with pytest.raises(ValueError):
        StagePlanner(PLATE, (0.01, 0.03, 0.3), params)


def test_planner_params_load_from_yaml_with_the_model_nested():
    params = yaml_load_typed(schema=PlannerParams, data="""
r_error: 0.004
max_touchups: 2
reaim_angle: 0.05
model:
  c: 0.7
  pressure_centre: [0.001, 0.0]
""", defaults=PlannerParams())
    assert params.validate() is params
    assert (params.r_error, params.max_touchups, params.reaim_angle) == (
        0.004, 2, 0.05)
    assert params.model.c == 0.7
    assert params.model.pressure_centre == [0.001, 0.0]
    assert params.model.pad_radius == 0.015       # default kept
    assert params.time_budget == PARAMS.time_budget


def test_min_lever_arm_follows_a_changed_params():
    params = PlannerParams()
    lever = min_lever_arm(params)
    assert lever == min_lever_arm(PlannerParams())
    params.max_tilt = math.radians(20.0)         # a smaller tilt needs more
    assert min_lever_arm(params) > lever
    params.max_tilt = PARAMS.max_tilt
    params.model.c = 0.4                         # a smaller r c needs less
    assert min_lever_arm(params) < lever


def test_phases_are_an_enum_that_compares_with_their_names():
    assert [p.value for p in Phase] == ["observe", "aim", "turn", "pulse",
                                        "settle", "stopped"]
    assert Phase.PULSE == "pulse" and Phase("turn") is Phase.TURN
    assert PlannerMemory().phase is Phase.OBSERVE
    memory = _memory_turned()
    failed = planner_step(memory, PARAMS.time_budget + 0.01, [0, 0, 0],
                          [0, 0.04, 0], 0.05, 0.0, PLATE, (0.01, 0.03, 0.3),
                          PARAMS)
    assert failed.phase is Phase.STOPPED
    assert outcome_message(failed).startswith("planner failed: time budget")
    assert outcome_message(memory) == ""


def _planner_simulator(q_r, goal):
    """A StagePlanner alone, its inputs fixed: the gripper at the origin,
    the camera seeing the plate with the finger at ``q_r``, fresh."""
    planner = StagePlanner(PLATE, goal, PARAMS)
    simulator = Simulator(planner)
    context = simulator.get_mutable_context()
    q_e = np.zeros(3)
    inputs = {ports.GRIPPER_POSE_MEASURED: q_e,
              ports.OBJECT_POSE_MEASURED: limit_surface.object_pose(q_e, q_r),
              ports.OBJECT_POSE_AGE: [0.0], ports.VIBRATION_STATE: [0.0],
              ANGLE_COMMAND: [0.0]}
    for name, value in inputs.items():
        planner.GetInputPort(name).FixValue(context, np.asarray(value, float))
    return planner, simulator, context


@pytest.mark.parametrize("q_r, goal, message", [
    # The pad 50 mm over the plate's edge: the first observation fails.
    ((0.08, 0.0, 0.0), (0.01, 0.03, 0.3),
     "planner failed: plate lost: the pad overhangs the plate's edge by "
     "50.0 mm"),
    # Within r_error of the centre and of a goal point there, at its angle.
    ((0.0, 0.0025, 0.0), (0.0, 0.003, 0.0), "planner done: goal reached"),
])
def test_the_planner_ends_the_simulation_with_its_message(q_r, goal,
                                                          message):
    planner, simulator, context = _planner_simulator(np.array(q_r), goal)
    status = simulator.AdvanceTo(5.0)
    assert status.reason() == \
        SimulatorStatus.ReturnReason.kReachedTerminationCondition
    assert status.system() is planner
    assert status.message().startswith(message)
    assert message in status.FormatMessage()
    assert context.get_time() < 0.1                   # stopped early
    memory = planner.memory(context)
    assert memory.stage in (Stage.DONE, Stage.FAILED)
    assert memory.phase is Phase.STOPPED
    assert planner.GetOutputPort(ports.VIBRATION_COMMAND).Eval(
        context)[0] == 0.0
    # Advancing again stops at the planner's next update.
    again = simulator.AdvanceTo(5.0)
    assert again.reason() == \
        SimulatorStatus.ReturnReason.kReachedTerminationCondition
    assert context.get_time() <= status.return_time() + PARAMS.update_period

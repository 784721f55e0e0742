"""The iiwa in the closed loop: the simulated station with the arm between
the gripper actuator and the plate; arm failures and Ctrl-C mid-run."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from vib2move_drake import ports
from vib2move_drake.run import build_run_diagram, run_reconfiguration
from vib2move_drake.planner import Stage
from vib2move_drake.recording import Recording
from vib2move_drake.robot.systems import IIWA_POSITION_COMMAND, POSE_REACHED
from vib2move_drake.scenario import load_scenario
from vib2move_drake.station import make_station

#: The issue's accuracy of the arm's kinematics: 0.1 mm and 0.01 degree.
POSITION_SPEC = 1e-4
ANGLE_SPEC = math.radians(0.01)


def _scenario(robot: bool, camera_noise: bool = True):
    scenario = load_scenario()            # systems/sim.yaml, seed 0
    scenario.task.goal = [0.01, 0.03, math.radians(17.0)]
    scenario.robot.enabled = robot
    if not camera_noise:
        scenario.station.camera.position_noise = scenario.station.camera.angle_noise = 0.0
    return scenario


@pytest.fixture(scope="module")
def runs():
    """The same scenario and seed with and without the arm; a noise-free
    camera, so that a planner decision can only change by the arm (with
    the 1 mm camera noise a few-ms delay changes which noisy image a
    decision reads, and the runs part by a pulse or two)."""
    return {robot: run_reconfiguration(_scenario(robot, camera_noise=False),
                               record=True)
            for robot in (False, True)}


def test_default_scenario_has_the_arm_in_the_loop():
    scenario = load_scenario()
    assert scenario.robot.enabled
    with_arm = make_station(scenario)
    scenario.robot.enabled = False
    without = make_station(scenario)
    assert with_arm.HasOutputPort(ports.IIWA_POSITION_MEASURED)
    assert with_arm.GetOutputPort(ports.IIWA_POSITION_MEASURED).size() == 7
    assert not without.HasOutputPort(ports.IIWA_POSITION_MEASURED)
    # Both keep the station contract's other ports.
    for name in (ports.GRIPPER_POSE_MEASURED, ports.OBJECT_POSE_MEASURED,
                 ports.VIBRATION_STATE, ports.OBJECT_POSE_TRUE):
        assert with_arm.HasOutputPort(name) and without.HasOutputPort(name)


def test_robot_station_reaches_the_goal_like_the_planar_one(runs):
    planar, robot = runs[False], runs[True]
    assert planar.success and robot.success, (planar.reason, robot.reason)
    # The same planner decisions: the same stages with the same pulse
    # counts, entered a little later (the arm follows the actuator within
    # a 5 ms command period; the planner then waits for the next image).
    assert [s["stage"] for s in robot.stages] == \
        [s["stage"] for s in planar.stages]
    assert robot.pulses == planar.pulses
    for a, b in zip(robot.stages, planar.stages):
        assert a["pulses"] == b["pulses"]
        assert -0.01 <= a["t_s"] - b["t_s"] <= 0.3
    # (Stage 2 re-plans its aim from the measured angle, which feeds a
    # difference back: 0.02 deg at its 3rd pulse grows to 0.2 deg by its
    # last, with the same decisions; its aim, planned for the angle the
    # model's travel arrives at, moves with it: 0.14 mm at the end.)
    assert abs(robot.final_error_mm - planar.final_error_mm) < 0.2
    assert abs(robot.final_error_deg - planar.final_error_deg) < 0.25
    # The finger on the plate where each stage began: within 0.5 mm, 0.5 deg.
    for a, b in zip(robot.stages, planar.stages):
        q_r = _finger_at(robot.recording, a["t_s"])
        q_r_planar = _finger_at(planar.recording, b["t_s"])
        assert math.hypot(*(q_r[:2] - q_r_planar[:2])) < 5e-4
        assert abs(q_r[2] - q_r_planar[2]) < math.radians(0.5)
    # The arm really turned the gripper over a good part of its range.
    angles = robot.recording.gripper_pose[:, 2]
    assert np.ptp(angles) > math.radians(30.0)
    assert robot.recording.iiwa_position.shape == (len(robot.recording), 7)
    assert planar.recording.iiwa_position is None


def _finger_at(recording, t):
    """q_r of the recording's last sample at or before time t (s)."""
    i = int(np.searchsorted(recording.t, t + 1e-9)) - 1
    return recording.finger_in_object[i]


def test_fk_of_the_commanded_joints_is_the_planar_pose_during_a_run():
    built = build_run_diagram(_scenario(True))
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    station = built.station
    actuator = station.GetSubsystemByName("gripper")
    ik = station.GetSubsystemByName("iiwa_ik")
    kinematics = ik.kinematics
    stage = built.controller.GetOutputPort("stage")
    errors, lags, angles = [], [], []
    # Sample half-way between the IK's ticks (every 5 ms), when it has
    # solved for the actuator's latest pose.
    t = 0.0075
    while t < 40.0:
        simulator.AdvanceTo(t)
        if stage.Eval(built.controller.GetMyContextFromRoot(context))[0] \
                >= Stage.DONE:
            break
        ik_context = ik.GetMyContextFromRoot(context)
        q = ik.GetOutputPort(IIWA_POSITION_COMMAND).Eval(ik_context)
        q_e = actuator.get_output_port().Eval(
            actuator.GetMyContextFromRoot(context))
        fk = kinematics.forward(q)
        error = (math.hypot(*(fk[:2] - q_e[:2])), abs(fk[2] - q_e[2]))
        if ik.GetOutputPort(POSE_REACHED).Eval(ik_context)[0] > 0.5:
            errors.append(error)
        else:    # still moving there at the joints' velocity limit
            lags.append(error)
        angles.append(q_e[2])
        # The station reports the FK of those joints.
        measured = station.GetOutputPort(ports.GRIPPER_POSE_MEASURED).Eval(
            station.GetMyContextFromRoot(context))
        np.testing.assert_allclose(measured, fk, atol=1e-12)
        t += 0.05
    errors, lags = np.array(errors), np.array(lags).reshape(-1, 2)
    assert len(errors) > 100
    assert np.ptp(angles) > math.radians(30.0)
    assert errors[:, 0].max() < POSITION_SPEC
    assert errors[:, 1].max() < ANGLE_SPEC
    # While catching up the arm lags the actuator by at most one of its
    # steps (1 rad/s for 10 ms), and never off the gripper's point.
    scenario = _scenario(True)
    step = scenario.actuator.max_turn_rate * scenario.actuator.update_period
    assert lags[:, 1].max(initial=0.0) <= step + ANGLE_SPEC
    assert lags[:, 0].max(initial=0.0) < POSITION_SPEC


def test_an_unreachable_pose_mid_run_ends_it_with_the_pads_off(tmp_path):
    scenario = _scenario(True)
    # The plane 0.79 m in front of the base: the start is reachable, but
    # the gripper angle of 37 deg the run asks for after 12 s is not.
    scenario.robot.plane_position = [0.0, 0.79, 0.241]
    log = tmp_path / "run.npz"
    result = run_reconfiguration(scenario, log_path=log)
    assert not result.success
    assert result.reason.startswith("arm: gripper pose")
    assert "unreachable" in result.reason
    assert result.vibration_off
    assert 0.5 < result.sim_time_s < scenario.planner.time_budget
    # The log up to the failure was written, ending with the pads off.
    saved = Recording.load(log)
    assert saved.reason == result.reason
    assert math.isclose(saved.t[-1], result.sim_time_s)
    assert saved.t[-2] >= saved.t[-1] - 0.0101
    assert saved.vibration[-1] == 0.0
    assert saved.vibration.max() == 1.0   # it had pulsed before
    np.testing.assert_allclose(saved.finger_in_object[-1],
                               result.final_finger_in_object)


def test_ctrl_c_during_a_pulse_keeps_the_log_and_turns_the_pads_off(
        tmp_path, monkeypatch):
    import vib2move_drake.sim_station as station_module

    class Interrupted(station_module.LimitSurfaceSlider):
        """Raises KeyboardInterrupt (as Ctrl-C does) 30 ms into the first
        pulse after t = 1 s."""

        pulse_start = None   # test double only: when the pulse began

        def _update(self, context, state):
            t = context.get_time()
            if self.GetInputPort("vibration").Eval(context)[0] < 0.5:
                self.pulse_start = None
            elif self.pulse_start is None:
                self.pulse_start = t
            elif t > 1.0 and t - self.pulse_start > 0.03:
                raise KeyboardInterrupt
            return super()._update(context, state)

    monkeypatch.setattr(station_module, "LimitSurfaceSlider", Interrupted)
    log = tmp_path / "partial.npz"
    with pytest.raises(KeyboardInterrupt):
        run_reconfiguration(_scenario(True), log_path=log)
    saved = Recording.load(log)
    assert saved.reason.startswith("interrupted at t = ")
    assert 1.0 < saved.t[-1] < 10.0
    # Vibrating when interrupted, off after.
    assert saved.vibration[-2] == 1.0
    assert saved.vibration[-1] == 0.0
    assert saved.iiwa_position.shape == (len(saved), 7)


def test_the_quick_ik_finds_snopts_posture():
    """The Gauss-Newton path the station's IK takes first ends where
    Drake's InverseKinematics (SNOPT) does, for 2-degree steps over the
    angle range: the same joint branch, no drift."""
    from vib2move_drake.robot.kinematics import ArmKinematics
    kinematics = ArmKinematics(load_scenario().robot)
    q = kinematics.inverse([0.0, 0.0, 0.0])
    differences = []
    sweep = np.r_[np.arange(0, 86, 2), np.arange(86, -69, -2)]   # deg
    for theta in np.radians(sweep):
        q_e = [0.03, -0.02, theta]
        quick = kinematics.solve_newton(q_e, q)
        reference = kinematics.solve_ik(q_e, q)
        assert quick is not None and reference.success
        differences.append(np.abs(quick.q - reference.q).max())
        fk = kinematics.forward(quick.q)
        assert math.hypot(fk[0] - 0.03, fk[1] + 0.02) < POSITION_SPEC
        assert abs(fk[2] - theta) < ANGLE_SPEC
        q = quick.q
    assert max(differences) < 3e-4   # rad; SNOPT's own tolerance ~1e-4

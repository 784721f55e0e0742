"""The loopback: the hardware station against simulated drivers on one
in-process memq:// bus, with the controller of `vib2move sim`."""

import math

import numpy as np
import pytest

from vib2move_drake import ports
from vib2move_drake.hardware import log as runlog
from vib2move_drake.hardware.lcm_systems import StatusTimeoutError
from vib2move_drake.hardware.log import (load_run_log, read_lcm_log,
                                         recording_from_lcmlog)
from vib2move_drake.devices.messages import (VibrationCommand,
                                              decode_drake_signal)
from vib2move_drake.hardware.station import EDGE_SEQ_BASE
from vib2move_drake.planner import Stage
from vib2move_drake.run import build_run_diagram, run_reconfiguration
from vib2move_drake.scenario import load_scenario

START = (0.0, -0.02, 0.0)             # finger in the plate, m, m, rad
GOAL = (0.005, 0.02, 0.2)             # a goal that needs all three stages


def _scenario(station="loopback", seed=0, **hardware):
    scenario = load_scenario(station)        # the bundled scenario
    scenario.seed = seed
    scenario.task.start = list(START)
    scenario.task.goal = list(GOAL)
    for name, value in hardware.items():
        setattr(scenario.hardware, name, value)
    return scenario


@pytest.fixture(scope="module")
def loopback_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("loopback") / "run.lcmlog"
    scenario = _scenario()
    return scenario, run_reconfiguration(scenario, log_path=path,
                                  record_path=True), path


@pytest.fixture(scope="module")
def sim_run():
    return run_reconfiguration(_scenario("sim"))


def test_loopback_reaches_the_goal_like_the_sim_of_the_same_seed(
        loopback_run, sim_run):
    scenario, loop, _ = loopback_run
    params = scenario.planner
    assert loop.station == "loopback" and loop.scored_on == "true pose"
    assert loop.success, loop.reason
    assert [s["stage"] for s in loop.stages] == [
        "centre", "goal", "orientation", "done"]
    assert loop.vibration_off
    # Scored on the simulated plate's true pose: within the planner's
    # tolerances plus the camera's noise (3 sigma).
    assert loop.final_error_mm < (params.r_error + 3 * scenario.station.camera
                                  .position_noise) * 1e3
    assert loop.final_error_deg < math.degrees(
        params.angle_tolerance + 3 * scenario.station.camera.angle_noise)
    # The same seed in simulation: the same plate, the same camera noise.
    # Both end inside the goal's tolerance, so they are at most twice it
    # apart; timing on the bus (a few ms) is all that differs.
    assert sim_run.success, sim_run.reason
    a = np.array(loop.final_finger_in_object)
    b = np.array(sim_run.final_finger_in_object)
    assert math.hypot(*(a[:2] - b[:2])) < 2 * (
        params.r_error + 3 * scenario.station.camera.position_noise)
    assert abs(a[2] - b[2]) < 2 * (params.angle_tolerance
                                   + 3 * scenario.station.camera.angle_noise)
    assert abs(loop.pulses - sim_run.pulses) <= 0.25 * sim_run.pulses


def test_the_same_controller_graph_serves_sim_and_loopback():
    graphs = {}
    for station in ("sim", "loopback"):
        run = build_run_diagram(_scenario(station))
        controller = run.controller
        graphs[station] = (
            type(controller).__name__, controller.get_name(),
            [(type(s).__name__, s.get_name()) for s in
             controller.GetSystems()],
            [controller.get_input_port(i).get_name()
             for i in range(controller.num_input_ports())],
            [controller.get_output_port(i).get_name()
             for i in range(controller.num_output_ports())],
            sorted(run.connected))
        assert run.station.get_name() == {"sim": "sim_station",
                                          "loopback": "loopback_station"}[
            station]
    assert graphs["sim"] == graphs["loopback"]
    assert set(graphs["sim"][5]) == {
        ports.GRIPPER_POSE_COMMAND, ports.VIBRATION_COMMAND,
        ports.GRIPPER_POSE_MEASURED, ports.OBJECT_POSE_MEASURED,
        ports.OBJECT_POSE_AGE, ports.VIBRATION_STATE}


def test_loopback_log_converts_into_a_recording_of_the_run(loopback_run):
    scenario, loop, path = loopback_run
    recording = recording_from_lcmlog(path)
    assert recording.source == "lcmlog"
    assert recording.object_id == scenario.task.object_id
    assert recording.seed == scenario.seed
    np.testing.assert_allclose(recording.goal, GOAL)
    assert recording.reason == loop.reason
    assert recording.stage[-1] == Stage.DONE
    assert load_scenario(data=recording.scenario_yaml).task.goal == list(GOAL)
    # The true finger pose in the log matches the run's (both sampled at
    # the planner's period).
    times = loop.path[:, 0]
    index = np.searchsorted(recording.t, times - 1e-9)
    assert np.allclose(recording.t[index], times, atol=1e-9)
    np.testing.assert_allclose(recording.finger_in_object[index],
                               loop.path[:, 1:4], atol=1e-9)
    np.testing.assert_allclose(recording.finger_in_object[-1],
                               loop.final_finger_in_object, atol=1e-9)
    # The gripper pose is the FK of the logged joints, and with the true
    # plate pose it gives the logged finger pose (q_r = f(q_e, q_o)).
    from vib2move_drake.limit_surface import finger_in_object
    np.testing.assert_allclose(
        finger_in_object(recording.gripper_pose, recording.object_pose),
        recording.finger_in_object, atol=1e-6)
    # The camera's pose scatters around the truth by its noise (plus its
    # lag while the plate turns with the gripper).
    seen = np.any(recording.object_pose_measured != 0.0, axis=1)
    residual = (recording.object_pose_measured[seen]
                - recording.object_pose[seen])[:, :2]
    rms = math.sqrt(np.mean(residual ** 2))
    assert 0.5 * scenario.station.camera.position_noise < rms < \
        3 * scenario.station.camera.position_noise
    assert 0.0 < recording.vibration.mean() < 0.5


def test_pulses_reach_the_pads_with_their_commanded_length(loopback_run):
    # Edges go out at once (not on the 50 ms heartbeat grid), so the relay
    # is on for as long as the planner commanded, to its 2 ms poll.
    scenario, _, path = loopback_run
    config = scenario.hardware
    edges, relay = [], []
    t0 = None
    for utime, channel, data in read_lcm_log(path):
        t0 = utime if t0 is None else t0
        t = (utime - t0) * 1e-6
        if channel == config.vibration_command_channel:
            command = VibrationCommand.decode(data)
            if command.seq >= EDGE_SEQ_BASE:
                edges.append((t, command.on))
        elif channel == config.vibration_status_channel:
            on = decode_drake_signal(data)[0][0] > 0.5
            if not relay or relay[-1][1] != on:
                relay.append((t, on))

    def lengths(changes):
        ons = [t for t, on in changes if on]
        offs = [t for t, on in changes if not on and t > ons[0]]
        return np.array(offs[:len(ons)]) - np.array(ons[:len(offs)])
    commanded, measured = lengths(edges), lengths(relay)
    assert len(commanded) == len(measured) > 10
    np.testing.assert_allclose(measured, commanded, atol=0.0041)


def test_a_silent_relay_stops_the_run_naming_its_channel(tmp_path):
    scenario = _scenario(vibration_status_timeout=0.3)
    scenario.station.devices = ["iiwa", "wsg", "tracker"]   # no relay
    path = tmp_path / "silent.lcmlog"
    with pytest.raises(StatusTimeoutError) as error:
        run_reconfiguration(scenario, log_path=path,
                     )
    config = scenario.hardware
    assert error.value.channel == config.vibration_status_channel
    assert "none has ever arrived" in str(error.value)
    assert "vib2move relay" in str(error.value)
    assert 0.3 < error.value.silent_for <= 0.3 + config.watchdog_period + 1e-6
    log = load_run_log(path)
    # The arm was alive until the stop; the last word to the relay is off.
    assert log.iiwa_status.t[-1] >= 0.3
    assert log.vibration_command.column("on")[-1] == 0.0
    end = [decode_drake_signal(d) for _, c, d in read_lcm_log(path)
           if c == runlog.RUN_END_CHANNEL]
    assert end[-1][0] == (0.0,) and config.vibration_status_channel in \
        end[-1][1][0]


def test_the_station_starts_where_the_arm_is(tmp_path):
    # The simulated arm starts away from home; the first joint command the
    # station sends is its measured position (no jump for the guard).
    scenario = _scenario()
    scenario.task.gripper_start = [0.04, -0.03, 0.4]
    scenario.planner.time_budget = 0.2
    path = tmp_path / "start.lcmlog"
    result = run_reconfiguration(scenario, log_path=path)
    assert not result.success and "time budget" in result.reason
    log = load_run_log(path)
    from vib2move_drake.robot.kinematics import ArmKinematics
    kinematics = ArmKinematics(scenario.robot)
    q0 = log.iiwa_status.values[0]
    np.testing.assert_allclose(kinematics.forward(q0),
                               scenario.task.gripper_start, atol=1e-4)
    assert np.max(np.abs(q0 - kinematics.home)) > 0.1
    np.testing.assert_allclose(log.iiwa_command.values[0], q0, atol=1e-9)


@pytest.mark.parametrize("how", ["stop request", "KeyboardInterrupt"])
def test_an_interrupted_loopback_log_ends_with_the_relay_off(tmp_path, how):
    # Stopped while it pulses: the off command, then the relay's off
    # status, then the run's end, all in the log.
    scenario = _scenario()
    path = tmp_path / "stopped.lcmlog"
    if how == "stop request":
        calls = []

        def asked():            # a signal after 1.2 s (checks every 0.1 s)
            calls.append(1)
            return "SIGTERM" if len(calls) > 12 else None
        result = run_reconfiguration(scenario, log_path=path,
                                     stop_requested=asked)
        assert result.interrupted == "SIGTERM" and not result.success
        assert result.reason.startswith("interrupted at t = ")
        assert result.relay_off is True and result.vibration_off
    else:
        import vib2move_drake.hardware.loopback as loopback

        class Interrupting(loopback.SimulatedRelay):
            def _update(self, context, state):
                if context.get_time() > 1.0 and self._inbox:
                    raise KeyboardInterrupt
                return super()._update(context, state)
        from unittest import mock
        with mock.patch.object(loopback, "SimulatedRelay", Interrupting), \
                pytest.raises(KeyboardInterrupt):
            run_reconfiguration(scenario, log_path=path)
    events = list(read_lcm_log(path))
    config = scenario.hardware
    statuses = [(i, decode_drake_signal(d)[0][0] > 0.5)
                for i, (_, c, d) in enumerate(events)
                if c == config.vibration_status_channel]
    assert any(on for _, on in statuses)          # it had vibrated
    end = max(i for i, (_, c, _) in enumerate(events)
              if c == runlog.RUN_END_CHANNEL)
    assert statuses[-1][1] is False and statuses[-1][0] < end
    recording_from_lcmlog(path)                   # and it reads

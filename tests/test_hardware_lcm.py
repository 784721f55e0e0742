"""The hardware station's LCM side, read back off an in-process memq:// bus."""

import math

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake import (lcmt_drake_signal, lcmt_iiwa_command, lcmt_iiwa_status,
                   lcmt_planar_manipuland_status, lcmt_schunk_wsg_command,
                   lcmt_schunk_wsg_status)
from vib2move_drake import ports
from vib2move_drake.devices import messages
from vib2move_drake.hardware.config import HardwareConfig
from vib2move_drake.hardware.lcm_systems import (IIWA_POSITION_COMMAND,
                                                 StatusTimeoutError,
                                                 add_hardware_interfaces,
                                                 send_vibration_off)
from vib2move_drake.hardware.log import (LcmLogRecorder, LcmLogWriter,
                                         load_run_log, read_lcm_log)

Q_COMMAND = np.array([0.1, -0.4, 0.2, -1.2, 0.3, 0.9, -0.5])
LONG = 50.0  # s: a timeout that never trips in these tests


def _iiwa_status(q, utime):
    status = lcmt_iiwa_status()
    status.utime = utime
    status.num_joints = len(q)
    status.joint_position_measured = list(q)
    for name in ("joint_position_commanded", "joint_position_ipo",
                 "joint_velocity_estimated", "joint_torque_measured",
                 "joint_torque_commanded", "joint_torque_external"):
        setattr(status, name, [0.0] * len(q))
    return status.encode()


def _wsg_status(width_mm, force, utime):
    status = lcmt_schunk_wsg_status()
    status.utime = utime
    status.actual_position_mm = width_mm
    status.actual_force = force
    return status.encode()


class Bench:
    """A hardware-interface diagram on memq:// with the test as the drivers:
    it publishes statuses between steps and records what the station sends."""

    def __init__(self, config, q_command=Q_COMMAND, vibration=0.0):
        self.config = config
        self.lcm = DrakeLcm("memq://")
        builder = DiagramBuilder()
        self.hw = add_hardware_interfaces(builder, config, self.lcm)
        q = builder.AddSystem(ConstantVectorSource(q_command))
        builder.Connect(q.get_output_port(),
                        self.hw.iiwa_guard.GetInputPort(IIWA_POSITION_COMMAND))
        builder.ExportInput(self.hw.vibration_sender.get_input_port(),
                            ports.VIBRATION_COMMAND)
        for name in (ports.OBJECT_POSE_MEASURED, ports.OBJECT_POSE_AGE):
            builder.ExportOutput(
                self.hw.plate_pose_receiver.GetOutputPort(name), name)
        builder.ExportOutput(self.hw.vibration_status_receiver
                             .get_output_port(), ports.VIBRATION_STATE)
        builder.ExportOutput(self.hw.wsg_status_receiver
                             .GetOutputPort("state"), "wsg_state")
        builder.ExportOutput(self.hw.wsg_status_receiver
                             .GetOutputPort("force"), "wsg_force")
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self.vibration = self.diagram.GetInputPort(ports.VIBRATION_COMMAND)
        self.vibration.FixValue(self.context, [vibration])
        self.sent = {}
        for channel in (config.iiwa_command_channel,
                        config.wsg_command_channel,
                        config.vibration_command_channel):
            self.lcm.Subscribe(channel, lambda data, c=channel:
                               self.sent.setdefault(c, []).append(
                                   (self.context.get_time(), data)))

    def output(self, name):
        return self.diagram.GetOutputPort(name).Eval(self.context)

    def run(self, until, step=0.005, iiwa=None, wsg=None, relay=None,
            pose=None):
        """Advances to ``until`` s, publishing the given statuses (callables
        of t returning bytes, or None for a silent device) every step."""
        t = self.context.get_time()
        while t < until - 1e-9:
            for channel, source in ((self.config.iiwa_status_channel, iiwa),
                                    (self.config.wsg_status_channel, wsg),
                                    (self.config.vibration_status_channel,
                                     relay),
                                    (self.config.plate_pose_channel, pose)):
                data = source(t) if source else None
                if data is not None:
                    self.lcm.Publish(channel, data)
            t = min(until, t + step)
            self.simulator.AdvanceTo(t)


def _alive_config(**overrides):
    values = dict(iiwa_status_timeout=LONG, wsg_status_timeout=LONG,
                  vibration_status_timeout=LONG, plate_pose_timeout=LONG)
    values.update(overrides)
    return HardwareConfig(**values)


def test_our_encoders_write_drakes_bytes():
    # The Pi encodes without Drake; the station decodes with Drake's types.
    signal = lcmt_drake_signal()
    signal.dim, signal.val = 2, [1.0, 42.0]
    signal.coord, signal.timestamp = ["on", "seq"], 1234
    assert messages.VibrationCommand(True, 42, 1234).encode() == \
        signal.encode()
    status = messages.VibrationStatus(False, 7, messages.REASON_ON_TIME_LIMIT,
                                      0.0, 0.125, 99)
    decoded = lcmt_drake_signal.decode(status.encode())
    assert list(decoded.val) == [0.0, 7.0, 3.0, 0.0, 0.125]
    assert list(decoded.coord) == list(messages.VIBRATION_STATUS_COORDS)
    pose = lcmt_planar_manipuland_status()
    pose.utime, pose.position, pose.theta = 77, [0.01, -0.02], 0.3
    assert messages.encode_plate_pose(77, 0.01, -0.02, 0.3) == pose.encode()
    assert messages.decode_plate_pose(pose.encode()) == (77, 0.01, -0.02,
                                                         0.3)
    with pytest.raises(ValueError, match="lcmt_drake_signal"):
        messages.VibrationCommand.decode(pose.encode())


def test_iiwa_command_carries_the_commanded_positions_once_heard_from():
    bench = Bench(_alive_config())
    q_measured = Q_COMMAND - 0.05
    bench.run(0.1)  # the arm is silent: nothing may be commanded
    assert bench.config.iiwa_command_channel not in bench.sent
    bench.run(0.2, iiwa=lambda t: _iiwa_status(q_measured,
                                               int(1e6 * (5.0 + t))))
    sent = bench.sent[bench.config.iiwa_command_channel]
    assert 15 <= len(sent) <= 21  # 200 Hz once status arrives, for ~0.1 s
    last = lcmt_iiwa_command.decode(sent[-1][1])
    np.testing.assert_array_equal(last.joint_position, Q_COMMAND)
    assert last.num_joints == 7
    # stamped with the robot's time of the latest status (5 s + t), in us
    assert 5.15e6 <= last.utime <= 5.2e6


def test_iiwa_command_that_jumps_from_the_measured_position_is_refused():
    bench = Bench(_alive_config(max_joint_step=0.1))
    q_measured = Q_COMMAND.copy()
    q_measured[3] += 0.3
    with pytest.raises(RuntimeError, match=r"jumps 0\.300 rad .* joint 4"):
        bench.run(0.1, iiwa=lambda t: _iiwa_status(q_measured, int(t * 1e6)))
    assert bench.config.iiwa_command_channel not in bench.sent


def test_wsg_command_width_in_mm_and_grasp_force():
    bench = Bench(_alive_config(grasp_width=0.012, grasp_force=5.0))
    bench.run(0.3, wsg=lambda t: _wsg_status(31.5, 4.8, int(t * 1e6)))
    sent = bench.sent[bench.config.wsg_command_channel]
    command = lcmt_schunk_wsg_command.decode(sent[-1][1])
    assert command.target_position_mm == pytest.approx(12.0)
    assert command.force == pytest.approx(5.0)
    # and the status comes back in SI: width m, force N
    assert bench.output("wsg_state")[0] == pytest.approx(0.0315)
    assert bench.output("wsg_force")[0] == pytest.approx(4.8)


def test_a_silent_status_channel_raises_naming_it():
    config = _alive_config(wsg_status_timeout=0.2)
    bench = Bench(config)
    wsg_until = 0.3
    with pytest.raises(StatusTimeoutError) as raised:
        bench.run(2.0, iiwa=lambda t: _iiwa_status(Q_COMMAND, int(t * 1e6)),
                  wsg=lambda t: (_wsg_status(20.0, 5.0, int(t * 1e6))
                                 if t < wsg_until else None))
    error = raised.value
    assert error.channel == config.wsg_status_channel
    assert "'SCHUNK_WSG_STATUS'" in str(error)
    assert "drake-schunk-driver" in str(error)
    # raised at the first check after the timeout, not before
    t_raise = bench.context.get_time()
    assert wsg_until + 0.2 < t_raise <= wsg_until + 0.2 + 0.02


def test_a_channel_never_heard_from_raises_at_its_timeout():
    bench = Bench(_alive_config(iiwa_status_timeout=0.25))
    with pytest.raises(StatusTimeoutError, match="IIWA_STATUS.*none has ever"):
        bench.run(1.0)
    assert 0.25 < bench.context.get_time() <= 0.27


def test_vibration_heartbeat_follows_the_command_with_fresh_seq():
    config = _alive_config(vibration_heartbeat_period=0.05)
    bench = Bench(config, vibration=1.0)
    bench.run(0.5)
    bench.vibration.FixValue(bench.context, [0.0])
    bench.run(1.0)
    bench.lcm.HandleSubscriptions(0)  # the one published at 1.0 s
    sent = [lcmt_drake_signal.decode(d)
            for _, d in bench.sent[config.vibration_command_channel]]
    assert len(sent) == 21  # t = 0, 0.05, ..., 1.0
    seqs = [m.val[1] for m in sent]
    assert np.all(np.diff(seqs) == 1)  # each heartbeat is fresh
    on = [m.val[0] for m in sent]
    assert on[:10] == [1.0] * 10 and on[-10:] == [0.0] * 10
    assert all(m.coord == ["on", "seq"] for m in sent)


def test_vibration_state_is_what_the_relay_reports():
    bench = Bench(_alive_config())
    assert bench.output(ports.VIBRATION_STATE)[0] == 0.0  # nothing heard yet
    on = messages.VibrationStatus(True, 3, messages.REASON_COMMANDED, 0.2,
                                  0.01).encode()
    bench.run(0.05, relay=lambda t: on)
    assert bench.output(ports.VIBRATION_STATE)[0] == 1.0
    off = messages.VibrationStatus(False, 3, messages.REASON_HEARTBEAT_LAPSE,
                                   0.0, 0.3).encode()
    bench.run(0.1, relay=lambda t: off)
    assert bench.output(ports.VIBRATION_STATE)[0] == 0.0


def test_plate_pose_and_its_age_on_the_station_clock():
    bench = Bench(_alive_config(plate_pose_poll_period=0.005))
    assert math.isinf(bench.output(ports.OBJECT_POSE_AGE)[0])
    pose = (0.012, -0.034, 0.2)
    # (utime: the capture time, on the station's clock here)
    sent_once = messages.encode_plate_pose(95_000, *pose)
    bench.run(0.095)
    bench.run(0.1, pose=lambda t: sent_once)  # published once, at 0.095 s
    bench.run(0.3)
    np.testing.assert_allclose(bench.output(ports.OBJECT_POSE_MEASURED),
                               pose)
    age = bench.output(ports.OBJECT_POSE_AGE)[0]
    # counted from its capture time, 0.095 s (not from its arrival)
    assert 0.2 - 1e-9 <= age <= 0.205 + 1e-9
    stale = messages.encode_plate_pose(300_000, math.nan, math.nan, math.nan)
    bench.run(0.35, pose=lambda t: stale)
    assert math.isinf(bench.output(ports.OBJECT_POSE_AGE)[0])
    np.testing.assert_allclose(bench.output(ports.OBJECT_POSE_MEASURED),
                               pose)  # the last good pose is kept
    fresh = messages.encode_plate_pose(350_000, 0.013, -0.034, 0.2)
    bench.run(0.4, pose=lambda t: fresh)
    assert bench.output(ports.OBJECT_POSE_AGE)[0] < 0.06


def test_send_vibration_off_publishes_an_off_command():
    lcm = DrakeLcm("memq://")
    got = []
    config = HardwareConfig()
    lcm.Subscribe(config.vibration_command_channel, got.append)
    send_vibration_off(lcm, config)
    lcm.HandleSubscriptions(0)
    assert len(got) == 1
    assert messages.VibrationCommand.decode(got[0]).on is False


def test_run_is_recorded_and_read_back_as_time_series(tmp_path):
    config = _alive_config()
    bench = Bench(config, vibration=1.0)
    path = tmp_path / "run.lcmlog"
    recorder = LcmLogRecorder(bench.lcm, path,
                              clock=bench.context.get_time)
    pose = messages.encode_plate_pose(1, 0.01, 0.02, 0.03)
    bench.run(0.2, iiwa=lambda t: _iiwa_status(Q_COMMAND - 0.01,
                                               int(t * 1e6)),
              wsg=lambda t: _wsg_status(22.0, 5.0, int(t * 1e6)),
              pose=lambda t: pose)
    recorder.close()
    log = load_run_log(path, config)
    np.testing.assert_allclose(log.iiwa_command.values[-1], Q_COMMAND)
    np.testing.assert_allclose(log.iiwa_status.values[-1], Q_COMMAND - 0.01)
    assert log.wsg_status.column("width")[-1] == pytest.approx(0.022)
    assert log.wsg_command.column("force")[-1] == pytest.approx(5.0)
    assert set(log.vibration_command.column("on")) == {1.0}
    np.testing.assert_allclose(log.plate_pose.values[-1], (0.01, 0.02, 0.03))
    assert 35 <= len(log.iiwa_status) <= 41  # one per 5 ms step
    assert np.all(np.diff(log.iiwa_command.t) >= 0)
    assert log.iiwa_command.t[-1] <= 0.2 + 1e-9


def test_log_files_are_lcm_event_logs(tmp_path):
    import lcm
    ours = tmp_path / "ours.lcmlog"
    with LcmLogWriter(ours) as writer:
        writer.write(1_000_000, "A", b"\x01\x02")
        writer.write(1_500_000, "BB", b"")
    events = [(e.timestamp, e.channel, e.data) for e in lcm.EventLog(
        str(ours), "r")]
    assert events == [(1_000_000, "A", b"\x01\x02"), (1_500_000, "BB", b"")]
    theirs = tmp_path / "theirs.lcmlog"
    log = lcm.EventLog(str(theirs), "w", overwrite=True)
    log.write_event(7, "C", b"xyz")
    log.close()
    assert list(read_lcm_log(theirs)) == [(7, "C", b"xyz")]


def test_config_rejects_bad_values_naming_the_field():
    with pytest.raises(ValueError, match="grasp_force = 200 N"):
        HardwareConfig(grasp_force=200).validate()
    with pytest.raises(ValueError, match="channel names must differ"):
        HardwareConfig(wsg_status_channel="IIWA_STATUS").validate()
    with pytest.raises(ValueError, match="heartbeat_period"):
        HardwareConfig(vibration_heartbeat_period=0.3).validate()


def test_config_loads_with_yaml_load_typed():
    from pydrake.common.yaml import yaml_load_typed
    config = yaml_load_typed(schema=HardwareConfig, data="""
lcm_url: memq://
grasp_force: 4.5
relay: {gpio_pin: 22, active_high: false}
camera: {source: opencv:0, fx: 900.0, distortion: [0.1, 0.0, 0.0, 0.0]}
""")
    assert config.grasp_force == 4.5
    assert config.relay.gpio_pin == 22 and config.relay.active_high is False
    assert config.relay.max_on_time == 10.0  # default kept
    assert config.camera.distortion == [0.1, 0.0, 0.0, 0.0]
    config.validate()


def test_at_start_each_receiver_waits_for_a_first_valid_message():
    # status_wait_on_start: garbage does not count; the silent channel is
    # named, with what was rejected meanwhile.
    bench = Bench(_alive_config(status_wait_on_start=0.1))
    for _ in range(3):
        bench.lcm.Publish(bench.config.wsg_status_channel, b"garbage")
    bench.lcm.Publish(bench.config.iiwa_status_channel,
                      _iiwa_status(Q_COMMAND, 1))
    with pytest.raises(StatusTimeoutError) as raised:
        bench.simulator.Initialize()
    assert raised.value.channel == bench.config.wsg_status_channel
    assert raised.value.rejected == {"undecodable": 3}
    assert "waited status_wait_on_start" in str(raised.value)


def test_bad_status_messages_are_counted_and_never_used():
    bench = Bench(_alive_config())
    good = _iiwa_status(Q_COMMAND, 1_000)
    nan = _iiwa_status([math.nan] * 7, 2_000)
    short = good[:30]
    older = _iiwa_status(Q_COMMAND + 0.05, 500)
    sources = iter([good, nan, short, older, good, b"x" * 412])
    poses = []

    def inf_pose(t):
        poses.append(messages.encode_plate_pose(int(t * 1e6), math.inf, 0.0,
                                                0.0))
        return poses[-1]
    bench.run(0.045, iiwa=lambda t: next(sources, None), pose=inf_pose)
    hw = bench.hw
    context = hw.iiwa_status_input.GetMyContextFromRoot(bench.context)
    assert hw.iiwa_status_input.rejected(context) == {
        "nonfinite": 1, "undecodable": 2, "out_of_order": 2}
    measured = hw.iiwa_status_receiver.get_position_measured_output_port()
    np.testing.assert_array_equal(measured.Eval(
        hw.iiwa_status_receiver.GetMyContextFromRoot(bench.context)),
        Q_COMMAND)
    plate = hw.plate_pose_receiver
    assert plate.rejected(plate.GetMyContextFromRoot(bench.context)) == {
        "nonfinite": len(poses)}
    assert math.isinf(bench.output(ports.OBJECT_POSE_AGE)[0])

"""Recording and reading LCM logs (``.lcmlog``) of hardware and loopback runs.

The file format is LCM's event log (what ``lcm-logger`` writes and
``lcm.EventLog`` reads): per event a big-endian sync word 0xEDA1DA01, event
number (int64), timestamp (int64, microseconds), channel length (int32),
data length (int32), the channel, the data.  Reading and writing it here
needs no ``lcm`` package; decoding the iiwa and WSG messages uses Drake's
``drake`` lcmtypes.
"""

from __future__ import annotations

import dataclasses
import math
import struct
import time

import numpy as np

from vib2move_drake.devices import messages
from vib2move_drake.hardware.config import HardwareConfig
from vib2move_drake.limit_surface import finger_in_object
from vib2move_drake.recording import Recording
from vib2move_drake.robot.kinematics import ArmKinematics
from vib2move_drake.scenario import Scenario, load_scenario

_SYNC = 0xEDA1DA01
_HEADER = struct.Struct(">Iqqii")


class LcmLogWriter:
    """Writes events to an LCM log file."""

    def __init__(self, path):
        self._file = open(path, "wb")
        self._count = 0

    def write(self, utime: int, channel: str, data: bytes):
        raw = channel.encode("utf-8")
        self._file.write(_HEADER.pack(_SYNC, self._count, int(utime),
                                      len(raw), len(data)))
        self._file.write(raw)
        self._file.write(data)
        self._count += 1

    @property
    def count(self) -> int:
        return self._count

    def flush(self):
        self._file.flush()

    def close(self):
        if not self._file.closed:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_lcm_log(path):
    """Yields (utime, channel, data) for each event of an LCM log file.
    ValueError on a corrupt event; a truncated last event is dropped (a run
    that was killed mid-write)."""
    with open(path, "rb") as f:
        while True:
            header = f.read(_HEADER.size)
            if len(header) < _HEADER.size:
                return
            sync, _, utime, channel_len, data_len = _HEADER.unpack(header)
            if sync != _SYNC or channel_len < 0 or data_len < 0:
                raise ValueError(f"{path}: not an LCM log (bad event header "
                                 f"at byte {f.tell() - _HEADER.size})")
            channel = f.read(channel_len)
            data = f.read(data_len)
            if len(channel) < channel_len or len(data) < data_len:
                return
            yield utime, channel.decode("utf-8", "replace"), data


class LcmLogRecorder:
    """Records every message on a DrakeLcm into an LCM log file.

    Messages are written when the bus is pumped (``HandleSubscriptions``,
    e.g. by the Simulator's LcmInterfaceSystem), stamped with ``clock()``
    seconds (default: wall clock; a loopback run passes the simulator's
    time).  With memq:// the station's own publications are recorded too.
    """

    def __init__(self, lcm, path, clock=time.time):
        self._writer = LcmLogWriter(path)
        self._clock = clock
        lcm.SubscribeAllChannels(self._on_message)

    def _on_message(self, channel, data):
        if not self._writer._file.closed:
            self._writer.write(int(round(self._clock() * 1e6)), channel, data)

    @property
    def count(self) -> int:
        return self._writer.count

    def close(self):
        self._writer.close()


@dataclasses.dataclass
class Series:
    """Samples of one signal: ``t`` (N,) s from the log's first event and
    ``values`` (N, k) in SI units, columns named by ``names``."""
    t: np.ndarray
    values: np.ndarray
    names: tuple

    def __len__(self):
        return len(self.t)

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.names.index(name)]


@dataclasses.dataclass
class RunLog:
    """The signals of a recorded run, by channel (see HardwareConfig)."""
    iiwa_status: Series      # q_measured_1..7 rad
    iiwa_command: Series     # q_1..7 rad
    wsg_status: Series       # width m, force N
    wsg_command: Series      # width m, force N
    vibration_command: Series  # on, seq
    vibration_status: Series   # on, seq, reason, on_time s, command_age s
    plate_pose: Series       # x m, y m, theta rad (NaN: stale frame)
    t0_utime: int            # the first event's timestamp, microseconds
    other_channels: dict     # channel -> number of events not decoded
    undecodable: dict = dataclasses.field(default_factory=dict)
    # ^ channel -> events of a known channel skipped: they do not decode,
    #   have the wrong size or NaN / inf (but the plate pose's NaN frames)


def _series(rows, times, names):
    values = np.asarray(rows, dtype=float).reshape(len(rows), len(names))
    return Series(np.asarray(times, dtype=float), values, tuple(names))


def load_run_log(path, config: HardwareConfig | None = None) -> RunLog:
    """Reads an ``.lcmlog`` into time series of the station's signals.
    Messages that do not decode, have the wrong size or hold NaN / inf
    (but the plate pose's NaN "no tag" frames) are skipped and counted in
    ``undecodable``; they never make the log unreadable."""
    from drake import (lcmt_iiwa_command, lcmt_iiwa_status,
                       lcmt_schunk_wsg_command, lcmt_schunk_wsg_status)
    c = config or HardwareConfig()
    q_names = [f"q{i}" for i in range(1, 8)]
    decoders = {
        c.iiwa_status_channel: ("iiwa_status", q_names, lambda d: list(
            lcmt_iiwa_status.decode(d).joint_position_measured)),
        c.iiwa_command_channel: ("iiwa_command", q_names, lambda d: list(
            lcmt_iiwa_command.decode(d).joint_position)),
        c.wsg_status_channel: ("wsg_status", ["width", "force"], lambda d: (
            lambda m: [m.actual_position_mm / 1e3, m.actual_force])(
            lcmt_schunk_wsg_status.decode(d))),
        c.wsg_command_channel: ("wsg_command", ["width", "force"], lambda d: (
            lambda m: [m.target_position_mm / 1e3, m.force])(
            lcmt_schunk_wsg_command.decode(d))),
        c.vibration_command_channel: (
            "vibration_command", ["on", "seq"], lambda d: (
                lambda m: [float(m.on), m.seq])(
                messages.VibrationCommand.decode(d))),
        c.vibration_status_channel: (
            "vibration_status", list(messages.VIBRATION_STATUS_COORDS),
            lambda d: (lambda m: [float(m.on), m.seq, m.reason, m.on_time,
                                  m.command_age])(
                messages.VibrationStatus.decode(d))),
        c.plate_pose_channel: ("plate_pose", ["x", "y", "theta"],
                               lambda d: list(
                                   messages.decode_plate_pose(d)[1:])),
    }
    rows = {key: ([], []) for key, _, _ in decoders.values()}
    other: dict = {}
    bad: dict = {}
    t0 = None
    for utime, channel, data in read_lcm_log(path):
        t0 = utime if t0 is None else t0
        if channel not in decoders:
            other[channel] = other.get(channel, 0) + 1
            continue
        key, names, decode = decoders[channel]
        try:
            values = [float(v) for v in decode(data)]
        except Exception:        # garbage on a known channel: skipped
            values = None
        if values is None or len(values) != len(names) or (
                key != "plate_pose" and not all(
                    math.isfinite(v) for v in values)):
            bad[channel] = bad.get(channel, 0) + 1
            continue
        rows[key][0].append((utime - t0) * 1e-6)
        rows[key][1].append(values)
    series = {key: _series(rows[key][1], rows[key][0], names)
              for key, names, _ in decoders.values()}
    return RunLog(t0_utime=t0 or 0, other_channels=other, undecodable=bad,
                  **series)


# --- The run channels and the replay ----------------------------------------
#
# `vib2move run` publishes these on the run's bus (so they are in its log),
# all as lcmt_drake_signal (vib2move_drake.devices.messages.
# encode_drake_signal), SI units:
#   VIB2MOVE_RUN_INFO      once at the start: RUN_INFO_COORDS (plate id,
#                          seed, goal q_g, start q_r, gripper start q_e).
#   VIB2MOVE_RUN_SCENARIO  once at the start: val = [number of characters],
#                          coord[0] = the scenario as YAML (yaml_dump_typed).
#   VIB2MOVE_STAGE         every planner period (10 ms): val = [stage], the
#                          vib2move_drake.planner.Stage value.
#   VIB2MOVE_RUN_REJECTED  once at the end: the messages the station did
#                          not use, val = counts, coord = "CHANNEL kind"
#                          (hardware.lcm_systems.REJECT_KINDS).
#   VIB2MOVE_RUN_END       once at the end: val = [1 success / 0 not],
#                          coord[0] = how the run ended (text).
#   VIB2MOVE_LOOPBACK_TRUTH  loopback only, every planner period: the
#                          simulated plate's true q_o and q_r (TRUTH_COORDS).

RUN_INFO_CHANNEL = "VIB2MOVE_RUN_INFO"
RUN_SCENARIO_CHANNEL = "VIB2MOVE_RUN_SCENARIO"
STAGE_CHANNEL = "VIB2MOVE_STAGE"
RUN_END_CHANNEL = "VIB2MOVE_RUN_END"
RUN_REJECTED_CHANNEL = "VIB2MOVE_RUN_REJECTED"
TRUTH_CHANNEL = "VIB2MOVE_LOOPBACK_TRUTH"
RUN_CHANNELS = (RUN_INFO_CHANNEL, RUN_SCENARIO_CHANNEL, STAGE_CHANNEL,
                RUN_END_CHANNEL, TRUTH_CHANNEL, RUN_REJECTED_CHANNEL)

RUN_INFO_COORDS = ("object_id", "seed", "goal_x", "goal_y", "goal_phi",
                   "start_x", "start_y", "start_phi", "gripper_start_x",
                   "gripper_start_y", "gripper_start_theta")
STAGE_COORDS = ("stage",)
TRUTH_COORDS = ("object_x", "object_y", "object_theta", "finger_x",
                "finger_y", "finger_phi")


def encode_run_info(scenario) -> bytes:
    """The VIB2MOVE_RUN_INFO message of a Scenario."""
    task = scenario.task
    values = ([task.object_id, scenario.seed] + list(task.goal)
              + list(task.start) + list(task.gripper_start))
    return messages.encode_drake_signal(values, RUN_INFO_COORDS, 0)


def encode_text(text: str) -> bytes:
    """An lcmt_drake_signal carrying ``text`` in coord[0]."""
    return messages.encode_drake_signal([len(text)], [text], 0)


def encode_run_end(success: bool, reason: str, time_sec: float) -> bytes:
    """The VIB2MOVE_RUN_END message: [success] and the reason as text."""
    return messages.encode_drake_signal([1.0 if success else 0.0],
                                        [reason or ""],
                                        int(round(time_sec * 1000)))


def encode_rejected(rejected: dict, time_sec: float) -> bytes:
    """The VIB2MOVE_RUN_REJECTED message of {channel: {kind: count}}."""
    pairs = [(f"{channel} {kind}", n) for channel, counts in
             sorted(rejected.items()) for kind, n in sorted(counts.items())]
    return messages.encode_drake_signal([n for _, n in pairs],
                                        [name for name, _ in pairs],
                                        int(round(time_sec * 1000)))


def decode_rejected(data: bytes) -> dict:
    """{channel: {kind: count}} of a VIB2MOVE_RUN_REJECTED message."""
    values, coords, _ = messages.decode_drake_signal(data)
    out: dict = {}
    for name, n in zip(coords, values):
        channel, _, kind = name.rpartition(" ")
        out.setdefault(channel, {})[kind] = int(n)
    return out


def run_rejected(path) -> dict | None:
    """The counts of rejected messages a ``vib2move run`` log ends with
    ({channel: {kind: count}}), or None if it has none."""
    found = None
    for _, channel, data in read_lcm_log(path):
        if channel == RUN_REJECTED_CHANNEL:
            try:
                found = decode_rejected(data)
            except Exception:
                pass
    return found


def _hold(times, values, at, before):
    """Zero-order hold: the newest of ``values`` at or before each ``at``
    (``before`` where there is none)."""
    values = np.asarray(values, dtype=float)
    out = np.empty((len(at),) + values.shape[1:])
    if len(times) == 0:
        out[...] = before
        return out
    index = np.searchsorted(np.asarray(times), at, side="right") - 1
    out[...] = values[np.maximum(index, 0)]
    out[index < 0] = before
    return out


def recording_from_lcmlog(path, config: HardwareConfig | None = None):
    """The vib2move_drake.recording.Recording of a ``vib2move run`` log.

    Samples at the VIB2MOVE_STAGE messages (s from the log's first event):
    gripper_pose is the FK (scenario.robot) of the newest IIWA_STATUS
    measured joints (iiwa_position); object_pose_measured the newest finite
    plate pose (zeros before the first); vibration the relay's reported
    state; object_pose and finger_in_object the loopback's true ones when
    the log has VIB2MOVE_LOOPBACK_TRUTH, else the measured plate pose and
    finger_in_object(gripper_pose, it).  Goal, plate id, seed, scenario and
    reason from the run channels above.  ``config``: the channel names
    (default: the logged scenario's ``hardware``).  ValueError naming the
    file when it is not a log of ``vib2move run``.
    """
    t0 = None
    info = scenario_yaml = end = None
    stage_t, stage_v, truth_t, truth_v = [], [], [], []
    for utime, channel, data in read_lcm_log(path):
        t0 = utime if t0 is None else t0
        if channel not in RUN_CHANNELS:
            continue
        try:
            values, coords, _ = messages.decode_drake_signal(data)
        except Exception:        # garbage: skipped (the log stays readable)
            continue
        t = (utime - t0) * 1e-6
        if channel == STAGE_CHANNEL:
            if not values:
                continue
            stage_t.append(t)
            stage_v.append(values[0])
        elif channel == TRUTH_CHANNEL:
            if len(values) != len(TRUTH_COORDS) or not all(
                    math.isfinite(v) for v in values):
                continue
            truth_t.append(t)
            truth_v.append(values)
        elif channel == RUN_INFO_CHANNEL and info is None:
            candidate = dict(zip(coords, values))
            if set(RUN_INFO_COORDS) <= set(candidate):
                info = candidate
        elif channel == RUN_SCENARIO_CHANNEL and scenario_yaml is None:
            scenario_yaml = coords[0] if coords else ""
        elif channel == RUN_END_CHANNEL and values:
            end = (values[0] > 0.5, coords[0] if coords else "")
    if info is None or not stage_t:
        raise ValueError(
            f"{path}: not a log of `vib2move run` (no {RUN_INFO_CHANNEL} or "
            f"{STAGE_CHANNEL} messages)")
    scenario = (load_scenario(data=scenario_yaml) if scenario_yaml
                else Scenario())
    config = config or scenario.hardware or HardwareConfig()
    log = load_run_log(path, config)
    if len(log.iiwa_status) == 0:
        raise ValueError(f"{path}: no {config.iiwa_status_channel} messages;"
                         f" the gripper pose is unknown")
    t = np.asarray(stage_t)
    q = _hold(log.iiwa_status.t, log.iiwa_status.values, t,
              log.iiwa_status.values[0])
    kinematics = ArmKinematics(scenario.robot.validate())
    unique, inverse = np.unique(q, axis=0, return_inverse=True)
    q_e = np.array([kinematics.forward(row) for row in unique])[
        inverse.reshape(-1)]
    good = np.all(np.isfinite(log.plate_pose.values), axis=1) if len(
        log.plate_pose) else np.zeros(0, dtype=bool)
    measured = _hold(log.plate_pose.t[good], log.plate_pose.values[good], t,
                     np.zeros(3))
    vibration = _hold(log.vibration_status.t,
                      log.vibration_status.column("on") if len(
                          log.vibration_status) else np.zeros(0), t, 0.0)
    if truth_t:
        truth = _hold(truth_t, truth_v, t, np.asarray(truth_v[0]))
        object_pose, q_r = truth[:, :3], truth[:, 3:]
    else:
        object_pose = measured
        q_r = finger_in_object(q_e, object_pose)
    goal = [info[k] for k in ("goal_x", "goal_y", "goal_phi")]
    return Recording(
        t=t, gripper_pose=q_e, object_pose=object_pose,
        finger_in_object=q_r, object_pose_measured=measured,
        vibration=vibration, stage=np.asarray(stage_v), iiwa_position=q,
        goal=goal, object_id=int(info["object_id"]),
        scenario_yaml=scenario_yaml or "", seed=int(info["seed"]),
        source="lcmlog",
        pressure_centre=list(scenario.planner.model.pressure_centre),
        reason=end[1] if end else "")

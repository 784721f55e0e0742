"""Fault injection on the loopback (vib2move_drake.hardware.faults): broken
inputs on every channel the drivers publish, and what the hardware station
does with each.  Faults start early and the runs are short (a 1.5 s time
budget), so that every kind is tried on the suite's budget."""

import math

import numpy as np
import pytest

from vib2move_drake.cli import main
from vib2move_drake.devices import messages
from vib2move_drake.hardware import log as runlog
from vib2move_drake.hardware.faults import (KINDS, FaultConfig,
                                            FaultInjector, validate_faults)
from vib2move_drake.hardware.lcm_systems import StatusTimeoutError
from vib2move_drake.hardware.log import (load_run_log, read_lcm_log,
                                         recording_from_lcmlog, run_rejected)
from vib2move_drake.hardware.station import EDGE_SEQ_BASE
from vib2move_drake.planner import PlannerParams
from vib2move_drake.scenario import load_scenario

PLATE = "VIB2MOVE_PLATE_POSE"
IIWA = "IIWA_STATUS"
WSG = "SCHUNK_WSG_STATUS"
RELAY = "VIB2MOVE_VIBRATION_STATUS"
START, WINDOW = 0.5, 0.4        # s: when the faults act, for how long


def _scenario(*faults, budget=1.5, seed=0):
    scenario = load_scenario("loopback")
    # (The paper's planner: the fault windows are timed on its pulses.)
    scenario.planner = PlannerParams()
    scenario.seed = seed
    scenario.task.start = [0.0, -0.02, 0.0]
    scenario.task.goal = [0.005, 0.02, 0.2]
    scenario.planner.time_budget = budget
    scenario.station.faults = list(faults)
    return scenario


def _run(tmp_path, *faults, **kwargs):
    """(result or the StatusTimeoutError, log path) of a loopback run."""
    from vib2move_drake.run import run_reconfiguration
    path = tmp_path / "faulty.lcmlog"
    try:
        result = run_reconfiguration(_scenario(*faults, **kwargs),
                                     log_path=path, record=True)
    except StatusTimeoutError as error:
        result = error
    return result, path


def _relay_statuses(path):
    out, t0 = [], None
    for utime, channel, data in read_lcm_log(path):
        t0 = utime if t0 is None else t0
        if channel == RELAY:
            try:
                out.append(((utime - t0) * 1e-6,
                            messages.VibrationStatus.decode(data).on))
            except (ValueError, Exception):
                pass
    return out


def _on_edges(path):
    """Times (s from the log's start) of the station's vibration-on edges."""
    out, t0 = [], None
    for utime, channel, data in read_lcm_log(path):
        t0 = utime if t0 is None else t0
        if channel == messages.VIBRATION_COMMAND_CHANNEL:
            command = messages.VibrationCommand.decode(data)
            if command.seq >= EDGE_SEQ_BASE and command.on:
                out.append((utime - t0) * 1e-6)
    return out


def _assert_stopped_safely(path, relay_answers=True):
    """Every stop: vibration off sent, the relay's off status recorded
    after it (unless its channel is the one cut), then the run's end, and
    the log still reads as a run (recording_from_lcmlog)."""
    events = list(read_lcm_log(path))
    channels = [c for _, c, _ in events]
    offs = [i for i, (_, c, d) in enumerate(events)
            if c == messages.VIBRATION_COMMAND_CHANNEL
            and not messages.VibrationCommand.decode(d).on
            and messages.VibrationCommand.decode(d).seq == -1]
    assert offs, "no explicit vibration off"
    end = channels.index(runlog.RUN_END_CHANNEL)
    assert offs[-1] < end
    if relay_answers:
        statuses = [i for i, (_, c, d) in enumerate(events) if c == RELAY]
        last = [i for i in statuses if i > offs[-1]]
        assert last and last[-1] < end
        assert not messages.VibrationStatus.decode(events[last[-1]][2]).on
    recording = recording_from_lcmlog(path)
    assert recording.vibration[-1] == 0.0 or not relay_answers
    assert run_rejected(path) is not None
    return recording


# --- The injector itself -----------------------------------------------------

class _Bus:
    def __init__(self):
        self.sent = []

    def Publish(self, channel, data, time_sec=0.0):
        self.sent.append((channel, bytes(data), time_sec))


def _pose(t):
    return messages.encode_plate_pose(int(t * 1e6), 0.01, 0.02, 0.3)


@pytest.mark.parametrize("kind", KINDS)
def test_each_kind_changes_only_its_window(kind):
    value = {"stale": 0.5, "truncate": 10, "jump": 0.03}.get(kind, 0.0)
    fault = FaultConfig(PLATE, kind, 0.1, 0.1, value)
    bus = _Bus()
    injector = FaultInjector(bus, [fault], {PLATE: "plate"}, seed=1)
    times = [0.05, 0.1, 0.15, 0.25, 0.3]
    for t in times:
        injector.Publish(PLATE, _pose(t), t)
        injector.Publish("OTHER", b"x", t)         # never touched
    plate = [(d, t) for c, d, t in bus.sent if c == PLATE]
    assert [d for c, d, _ in bus.sent if c == "OTHER"] == [b"x"] * 5
    before, after = _pose(0.05), [_pose(0.25), _pose(0.3)]
    assert plate[0] == (before, 0.05)
    if kind == "stop":
        assert len(plate) == 1
        return
    assert [d for d, _ in plate[-2:]] == after
    middle = [d for d, _ in plate[1:-2]]
    good = [_pose(0.1), _pose(0.15)]
    if kind == "drop":
        assert middle == []
    elif kind == "duplicate":
        assert middle == [good[0], good[0], good[1], good[1]]
    elif kind == "reorder":
        assert middle == [good[1], good[0]]
    elif kind == "corrupt":
        assert [len(d) for d in middle] == [len(g) for g in good]
        assert all(d != g for d, g in zip(middle, good))
    elif kind == "truncate":
        assert middle == [g[:10] for g in good]
    elif kind == "stale":
        assert [messages.decode_plate_pose(d)[0] for d in middle] == [
            100_000 - 500_000, 150_000 - 500_000]
    elif kind == "nan":
        assert all(math.isnan(v) for d in middle
                   for v in messages.decode_plate_pose(d)[1:])
    elif kind == "jump":
        assert [messages.decode_plate_pose(d)[1] for d in middle] == \
            pytest.approx([0.04, 0.04])


def test_corrupt_bytes_are_seeded():
    def corrupted(seed):
        bus = _Bus()
        FaultInjector(bus, [FaultConfig(PLATE, "corrupt", 0.0, 1.0)],
                      {PLATE: "plate"}, seed=seed).Publish(PLATE, _pose(0.1),
                                                           0.1)
        return bus.sent[0][1]
    assert corrupted(3) == corrupted(3) != corrupted(4)


def test_bad_faults_are_refused_naming_the_entry():
    channels = [IIWA, WSG, RELAY, PLATE]
    for fault, match in (
            (FaultConfig(PLATE, "melt", 0, 1), r"faults\[0\]\.kind"),
            (FaultConfig("NOPE", "drop", 0, 1), r"faults\[0\]\.channel"),
            (FaultConfig(PLATE, "drop", -1, 1), r"faults\[0\]\.start_s"),
            (FaultConfig(PLATE, "drop", 0, 0), r"faults\[0\]\.duration_s"),
            (FaultConfig(PLATE, "stale", 0, 1, 0), r"faults\[0\]\.value"),
            (FaultConfig(PLATE, "truncate", 0, 1, 2.5), r"faults\[0\]\.value"),
            (FaultConfig(IIWA, "jump", 0, 1, 0.01), r"faults\[0\]\.kind"),
            (FaultConfig(PLATE, "drop", math.nan, 1),
             r"faults\[0\]\.start_s")):
        with pytest.raises(ValueError, match=match):
            validate_faults([fault], channels)
    assert validate_faults([FaultConfig(PLATE, "stop", 1.0)], channels)


def test_faults_load_from_the_scenario_yaml():
    scenario = load_scenario("loopback", text="""
station: !LoopbackStation
  faults:
    - {channel: VIB2MOVE_PLATE_POSE, kind: stale, start_s: 1.0,
       duration_s: 0.4, value: 0.55}
    - {channel: IIWA_STATUS, kind: stop, start_s: 2.0}
""")
    assert [(f.channel, f.kind, f.value) for f in scenario.station.faults] \
        == [(PLATE, "stale", 0.55), (IIWA, "stop", 0.0)]


# --- What the station does with each -----------------------------------------

def test_a_clean_run_rejects_nothing_and_the_relay_confirms_off(tmp_path):
    result, path = _run(tmp_path)
    assert result.rejected == {} and result.relay_off is True
    assert run_rejected(path) == {}
    _assert_stopped_safely(path)


def test_stale_plate_poses_are_not_used_no_pulse_starts_on_them(tmp_path):
    # Frames 0.55 s old by their own capture time, arriving on time, over a
    # window in which the clean run starts a pulse.
    clean, clean_path = _run(tmp_path, budget=2.5)
    limit = _scenario().planner.staleness_limit
    latency = _scenario().station.camera.latency
    edge = next(t for t in _on_edges(clean_path) if t > 0.6)
    start, window = edge - 0.3, 0.45      # (below plate_pose_timeout)
    result, path = _run(tmp_path, FaultConfig(PLATE, "stale", start, window,
                                              0.55), budget=2.5)
    counts = result.rejected[PLATE]
    assert counts == {"stale": pytest.approx(window * 30, abs=1)}
    # The last good frame was captured before start - latency: once it is
    # older than the staleness limit, no pulse starts until fresh ones.
    blind_from = start - latency + limit + 0.011
    assert blind_from < edge < start + window
    assert not [t for t in _on_edges(path)
                if blind_from <= t < start + window]
    assert result.pulses > 0 and result.vibration_off and result.relay_off
    _assert_stopped_safely(path)


def test_out_of_order_and_repeated_plate_poses_are_not_used(tmp_path):
    for kind in ("reorder", "duplicate"):
        result, path = _run(tmp_path, FaultConfig(PLATE, kind, START,
                                                  WINDOW))
        counts = result.rejected[PLATE]
        assert set(counts) == {"out_of_order"}
        expected = WINDOW * 30 / (2 if kind == "reorder" else 1)
        assert counts["out_of_order"] == pytest.approx(expected, abs=1)
        _assert_stopped_safely(path)


def test_a_30_mm_glitch_for_0_4_s_is_rejected_as_an_outlier(tmp_path):
    result, path = _run(tmp_path, FaultConfig(PLATE, "jump", START, WINDOW,
                                              0.03))
    assert result.rejected == {PLATE: {"outlier": pytest.approx(
        WINDOW * 30, abs=1)}}
    recording = result.recording
    seen = np.any(recording.object_pose_measured != 0.0, axis=1)
    error = np.hypot(*(recording.object_pose_measured[seen]
                       - recording.object_pose[seen])[:, :2].T)
    assert error.max() < 0.01      # the glitch never became the pose
    _assert_stopped_safely(path)


def test_a_real_move_is_confirmed_by_consecutive_frames(tmp_path):
    # Held for longer than plate_pose_confirm_frames frames: accepted.
    scenario = _scenario(FaultConfig(PLATE, "jump", START, 1.5, 0.02),
                         budget=2.5)
    scenario.hardware.plate_pose_confirm_frames = 5
    scenario.hardware.plate_pose_timeout = 1.0
    from vib2move_drake.run import run_reconfiguration
    result = run_reconfiguration(scenario, record=True)
    assert result.rejected[PLATE]["outlier"] >= 4
    recording = result.recording
    during = (recording.t > START + 0.5) & (recording.t < START + 1.4)
    offset = (recording.object_pose_measured[during, 0]
              - recording.object_pose[during, 0])
    assert np.median(offset) == pytest.approx(0.02, abs=0.005)


@pytest.mark.parametrize("channel, kind, window, value, expected", [
    (PLATE, "corrupt", WINDOW, 0, "undecodable"),
    (PLATE, "truncate", WINDOW, 10, "undecodable"),
    (PLATE, "nan", WINDOW, 0, "nonfinite"),
    (IIWA, "corrupt", 0.1, 0, "undecodable"),
    (IIWA, "truncate", 0.1, 30, "undecodable"),
    (IIWA, "nan", 0.1, 0, "nonfinite"),
    (IIWA, "stale", 0.1, 0.5, "out_of_order"),
    (WSG, "corrupt", 0.2, 0, "undecodable"),
    (WSG, "nan", 0.2, 0, "nonfinite"),
    (RELAY, "corrupt", 0.25, 0, "undecodable"),
    (RELAY, "nan", 0.25, 0, "nonfinite"),
])
def test_bad_messages_are_counted_and_skipped_the_run_goes_on(
        tmp_path, channel, kind, window, value, expected):
    result, path = _run(tmp_path, FaultConfig(channel, kind, START, window,
                                              value))
    assert not isinstance(result, Exception), result
    assert "time budget" in result.reason or result.all_stages_finished
    assert set(result.rejected) == {channel}
    assert set(result.rejected[channel]) == {expected}
    assert result.rejected[channel][expected] >= 1
    assert run_rejected(path) == result.rejected
    # The log stays readable: the bad messages are skipped, not fatal.
    log = load_run_log(path)
    if kind != "stale":
        assert log.undecodable.get(channel, 0) >= (
            1 if channel != PLATE or kind != "nan" else 0)
    _assert_stopped_safely(path)


@pytest.mark.parametrize("channel, timeout_field", [
    (PLATE, "plate_pose_timeout"), (IIWA, "iiwa_status_timeout"),
    (WSG, "wsg_status_timeout"), (RELAY, "vibration_status_timeout")])
def test_a_channel_that_stops_is_silent_the_run_stops_naming_it(
        tmp_path, channel, timeout_field):
    result, path = _run(tmp_path, FaultConfig(channel, "stop", START))
    assert isinstance(result, StatusTimeoutError)
    assert result.channel == channel and repr(channel) in str(result)
    timeout = getattr(_scenario().hardware, timeout_field)
    assert timeout <= result.silent_for <= timeout + 0.011
    # The relay's own status is what was cut: it cannot confirm off.
    _assert_stopped_safely(path, relay_answers=channel != RELAY)


def test_undecodable_messages_for_longer_than_the_timeout_stop_the_run(
        tmp_path):
    result, path = _run(tmp_path, FaultConfig(IIWA, "corrupt", START, 1.0))
    assert isinstance(result, StatusTimeoutError)
    assert result.channel == IIWA
    assert result.rejected["undecodable"] >= 45
    assert "undecodable" in str(result)
    _assert_stopped_safely(path)


def test_cli_run_with_a_silent_tracker_exits_3_naming_it(tmp_path, capsys):
    log = tmp_path / "cut.lcmlog"
    code = main([
        "run", "--scenario", "loopback", "--object", "1", "--goal",
        "5,20,11", "--start", "0,-20,0", "--log", str(log),
        "--scenario-text", "{planner: {time_budget: 3.0}, station: "
        "!LoopbackStation {faults: [{channel: VIB2MOVE_PLATE_POSE, kind: "
        "stop, start_s: 0.5}]}}"])
    err = capsys.readouterr().err
    assert code == 3
    stopped = [line for line in err.splitlines() if "STOPPED" in line]
    assert len(stopped) == 1 and repr(PLATE) in stopped[0]
    assert "Traceback" not in err
    _assert_stopped_safely(log)

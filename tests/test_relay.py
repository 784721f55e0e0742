"""The vibration relay program on gpiozero's mock pins and LCM memq:// / file://."""

import os
import signal
import subprocess
import sys
import time

import pytest
from gpiozero.pins.mock import MockFactory

from vib2move_drake.devices import messages as msg
from vib2move_drake.devices.config import RelayConfig
from vib2move_drake.hardware.log import LcmLogWriter, read_lcm_log
from vib2move_drake.devices.relay import Relay

CMD, STATUS = "VIB_CMD", "VIB_STATUS"
PIN = 17


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


@pytest.fixture
def rig():
    """A relay on mock pins and memq://, driven by a hand-moved clock."""
    factory = MockFactory()
    clock = Clock()
    config = RelayConfig(gpio_pin=PIN, active_high=False,
                         heartbeat_timeout=0.25, max_on_time=2.0,
                         status_period=0.1)
    relay = Relay(config, "memq://", CMD, STATUS, pin_factory=factory,
                  clock=clock)
    statuses = []
    relay.lcm.subscribe(STATUS, lambda c, d: statuses.append(
        msg.VibrationStatus.decode(d)))
    yield relay, factory.pin(PIN), clock, statuses
    factory.close()


def _send(relay, on, seq):
    relay.lcm.publish(CMD, msg.VibrationCommand(on, seq).encode())


def _advance(relay, clock, until, step=0.01, beat=None, on=True, seq0=0):
    """Polls every ``step`` s up to ``until``; with ``beat`` also sends a
    fresh command every ``beat`` s.  Returns the next seq."""
    seq = seq0
    next_beat = clock.t
    while clock.t < until - 1e-9:
        if beat and clock.t >= next_beat - 1e-9:
            _send(relay, on, seq)
            seq += 1
            next_beat += beat
        relay.poll()
        clock.t = round(clock.t + step, 9)
    relay.poll()
    return seq


def test_on_command_energises_an_active_low_relay_and_off_releases(rig):
    relay, pin, clock, statuses = rig
    assert pin.state == 1 and not relay.pin_on  # active low: high is off
    _send(relay, True, 1)
    relay.poll()
    assert pin.state == 0 and relay.pin_on
    _send(relay, False, 2)
    clock.t = 0.01
    relay.poll()
    assert pin.state == 1 and not relay.pin_on
    assert relay.state.reason == msg.REASON_COMMANDED


def test_heartbeat_lapse_switches_off_within_the_timeout(rig):
    relay, pin, clock, statuses = rig
    _advance(relay, clock, 1.0, beat=0.05)
    last_beat = 0.95
    assert relay.pin_on
    off_at = None
    while clock.t < 2.0:
        clock.t = round(clock.t + 0.01, 9)
        relay.poll()
        if off_at is None and not relay.pin_on:
            off_at = clock.t
    assert off_at is not None
    # on until the timeout has passed, off at the first poll after it
    assert last_beat + 0.25 < off_at <= last_beat + 0.25 + 0.01 + 1e-9
    assert pin.state == 1
    assert relay.state.reason == msg.REASON_HEARTBEAT_LAPSE


def test_a_repeated_message_does_not_hold_the_relay_on(rig):
    relay, pin, clock, statuses = rig
    while clock.t < 1.0:
        _send(relay, True, 7)  # the same seq, over and over
        relay.poll()
        clock.t = round(clock.t + 0.05, 9)
    assert not relay.pin_on
    assert relay.state.reason == msg.REASON_HEARTBEAT_LAPSE


def test_continuous_on_time_is_limited_and_latched_until_off(rig):
    relay, pin, clock, statuses = rig
    seq = _advance(relay, clock, 1.99, beat=0.05)
    assert relay.pin_on
    seq = _advance(relay, clock, 2.5, beat=0.05, seq0=seq)
    assert not relay.pin_on  # max_on_time 2 s, though commands say on
    assert relay.state.reason == msg.REASON_ON_TIME_LIMIT
    off = [s for s in statuses if not s.on]
    assert off and off[0].reason == msg.REASON_ON_TIME_LIMIT
    _send(relay, False, seq)
    relay.poll()
    seq = _advance(relay, clock, 2.6, beat=0.05, seq0=seq + 1)
    assert relay.pin_on  # an off command clears the latch
    assert relay.state.on_time(clock.t) == pytest.approx(0.1, abs=0.011)


def test_status_reports_pin_seq_reason_and_times(rig):
    relay, pin, clock, statuses = rig
    _advance(relay, clock, 0.5, beat=0.05)
    periodic = len(statuses)
    relay.publish_status()  # at 0.5 s
    while relay.lcm.handle_timeout(0) > 0:  # deliver what is still queued
        pass
    assert periodic >= 4  # every status_period (0.1 s) and on change
    last = statuses[-1]
    assert last.on and last.reason == msg.REASON_COMMANDED
    assert last.seq == 9  # seq 0..9 sent at 0.00..0.45 s
    assert last.on_time == pytest.approx(0.5, abs=0.011)
    assert last.command_age == pytest.approx(0.05, abs=0.011)
    first = statuses[0]
    assert first.on  # the first poll already followed the first command


def test_an_exception_in_the_loop_switches_off_and_reports_it(rig):
    relay, pin, clock, statuses = rig
    _send(relay, True, 1)
    calls = []

    def failing_clock():
        calls.append(1)
        if len(calls) > 6:
            raise RuntimeError("clock failure")
        return 0.001 * len(calls)

    relay._clock = failing_clock
    with pytest.raises(RuntimeError, match="clock failure"):
        relay.run(poll_ms=0)
    assert pin.state == 1 and not relay.pin_on
    assert relay.state.reason == msg.REASON_ERROR


def _command_log(path, duration=60.0, period=0.02):
    """An LCM log of fresh on-commands at 50 Hz for ``duration`` s."""
    with LcmLogWriter(path) as writer:
        for k in range(int(duration / period)):
            writer.write(int(k * period * 1e6), CMD,
                         msg.VibrationCommand(True, k).encode())


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_signal_switches_the_relay_program_off(tmp_path, signum):
    commands = tmp_path / "commands.lcmlog"
    status_log = tmp_path / "status.lcmlog"
    _command_log(commands)
    env = dict(os.environ, GPIOZERO_PIN_FACTORY="mock")
    process = subprocess.Popen(
        [sys.executable, "-m", "vib2move_drake.cli", "relay",
         "--lcm-url", f"file://{commands}?mode=r&speed=1",
         "--status-url", f"file://{status_log}?mode=w",
         "--command-channel", CMD, "--status-channel", STATUS,
         "--timeout", "0.2", "--max-on", "60", "--active-low"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        lines = []
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            line = process.stdout.readline()
            lines.append(line)
            if line.startswith("relay ON") or not line:
                break
        assert lines[-1].startswith("relay ON"), "".join(lines)
        process.send_signal(signum)
        out, err = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    name = signal.Signals(signum).name
    assert f"relay: {name}, switching off" in out
    assert "relay OFF (shutdown" in out
    status = [msg.VibrationStatus.decode(data)
              for _, channel, data in read_lcm_log(status_log)
              if channel == STATUS]
    assert any(s.on for s in status)
    assert not status[-1].on and status[-1].reason == msg.REASON_SHUTDOWN


def test_bad_settings_are_refused_before_the_pin_is_touched():
    factory = MockFactory()
    with pytest.raises(ValueError, match="relay.max_on_time"):
        Relay(RelayConfig(max_on_time=0.0), "memq://", CMD, STATUS,
              pin_factory=factory)
    assert factory.pin(PIN).state == 0  # never driven
    factory.close()

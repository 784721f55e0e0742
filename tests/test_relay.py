"""The vibration relay program on gpiozero's mock pins and LCM memq:// / file://."""

import os
import re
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
            line = process.stderr.readline()   # the log
            lines.append(line)
            if "relay ON" in line or not line:
                break
        assert "relay ON" in lines[-1], "".join(lines)
        process.send_signal(signum)
        out, err = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    err = "".join(lines) + err
    name = signal.Signals(signum).name
    # Timestamped, levelled log lines (the relay runs unattended).
    assert re.search(rf"^\d{{4}}-\d\d-\d\d \d\d:\d\d:\d\d\.\d{{3}} "
                     rf"WARNING +vib2move\.relay: {name}, switching off$",
                     err, re.M), err
    assert re.search(r"INFO +vib2move\.relay: relay OFF \(shutdown", err)
    assert out == ""                            # stdout: results only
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


# The relay's settings come from the station's scenario file ---------------

def _write(path, text):
    path.write_text(text)
    return path


CUSTOM = """station: !HardwareStation
  interface:
    lcm_url: "memq://"
    vibration_command_channel: LAB_VIB_CMD
    vibration_status_channel: LAB_VIB_STATUS
    relay: {gpio_pin: 5, active_high: false, heartbeat_timeout: 0.3,
            max_on_time: 20}
"""


@pytest.mark.parametrize("custom", [False, True])
def test_relay_settings_are_the_stations_by_construction(tmp_path, custom):
    """The relay (PyYAML, no Drake) and the station (yaml_load_typed) read
    the same file into the same classes: nothing to keep in step by
    hand."""
    from vib2move_drake.devices.config import load_relay_settings
    from vib2move_drake.scenario import load_scenario
    scenario = (str(_write(tmp_path / "lab.yaml", CUSTOM)) if custom
                else "hardware")
    relay = load_relay_settings(scenario)
    station = load_scenario(scenario).station.interface
    assert relay.lcm_url == station.lcm_url
    assert relay.command_channel == station.vibration_command_channel
    assert relay.status_channel == station.vibration_status_channel
    assert relay.relay == station.relay
    if custom:
        assert (relay.relay.gpio_pin, relay.relay.active_high,
                relay.command_channel) == (5, False, "LAB_VIB_CMD")
        assert relay.relay.status_period == RelayConfig().status_period


@pytest.mark.parametrize("text, message", [
    ("station: !HardwareStation\n  interface: {relay: {gpio_pn: 5}}\n",
     "station.interface.relay: the field 'gpio_pn' is unknown"),
    ("station: !HardwareStation\n  interface: {relay: {max_on_time: 0}}\n",
     "relay.max_on_time = 0 s is out of range"),
    ("station: !HardwareStation\n  interface: {relay: {active_high: 1}}\n",
     "station.interface.relay.active_high = 1 has the wrong type"),
    ("station: !LoopbackStation {}\n", "its station is !LoopbackStation"),
    ("{}\n", "its station is the simulated one"),
])
def test_bad_relay_settings_name_the_file_and_the_field(tmp_path, text,
                                                       message):
    from vib2move_drake.devices.config import load_relay_settings
    path = _write(tmp_path / "bad.yaml", text)
    with pytest.raises(ValueError) as error:
        load_relay_settings(str(path))
    assert str(path) in str(error.value) and message in str(error.value)
    with pytest.raises(ValueError, match="no such file"):
        load_relay_settings(str(tmp_path / "missing.yaml"))


def test_relay_settings_load_without_drake():
    code = ("import sys\n"
            "sys.modules['pydrake'] = None\nsys.modules['drake'] = None\n"
            "from vib2move_drake.devices.config import load_relay_settings\n"
            "s = load_relay_settings('hardware')\n"
            "print(s.lcm_url, s.relay.gpio_pin, s.command_channel)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["udpm://239.255.76.67:7667?ttl=1", "17",
                                     msg.VIBRATION_COMMAND_CHANNEL]


def test_relay_program_takes_its_defaults_from_the_scenario(tmp_path):
    lab = _write(tmp_path / "lab.yaml", CUSTOM)
    env = dict(os.environ, GPIOZERO_PIN_FACTORY="mock")
    result = subprocess.run(
        [sys.executable, "-m", "vib2move_drake.cli", "relay", "--scenario",
         str(lab), "--duration", "0.3"],
        capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 0, result.stderr
    assert ("GPIO 5 (active-low), commands on LAB_VIB_CMD, status on "
            "LAB_VIB_STATUS, LCM memq://, timeout 0.3 s, max on 20 s"
            in result.stderr)
    assert f"settings from {lab} (station.interface)" in result.stderr
    assert "WARNING" not in result.stderr
    # An option overrides the file, and the log says the station won't know.
    result = subprocess.run(
        [sys.executable, "-m", "vib2move_drake.cli", "relay", "--scenario",
         str(lab), "--duration", "0.2", "--pin", "6", "--timeout", "0.3"],
        capture_output=True, text=True, timeout=60, env=env)
    assert result.returncode == 0, result.stderr
    assert "GPIO 6 (active-low)" in result.stderr
    assert re.search(r"WARNING +vib2move\.relay: the command line changed "
                     r"relay\.gpio_pin from the scenario's", result.stderr)

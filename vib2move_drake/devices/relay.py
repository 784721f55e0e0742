"""The vibration relay program for the Raspberry Pi (``vib2move relay``).

Needs only the ``lcm`` and ``gpiozero`` packages (a Pi 3B has no Drake).
It follows the station's heartbeat on the vibration command channel and
switches the relay off, whatever the commands say, when

- no fresh command (a new ``seq``) came for ``heartbeat_timeout`` s,
- the relay has been on for ``max_on_time`` s without a break (latched off
  until the station commands off),
- the program gets SIGINT or SIGTERM, or anything raises.

It publishes its status (pin read back, reason, on-time) every
``status_period`` s and on every change.  Times in s (monotonic clock); the
status timestamps are wall-clock ms.  It logs each change of the relay, the
signal that stops it and any error through ``logging`` (logger
``vib2move.relay``; devices.console gives the lines their time and level).
"""

import dataclasses
import math
import signal
import time

from vib2move_drake.devices import messages as msg
from vib2move_drake.devices.config import RelayConfig
from vib2move_drake.devices.console import get_logger

#: The relay program's logger.
LOG = get_logger("relay")


@dataclasses.dataclass(frozen=True)
class RelayState:
    """What the relay logic knows; ``on`` is what the pin should do."""
    on: bool = False
    reason: int = msg.REASON_NO_COMMAND
    seq: int = -1                 # last fresh command's seq; -1: none yet
    commanded_on: bool = False
    last_fresh: float = -math.inf  # s, when the last fresh command came
    on_since: float = math.nan     # s, when the pin went on
    latched: bool = False          # on-time limit tripped

    def on_time(self, now: float) -> float:
        return now - self.on_since if self.on else 0.0

    def command_age(self, now: float) -> float:
        return now - self.last_fresh


def relay_step(state: RelayState, config: RelayConfig, now: float,
               command: "msg.VibrationCommand | None" = None) -> RelayState:
    """The relay's decision at time ``now`` (s), after ``command`` if any.

    An off command always counts (and clears the on-time latch); an on
    command is a fresh heartbeat only if its seq differs from the last one,
    so a repeated message cannot hold the relay on.
    """
    s = state
    if command is not None:
        if not command.on:
            s = dataclasses.replace(s, commanded_on=False, latched=False,
                                    seq=command.seq, last_fresh=now)
        elif command.seq != s.seq:
            s = dataclasses.replace(s, commanded_on=True, seq=command.seq,
                                    last_fresh=now)
    if s.seq < 0 and s.last_fresh == -math.inf:
        want, reason = False, msg.REASON_NO_COMMAND
    elif now - s.last_fresh > config.heartbeat_timeout:
        want, reason = False, msg.REASON_HEARTBEAT_LAPSE
    elif s.latched:
        want, reason = False, msg.REASON_ON_TIME_LIMIT
    else:
        want, reason = s.commanded_on, msg.REASON_COMMANDED
    if want:
        on_since = s.on_since if s.on else now
        if now - on_since > config.max_on_time:
            return dataclasses.replace(s, on=False, latched=True,
                                       reason=msg.REASON_ON_TIME_LIMIT,
                                       on_since=math.nan)
        return dataclasses.replace(s, on=True, reason=reason,
                                   on_since=on_since)
    return dataclasses.replace(s, on=False, reason=reason, on_since=math.nan)


class Relay:
    """The relay on a GPIO pin, driven by LCM commands.

    ``lcm_url`` is where the commands come from; ``status_url`` (default: the
    same) where the status goes, e.g. a ``file://...?mode=w`` log.
    ``pin_factory``: a gpiozero pin factory (tests pass MockFactory); None
    uses gpiozero's default (GPIOZERO_PIN_FACTORY selects one).
    ``clock``: monotonic seconds; ``wall``: epoch seconds for timestamps.
    ``echo``: called with a line at each change of the relay (default: the
    ``vib2move.relay`` logger at INFO).
    """

    def __init__(self, config: RelayConfig, lcm_url: str,
                 command_channel: str, status_channel: str,
                 status_url: "str | None" = None, pin_factory=None,
                 clock=time.monotonic, wall=time.time, echo=None):
        # Optional packages (the hardware extra), imported on use; `lcm` is
        # the lcm package, not pydrake's.
        import lcm
        from gpiozero import OutputDevice

        self.config = config.validate()
        self._clock, self._wall = clock, wall
        self._echo = echo or LOG.info
        self._status_channel = status_channel
        self.state = RelayState()
        self.bad_messages = 0
        self._pending = []
        self._last_status = -math.inf
        self._closed_on = None  # the pin's last read-back once released
        self._device = OutputDevice(config.gpio_pin,
                                    active_high=config.active_high,
                                    initial_value=False,
                                    pin_factory=pin_factory)
        try:
            self._lcm = lcm.LCM(lcm_url)
            self._status_lcm = (self._lcm if status_url in (None, lcm_url)
                                else lcm.LCM(status_url))
            self._lcm.subscribe(command_channel, self._on_message)
        except Exception:
            self._device.off()
            self._device.close()
            raise

    @property
    def lcm(self):
        """The command bus (tests publish on it when it is ``memq://``)."""
        return self._lcm

    @property
    def pin_on(self) -> bool:
        """The relay as read back from the pin (True: energised)."""
        if self._closed_on is not None:
            return self._closed_on
        return bool(self._device.value)

    def _on_message(self, channel, data):
        try:
            self._pending.append(msg.VibrationCommand.decode(data))
        except ValueError:
            self.bad_messages += 1  # not a heartbeat: ignored

    def poll(self, timeout_ms: int = 0, now: "float | None" = None):
        """Handles waiting commands (waits up to ``timeout_ms``), applies the
        logic at ``now`` (default: the clock) and publishes status if due."""
        handled = self._lcm.handle_timeout(timeout_ms)
        for _ in range(1000):
            if handled <= 0:
                break
            handled = self._lcm.handle_timeout(0)
        now = self._clock() if now is None else now
        before = self.state
        for command in self._pending:
            self.state = relay_step(self.state, self.config, now, command)
        self._pending.clear()
        self.state = relay_step(self.state, self.config, now)
        self._apply()
        changed = (self.state.on, self.state.reason) != (before.on,
                                                          before.reason)
        if changed:
            self._echo(self._describe())
        if changed or now - self._last_status >= self.config.status_period:
            self.publish_status(now)
        return self.state

    def _apply(self):
        if self.state.on:
            self._device.on()
        else:
            self._device.off()

    def _describe(self) -> str:
        s = self.state
        word = "ON" if self.pin_on else "OFF"
        return f"relay {word} ({msg.REASON_NAMES[s.reason]}, seq {s.seq})"

    def publish_status(self, now: "float | None" = None):
        now = self._clock() if now is None else now
        status = msg.VibrationStatus(
            on=self.pin_on, seq=self.state.seq, reason=self.state.reason,
            on_time=self.state.on_time(now),
            command_age=self.state.command_age(now),
            timestamp_ms=int(self._wall() * 1000))
        self._status_lcm.publish(self._status_channel, status.encode())
        self._last_status = now

    def shutdown(self, reason: int = msg.REASON_SHUTDOWN):
        """Switches off (first), reports, and releases the pin."""
        self._device.off()
        self.state = dataclasses.replace(self.state, on=False, reason=reason,
                                         on_since=math.nan)
        try:
            self._echo(self._describe())
            self.publish_status()
        finally:
            self._closed_on = bool(self._device.value)
            self._device.close()

    def run(self, poll_ms: int = 10, duration: "float | None" = None) -> int:
        """The loop: until SIGINT/SIGTERM (exit 0), an exception (re-raised)
        or ``duration`` s.  The relay is off when this returns or raises.

        The signal handlers only set a flag (an exception raised from a
        handler could land inside the shutdown itself); a signal that
        interrupts LCM's wait ends the loop through that flag."""
        stop = []

        def on_signal(signum, frame):
            stop.append(signal.Signals(signum).name)

        previous = {s: signal.signal(s, on_signal)
                    for s in (signal.SIGINT, signal.SIGTERM)}
        reason = msg.REASON_ERROR
        end = math.inf if duration is None else self._clock() + duration
        try:
            self.publish_status()
            self._echo(self._describe())
            while not stop and self._clock() < end:
                try:
                    self.poll(poll_ms)
                except OSError:
                    # A signal interrupts LCM's wait (EINTR) before its
                    # Python handler has run; let it run, then decide.
                    time.sleep(0.001)
                    if not stop:  # not an interrupted wait: a real failure
                        raise
            if stop:
                LOG.warning("%s, switching off", stop[0])
            reason = msg.REASON_SHUTDOWN
            return 0
        except Exception as error:
            LOG.error("%s: %s; switching off", type(error).__name__, error)
            raise
        finally:
            try:
                self.shutdown(reason)
            finally:
                for s, handler in previous.items():
                    signal.signal(s, handler)

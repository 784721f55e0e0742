"""Our own LCM channels on the wire, pure Python (the Pi has no Drake).

The vibration channels carry Drake's ``lcmt_drake_signal`` and the plate pose
Drake's ``lcmt_planar_manipuland_status``; the two encoders below write the
same bytes as the ``drake`` package's lcm-gen classes (same fingerprints;
tests/test_hardware_lcm.py checks byte equality), so no code generation is
needed on either side.

Vibration command  ``val = [on, seq]``  (on: 1/0; seq: counts up with every
heartbeat), ``timestamp`` in ms of the sender's clock.
Vibration status   ``val = [on, seq, reason, on_time, command_age]``: what
the relay pin does (read back from the pin), the last command's seq, why
(REASON_*), seconds on continuously, seconds since the last fresh command.
Plate pose         position (x, y) m and theta rad in P; ``utime`` the frame's
time in microseconds; NaN pose: that frame showed no usable tag (stale).
"""

import dataclasses
import math
import struct

# lcm-gen base hashes of the two types (from Drake's lcmtypes).
_SIGNAL_HASH = 0x236e73ecd6fc3932
_PLANAR_HASH = 0xd2ae3532484f4461


def _fingerprint(base_hash: int) -> bytes:
    rotated = (((base_hash << 1) & 0xffffffffffffffff) + (base_hash >> 63)) \
        & 0xffffffffffffffff
    return struct.pack(">Q", rotated)


_SIGNAL_FP = _fingerprint(_SIGNAL_HASH)
_PLANAR_FP = _fingerprint(_PLANAR_HASH)

# Default names of our own channels: HardwareConfig's defaults and those of
# the relay's and the tracker's command lines.
VIBRATION_COMMAND_CHANNEL = "VIB2MOVE_VIBRATION_COMMAND"
VIBRATION_STATUS_CHANNEL = "VIB2MOVE_VIBRATION_STATUS"
PLATE_POSE_CHANNEL = "VIB2MOVE_PLATE_POSE"

VIBRATION_COMMAND_COORDS = ("on", "seq")
VIBRATION_STATUS_COORDS = ("on", "seq", "reason", "on_time", "command_age")

# Why the relay is in its state (the status message's ``reason``).
REASON_COMMANDED = 0      # following the commands
REASON_NO_COMMAND = 1     # nothing received yet
REASON_HEARTBEAT_LAPSE = 2  # commands stopped for longer than the timeout
REASON_ON_TIME_LIMIT = 3  # on for longer than max_on_time; off until an off
REASON_SHUTDOWN = 4       # SIGINT/SIGTERM or the program's end
REASON_ERROR = 5          # an exception; the program stops
REASON_NAMES = {REASON_COMMANDED: "commanded", REASON_NO_COMMAND: "no command",
                REASON_HEARTBEAT_LAPSE: "heartbeat lapse",
                REASON_ON_TIME_LIMIT: "on-time limit",
                REASON_SHUTDOWN: "shutdown", REASON_ERROR: "error"}


def encode_drake_signal(values, coords, timestamp_ms: int) -> bytes:
    """``lcmt_drake_signal`` bytes (same as drake.lcmt_drake_signal.encode)."""
    values = [float(v) for v in values]
    if len(values) != len(coords):
        raise ValueError("values and coords must have the same length")
    out = [_SIGNAL_FP, struct.pack(">i", len(values)),
           struct.pack(f">{len(values)}d", *values)]
    for name in coords:
        raw = name.encode("utf-8")
        out += [struct.pack(">I", len(raw) + 1), raw, b"\0"]
    out.append(struct.pack(">q", int(timestamp_ms)))
    return b"".join(out)


def decode_drake_signal(data: bytes):
    """(values tuple, coords tuple, timestamp_ms) of ``lcmt_drake_signal``."""
    if data[:8] != _SIGNAL_FP:
        raise ValueError("not an lcmt_drake_signal message (fingerprint)")
    offset = 8
    (dim,) = struct.unpack_from(">i", data, offset)
    offset += 4
    if dim < 0 or dim > 1024:
        raise ValueError(f"lcmt_drake_signal dim = {dim} out of range")
    values = struct.unpack_from(f">{dim}d", data, offset)
    offset += 8 * dim
    coords = []
    for _ in range(dim):
        (length,) = struct.unpack_from(">I", data, offset)
        offset += 4
        coords.append(data[offset:offset + length - 1].decode("utf-8",
                                                              "replace"))
        offset += length
    (timestamp,) = struct.unpack_from(">q", data, offset)
    return tuple(values), tuple(coords), timestamp


@dataclasses.dataclass(frozen=True)
class VibrationCommand:
    """The station's command to the relay (one heartbeat)."""
    on: bool
    seq: int
    timestamp_ms: int = 0

    def encode(self) -> bytes:
        return encode_drake_signal([1.0 if self.on else 0.0, self.seq],
                                   VIBRATION_COMMAND_COORDS, self.timestamp_ms)

    @staticmethod
    def decode(data: bytes) -> "VibrationCommand":
        values, _, timestamp = decode_drake_signal(data)
        if len(values) < 2:
            raise ValueError(f"vibration command needs [on, seq], got "
                             f"{len(values)} values")
        return VibrationCommand(values[0] > 0.5, int(values[1]), timestamp)


@dataclasses.dataclass(frozen=True)
class VibrationStatus:
    """The relay's report: what its pin does and why."""
    on: bool
    seq: int
    reason: int
    on_time: float
    command_age: float
    timestamp_ms: int = 0

    @property
    def reason_name(self) -> str:
        return REASON_NAMES.get(self.reason, f"reason {self.reason}")

    def encode(self) -> bytes:
        age = self.command_age if math.isfinite(self.command_age) else -1.0
        return encode_drake_signal(
            [1.0 if self.on else 0.0, self.seq, self.reason, self.on_time,
             age], VIBRATION_STATUS_COORDS, self.timestamp_ms)

    @staticmethod
    def decode(data: bytes) -> "VibrationStatus":
        values, _, timestamp = decode_drake_signal(data)
        if len(values) < 5:
            raise ValueError(f"vibration status needs 5 values, got "
                             f"{len(values)}")
        age = values[4] if values[4] >= 0 else math.inf
        return VibrationStatus(values[0] > 0.5, int(values[1]),
                               int(values[2]), values[3], age, timestamp)


def encode_plate_pose(utime: int, x: float, y: float, theta: float) -> bytes:
    """``lcmt_planar_manipuland_status`` bytes; NaN pose marks a stale frame.
    Velocities are sent as zero (the tracker does not estimate them)."""
    return _PLANAR_FP + struct.pack(">q6d", int(utime), x, y, theta,
                                    0.0, 0.0, 0.0)


def decode_plate_pose(data: bytes):
    """(utime, x, y, theta) of ``lcmt_planar_manipuland_status``."""
    if data[:8] != _PLANAR_FP:
        raise ValueError("not an lcmt_planar_manipuland_status message")
    utime, x, y, theta = struct.unpack_from(">q3d", data, 8)
    return utime, x, y, theta

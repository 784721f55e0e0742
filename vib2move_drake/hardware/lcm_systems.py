"""Drake systems of the hardware station: the devices behind LCM.

Every status channel is received by one :class:`LcmChannelReceiver`: it
collects the raw bytes that arrive (a ``DrakeLcm.Subscribe`` handler into
an inbox, emptied every poll), checks each message itself and passes on
only valid ones.  A message is valid when it decodes (fingerprint, exact
length, the expected size), every number in it is finite, and its capture
time is newer than the last valid one's; the plate pose is also checked
for age and jumps (:class:`PlatePoseReceiver`).  What is rejected is
counted per channel and kind (:data:`REJECT_KINDS`; ``rejected()``) and
skipped, never raised: only a channel with no valid message for its
timeout stops the run (:class:`StatusTimeoutError`, naming the channel).
The receivers keep immutable memories in abstract state (no per-step deep
copies of LCM messages) and feed Drake's C++ systems validated bytes only.

- iiwa: :class:`IiwaStatusInput` -> Drake's IiwaStatusReceiver ->
  :class:`SeededJointPositions` -> ``IiwaPositionGuard`` (refuses a
  command that jumps from the measured position) -> IiwaCommandSender ->
  ``GatedLcmPublisher`` (sends nothing before the arm has been heard from).
- WSG-50: :class:`WsgStatusInput` -> Drake's SchunkWsgStatusReceiver;
  SchunkWsgCommandSender (width and force limit from HardwareConfig) ->
  ``GatedLcmPublisher``.
- the relay: ``VibrationCommandSender`` (heartbeat with a sequence number)
  and ``VibrationStatusReceiver`` (what the relay pin does).
- the tracker: ``PlatePoseReceiver`` -> object_pose_measured and
  object_pose_age.

``add_hardware_interfaces(builder, config, lcm)`` adds them all.  Units SI;
times are station (context) time, s.
"""

import dataclasses
import logging
import math
import struct
import time
import typing

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (DiagramBuilder, EventStatus,
                                       LeafSystem)
from pydrake.systems.lcm import LcmInterfaceSystem, _Serializer_
from pydrake.systems.primitives import ConstantVectorSource

from drake import (lcmt_iiwa_command, lcmt_iiwa_status,
                   lcmt_schunk_wsg_command, lcmt_schunk_wsg_status)
from pydrake.manipulation import (IiwaCommandSender, IiwaControlMode,
                                  IiwaStatusReceiver, SchunkWsgCommandSender,
                                  SchunkWsgStatusReceiver)

from vib2move_drake import ports
from vib2move_drake.devices import messages
from vib2move_drake.hardware.config import HardwareConfig

IIWA_POSITION_COMMAND = "iiwa_position_command"  # guard input, rad (7,)
STATUS_VALID = "status_valid"    # receiver output: 1 once a valid message

#: What a receiver rejects, by kind: undecodable (bad fingerprint, short,
#: wrong size), nonfinite (NaN or inf in a number), out_of_order (capture
#: time not newer than the last valid one: reordered, repeated or
#: duplicated), stale (plate pose captured longer ago than
#: plate_pose_max_age, or ahead by more than plate_pose_clock_tolerance),
#: outlier (plate pose jumped, held back), no_tag (the tracker's NaN pose:
#: a live tracker that sees no tag).
REJECT_KINDS = ("undecodable", "nonfinite", "out_of_order", "stale",
                "outlier", "no_tag")

#: Under the ``vib2move`` logger of the programs (devices.console), so that
#: `vib2move run` prints it as one timestamped line on standard error.
_log = logging.getLogger("vib2move.hardware")


class StatusTimeoutError(RuntimeError):
    """A status channel had no valid message for longer than its timeout."""

    def __init__(self, channel: str, type_name: str, silent_for: float,
                 timeout: float, hint: str, ever: bool,
                 rejected: dict | None = None):
        self.channel = channel
        self.silent_for = silent_for
        self.rejected = dict(rejected or {})
        since = ("since the last one" if ever else
                 "since the start; none has ever arrived")
        bad = ""
        if self.rejected:
            bad = (f"; {sum(self.rejected.values())} rejected (" + ", ".join(
                f"{n} {kind}" for kind, n in self.rejected.items()) + ")")
        super().__init__(
            f"status timeout: no valid {type_name} on LCM channel "
            f"{channel!r} for {silent_for:.3f} s {since} (timeout "
            f"{timeout:g} s{bad}). {hint}".rstrip())


@dataclasses.dataclass(frozen=True)
class ChannelMemory:
    """A receiver's abstract state (immutable, so Drake's state copies
    share it): the last valid message (decoded, never modified) and its
    bytes, its capture time ``stamp`` (s, the sender's clock), the station
    time of the last valid message ``arrival`` (s), whether one ever came,
    how many were accepted and rejected (``rejected``: ((kind, n), ...)),
    and the receiver's own ``extra`` (plate pose: see PlateTrack)."""
    message: object = None
    data: bytes = b""
    stamp: float = -math.inf
    arrival: float = 0.0
    ever: bool = False
    accepted: int = 0
    rejected: tuple = ()
    extra: object = None

    def __deepcopy__(self, memo):
        return self

    def reject(self, kind: str) -> "ChannelMemory":
        counts = dict(self.rejected)
        counts[kind] = counts.get(kind, 0) + 1
        return dataclasses.replace(self, rejected=tuple(sorted(
            counts.items())))


class Rejected(ValueError):
    """A message a receiver does not use; ``kind`` of REJECT_KINDS."""

    def __init__(self, kind: str, detail: str = ""):
        super().__init__(detail or kind)
        self.kind = kind


class Kept(Rejected):
    """A message not used that still changes the receiver's ``memory``
    (which already counts it), e.g. a plate-pose outlier."""

    def __init__(self, kind: str, memory, detail: str = ""):
        super().__init__(kind, detail)
        self.memory = memory


class LcmChannelReceiver(LeafSystem):
    """Receives one LCM channel as raw bytes and keeps its valid messages.

    Subscribes ``channel`` on ``lcm`` (a DrakeLcm) into an inbox; every
    ``period`` s (and at initialisation) an unrestricted update pumps the
    bus (``HandleSubscriptions(0)``: every receiver does, so no
    LcmInterfaceSystem and none of its extra zero-length steps are needed),
    reads each message in arrival order (:meth:`receive`) into the
    ChannelMemory -- a rejected one is counted and skipped, the first of
    each kind logged as a warning -- and raises StatusTimeoutError when no
    valid message has come for ``timeout`` s (None: never).  With
    ``wait_on_start`` > 0 the initialisation pumps the bus for up to that
    many s of wall clock for a first valid message.

    Subclasses define ``decode(data) -> (message, stamp s)`` (raising
    Rejected) and their outputs; :meth:`receive` may be extended.
    """

    type_name = "message"
    strict_order = True   # stamps must increase (else: may repeat)

    def __init__(self, lcm, channel: str, period: float,
                 timeout: float | None = None, hint: str = "",
                 wait_on_start: float = 0.0):
        super().__init__()
        self._lcm = lcm
        self._channel = channel
        self._timeout = timeout
        self._hint = hint
        self._wait = wait_on_start
        self._inbox = []
        self._warned = set()
        lcm.Subscribe(channel, self._inbox.append)
        self._memory = self.DeclareAbstractState(AbstractValue.Make(
            ChannelMemory(extra=self.initial_extra())))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._poll)
        self.set_name(f"{channel} (receiver)")

    @property
    def channel(self) -> str:
        return self._channel

    def initial_extra(self):
        return None

    def memory(self, context) -> ChannelMemory:
        """The ChannelMemory in this system's ``context``."""
        return context.get_abstract_state(self._memory).get_value()

    def rejected(self, context) -> dict:
        """{kind: count} of the messages rejected so far (nonzero only)."""
        return dict(self.memory(context).rejected)

    def memory_ticket(self):
        return self.abstract_state_ticket(self._memory)

    # -- reading messages --------------------------------------------------

    def decode(self, data: bytes):
        raise NotImplementedError

    def receive(self, memory: ChannelMemory, data: bytes, now: float
                ) -> ChannelMemory:
        """The memory after the message ``data`` arrived at ``now``."""
        message, stamp = self.decode(data)
        if stamp < memory.stamp or (stamp == memory.stamp and (
                self.strict_order or data == memory.data)):
            raise Rejected("out_of_order", f"capture time {stamp:.6f} s is "
                           f"not after the last one's, {memory.stamp:.6f} s")
        return self.accept(memory, message, data, stamp, now)

    def accept(self, memory, message, data, stamp, now, extra=None):
        """The memory with ``message`` accepted (``extra``: the new
        ``ChannelMemory.extra``; None keeps it)."""
        return ChannelMemory(message, data, stamp, now, True,
                             memory.accepted + 1, memory.rejected,
                             memory.extra if extra is None else extra)

    def _read(self, memory: ChannelMemory, now: float) -> ChannelMemory:
        inbox = self._inbox       # (the subscription appends to this list)
        if not inbox:
            return memory
        batch = inbox[:]
        inbox.clear()
        for data in batch:
            try:
                memory = self.receive(memory, data, now)
            except Kept as kept:
                memory = kept.memory
                self._warn(kept.kind, str(kept))
            except Rejected as why:
                memory = memory.reject(why.kind)
                self._warn(why.kind, str(why))
            except Exception as error:   # a decoder's struct.error, ...
                memory = memory.reject("undecodable")
                self._warn("undecodable", f"{type(error).__name__}: {error}")
        return memory

    def _warn(self, kind, detail):
        if kind not in self._warned and kind != "no_tag":
            self._warned.add(kind)
            _log.warning("%s: %s message skipped (%s); further ones are "
                         "counted", self._channel, kind.replace("_", " "),
                         detail)

    # -- events ------------------------------------------------------------

    def _initialize(self, context, state):
        now = context.get_time()
        self._lcm.HandleSubscriptions(0)
        memory = dataclasses.replace(self.memory(context), arrival=now)
        memory = self._read(memory, now)
        if self._wait > 0 and not memory.ever:
            start = time.monotonic()
            while not memory.ever:
                left = self._wait - (time.monotonic() - start)
                if left <= 0:
                    raise StatusTimeoutError(
                        self._channel, self.type_name, self._wait, self._wait,
                        self._hint + " (waited status_wait_on_start at the "
                        "start)", ever=False, rejected=dict(memory.rejected))
                self._lcm.HandleSubscriptions(int(min(left, 0.01) * 1000)
                                              or 1)
                memory = self._read(memory, now)
        state.get_mutable_abstract_state(self._memory).set_value(memory)

    def _poll(self, context, state):
        self._lcm.HandleSubscriptions(0)
        old = context.get_abstract_state(self._memory).get_value()
        now = context.get_time()
        memory = self._read(old, now) if self._inbox else old
        if self._timeout is not None and now - memory.arrival > \
                self._timeout:
            raise StatusTimeoutError(
                self._channel, self.type_name, now - memory.arrival,
                self._timeout, self._hint, memory.ever,
                dict(memory.rejected))
        if memory is old:
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self._memory).set_value(memory)
        return EventStatus.Succeeded()


# --- The iiwa and the WSG: exact layouts, then Drake's C++ receivers ---------

def _finite(values) -> bool:
    """Whether every number is finite (a sum of finite numbers that
    overflows counts as not: no device sends 1e308)."""
    return math.isfinite(sum(values))


_IIWA_STATUS_FP = lcmt_iiwa_status._get_packed_fingerprint()
_WSG_STATUS_FP = lcmt_schunk_wsg_status._get_packed_fingerprint()
_IIWA_ARRAYS = 7     # double arrays of num_joints in lcmt_iiwa_status


def check_iiwa_status(data: bytes, num_joints: int = 7):
    """(utime s, measured joint positions (num_joints,) rad) of a valid
    lcmt_iiwa_status; Rejected("undecodable") unless it is one of exactly
    ``num_joints`` joints, Rejected("nonfinite") for NaN or inf."""
    if data[:8] != _IIWA_STATUS_FP:
        raise Rejected("undecodable", "not an lcmt_iiwa_status "
                       "(fingerprint)")
    if len(data) < 20:
        raise Rejected("undecodable", f"{len(data)} bytes, too short")
    utime, n = struct.unpack_from(">qi", data, 8)
    if n != num_joints:
        raise Rejected("undecodable", f"{n} joints; expected {num_joints}")
    if len(data) != 20 + 8 * _IIWA_ARRAYS * n:
        raise Rejected("undecodable", f"{len(data)} bytes for {n} joints")
    values = struct.unpack_from(f">{_IIWA_ARRAYS * n}d", data, 20)
    if not _finite(values):
        raise Rejected("nonfinite", "NaN or inf in the joint values")
    return utime * 1e-6, values[:n]


def check_wsg_status(data: bytes):
    """(utime s, (width mm, force N, speed mm/s)) of a valid
    lcmt_schunk_wsg_status; Rejected otherwise."""
    if data[:8] != _WSG_STATUS_FP:
        raise Rejected("undecodable", "not an lcmt_schunk_wsg_status "
                       "(fingerprint)")
    if len(data) != 40:
        raise Rejected("undecodable", f"{len(data)} bytes; expected 40")
    utime, width, force, speed = struct.unpack_from(">qddd", data, 8)
    if not _finite((width, force, speed)):
        raise Rejected("nonfinite", "NaN or inf in width, force or speed")
    return utime * 1e-6, (width, force, speed)


class _CppMessageInput(LcmChannelReceiver):
    """A receiver whose output ``lcm_type`` (a C++ message for Drake's
    receivers) is the last valid message, decoded by Drake's C++
    serializer from bytes already checked to have the exact layout (the
    default message before any); output ``status_valid`` (1 once one came).
    """

    lcm_type = None

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._serializer = _Serializer_[self.lcm_type]()
        self._default = self.lcm_type().encode()
        ticket = {self.memory_ticket()}
        self.DeclareAbstractOutputPort(
            self.lcm_type.__name__, self._serializer.CreateDefaultValue,
            self._calc_message, prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort(STATUS_VALID, 1, self._calc_valid,
                                     prerequisites_of_calc=ticket)

    def _calc_message(self, context, output):
        data = self.memory(context).data
        self._serializer.Deserialize(data or self._default, output)

    def _calc_valid(self, context, output):
        output.SetAtIndex(0, 1.0 if self.memory(context).ever else 0.0)


_IIWA_COMMAND_FP = lcmt_iiwa_command._get_packed_fingerprint()
_WSG_COMMAND_FP = lcmt_schunk_wsg_command._get_packed_fingerprint()


def check_iiwa_command(data: bytes) -> float:
    """The utime (s) of an lcmt_iiwa_command of exactly its layout (no
    NaN or inf); Rejected otherwise."""
    if data[:8] != _IIWA_COMMAND_FP or len(data) < 24:
        raise Rejected("undecodable", "not an lcmt_iiwa_command")
    utime, n = struct.unpack_from(">qi", data, 8)
    if not 0 <= n <= 64 or len(data) < 24 + 8 * n:
        raise Rejected("undecodable", f"{n} joints in {len(data)} bytes")
    (m,) = struct.unpack_from(">i", data, 20 + 8 * n)
    if not 0 <= m <= 64 or len(data) != 24 + 8 * (n + m):
        raise Rejected("undecodable", f"{len(data)} bytes")
    if not (_finite(struct.unpack_from(f">{n}d", data, 20)) and _finite(
            struct.unpack_from(f">{m}d", data, 24 + 8 * n))):
        raise Rejected("nonfinite", "NaN or inf in the command")
    return utime * 1e-6


def check_wsg_command(data: bytes) -> float:
    """The utime (s) of a valid lcmt_schunk_wsg_command; Rejected
    otherwise."""
    if data[:8] != _WSG_COMMAND_FP or len(data) != 32:
        raise Rejected("undecodable", "not an lcmt_schunk_wsg_command")
    utime, width, force = struct.unpack_from(">qdd", data, 8)
    if not (math.isfinite(width) and math.isfinite(force)):
        raise Rejected("nonfinite", "NaN or inf in the command")
    return utime * 1e-6


class CommandInput(_CppMessageInput):
    """A driver's side of a command channel (the loopback's simulated iiwa
    and WSG drivers): the newest valid lcmt_iiwa_command or
    lcmt_schunk_wsg_command (``lcm_type``), as the C++ message for Drake's
    IiwaCommandReceiver / SchunkWsgCommandReceiver.  No timeout (the
    drivers' own command timeouts are not simulated); out-of-order ones
    are not refused (a command's utime is the status it answers)."""
    strict_order = False

    def __init__(self, lcm_type, lcm, channel: str, period: float):
        self.lcm_type = lcm_type
        self.type_name = lcm_type.__name__
        self._check = (check_iiwa_command if lcm_type is lcmt_iiwa_command
                       else check_wsg_command)
        super().__init__(lcm, channel, period)
        self.set_name(f"{channel} (driver)")

    def decode(self, data):
        return None, self._check(data)

    def receive(self, memory, data, now):
        _, stamp = self.decode(data)
        return self.accept(memory, None, data, stamp, now)


class IiwaStatusInput(_CppMessageInput):
    """IIWA_STATUS (lcmt_iiwa_status of 7 joints, stamped with the robot's
    utime) -> its last valid message (C++, for IiwaStatusReceiver)."""
    type_name = "lcmt_iiwa_status"
    lcm_type = lcmt_iiwa_status

    def decode(self, data):
        stamp, q = check_iiwa_status(data)
        return q, stamp


class WsgStatusInput(_CppMessageInput):
    """SCHUNK_WSG_STATUS -> its last valid message (C++, for
    SchunkWsgStatusReceiver).  Its utime may repeat with new content (the
    driver's clock is coarser than its status rate); an older one or an
    exact repeat is out of order."""
    type_name = "lcmt_schunk_wsg_status"
    lcm_type = lcmt_schunk_wsg_status
    strict_order = False

    def decode(self, data):
        stamp, values = check_wsg_status(data)
        return values, stamp


# --- The relay ---------------------------------------------------------------

def decode_signal_strict(data: bytes):
    """(values, coords, timestamp_ms) of an lcmt_drake_signal that uses
    every byte; Rejected("undecodable") otherwise (short, long, bad
    fingerprint, bad strings)."""
    if data[:8] != messages._SIGNAL_FP:
        raise Rejected("undecodable", "not an lcmt_drake_signal "
                       "(fingerprint)")
    try:
        (dim,) = struct.unpack_from(">i", data, 8)
        if not 0 <= dim <= 1024:
            raise ValueError(f"dim = {dim}")
        values = struct.unpack_from(f">{dim}d", data, 12)
        offset = 12 + 8 * dim
        coords = []
        for _ in range(dim):
            (length,) = struct.unpack_from(">I", data, offset)
            raw = data[offset + 4:offset + 4 + length]
            if length < 1 or len(raw) != length or raw[-1:] != b"\0":
                raise ValueError("bad coordinate name")
            coords.append(raw[:-1].decode("utf-8"))
            offset += 4 + length
        (stamp,) = struct.unpack_from(">q", data, offset)
    except (struct.error, ValueError, UnicodeDecodeError) as error:
        raise Rejected("undecodable", str(error)) from None
    if offset + 8 != len(data):
        raise Rejected("undecodable", f"{len(data) - offset - 8} bytes "
                       f"past the message")
    return values, tuple(coords), stamp


def check_vibration_status(data: bytes):
    """(timestamp s, VibrationStatus) of a valid relay status; Rejected
    otherwise (fewer than 5 values, NaN or inf)."""
    values, _, stamp = decode_signal_strict(data)
    if len(values) < 5:
        raise Rejected("undecodable", f"{len(values)} values; a status "
                       f"has 5")
    if not _finite(values):
        raise Rejected("nonfinite", "NaN or inf in the status")
    return stamp * 1e-3, messages.VibrationStatus.decode(data)


class VibrationStatusReceiver(LcmChannelReceiver):
    """The relay's status (lcmt_drake_signal) -> vibration_state (1: the
    pin is on, 0: off or nothing valid heard yet).  Its timestamps (ms of
    the relay's clock) may repeat, with different content."""
    type_name = "lcmt_drake_signal (relay status)"
    strict_order = False

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.DeclareVectorOutputPort(
            ports.VIBRATION_STATE, 1, self._calc,
            prerequisites_of_calc={self.memory_ticket()})

    def decode(self, data):
        stamp, status = check_vibration_status(data)
        return status, stamp

    def _calc(self, context, output):
        status = self.memory(context).message
        output.SetAtIndex(0, 1.0 if status is not None and status.on
                          else 0.0)


# --- The plate pose ----------------------------------------------------------

#: The capture interval the plate's allowed motion counts up to, s: a frame
#: after a longer gap is checked as if it came this soon (and confirmed by
#: the frames after it, if it jumped).
JUMP_INTERVAL_CAP = 0.1


@dataclasses.dataclass(frozen=True)
class PlateTrack:
    """PlatePoseReceiver's own memory: the accepted pose (x, y, theta) or
    None and its capture time (station clock, s); ``blind``: the newest
    in-order frame showed no tag; the outlier candidates: how many
    consecutive frames agree, the last one's pose and capture time."""
    pose: tuple | None = None
    capture: float = -math.inf
    blind: bool = False
    candidates: int = 0
    candidate: tuple | None = None
    candidate_capture: float = -math.inf


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class PlatePoseReceiver(LcmChannelReceiver):
    """lcmt_planar_manipuland_status (the tracker) -> object_pose_measured
    (x, y, theta in P: m, m, rad; zeros before any) and object_pose_age
    (s since the accepted pose was captured; inf: none yet, or the newest
    frame showed no tag).

    The age is counted from each frame's capture time (its utime) on the
    station's clock: ``clock`` (s, the tracker's time base: the wall clock
    on hardware) or, with None, the station (context) time the loopback's
    simulated tracker stamps with.  A frame is not used when
    - it is older than ``config.plate_pose_max_age`` or lies ahead by more
      than ``plate_pose_clock_tolerance`` (stale);
    - its utime does not increase (out_of_order);
    - it is NaN (no_tag; the age becomes inf) or has NaN / inf elsewhere
      (nonfinite);
    - it is farther from the last accepted pose than the plate can move,
      ``plate_pose_jump_margin + plate_pose_max_speed * dt`` (angle:
      ``..._angle + plate_pose_max_turn_rate * dt``; dt the capture
      interval, up to JUMP_INTERVAL_CAP), until
      ``plate_pose_confirm_frames`` consecutive frames agree with each
      other (outlier; the last of them is then accepted).
    Outliers and no-tag frames still show a live tracker (for the timeout).
    """
    type_name = "lcmt_planar_manipuland_status"

    def __init__(self, lcm, channel: str, config: HardwareConfig,
                 clock=None, **kwargs):
        self._config = config
        self._clock = clock
        super().__init__(lcm, channel, config.plate_pose_poll_period,
                         **kwargs)
        ticket = self.memory_ticket()
        self.DeclareVectorOutputPort(
            ports.OBJECT_POSE_MEASURED, 3, self._calc_pose,
            prerequisites_of_calc={ticket})
        self.DeclareVectorOutputPort(
            ports.OBJECT_POSE_AGE, 1, self._calc_age,
            prerequisites_of_calc={ticket, self.time_ticket()})

    def initial_extra(self):
        return PlateTrack()

    def decode(self, data):
        if data[:8] != messages._PLANAR_FP:
            raise Rejected("undecodable", "not an "
                           "lcmt_planar_manipuland_status (fingerprint)")
        if len(data) != 64:
            raise Rejected("undecodable", f"{len(data)} bytes; expected 64")
        utime, x, y, theta, vx, vy, w = struct.unpack_from(">q6d", data, 8)
        return (x, y, theta, vx, vy, w), utime * 1e-6

    def _consistent(self, a, b, dt) -> bool:
        c = self._config
        dt = min(max(dt, 0.0), JUMP_INTERVAL_CAP)
        return (math.hypot(a[0] - b[0], a[1] - b[1])
                <= c.plate_pose_jump_margin + c.plate_pose_max_speed * dt
                and abs(_wrap(a[2] - b[2])) <= c.plate_pose_jump_margin_angle
                + c.plate_pose_max_turn_rate * dt)

    def receive(self, memory, data, now):
        c = self._config
        values, stamp = self.decode(data)
        pose, velocity = values[:3], values[3:]
        if not all(math.isfinite(v) for v in velocity) or (
                any(math.isfinite(v) for v in pose)
                and not all(math.isfinite(v) for v in pose)):
            raise Rejected("nonfinite", "NaN or inf in the pose")
        if not math.isfinite(stamp):
            raise Rejected("undecodable", "utime")
        age = (self._clock() if self._clock else now) - stamp
        if age > c.plate_pose_max_age or age < -c.plate_pose_clock_tolerance:
            raise Rejected("stale", f"captured {age:.3f} s before it "
                           f"arrived (max {c.plate_pose_max_age:g} s)")
        if stamp <= memory.stamp:
            raise Rejected("out_of_order", f"utime {stamp:.6f} s is not "
                           f"after the last one's, {memory.stamp:.6f} s")
        capture = now - max(age, 0.0)
        track = memory.extra
        if not math.isfinite(pose[0]):       # the tracker sees no tag
            memory = dataclasses.replace(
                memory, stamp=stamp, arrival=now, ever=True,
                extra=dataclasses.replace(track, blind=True))
            raise Kept("no_tag", memory.reject("no_tag"))
        pose = tuple(float(v) for v in pose)
        if track.pose is None or self._consistent(
                pose, track.pose, capture - track.capture):
            return self.accept(memory, values, data, stamp, now,
                               PlateTrack(pose, capture))
        # An outlier: held back until enough consecutive frames agree.
        count = (track.candidates + 1 if track.candidate is not None
                 and self._consistent(pose, track.candidate,
                                      capture - track.candidate_capture)
                 else 1)
        if count >= c.plate_pose_confirm_frames:
            return self.accept(memory, values, data, stamp, now,
                               PlateTrack(pose, capture))
        memory = dataclasses.replace(
            memory, stamp=stamp, arrival=now, ever=True,
            extra=dataclasses.replace(track, candidates=count,
                                      candidate=pose,
                                      candidate_capture=capture))
        raise Kept("outlier", memory.reject("outlier"),
                   f"{count} consecutive frame(s) away from the accepted "
                   f"pose; {c.plate_pose_confirm_frames} confirm a move")

    def _calc_pose(self, context, output):
        pose = self.memory(context).extra.pose
        output.SetFromVector(pose if pose is not None else np.zeros(3))

    def _calc_age(self, context, output):
        track = self.memory(context).extra
        if track.pose is None or track.blind:
            output.SetAtIndex(0, math.inf)
        else:
            output.SetAtIndex(0, max(context.get_time() - track.capture,
                                     0.0))


# --- Commands ----------------------------------------------------------------

class GatedLcmPublisher(LeafSystem):
    """Publishes a C++-typed LCM message periodically, but only once the
    device's status is valid (input ``status_valid`` > 0.5, a receiver's
    output): the station never commands a device it has not heard from.

    Input ``message``: the C++ message (e.g. from IiwaCommandSender).
    """

    def __init__(self, channel: str, lcm_type, lcm, period: float):
        super().__init__()
        self._channel = channel
        self._lcm = lcm
        self._serializer = _Serializer_[lcm_type]()
        self._message = self.DeclareAbstractInputPort(
            "message", self._serializer.CreateDefaultValue())
        self._valid = self.DeclareVectorInputPort(STATUS_VALID, 1)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    def _publish(self, context):
        if self._valid.Eval(context)[0] < 0.5:
            return EventStatus.DidNothing()
        data = self._serializer.Serialize(self._message.EvalAbstract(context))
        self._lcm.Publish(self._channel, data, context.get_time())
        return EventStatus.Succeeded()


def check_joint_step(q_command, q_measured, max_step: float):
    """ValueError if any |q_command - q_measured| > max_step (rad), or the
    command is not finite; returns q_command."""
    if (isinstance(q_command, np.ndarray) and isinstance(
            q_measured, np.ndarray) and q_command.shape == q_measured.shape):
        # The quick check (NaN compares false): the message below if not.
        if (np.abs(q_command - q_measured) <= max_step).all() and \
                _finite(q_command.tolist()):
            return q_command
    command = [float(v) for v in q_command]
    measured = [float(v) for v in q_measured]
    if len(command) != len(measured):
        raise ValueError(f"iiwa command has {len(command)} joints, the "
                         f"status {len(measured)}")
    steps = [abs(a - b) for a, b in zip(command, measured)]
    worst = max(range(len(steps)), key=steps.__getitem__)
    if not (steps[worst] <= max_step and _finite(command)):  # NaN fails too
        if not _finite(command):
            raise ValueError(f"iiwa command is not finite: "
                             f"{np.asarray(command)}")
        raise ValueError(
            f"iiwa command jumps {steps[worst]:.3f} rad from the measured "
            f"position on joint {worst + 1} (max_joint_step {max_step:g} "
            f"rad); refusing to send it")
    return q_command


class IiwaPositionGuard(LeafSystem):
    """Passes the joint command (rad, (7,)) through unchanged, and raises if
    it leaves max_joint_step of the measured position (input
    ``position_measured``, rad) once the status is valid (input
    ``status_valid``); before: passes through (the gated publisher sends
    nothing then)."""

    def __init__(self, max_joint_step: float, num_joints: int = 7):
        super().__init__()
        self._max_step = max_joint_step
        self._command = self.DeclareVectorInputPort(IIWA_POSITION_COMMAND,
                                                    num_joints)
        self._measured = self.DeclareVectorInputPort("position_measured",
                                                     num_joints)
        self._valid = self.DeclareVectorInputPort(STATUS_VALID, 1)
        self.DeclareVectorOutputPort(
            "position", num_joints, self._calc,
            prerequisites_of_calc={self._command.ticket(),
                                   self._measured.ticket(),
                                   self._valid.ticket()})

    def _calc(self, context, output):
        q = self._command.Eval(context)
        if self._valid.Eval(context)[0] > 0.5:
            try:
                q = check_joint_step(q, self._measured.Eval(context),
                                     self._max_step)
            except ValueError as error:
                raise RuntimeError(f"t = {context.get_time():.3f} s: "
                                   f"{error}") from None
        output.SetFromVector(q)


class SeededJointPositions(LeafSystem):
    """The iiwa's measured joint positions, or a seed before any status.

    Inputs: ``position_measured`` (7, rad, from IiwaStatusReceiver) and
    ``status_valid`` (1 once a valid status has arrived).  Output
    ``iiwa_position_measured`` (7, rad): discrete state, the seed
    (:meth:`set_seed`; default ``seed``) until a status is valid, then the
    measured positions, copied every ``period`` s when they change (so
    what depends on them, the FK and the guard, is computed again only
    when the arm moves).  So the gripper pose the controller reads at
    initialisation is where the arm is, not the forward kinematics of
    zeros.
    """

    def __init__(self, seed, period: float = 0.005):
        super().__init__()
        self._measured = self.DeclareVectorInputPort("position_measured", 7)
        self._valid = self.DeclareVectorInputPort(STATUS_VALID, 1)
        self._q = self.DeclareDiscreteState(np.asarray(seed, dtype=float))
        self.DeclareStateOutputPort(ports.IIWA_POSITION_MEASURED, self._q)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def set_seed(self, context, q):
        """Sets the positions output before any status (rad, 7)."""
        context.SetDiscreteState(self._q, np.asarray(q, dtype=float))

    def _update(self, context, discrete_state):
        if self._valid.Eval(context)[0] < 0.5:
            return EventStatus.DidNothing()
        q = self._measured.Eval(context)
        if (q == context.get_discrete_state(self._q).value()).all():
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._q).SetFromVector(q)
        return EventStatus.Succeeded()


class VibrationCommandSender(LeafSystem):
    """Input vibration_command (1 on / 0 off) -> the relay's heartbeat on
    ``channel``: lcmt_drake_signal ``[on, seq]`` every ``period`` s; seq
    (discrete state) counts the heartbeats, so each one is fresh."""

    def __init__(self, lcm, channel: str, period: float):
        super().__init__()
        self._lcm = lcm
        self._channel = channel
        self._input = self.DeclareVectorInputPort(ports.VIBRATION_COMMAND, 1)
        self._seq = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._count)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    def _count(self, context, discrete_state):
        seq = context.get_discrete_state(self._seq).GetAtIndex(0)
        discrete_state.get_mutable_vector(self._seq).SetAtIndex(0, seq + 1)

    def _publish(self, context):
        on = self._input.Eval(context)[0] > 0.5
        seq = int(context.get_discrete_state(self._seq).GetAtIndex(0))
        now = context.get_time()
        self._lcm.Publish(self._channel, messages.VibrationCommand(
            on, seq, int(round(now * 1000))).encode(), now)


@dataclasses.dataclass
class HardwareInterfaces:
    """The systems ``add_hardware_interfaces`` added, to connect by name.

    To connect: ``iiwa_guard`` input ``iiwa_position_command`` (rad, (7,),
    from the planar-pose IK) and ``vibration_sender`` input
    ``vibration_command``.  To read: ``iiwa_status_receiver``
    (position_measured, rad), ``iiwa_measured`` (iiwa_position_measured,
    rad, the seed before any status), ``wsg_status_receiver`` (state:
    width m, speed m/s; force N), ``vibration_status_receiver``
    (vibration_state), ``plate_pose_receiver`` (object_pose_measured,
    object_pose_age); ``receivers``: the four channel receivers by channel
    (``rejected(context)``, the counts).
    """
    iiwa_status_input: IiwaStatusInput
    iiwa_status_receiver: IiwaStatusReceiver
    iiwa_measured: SeededJointPositions
    iiwa_guard: IiwaPositionGuard
    iiwa_command_sender: IiwaCommandSender
    iiwa_command_publisher: GatedLcmPublisher
    wsg_status_input: WsgStatusInput
    wsg_status_receiver: SchunkWsgStatusReceiver
    wsg_width: ConstantVectorSource
    wsg_force_limit: ConstantVectorSource
    wsg_command_sender: SchunkWsgCommandSender
    wsg_command_publisher: GatedLcmPublisher
    vibration_sender: VibrationCommandSender
    vibration_status_receiver: VibrationStatusReceiver
    plate_pose_receiver: PlatePoseReceiver
    receivers: typing.Dict[str, LcmChannelReceiver]
    lcm_interface: typing.Optional[LcmInterfaceSystem] = None

    def export_station_ports(self, builder: DiagramBuilder):
        """Exports the station ports that need no kinematics:
        vibration_command, vibration_state, object_pose_measured and
        object_pose_age (names from vib2move_drake.ports)."""
        builder.ExportInput(self.vibration_sender.get_input_port(),
                            ports.VIBRATION_COMMAND)
        builder.ExportOutput(self.vibration_status_receiver.get_output_port(),
                             ports.VIBRATION_STATE)
        for name in (ports.OBJECT_POSE_MEASURED, ports.OBJECT_POSE_AGE):
            builder.ExportOutput(
                self.plate_pose_receiver.GetOutputPort(name), name)


#: The program to check for each status channel, by config field.
HINTS = {
    "iiwa_status_channel": "Is drake-iiwa-driver running (FRI connected) "
                           "and on the same LCM URL?",
    "wsg_status_channel": "Is drake-schunk-driver running and on the same "
                          "LCM URL?",
    "vibration_status_channel": "Is `vib2move relay` running on the "
                                "Raspberry Pi and reachable on this LCM URL "
                                "(multicast ttl=1)?",
    "plate_pose_channel": "Is `vib2move tracker` running?",
}


def add_hardware_interfaces(builder: DiagramBuilder, config: HardwareConfig,
                            lcm, add_lcm_interface: bool = True,
                            plate_clock=None, iiwa_seed=None
                            ) -> HardwareInterfaces:
    """Adds the LCM systems of the hardware station to ``builder``.

    ``lcm``: a DrakeLcm on ``config.lcm_url``.  With ``add_lcm_interface``
    an LcmInterfaceSystem is added so that a Simulator pumps the bus (add
    only one per DrakeLcm).  Receivers wait up to
    ``config.status_wait_on_start`` s (wall clock) for a first valid
    message when the Simulator initialises.  ``plate_clock``: the tracker's
    clock (PlatePoseReceiver; None: station time).  ``iiwa_seed``: the
    joint positions (rad, 7) reported before the arm's first status
    (default zeros).
    """
    config.validate()
    c = config
    wait = c.status_wait_on_start
    interface = (builder.AddSystem(LcmInterfaceSystem(lcm))
                 if add_lcm_interface else None)

    def timeout(field):
        return dict(timeout=getattr(c, field.replace("channel", "timeout")),
                    hint=HINTS[field], wait_on_start=wait)

    # iiwa, position control.
    iiwa_in = builder.AddSystem(IiwaStatusInput(
        lcm, c.iiwa_status_channel, c.watchdog_period,
        **timeout("iiwa_status_channel")))
    iiwa_rx = builder.AddSystem(IiwaStatusReceiver())
    builder.Connect(iiwa_in.GetOutputPort("lcmt_iiwa_status"),
                    iiwa_rx.get_input_port())
    measured = builder.AddNamedSystem("iiwa_measured", SeededJointPositions(
        np.zeros(7) if iiwa_seed is None else iiwa_seed, c.watchdog_period))
    builder.Connect(iiwa_rx.get_position_measured_output_port(),
                    measured.GetInputPort("position_measured"))
    builder.Connect(iiwa_in.GetOutputPort(STATUS_VALID),
                    measured.GetInputPort(STATUS_VALID))
    guard = builder.AddSystem(IiwaPositionGuard(c.max_joint_step))
    builder.Connect(measured.get_output_port(),
                    guard.GetInputPort("position_measured"))
    builder.Connect(iiwa_in.GetOutputPort(STATUS_VALID),
                    guard.GetInputPort(STATUS_VALID))
    iiwa_tx = builder.AddSystem(
        IiwaCommandSender(control_mode=IiwaControlMode.kPositionOnly))
    builder.Connect(guard.get_output_port(),
                    iiwa_tx.get_position_input_port())
    # Stamp each command with the robot's time of the latest status.
    builder.Connect(iiwa_rx.get_time_measured_output_port(),
                    iiwa_tx.get_time_input_port())
    iiwa_pub = builder.AddSystem(GatedLcmPublisher(
        c.iiwa_command_channel, lcmt_iiwa_command, lcm,
        c.iiwa_command_period))
    iiwa_pub.set_name(f"{c.iiwa_command_channel} (gated)")
    builder.Connect(iiwa_tx.get_output_port(),
                    iiwa_pub.GetInputPort("message"))
    builder.Connect(iiwa_in.GetOutputPort(STATUS_VALID),
                    iiwa_pub.GetInputPort(STATUS_VALID))

    # WSG-50: hold the plate at the grasp force.
    wsg_in = builder.AddSystem(WsgStatusInput(
        lcm, c.wsg_status_channel, c.watchdog_period,
        **timeout("wsg_status_channel")))
    wsg_rx = builder.AddSystem(SchunkWsgStatusReceiver())
    builder.Connect(wsg_in.GetOutputPort("lcmt_schunk_wsg_status"),
                    wsg_rx.get_input_port())
    wsg_tx = builder.AddSystem(SchunkWsgCommandSender(c.grasp_force))
    width = builder.AddSystem(ConstantVectorSource([c.grasp_width]))
    width.set_name("wsg_grasp_width")
    force = builder.AddSystem(ConstantVectorSource([c.grasp_force]))
    force.set_name("wsg_grasp_force")
    builder.Connect(width.get_output_port(), wsg_tx.GetInputPort("position"))
    builder.Connect(force.get_output_port(),
                    wsg_tx.GetInputPort("force_limit"))
    wsg_pub = builder.AddSystem(GatedLcmPublisher(
        c.wsg_command_channel, lcmt_schunk_wsg_command, lcm,
        c.wsg_command_period))
    wsg_pub.set_name(f"{c.wsg_command_channel} (gated)")
    builder.Connect(wsg_tx.get_output_port(), wsg_pub.GetInputPort("message"))
    builder.Connect(wsg_in.GetOutputPort(STATUS_VALID),
                    wsg_pub.GetInputPort(STATUS_VALID))

    # Vibration relay: heartbeat out, pin state back.
    vib_tx = builder.AddNamedSystem("vibration_heartbeat",
                                    VibrationCommandSender(
        lcm, c.vibration_command_channel, c.vibration_heartbeat_period))
    vib_rx = builder.AddSystem(VibrationStatusReceiver(
        lcm, c.vibration_status_channel, c.watchdog_period,
        **timeout("vibration_status_channel")))

    # Plate pose from the tracker.
    plate_rx = builder.AddSystem(PlatePoseReceiver(
        lcm, c.plate_pose_channel, c, clock=plate_clock,
        **timeout("plate_pose_channel")))

    receivers = {r.channel: r for r in (iiwa_in, wsg_in, vib_rx, plate_rx)}
    return HardwareInterfaces(
        iiwa_status_input=iiwa_in, iiwa_status_receiver=iiwa_rx,
        iiwa_measured=measured, iiwa_guard=guard, iiwa_command_sender=iiwa_tx,
        iiwa_command_publisher=iiwa_pub, wsg_status_input=wsg_in,
        wsg_status_receiver=wsg_rx, wsg_width=width, wsg_force_limit=force,
        wsg_command_sender=wsg_tx, wsg_command_publisher=wsg_pub,
        vibration_sender=vib_tx, vibration_status_receiver=vib_rx,
        plate_pose_receiver=plate_rx, receivers=receivers,
        lcm_interface=interface)


def send_vibration_off(lcm, config: HardwareConfig, time_sec: float = 0.0):
    """Publishes an explicit off command now (for a runner's ``finally``:
    the relay honours an off at once, without waiting for its timeout)."""
    command = messages.VibrationCommand(False, -1, int(time_sec * 1000))
    lcm.Publish(config.vibration_command_channel, command.encode())


def await_relay_off(lcm, config: HardwareConfig, timeout: float) -> bool:
    """Pumps ``lcm`` for up to ``timeout`` s of wall clock until a valid
    relay status that says off arrives on ``config.vibration_status_channel``
    (call after send_vibration_off).  Returns whether one did.  What it
    receives is on the bus, so an LcmLogRecorder records it."""
    seen = []

    def on_status(data):
        try:
            if not check_vibration_status(data)[1].on:
                seen.append(True)
        except Rejected:
            pass

    lcm.Subscribe(config.vibration_status_channel, on_status)
    start = time.monotonic()
    lcm.HandleSubscriptions(0)
    while not seen:
        left = timeout - (time.monotonic() - start)
        if left <= 0:
            return False
        lcm.HandleSubscriptions(max(1, int(min(left, 0.01) * 1000)))
    return True

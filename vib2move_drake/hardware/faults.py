"""Fault injection on the loopback: broken inputs for the hardware station.

A loopback scenario's ``faults:`` list (``LoopbackStation.faults``) makes
the simulated drivers misbehave on the bus, to rehearse a bring-up against
broken inputs.  Each entry acts on what the simulated drivers publish on
one channel during ``[start_s, start_s + duration_s)`` of station time:

==========  =============================================================
kind        what is published instead of each message
==========  =============================================================
drop        nothing
stale       the message with its capture time ``value`` s older
reorder     consecutive messages swapped (the first is held back until
            the second has gone out)
duplicate   the message twice
corrupt     as many random bytes (seeded)
truncate    only the first ``value`` bytes
nan         the message with NaN in every floating-point field
jump        the plate pose with ``value`` m added to x (plate pose only)
stop        nothing, from ``start_s`` on for good (``duration_s`` unused)
==========  =============================================================

The channels: the ones the simulated drivers publish, by their names in
``station.interface`` (default ``IIWA_STATUS``, ``SCHUNK_WSG_STATUS``,
``VIB2MOVE_VIBRATION_STATUS``, ``VIB2MOVE_PLATE_POSE``).  ``corrupt`` draws
from the scenario's ``seed``, so a scenario fixes its faults.  Example::

    station: !LoopbackStation
      faults:
        - {channel: VIB2MOVE_PLATE_POSE, kind: stale, start_s: 1.0,
           duration_s: 0.4, value: 0.55}
        - {channel: IIWA_STATUS, kind: corrupt, start_s: 2.0,
           duration_s: 0.02}

:class:`FaultInjector` applies a list of them in front of a DrakeLcm; the
simulated drivers publish through it (vib2move_drake.hardware.loopback).
"""

import dataclasses
import math
import struct

import numpy as np

from vib2move_drake.devices import messages

#: The fault kinds, in the order of the table above.
KINDS = ("drop", "stale", "reorder", "duplicate", "corrupt", "truncate",
         "nan", "jump", "stop")


@dataclasses.dataclass
class FaultConfig:
    """One fault: ``kind`` (of KINDS) on ``channel`` during [start_s,
    start_s + duration_s) of station time, s; ``value``: the age added by
    ``stale`` (s), the bytes kept by ``truncate``, the metres added to x by
    ``jump``; unused by the other kinds."""
    channel: str = ""
    kind: str = "drop"
    start_s: float = 0.0
    duration_s: float = 0.0
    value: float = 0.0

    def validate(self, channels=None) -> "FaultConfig":
        """Returns self; ValueError naming the bad field.  ``channels``:
        the channels a fault may act on (those the drivers publish)."""
        if self.kind not in KINDS:
            raise ValueError(f"kind = {self.kind!r}; accepted: "
                             f"{', '.join(KINDS)}")
        if channels is not None and self.channel not in channels:
            raise ValueError(
                f"channel = {self.channel!r}; the simulated drivers publish "
                f"{', '.join(repr(c) for c in channels)}")
        for name in ("start_s", "duration_s", "value"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(
                    value):
                raise ValueError(f"{name} = {value!r} must be a finite "
                                 f"number")
        if self.start_s < 0:
            raise ValueError(f"start_s = {self.start_s:g} s must be >= 0")
        if self.kind != "stop" and self.duration_s <= 0:
            raise ValueError(f"duration_s = {self.duration_s:g} s must be "
                             f"> 0 for kind {self.kind!r}")
        if self.kind == "stale" and not 0 < self.value <= 3600:
            raise ValueError(f"value = {self.value:g} s: a stale fault "
                             f"ages the message by (0, 3600] s")
        if self.kind == "truncate" and (self.value < 0 or self.value != int(
                self.value)):
            raise ValueError(f"value = {self.value:g}: truncate keeps a "
                             f"whole number >= 0 of bytes")
        if self.kind == "jump" and not 0 < abs(self.value) <= 10:
            raise ValueError(f"value = {self.value:g} m: a jump moves x by "
                             f"0 < |value| <= 10 m")
        return self

    def active(self, t: float) -> bool:
        """Whether the fault acts on a message published at ``t`` s."""
        if t < self.start_s - 1e-12:
            return False
        return self.kind == "stop" or t < self.start_s + self.duration_s \
            - 1e-12


def validate_faults(faults, channels) -> list:
    """Checks each of ``faults`` (ValueError naming ``faults[i].field``);
    ``jump`` only on the plate-pose channel (``channels[-1]``)."""
    for i, fault in enumerate(faults):
        try:
            fault.validate(channels)
            if fault.kind == "jump" and fault.channel != channels[-1]:
                raise ValueError(f"kind = 'jump' moves the plate pose; "
                                 f"channel must be {channels[-1]!r}")
        except ValueError as error:
            raise ValueError(f"station.faults[{i}].{error}") from None
    return list(faults)


# --- Rewriting a message of a known type -------------------------------------

def _drake_types():
    from drake import lcmt_iiwa_status, lcmt_schunk_wsg_status
    return lcmt_iiwa_status, lcmt_schunk_wsg_status

_IIWA_ARRAYS = ("joint_position_measured", "joint_position_commanded",
                "joint_position_ipo", "joint_velocity_estimated",
                "joint_torque_measured", "joint_torque_commanded",
                "joint_torque_external")
_WSG_FLOATS = ("actual_position_mm", "actual_force", "actual_speed_mm_per_s")


def _rewrite(kind, data: bytes, value: float, channel_type: str) -> bytes:
    """``data`` (a message of ``channel_type``: "iiwa", "wsg", "relay" or
    "plate") with its capture time ``value`` s older (stale), NaN in every
    floating-point field (nan) or ``value`` m added to x (jump)."""
    nan = math.nan
    if channel_type == "plate":
        utime, x, y, theta = messages.decode_plate_pose(data)
        if kind == "stale":
            return messages.encode_plate_pose(utime - int(round(value * 1e6)),
                                              x, y, theta)
        if kind == "jump":
            return messages.encode_plate_pose(utime, x + value, y, theta)
        # every double NaN, the velocities too (the tracker's "no tag"
        # frame has a NaN pose but zero velocities)
        return data[:8] + struct.pack(">q6d", utime, *[nan] * 6)
    if channel_type == "relay":
        values, coords, stamp = messages.decode_drake_signal(data)
        if kind == "stale":
            return messages.encode_drake_signal(
                values, coords, stamp - int(round(value * 1e3)))
        return messages.encode_drake_signal([nan] * len(values), coords,
                                            stamp)
    iiwa_type, wsg_type = _drake_types()
    lcm_type, floats = ((iiwa_type, None) if channel_type == "iiwa"
                        else (wsg_type, _WSG_FLOATS))
    message = lcm_type.decode(data)
    if kind == "stale":
        message.utime -= int(round(value * 1e6))
    elif channel_type == "iiwa":
        for name in _IIWA_ARRAYS:
            setattr(message, name, [nan] * len(getattr(message, name)))
    else:
        for name in floats:
            setattr(message, name, nan)
    return message.encode()


class FaultInjector:
    """Publishes through ``lcm`` with ``faults`` (FaultConfigs) applied.

    ``channel_types``: channel -> "iiwa", "wsg", "relay" or "plate" (how
    to rewrite its messages for stale / nan / jump).  ``seed`` seeds the
    random bytes of ``corrupt``.  Has DrakeLcm's ``Publish(channel, data,
    time_sec)``; ``time_sec`` (station time, s) decides which faults act.
    ``applied`` counts the messages each fault changed, by index."""

    def __init__(self, lcm, faults, channel_types: dict, seed: int = 0):
        self._lcm = lcm
        self._faults = list(faults)
        self._types = dict(channel_types)
        self._rng = np.random.default_rng([int(seed), 11])
        self._held = {}          # channel -> bytes held back by reorder
        self.applied = [0] * len(self._faults)
        self.channels = {f.channel for f in self._faults}

    def Publish(self, channel: str, data: bytes, time_sec: float = 0.0):
        if channel not in self.channels:
            self._lcm.Publish(channel, data, time_sec)
            return
        out = [bytes(data)]
        reorder = False
        for i, fault in enumerate(self._faults):
            if fault.channel != channel or not fault.active(time_sec):
                continue
            self.applied[i] += 1
            kind = fault.kind
            if kind in ("drop", "stop"):
                out = []
            elif kind == "duplicate":
                out = out + out
            elif kind == "corrupt":
                out = [self._rng.integers(0, 256, len(d), dtype=np.uint8)
                       .tobytes() for d in out]
            elif kind == "truncate":
                out = [d[:int(fault.value)] for d in out]
            elif kind == "reorder":
                reorder = True
            else:    # stale, nan, jump
                out = [_rewrite(kind, d, fault.value, self._types[channel])
                       for d in out]
        held = self._held.pop(channel, None)
        if reorder and held is None and out:
            self._held[channel] = out[0]
            out = out[1:]
        elif held is not None:
            out = out + [held] if reorder else [held] + out
        for d in out:
            self._lcm.Publish(channel, d, time_sec)

    def __getattr__(self, name):      # HandleSubscriptions, Subscribe, ...
        return getattr(self._lcm, name)

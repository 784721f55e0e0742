"""Settings of the hardware station: LCM bus, channels, timeouts, devices.

A plain dataclass, loadable with ``pydrake.common.yaml.yaml_load_typed`` (so
no ``from __future__ import annotations`` here).  The device programs'
settings (``RelayConfig``, ``CameraConfig``) live in
``vib2move_drake.devices.config``.  SI units: m, s, N, rad.
"""

import dataclasses
import math

from vib2move_drake.devices import messages
from vib2move_drake.devices.config import CameraConfig, RelayConfig
from vib2move_drake.validation import check_range


#: The LCM providers a URL may name (LCM prints an error and carries on
#: with a dead bus for any other, so they are checked here).
LCM_PROVIDERS = ("memq", "udpm", "mpudpm", "file", "tcpq")


def check_lcm_url(url: str, name: str = "lcm_url") -> str:
    """Returns ``url``; ValueError naming ``name`` unless it is an LCM URL
    that can work: a known provider (LCM_PROVIDERS); for udpm, an IPv4
    address and a port; for file, a log to read that exists or a folder to
    write into that exists."""
    import ipaddress
    import os
    from urllib.parse import parse_qs, urlsplit

    text = str(url or "")
    scheme, sep, rest = text.partition("://")
    if not sep or scheme not in LCM_PROVIDERS:
        raise ValueError(f"{name} = {text!r}; expected a URL such as "
                         f"memq://, file://PATH?mode=w or "
                         f"udpm://239.255.76.67:7667?ttl=1 (providers: "
                         f"{', '.join(LCM_PROVIDERS)})")
    parts = urlsplit(text)
    if scheme in ("udpm", "mpudpm") and rest:
        try:
            ipaddress.IPv4Address(parts.hostname or "")
            port = parts.port
        except ValueError as error:
            raise ValueError(f"{name} = {text!r}: {error}") from None
        if port is None:
            raise ValueError(f"{name} = {text!r}: no port")
    if scheme == "file":
        path = rest.split("?", 1)[0]
        mode = parse_qs(parts.query).get("mode", ["r"])[0]
        if mode.startswith("r") and not os.path.isfile(path):
            raise ValueError(f"{name} = {text!r}: no log file {path!r} to "
                             f"read")
        if mode.startswith(("w", "a")) and not os.path.isdir(
                os.path.dirname(path) or "."):
            raise ValueError(f"{name} = {text!r}: folder of {path!r} does "
                             f"not exist")
    return text


@dataclasses.dataclass
class HardwareConfig:
    """The LCM side of the hardware (and loopback) station.

    The default URL is ``memq://`` (in-process, sends nothing); a real
    station names its bus, e.g. ``udpm://239.255.76.67:7667?ttl=1``.
    Timeouts are in station (context) time, which a hardware run advances
    at real-time rate 1.

    Why our own struct and not Drake's ``IiwaDriver`` / ``SchunkWsgDriver``
    / ``DrakeLcmParams``: Drake's driver configs describe the drivers of a
    *simulated* MultibodyPlant (its hand model, PD gains, status period,
    which bus by name), and its LCM bus config only a URL and a channel
    suffix; this station needs the lab's channel names, a timeout per
    status channel, the joint-step guard, the WSG grasp and the relay --
    none of which those structs hold.  The URL is a plain ``lcm_url``
    (what ``DrakeLcm`` takes) so a scenario names it in one line.
    """
    lcm_url: str = "memq://"
    iiwa_command_channel: str = "IIWA_COMMAND"
    iiwa_status_channel: str = "IIWA_STATUS"
    wsg_command_channel: str = "SCHUNK_WSG_COMMAND"
    wsg_status_channel: str = "SCHUNK_WSG_STATUS"
    vibration_command_channel: str = messages.VIBRATION_COMMAND_CHANNEL
    vibration_status_channel: str = messages.VIBRATION_STATUS_CHANNEL
    plate_pose_channel: str = messages.PLATE_POSE_CHANNEL

    # s without a valid message (decodes, finite, newer than the last)
    # before the run stops naming the channel:
    iiwa_status_timeout: float = 0.25   # s; drake-iiwa-driver sends at 200 Hz
    wsg_status_timeout: float = 0.5     # s
    vibration_status_timeout: float = 0.5  # s; the relay sends at 10 Hz
    plate_pose_timeout: float = 0.5     # s; the tracker sends every frame
    status_wait_on_start: float = 0.0   # s of wall clock to wait at start
    watchdog_period: float = 0.01       # s between watchdog checks

    iiwa_command_period: float = 0.005  # s
    max_joint_step: float = 0.1         # rad, |command - measured| allowed
    wsg_command_period: float = 0.05    # s
    grasp_force: float = 5.0            # N, WSG force limit (paper: ~5 N)
    grasp_width: float = 0.0            # m; below the plate: squeeze at force
    vibration_heartbeat_period: float = 0.05  # s between relay commands
    plate_pose_poll_period: float = 0.005     # s

    # The plate pose's checks (hardware.lcm_systems.PlatePoseReceiver).  A
    # frame's age is counted from its capture time (utime) on the station's
    # clock (the wall clock on hardware, simulated time on the loopback):
    plate_pose_max_age: float = 0.25    # s; an older frame is stale, unused
    plate_pose_clock_tolerance: float = 0.05  # s a capture may lie ahead
    # A frame farther from the last accepted one than the plate can move,
    # jump_margin + max_speed * dt (dt the capture interval, counted up to
    # 0.1 s), is an outlier, held back until plate_pose_confirm_frames
    # consecutive frames agree on it:
    plate_pose_max_speed: float = 0.15  # m/s
    plate_pose_max_turn_rate: float = 2.0  # rad/s
    plate_pose_jump_margin: float = 0.005  # m
    plate_pose_jump_margin_angle: float = 0.05  # rad
    plate_pose_confirm_frames: int = 15

    relay: RelayConfig = dataclasses.field(default_factory=RelayConfig)
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)

    def validate(self) -> "HardwareConfig":
        """Returns self; ValueError naming the first bad field."""
        check_lcm_url(self.lcm_url)
        channels = [f.name for f in dataclasses.fields(self)
                    if f.name.endswith("_channel")]
        for name in channels:
            if not getattr(self, name):
                raise ValueError(f"{name} must not be empty")
        used = [getattr(self, n) for n in channels]
        if len(set(used)) != len(used):
            raise ValueError(f"channel names must differ; got {used}")
        for name in ("iiwa_status_timeout", "wsg_status_timeout",
                     "vibration_status_timeout", "plate_pose_timeout"):
            check_range(name, getattr(self, name), 0.01, 60.0, "s")
        check_range("status_wait_on_start", self.status_wait_on_start,
                    0.0, 600.0, "s")
        for name in ("watchdog_period", "iiwa_command_period",
                     "wsg_command_period", "vibration_heartbeat_period",
                     "plate_pose_poll_period"):
            check_range(name, getattr(self, name), 1e-4, 1.0, "s")
        check_range("max_joint_step", self.max_joint_step, 1e-3, math.pi,
                    "rad")
        check_range("plate_pose_max_age", self.plate_pose_max_age, 1e-3,
                    60.0, "s")
        check_range("plate_pose_clock_tolerance",
                    self.plate_pose_clock_tolerance, 0.0, 10.0, "s")
        check_range("plate_pose_max_speed", self.plate_pose_max_speed, 1e-4,
                    10.0, "m/s")
        check_range("plate_pose_max_turn_rate", self.plate_pose_max_turn_rate,
                    1e-3, 100.0, "rad/s")
        check_range("plate_pose_jump_margin", self.plate_pose_jump_margin,
                    0.0, 1.0, "m")
        check_range("plate_pose_jump_margin_angle",
                    self.plate_pose_jump_margin_angle, 0.0, math.pi, "rad")
        check_range("plate_pose_confirm_frames",
                    self.plate_pose_confirm_frames, 1, 10000)
        if int(self.plate_pose_confirm_frames) != \
                self.plate_pose_confirm_frames:
            raise ValueError(f"plate_pose_confirm_frames must be a whole "
                             f"number, got {self.plate_pose_confirm_frames!r}")
        check_range("grasp_force", self.grasp_force, 0.5, 80.0, "N")
        check_range("grasp_width", self.grasp_width, 0.0, 0.11, "m")
        if self.vibration_heartbeat_period >= self.relay.heartbeat_timeout:
            raise ValueError(
                f"vibration_heartbeat_period = "
                f"{self.vibration_heartbeat_period:g} s must be shorter than "
                f"relay.heartbeat_timeout = {self.relay.heartbeat_timeout:g} s")
        self.relay.validate()
        self.camera.validate()
        return self

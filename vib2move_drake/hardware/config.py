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


@dataclasses.dataclass
class HardwareConfig:
    """The LCM side of the hardware (and loopback) station.

    The default URL is ``memq://`` (in-process, sends nothing); a real
    station names its bus, e.g. ``udpm://239.255.76.67:7667?ttl=1``.
    Timeouts are in station (context) time, which a hardware run advances
    at real-time rate 1.
    """
    lcm_url: str = "memq://"
    iiwa_command_channel: str = "IIWA_COMMAND"
    iiwa_status_channel: str = "IIWA_STATUS"
    wsg_command_channel: str = "SCHUNK_WSG_COMMAND"
    wsg_status_channel: str = "SCHUNK_WSG_STATUS"
    vibration_command_channel: str = messages.VIBRATION_COMMAND_CHANNEL
    vibration_status_channel: str = messages.VIBRATION_STATUS_CHANNEL
    plate_pose_channel: str = messages.PLATE_POSE_CHANNEL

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

    relay: RelayConfig = dataclasses.field(default_factory=RelayConfig)
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)

    def validate(self) -> "HardwareConfig":
        """Returns self; ValueError naming the first bad field."""
        if not self.lcm_url or "://" not in self.lcm_url:
            raise ValueError(f"lcm_url = {self.lcm_url!r}; expected a URL "
                             f"such as memq://, file://... or udpm://...")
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

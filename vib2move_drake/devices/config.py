"""Settings of the device programs: the vibration relay and the plate camera.

Plain dataclasses, loadable with ``pydrake.common.yaml.yaml_load_typed`` (so
no ``from __future__ import annotations`` here; ``HardwareConfig`` holds
them as its ``relay`` and ``camera`` fields).  SI units: m, s.
"""

import dataclasses
import typing

from vib2move_drake.validation import check_range


@dataclasses.dataclass
class RelayConfig:
    """The vibration relay on the Raspberry Pi (``vib2move relay``)."""
    gpio_pin: int = 17               # BCM number of the relay's input pin
    active_high: bool = True         # False for the common low-level-trigger boards
    heartbeat_timeout: float = 0.25  # s without a fresh command -> off
    max_on_time: float = 10.0        # s of continuous vibration -> off, latched
    status_period: float = 0.1       # s between status messages

    def validate(self) -> "RelayConfig":
        check_range("relay.gpio_pin", self.gpio_pin, 0, 27)
        check_range("relay.heartbeat_timeout", self.heartbeat_timeout,
                    0.02, 5.0, "s")
        check_range("relay.max_on_time", self.max_on_time, 0.05, 600.0, "s")
        check_range("relay.status_period", self.status_period, 0.01, 1.0, "s")
        return self


@dataclasses.dataclass
class CameraConfig:
    """The plate camera (``vib2move tracker``) and its intrinsics.

    ``source``: ``realsense``, ``opencv:N`` (device N), a folder of images or
    a video file.  Intrinsics in pixels (pixel centres at integer
    coordinates, OpenCV's convention); fx = 0 means "ask the device" (only
    the RealSense can).  ``distortion``: OpenCV's (k1, k2, p1, p2[, k3]).
    """
    source: str = "realsense"
    width: int = 1280
    height: int = 720
    fps: float = 30.0
    fx: float = 0.0
    fy: float = 0.0
    cx: float = 0.0
    cy: float = 0.0
    distortion: typing.List[float] = dataclasses.field(default_factory=list)
    tag_family: str = "tag36h11"
    calibration_file: str = "calibration.yaml"  # X_CP from `vib2move calibrate`
    max_residual: float = 0.002      # m; worse tag fits are reported stale
    min_decision_margin: float = 20.0  # AprilTag decision margin to accept

    def validate(self) -> "CameraConfig":
        check_range("camera.width", self.width, 16, 8192, "px")
        check_range("camera.height", self.height, 16, 8192, "px")
        check_range("camera.fps", self.fps, 0.1, 1000.0, "Hz")
        check_range("camera.max_residual", self.max_residual, 1e-5, 0.05, "m")
        if self.tag_family != "tag36h11":
            raise ValueError(f"camera.tag_family = {self.tag_family!r}; "
                             f"accepted: 'tag36h11'")
        if len(self.distortion) not in (0, 4, 5, 8):
            raise ValueError(f"camera.distortion has {len(self.distortion)} "
                             f"coefficients; accepted: 0, 4, 5 or 8")
        return self

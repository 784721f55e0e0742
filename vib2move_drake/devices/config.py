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


# The relay's settings from the station's scenario file ---------------------

@dataclasses.dataclass
class RelaySettings:
    """What ``vib2move relay`` takes from the station's scenario: the LCM
    URL and the two vibration channels of ``station.interface`` and its
    ``relay`` section, with the defaults of the same classes the station
    loads (``HardwareConfig``, ``RelayConfig``).  ``source``: the file."""
    lcm_url: str
    command_channel: str
    status_channel: str
    relay: RelayConfig
    source: str = ""


def _scenario_file(scenario) -> "pathlib.Path":
    """The file of a bundled scenario's name (systems/NAME.yaml) or the
    path given; ValueError when neither exists.  (What
    vib2move_drake.scenario.scenario_path does, without Drake.)"""
    import pathlib

    from vib2move_drake.resources import systems_dir

    text = str(scenario)
    bundled = systems_dir() / f"{text}.yaml"
    if "/" not in text and not text.endswith((".yaml", ".yml")) and \
            bundled.is_file():
        return bundled
    path = pathlib.Path(text)
    if not path.is_file():
        names = sorted(p.stem for p in systems_dir().glob("*.yaml"))
        raise ValueError(f"scenario {text!r}: no such file, and not one of "
                         f"the bundled scenarios {names}")
    return path


def _tagged_yaml(text: str):
    """The YAML ``text`` with every ``!Tag`` mapping read as a dict holding
    the tag under ``"!"`` (PyYAML, no Drake)."""
    import yaml  # optional (hardware extra): imported on use

    class Loader(yaml.SafeLoader):
        pass

    def tagged(loader, suffix, node):
        value = (loader.construct_mapping(node, deep=True)
                 if isinstance(node, yaml.MappingNode) else {})
        return {"!": suffix, **value}

    Loader.add_multi_constructor("!", tagged)
    return yaml.load(text, Loader=Loader)


def _fill(instance, values: dict, where: str):
    """Sets the dataclass ``instance``'s fields from ``values`` (nested
    dataclasses recursively), as yaml_load_typed does: a missing key keeps
    its default; ValueError naming an unknown key or a wrong type."""
    fields = {f.name: f for f in dataclasses.fields(instance)}
    for key, value in (values or {}).items():
        if key not in fields:
            raise ValueError(f"{where}: the field {key!r} is unknown; "
                             f"known fields are {sorted(fields)}")
        current = getattr(instance, key)
        name = f"{where}.{key}"
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ValueError(f"{name} must be a mapping, got {value!r}")
            _fill(current, value, name)
            continue
        if isinstance(current, bool):
            ok = isinstance(value, bool)
        elif isinstance(current, (int, float)):
            ok = isinstance(value, (int, float)) and not isinstance(value,
                                                                    bool)
            if ok and isinstance(current, int) and not isinstance(
                    current, bool) and not float(value).is_integer():
                ok = False
        elif isinstance(current, str):
            ok = isinstance(value, str)
        elif isinstance(current, list):
            ok = isinstance(value, list)
        else:
            ok = True
        if not ok:
            raise ValueError(f"{name} = {value!r} has the wrong type; "
                             f"expected {type(current).__name__}")
        setattr(instance, key, type(current)(value) if isinstance(
            current, (int, float)) and not isinstance(current, bool)
            else value)


def load_relay_settings(scenario="hardware") -> RelaySettings:
    """The relay's settings from the scenario file that ``vib2move run
    --scenario`` reads (a bundled name or a path): ``station.interface``
    filled into the station's own HardwareConfig -- so every default is the
    station's, by construction -- and checked as the station checks it.
    PyYAML only, no Drake (the Raspberry Pi).

    ValueError naming the file and the field for a missing file, an
    unknown key, a wrong type, a bad value, or a station that is not
    ``!HardwareStation`` (the loopback simulates its relay in-process;
    the sim station has none).
    """
    # Drake-free (a plain dataclass); imported here, as it imports us.
    from vib2move_drake.hardware.config import HardwareConfig

    path = _scenario_file(scenario)
    try:
        data = _tagged_yaml(path.read_text()) or {}
    except Exception as error:     # PyYAML's errors, OSError
        raise ValueError(f"scenario {str(path)!r}: cannot read it "
                         f"({type(error).__name__}: {error})") from None
    station = data.get("station") if isinstance(data, dict) else None
    tag = station.get("!") if isinstance(station, dict) else None
    if tag != "HardwareStation":
        raise ValueError(
            f"scenario {str(path)!r}: its station is "
            f"{'!' + tag if tag else 'the simulated one'}; the relay program "
            f"serves a !HardwareStation (the loopback simulates its relay)")
    config = HardwareConfig()
    try:
        _fill(config, station.get("interface") or {},
              "station.interface")
        config.validate()
    except ValueError as error:
        raise ValueError(f"scenario {str(path)!r}: {error}") from None
    return RelaySettings(config.lcm_url, config.vibration_command_channel,
                         config.vibration_status_channel, config.relay,
                         str(path))

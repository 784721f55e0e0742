"""Scenario: every setting of a run, from YAML, in one schema.

The pattern of Drake's ``examples/hardware_sim``: one dataclass tree loaded
with ``pydrake.common.yaml.yaml_load_typed`` from a file (or a bundled
scenario's name), with an optional YAML overlay on top.  Each section is the
configuration dataclass of the system it is handed to (one home for each
default); choices of a kind of thing are tagged unions (``!Tag``):

    station: !SimStation        # or !LoopbackStation, !HardwareStation
      plate: !LimitSurfacePlate  # or !PhysicsPlantParams
        variation: {enabled: false}

All values are SI (m, rad, s) except where a field name says otherwise.
``vib2move run --scenario NAME --object 1 --goal 0,0,0 --dump-scenario``
prints every field.
"""

# No `from __future__ import annotations`: yaml_load_typed reads these
# dataclasses' field types at run time.

import dataclasses
import typing
from pathlib import Path

import yaml

from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import SimulatorConfig

from vib2move_drake.controller import PIParams
from vib2move_drake.hardware.config import HardwareConfig
from vib2move_drake.hardware.faults import FaultConfig
from vib2move_drake.physics import PhysicsPlantParams
from vib2move_drake.planner import PlannerParams
from vib2move_drake.precise_planner import PrecisePlannerParams
from vib2move_drake.resources import systems_dir
from vib2move_drake.robot.config import RobotConfig
from vib2move_drake.sim_station import (ActuatorConfig, LimitSurfacePlate,
                                        PoseSensorConfig)

#: The scenarios shipped in systems/, by name (``--scenario NAME``).
BUNDLED = ("sim", "sim_physics", "loopback", "hardware")


@dataclasses.dataclass
class TaskConfig:
    """What to do: plate id (models/plates.yaml), start and goal relative
    poses q_r (m, m, rad), and the gripper's start pose q_e in P (m, m,
    rad; simulated stations only -- a real arm starts where it is)."""
    object_id: int = 1
    start: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, -0.04, 0.0])
    goal: list[float] = dataclasses.field(
        default_factory=lambda: [0.01, 0.03, 0.3])
    gripper_start: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0, 0.0])


@dataclasses.dataclass
class SimStation:
    """The simulated station (vib2move_drake.sim_station): the gripper
    actuator, the arm when ``robot.enabled``, the plate and the camera."""
    plate: typing.Union[LimitSurfacePlate, PhysicsPlantParams] = \
        dataclasses.field(default_factory=LimitSurfacePlate)
    camera: PoseSensorConfig = dataclasses.field(
        default_factory=PoseSensorConfig)


@dataclasses.dataclass
class LoopbackStation:
    """The hardware station against simulated drivers on one in-process
    memq:// bus (vib2move_drake.hardware.loopback): ``interface`` is the
    hardware station's side, ``plate`` and ``camera`` what the simulated
    drivers simulate (as in SimStation); ``devices`` which simulated
    drivers run (of "iiwa", "wsg", "relay", "tracker"; a missing one stays
    silent, to rehearse a dead device); ``faults`` what goes wrong on the
    channels they publish (vib2move_drake.hardware.faults.FaultConfig:
    drop, stale, reorder, duplicate, corrupt, truncate, nan, jump, stop;
    docs/hardware.md)."""
    interface: HardwareConfig = dataclasses.field(
        default_factory=HardwareConfig)
    devices: list[str] = dataclasses.field(
        default_factory=lambda: ["iiwa", "wsg", "relay", "tracker"])
    plate: typing.Union[LimitSurfacePlate, PhysicsPlantParams] = \
        dataclasses.field(default_factory=LimitSurfacePlate)
    camera: PoseSensorConfig = dataclasses.field(
        default_factory=PoseSensorConfig)
    faults: list[FaultConfig] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class HardwareStation:
    """The real iiwa, WSG-50, vibration relay and tracker over LCM
    (vib2move_drake.hardware.station)."""
    interface: HardwareConfig = dataclasses.field(
        default_factory=HardwareConfig)


#: The station kinds, by the name ``RunResult.station`` reports.
STATION_KINDS = {SimStation: "sim", LoopbackStation: "loopback",
                 HardwareStation: "hardware"}


#: The planners by name (``vib2move bench --planners``): name -> the type
#: of its ``planner:`` section.
PLANNER_NAMES = {"paper": PlannerParams, "precise": PrecisePlannerParams}


@dataclasses.dataclass
class Scenario:
    """One reconfiguration: every setting of the run diagram.

    ``seed`` fixes the simulated plate's differences, its step noise and the
    camera noise.  ``planner`` (``!PrecisePlannerParams``, the default, or the
    paper's ``!PlannerParams``; with its limit-surface ``model`` and
    ``time_budget``) and ``controller`` are the controller's;
    ``compared_planners`` ({name: params}, names of :data:`PLANNER_NAMES`)
    the settings ``vib2move bench --planners`` gives the other planners
    on this scenario's plant (by default that type's defaults with
    ``planner.slide_speed_estimate``); ``actuator``
    the gripper's planar rate limits (every station: the hardware station
    limits its command the same way); ``robot`` the arm and the working
    plane; ``station`` which station, with its own settings; ``simulator``
    Drake's SimulatorConfig (``target_realtime_rate``: 0 as fast as
    possible; the hardware station always runs at 1).
    """
    seed: int = 0
    task: TaskConfig = dataclasses.field(default_factory=TaskConfig)
    planner: typing.Union[PrecisePlannerParams, PlannerParams] = \
        dataclasses.field(default_factory=PrecisePlannerParams)
    compared_planners: typing.Dict[
        str, typing.Union[PrecisePlannerParams, PlannerParams]] = \
        dataclasses.field(default_factory=dict)
    controller: PIParams = dataclasses.field(default_factory=PIParams)
    actuator: ActuatorConfig = dataclasses.field(
        default_factory=ActuatorConfig)
    robot: RobotConfig = dataclasses.field(default_factory=RobotConfig)
    station: typing.Union[SimStation, LoopbackStation, HardwareStation] = \
        dataclasses.field(default_factory=SimStation)
    simulator: SimulatorConfig = dataclasses.field(
        default_factory=SimulatorConfig)

    @property
    def station_kind(self) -> str:
        """"sim", "loopback" or "hardware"."""
        return STATION_KINDS[type(self.station)]

    @property
    def simulated_plate(self):
        """The simulated plate's config (LimitSurfacePlate or
        PhysicsPlantParams), None on hardware."""
        return getattr(self.station, "plate", None)

    @property
    def hardware(self) -> HardwareConfig | None:
        """The LCM interface's config (loopback, hardware), else None."""
        return getattr(self.station, "interface", None)


def scenario_path(name_or_file) -> Path:
    """The file of a bundled scenario's name (BUNDLED) or the path given.
    ValueError naming it and the bundled names when neither exists."""
    text = str(name_or_file)
    if text in BUNDLED:
        return systems_dir() / f"{text}.yaml"
    path = Path(text)
    if path.is_dir():
        raise ValueError(f"scenario {text!r} is a directory; give a YAML "
                         f"file or one of {list(BUNDLED)}")
    if not path.is_file():
        raise ValueError(f"scenario {text!r}: no such file, and not one of "
                         f"the bundled scenarios {list(BUNDLED)}")
    return path


def _load(what: str, **kwargs) -> Scenario:
    try:
        return yaml_load_typed(schema=Scenario, **kwargs)
    except (RuntimeError, ValueError, TypeError, KeyError,
            AssertionError) as error:   # pydrake yaml asserts on some shapes
        message = " ".join(str(error).split())
        where = _misshapen_field(kwargs)
        if where:
            field, expected, got = where
            message = (f"{field or 'the scenario'} must be {expected}, "
                       f"not {got} ({message})")
        raise ValueError(f"{what}: {message}") from None


class _UntaggedLoader(yaml.SafeLoader):
    """Reads a scenario's YAML as plain data, Drake's type tags dropped."""


def _untagged(loader, suffix, node):
    if isinstance(node, yaml.MappingNode):
        return loader.construct_mapping(node, deep=True)
    if isinstance(node, yaml.SequenceNode):
        return loader.construct_sequence(node, deep=True)
    return loader.construct_scalar(node)


_UntaggedLoader.add_multi_constructor("!", _untagged)


def _shape(value) -> str:
    return ("a mapping" if isinstance(value, dict) else
            "a list" if isinstance(value, (list, tuple)) else "a value")


def _misshapen(value, default, path: str):
    """(dotted field, expected, got) of the first field of the YAML data
    ``value`` whose shape (mapping, list, value) is not its default's;
    fields of other types (Drake's own configs) are not judged."""
    if dataclasses.is_dataclass(default):
        if not isinstance(value, dict):
            return path, "a mapping", _shape(value)
        for key, item in value.items():
            if isinstance(key, str) and hasattr(default, key):
                found = _misshapen(item, getattr(default, key),
                                   f"{path}.{key}" if path else key)
                if found:
                    return found
        return None
    if isinstance(default, (list, tuple, bool, int, float, str)) and \
            _shape(default) != _shape(value):
        return path, _shape(default), _shape(value)
    return None


def _misshapen_field(kwargs):
    """The field a failed yaml_load_typed(**kwargs) tripped on, when the
    YAML reads as data and one field's shape is wrong (Drake's own message
    names no field), else None."""
    try:
        text = kwargs["data"] if "data" in kwargs else Path(
            kwargs["filename"]).read_text()
        value = yaml.load(text, Loader=_UntaggedLoader)
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None
    return _misshapen(value, kwargs["defaults"], "")


def load_scenario(scenario=None, *, text: str | None = None,
                  data: str | None = None) -> Scenario:
    """The Scenario of ``scenario`` (a bundled name of BUNDLED or a YAML
    file; default "sim"), or of the YAML string ``data``, with the YAML
    ``text`` applied on top (keys it leaves out keep their values).
    ValueError naming the file and the field for a missing file, unknown
    keys, wrong types or a bad value."""
    if data is not None:
        result = _load("scenario data", data=data, defaults=Scenario())
    else:
        path = scenario_path(scenario or "sim")
        try:
            path.read_text()
        except (OSError, UnicodeDecodeError) as error:
            raise ValueError(f"scenario {str(path)!r}: cannot read it "
                             f"({error.__class__.__name__})") from None
        result = _load(f"scenario {str(scenario or path)!r}",
                       filename=str(path), defaults=Scenario())
    if text:
        result = _load("--scenario-text", data=text, defaults=result)
    return validate(result)


def validate(scenario: Scenario) -> Scenario:
    """Checks every section (ValueError naming the section and field)."""
    for name, section in (("planner", scenario.planner),
                          ("controller", scenario.controller),
                          ("actuator", scenario.actuator),
                          ("robot", scenario.robot)):
        _checked(name, section)
    for name, section in scenario.compared_planners.items():
        kind = PLANNER_NAMES.get(name)
        if kind is None or type(section) is not kind:
            raise ValueError(
                f"compared_planners.{name}: accepted are "
                + ", ".join(f"{n}: !{k.__name__}"
                            for n, k in PLANNER_NAMES.items()))
        _checked(f"compared_planners.{name}", section)
    station = scenario.station
    for field in dataclasses.fields(station):
        section = getattr(station, field.name)
        if hasattr(section, "validate"):
            _checked(f"station.{field.name}", section)
    if isinstance(station, LoopbackStation) and not \
            station.interface.lcm_url.startswith("memq://"):
        raise ValueError(
            f"station.interface.lcm_url = {station.interface.lcm_url!r}: "
            f"the loopback runs on memq:// only")
    return scenario


def _checked(name, section):
    try:
        section.validate()
    except ValueError as error:
        text = str(error)
        raise ValueError(text if text.startswith(name) else
                         f"{name}.{text}") from None


def dump_scenario(scenario: Scenario) -> str:
    """The whole scenario as YAML (every field, defaults included)."""
    return yaml_dump_typed(scenario)


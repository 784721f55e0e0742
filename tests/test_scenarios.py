"""The scenario schema: bundled scenarios, names, overlays, tagged unions,
one home per default, and a smoke run of every bundled scenario."""

import dataclasses
import json
import math
import typing

import pytest
import yaml

from vib2move_drake.cli import main
from vib2move_drake.physics import PhysicsPlantParams
from vib2move_drake.resources import systems_dir
from vib2move_drake.scenario import (BUNDLED, HardwareStation,
                                     LoopbackStation, Scenario, SimStation,
                                     load_scenario)
from vib2move_drake.sim_station import LimitSurfacePlate


@dataclasses.dataclass
class _Tagged:
    tag: str
    value: dict


def _raw(path):
    """The YAML of ``path`` with !Tag mappings kept as _Tagged."""
    class Loader(yaml.SafeLoader):
        pass
    Loader.add_multi_constructor(
        "!", lambda loader, suffix, node: _Tagged(
            suffix, loader.construct_mapping(node, deep=True)))
    return yaml.load(path.read_text(), Loader=Loader)


def _union_options(owner, name):
    hint = typing.get_type_hints(type(owner))[name]
    return {t.__name__: t for t in typing.get_args(hint)} or {
        hint.__name__: hint}


def _repeats(raw, default, where=""):
    """The paths in ``raw`` (a YAML mapping) that repeat ``default``'s
    value (a tag naming the default's own type counts as a repeat)."""
    found = []
    for key, value in raw.items():
        path = f"{where}{key}"
        current = getattr(default, key)
        if isinstance(value, _Tagged):
            if type(current).__name__ == value.tag:
                found.append(f"{path} (!{value.tag})")
            else:
                current = _union_options(default, key)[value.tag]()
            value = value.value
        if isinstance(value, dict):
            found += _repeats(value, current, path + ".")
        elif value == current or (isinstance(value, float) and math.isclose(
                value, current)):
            found.append(path)
    return found


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenario_repeats_no_default(name):
    raw = _raw(systems_dir() / f"{name}.yaml")
    assert _repeats(raw, Scenario()) == []


def test_repeat_detection_catches_a_repeat(tmp_path):
    path = tmp_path / "x.yaml"
    path.write_text("seed: 0\nstation: !SimStation\n  plate: "
                    "!LimitSurfacePlate {slide_speed: 0.02}\n")
    assert _repeats(_raw(path), Scenario()) == [
        "seed", "station (!SimStation)", "station.plate (!LimitSurfacePlate)",
        "station.plate.slide_speed"]


def test_bundled_names_pick_the_station_and_plate(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)            # names work from any directory
    stations = {name: load_scenario(name).station for name in BUNDLED}
    assert isinstance(stations["sim"], SimStation)
    assert isinstance(stations["sim"].plate, LimitSurfacePlate)
    assert isinstance(stations["sim_physics"].plate, PhysicsPlantParams)
    assert isinstance(stations["loopback"], LoopbackStation)
    assert stations["loopback"].interface.lcm_url == "memq://"
    assert isinstance(stations["hardware"], HardwareStation)
    assert stations["hardware"].interface.lcm_url.startswith("udpm://")
    assert load_scenario("sim_physics").planner.slide_speed_estimate == \
        pytest.approx(0.0168)


def test_scenario_text_overlays_the_file():
    base = load_scenario("loopback")
    # A union's overlay names its type (Drake's yaml: an untagged mapping
    # is the first type, SimStation); the same tag merges into the file's.
    over = load_scenario("loopback", text="{seed: 7, station: "
                                          "!LoopbackStation {interface: "
                                          "{plate_pose_timeout: 0.8}}}")
    assert (over.seed, base.seed) == (7, 0)
    assert over.station.interface.plate_pose_timeout == 0.8
    assert over.station.interface.lcm_url == base.station.interface.lcm_url
    switched = load_scenario("sim", text="{station: !LoopbackStation {}}")
    assert switched.station_kind == "loopback"


@pytest.mark.parametrize("text, message", [
    ("{hardwre: {}}", "scenario data: The fields ['hardwre'] were unknown"),
    ("{station: !Nope {}}", "did not match any of the allowed type options"),
    ("{planner: {r_error: 1.0}}", "planner.r_error = 1 m is out of range"),
    ("{station: !LoopbackStation {interface: {lcm_url: 'udpm://1.2.3.4:1'}}}",
     "station.interface.lcm_url = 'udpm://1.2.3.4:1': the loopback runs on "
     "memq:// only"),
])
def test_bad_scenarios_are_refused_naming_the_field(text, message):
    with pytest.raises(ValueError, match=None) as error:
        load_scenario(data=text)
    assert message in str(error.value)


def test_missing_scenario_names_the_bundled_ones(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["run", "--scenario", "/nope.yaml", "--object", "1", "--goal",
              "0,40,0"])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["vib2move run: error: scenario '/nope.yaml': no such "
                   "file, and not one of the bundled scenarios ['sim', "
                   "'sim_physics', 'loopback', 'hardware']"]


def _json_run(capsys, argv):
    code = main(argv + ["--json"])
    return code, json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_sim_and_run_share_one_run_path(capsys):
    task = ["--object", "1", "--goal", "10,30,17", "--seed", "3",
            "--scenario-text", "{robot: {enabled: false}}"]
    sim = _json_run(capsys, ["sim"] + task)
    run = _json_run(capsys, ["run", "--scenario", "sim"] + task)
    assert sim == run
    assert sim[0] == (0 if sim[1]["success"] else 1)
    assert sim[1]["station"] == "sim" and sim[1]["pulses"] > 10


def test_smoke_loopback(capsys, tmp_path):
    code, result = _json_run(capsys, [
        "run", "--scenario", "loopback", "--object", "1", "--goal",
        "0,0,0", "--log", str(tmp_path / "run.lcmlog"),
        "--scenario-text", "{planner: {time_budget: 1.0}}"])
    # The centre is reached or the 1 s budget runs out: either way the
    # planner ended the run itself and the log was written.
    assert code in (0, 1)
    assert result["station"] == "loopback"
    assert (tmp_path / "run.lcmlog").stat().st_size > 1000


@pytest.mark.slow
def test_smoke_sim_physics(capsys):
    code, result = _json_run(capsys, [
        "sim", "--scenario", "sim_physics", "--goal", "0,0,0",
        "--no-robot", "--scenario-text", "{planner: {time_budget: 0.3}}"])
    assert (code, result["success"]) == (1, False)
    assert result["reason"].startswith("time budget of 0.3 s used up")


def test_smoke_hardware_without_drivers_stops_naming_the_channel(
        capsys, tmp_path):
    code = main([
        "run", "--scenario", "hardware", "--object", "1", "--goal",
        "0,40,0", "--log", str(tmp_path / "hw.lcmlog"), "--scenario-text",
        "{station: !HardwareStation {interface: {lcm_url: 'memq://', "
        "status_wait_on_start: 0.2}}}"])
    assert code == 3
    err = capsys.readouterr().err
    assert "IIWA_STATUS" in err and "drake-iiwa-driver" in err

"""The physics plant in the simulated station: a scenario field picks it, it
exports the slider station's port names, and the unchanged closed loop
moves the plate on it in the commanded sense."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from vib2move_drake import ports
from vib2move_drake.cli import main
from vib2move_drake.cli.bench import PLANTS
from vib2move_drake.controller import build_controller
from vib2move_drake.physics import PhysicsPlantParams, PhysicsPlate
from vib2move_drake.planner import PlannerParams
from vib2move_drake.plates import get_plate
from vib2move_drake.resources import systems_dir
from vib2move_drake.run import run_reconfiguration
from vib2move_drake.scenario import load_scenario
from vib2move_drake.sim_station import LimitSurfacePlate, build_plate
from vib2move_drake.slider import LimitSurfaceSlider
from vib2move_drake.station import connect_by_port_name, make_station

#: The plate configs by the name --plant gives them.
PLATE_MODELS = {"limit_surface": LimitSurfacePlate,
                "physics": PhysicsPlantParams}


def _names(system, kind):
    count = (system.num_input_ports() if kind == "input"
             else system.num_output_ports())
    get = system.get_input_port if kind == "input" else system.get_output_port
    return sorted(get(i).get_name() for i in range(count))


def _scenario(model, **task):
    scenario = load_scenario()
    scenario.station.plate = PLATE_MODELS[model]()
    for key, value in task.items():
        setattr(scenario.task, key, list(value))
    return scenario


def test_the_scenario_field_picks_the_plate():
    assert isinstance(load_scenario().station.plate, LimitSurfacePlate)
    physics = load_scenario(systems_dir() / "sim_physics.yaml")
    assert isinstance(physics.station.plate, PhysicsPlantParams)
    assert isinstance(build_plate(physics, None), PhysicsPlate)
    assert isinstance(build_plate(load_scenario(), None), LimitSurfaceSlider)
    # The planner's slide-speed estimate is the one fitted on the physics
    # plant, not the limit-surface plate's default.
    assert physics.planner.slide_speed_estimate != \
        load_scenario().planner.slide_speed_estimate
    assert PLANTS == tuple(PLATE_MODELS)


def test_bad_plate_model_and_physics_settings_are_refused_naming_them():
    with pytest.raises(ValueError, match=r"'Rigid' did not match any of "
                       r"the allowed type options for 'plate'"):
        load_scenario(data="station: {plate: !Rigid {}}")
    with pytest.raises(ValueError, match=r"^station.plate.friction = 5 "
                       r".*\[0.01, 3\]"):
        load_scenario(data="station:\n  plate: !PhysicsPlantParams\n"
                           "    friction: 5.0\n")


@pytest.mark.parametrize("command", [["bench", "--model"],
                                     ["sim", "--goal", "10,30,17"]])
def test_the_plant_flag_refuses_other_values(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(command + ["--plant", "mujoco"])
    assert exit_info.value.code == 2
    assert ("argument --plant: invalid choice: 'mujoco' (choose from "
            "'limit_surface', 'physics')") in capsys.readouterr().err


def test_physics_station_has_the_slider_stations_ports_and_the_controller_connects():
    connected = {}
    for model in PLATE_MODELS:
        scenario = _scenario(model)
        station = make_station(scenario)
        names = (_names(station, "input"), _names(station, "output"))
        connected[model] = names
        builder = DiagramBuilder()
        builder.AddSystem(station)
        controller = builder.AddSystem(build_controller(
            get_plate(1), scenario.task.goal,
            scenario.planner,
            scenario.controller))
        assert sorted(connect_by_port_name(builder, station, controller)) \
            == sorted(_names(controller, "input") + names[0])
        builder.Build()
    assert connected["physics"] == connected["limit_surface"]
    assert ports.FINGER_IN_OBJECT_TRUE in connected["physics"][1]


def test_physics_station_starts_at_rest_where_the_task_says():
    """The carrier starts at the gripper's start pose, so its PD does not
    jerk the plate: held 0.1 s without vibration it stays put."""
    start, gripper = (0.005, -0.04, 0.1), (0.02, -0.01, 0.3)
    scenario = _scenario("physics", start=start, gripper_start=gripper)
    scenario.robot.enabled = False
    station = make_station(scenario)
    context = station.CreateDefaultContext()
    station.GetInputPort(ports.GRIPPER_POSE_COMMAND).FixValue(context,
                                                             gripper)
    station.GetInputPort(ports.VIBRATION_COMMAND).FixValue(context, [0.0])
    finger = station.GetOutputPort(ports.FINGER_IN_OBJECT_TRUE)
    np.testing.assert_allclose(finger.Eval(context), start, atol=1e-9)
    Simulator(station, context).AdvanceTo(0.1)
    q_r = finger.Eval(context)
    assert math.hypot(*(q_r[:2] - start[:2])) < 20e-6       # m
    assert abs(q_r[2] - start[2]) < math.radians(0.02)
    np.testing.assert_allclose(
        station.GetOutputPort(ports.GRIPPER_POSE_MEASURED).Eval(context),
        gripper, atol=1e-12)


def test_closed_loop_on_physics_centres_the_plate_and_stops_vibrating():
    """Stage 1 with the CoM 40 mm above the finger: the pulses let the plate
    slide down the finger (q_r's y rises towards 0) nearly straight; when
    the time budget runs out mid-stage the run fails with the pads off."""
    start = (0.0, -0.04, 0.0)
    scenario = _scenario("physics", start=start, goal=(0.01, 0.03, 0.3))
    # The paper's planner, with the physics scenario's speed (fitted on
    # the physics plant).
    scenario.planner = PlannerParams(slide_speed_estimate=load_scenario(
        systems_dir() / "sim_physics.yaml").planner.slide_speed_estimate)
    scenario.robot.enabled = False
    scenario.planner.time_budget = 0.8
    result = run_reconfiguration(scenario, record_path=True)
    assert not result.success and "time" in result.reason
    assert result.vibration_off
    assert result.pulses >= 2
    q_r = np.array(result.final_finger_in_object)
    slid = q_r[1] - start[1]
    assert slid > 2e-3                        # m, down the finger: centring
    assert abs(q_r[0] - start[0]) < 0.2 * slid   # nearly straight down
    assert abs(q_r[2]) < math.radians(3.0)
    # Between pulses the plate holds: the path has flat stretches.
    y = result.path[:, 2]
    assert np.sum(np.abs(np.diff(y)) < 1e-5) >= 3


def test_physics_table_i_cli_prints_the_fit_beside_the_paper(capsys):
    assert main(["bench", "--model", "--plant", "physics", "--trials", "2",
                 "--fit-pulses", "2", "--plates", "6", "--processes",
                 "1"]) == 0
    out = capsys.readouterr().out
    assert "paper (Table I, 1564 pulses, hardware): RMSE position 1.849 mm, " \
           "orientation 2.189 deg" in out
    line = next(l for l in out.splitlines() if "fitted slide speed" in l)
    speed = float(line.split(":")[1].split("mm/s")[0])
    assert 3.0 < speed < 100.0                # mm/s: the plate slid
    rmse = next(l for l in out.splitlines() if "model vs physics" in l)
    base = next(l for l in out.splitlines() if "no-motion baseline" in l)
    assert float(rmse.split("position")[1].split("mm")[0]) < float(
        base.split("position")[1].split("mm")[0])

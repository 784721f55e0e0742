"""The closed loop in simulation: stage planner + PI on the simulated
station, connected by port name; scored on the true plate pose."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import PassThrough

from vib2move_drake import ports
from vib2move_drake.controller import build_controller
from vib2move_drake.run import run_reconfiguration
from vib2move_drake.planner import PlannerParams, Stage
from vib2move_drake.plates import get_plate
from vib2move_drake.scenario import load_scenario
from vib2move_drake.slider import PlateVariation
from vib2move_drake.station import connect_by_port_name, make_station

STATION_PORTS = {ports.GRIPPER_POSE_MEASURED, ports.OBJECT_POSE_MEASURED,
                 ports.OBJECT_POSE_AGE, ports.VIBRATION_STATE,
                 ports.GRIPPER_POSE_COMMAND, ports.VIBRATION_COMMAND}


def _scenario(start, goal, *, ideal=True, seed=0):
    scenario = load_scenario()
    # This file tests the paper's planner and PI.
    scenario.planner = PlannerParams()
    scenario.task.start = list(start)
    scenario.task.goal = list(goal)
    scenario.station.plate.variation.enabled = not ideal
    scenario.seed = seed
    return scenario


@pytest.mark.parametrize("start, goal", [
    ((0.0, -0.04, 0.0), (0.01, 0.03, 0.3)),
    ((0.02, -0.03, 0.2), (-0.01, 0.035, -0.2)),
    ((-0.025, -0.01, -0.3), (0.0, 0.04, 0.1)),
])
def test_each_stage_converges_in_order(start, goal):
    scenario = _scenario(start, goal)
    result = run_reconfiguration(scenario, record_path=True)
    assert result.success, result.reason
    assert [s["stage"] for s in result.stages] == [
        "centre", "goal", "orientation", "done"]
    path = result.path
    params = scenario.planner
    # Each stage ends where its condition holds (true pose; the camera's
    # 1 mm noise lets it end a little outside).
    centre_end = path[path[:, 4] == Stage.GOAL][0]
    assert math.hypot(*centre_end[1:3]) < params.r_error + 0.003
    later = path[path[:, 4] >= Stage.ORIENTATION]
    # (Stage 3 may end on its first observation, before the 50 ms log.)
    goal_end = later[0, 1:3] if len(later) else \
        result.final_finger_in_object[:2]
    assert math.hypot(goal_end[0] - goal[0], goal_end[1] - goal[1]) < \
        params.r_error + 0.003
    # Stage 1 and 2 brought the finger closer to their targets.
    assert math.hypot(*centre_end[1:3]) < math.hypot(*start[:2]) - 0.01
    assert result.final_error_deg < math.degrees(params.angle_tolerance) + 1.5
    # Stage 3 turns the plate about a point near the pad: the finger
    # stays near the goal point.
    assert result.final_error_mm < 10.0
    assert result.vibration_off


def test_pi_beats_no_integral_with_the_pressure_centre_2mm_off():
    # The true pressure centre 2 mm off the pad centre the planner assumes.
    variation = PlateVariation(pressure_centre_offset=[0.002, 0.0])
    scenario = _scenario((0.0, -0.04, 0.0), (0.01, 0.03, 0.3))
    # The camera's white noise only: the comparison is of the PI, not of
    # the camera's correlated error.
    scenario.station.camera.bias_position = 0.0
    scenario.station.camera.bias_angle = 0.0
    with_integral = run_reconfiguration(scenario, variation=variation,
                                        record_path=True)
    scenario.controller.ki = [0.0, 0.0, 0.0]      # proportional only
    without = run_reconfiguration(scenario, variation=variation,
                                  record_path=True)
    print(f"PI: {with_integral.summary()}\nP only: {without.summary()}")

    def turned_in_stages_1_2(result):
        rows = result.path[result.path[:, 4] >= Stage.ORIENTATION]
        return abs(math.degrees(rows[0, 3] - scenario.task.start[2]))

    # (finished all stages: ``success`` now also asks for the goal's
    # tolerances, which the finger misses here by a few mm)
    assert with_integral.all_stages_finished, with_integral.reason
    assert with_integral.final_error_deg < 3.0
    # Without the integral the plate turns more while it slides (the offset
    # pressure centre), stage 3 has more to turn back, and the finger ends
    # farther from the goal point.
    assert turned_in_stages_1_2(without) > turned_in_stages_1_2(
        with_integral) + 10.0
    assert without.final_error_mm > 1.5 * with_integral.final_error_mm
    assert without.vibration_off


def test_a_failed_run_stops_vibrating_and_says_why():
    scenario = _scenario((0.0, -0.04, 0.0), (0.01, 0.03, 0.3))
    scenario.planner.time_budget = 2.0
    result = run_reconfiguration(scenario)
    assert not result.success
    assert result.reason.startswith("time budget of 2 s used up in stage "
                                    "centre")
    assert result.vibration_off
    assert [s["stage"] for s in result.stages][-1] == "failed"


def test_a_refused_goal_moves_nothing():
    scenario = _scenario((0.0, -0.04, 0.0), (0.0, 0.005, 0.5))
    with pytest.raises(ValueError, match="lever arm"):
        run_reconfiguration(scenario)


def test_seed_makes_runs_reproducible():
    first = run_reconfiguration(_scenario((0.0, -0.04, 0.0), (0.01, 0.03, 0.3),
                                  ideal=False, seed=7))
    again = run_reconfiguration(_scenario((0.0, -0.04, 0.0), (0.01, 0.03, 0.3),
                                  ideal=False, seed=7))
    other = run_reconfiguration(_scenario((0.0, -0.04, 0.0), (0.01, 0.03, 0.3),
                                  ideal=False, seed=8))
    assert first.summary() == again.summary()
    assert first.final_finger_in_object == again.final_finger_in_object
    assert first.final_finger_in_object != other.final_finger_in_object


def test_controller_is_built_once_and_connected_by_port_name():
    scenario = _scenario((0.0, -0.04, 0.0), (0.01, 0.03, 0.3))
    plate = get_plate(1)
    controller = build_controller(plate, scenario.task.goal,
                                  scenario.planner,
                                  scenario.controller)
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario))
    builder.AddSystem(controller)
    connected = connect_by_port_name(builder, station, controller)
    assert set(connected) == STATION_PORTS
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(3.0)
    context = simulator.get_context()
    q_r = station.GetOutputPort(ports.FINGER_IN_OBJECT_TRUE).Eval(
        station.GetMyContextFromRoot(context))
    # Three seconds of stage 1: the finger moved towards the centre.
    assert math.hypot(*q_r[:2]) < 0.04 - 0.005

    # A station without the contract's port is refused by name.
    builder = DiagramBuilder()
    fake = DiagramBuilder()
    through = fake.AddSystem(PassThrough(3))
    fake.ExportInput(through.get_input_port(), ports.GRIPPER_POSE_COMMAND)
    fake.ExportOutput(through.get_output_port(), ports.GRIPPER_POSE_MEASURED)
    fake_station = builder.AddSystem(fake.Build())
    other = builder.AddSystem(build_controller(
        plate, scenario.task.goal, scenario.planner, scenario.controller))
    with pytest.raises(ValueError, match="controller input "
                                         "'object_pose_measured' has no "
                                         "station output"):
        connect_by_port_name(builder, fake_station, other)


def test_sensor_delivers_noisy_poses_late_at_its_rate():
    scenario = _scenario((0.0, -0.04, 0.0), (0.01, 0.03, 0.3))
    station = make_station(scenario)
    context = station.CreateDefaultContext()
    station.GetInputPort(ports.GRIPPER_POSE_COMMAND).FixValue(
        context, [0.0, 0.0, 0.0])
    station.GetInputPort(ports.VIBRATION_COMMAND).FixValue(context, [0.0])
    simulator = Simulator(station, context)
    age = station.GetOutputPort(ports.OBJECT_POSE_AGE)
    assert age.Eval(context)[0] == math.inf
    errors, ages = [], []
    for k in range(1, 200):
        simulator.AdvanceTo(k * 0.0105)
        ages.append(age.Eval(context)[0])
        measured = station.GetOutputPort(ports.OBJECT_POSE_MEASURED).Eval(
            context)
        truth = station.GetOutputPort(ports.OBJECT_POSE_TRUE).Eval(context)
        if ages[-1] < math.inf:
            errors.append(measured - truth)
    ages = np.array(ages)[np.isfinite(ages)]
    sensor = scenario.station.camera
    assert ages.min() >= sensor.latency - 1e-9
    assert ages.max() <= sensor.latency + 1 / sensor.rate + 1e-6
    errors = np.array(errors)
    assert np.std(errors[:, 0]) == pytest.approx(sensor.position_noise,
                                                 rel=0.35)
    assert np.std(errors[:, 2]) == pytest.approx(sensor.angle_noise, rel=0.35)


def test_success_means_the_goal_was_met_not_only_all_stages_finished(
        monkeypatch, capsys):
    """A run that finished stage 3 with the finger outside r_error of the
    goal point is not a success (exit 1); ``all_stages_finished`` says it
    finished.  Scored on the true pose, with the planner's tolerances."""
    from vib2move_drake import run as run_module
    from vib2move_drake.cli import main
    from vib2move_drake.run import goal_met
    scenario = _scenario((0.0, -0.04, 0.0), (0.01, 0.03, 0.3))
    r_error_mm = scenario.planner.r_error * 1e3
    tolerance_deg = math.degrees(scenario.planner.angle_tolerance)
    assert goal_met(scenario, r_error_mm, tolerance_deg)
    assert not goal_met(scenario, r_error_mm + 0.1, 0.0)
    assert not goal_met(scenario, 0.0, tolerance_deg + 0.1)
    # The pressure centre 2 mm off and no integral: the finger ends far
    # from the goal point although every stage finished.
    variation = PlateVariation(pressure_centre_offset=[0.002, 0.0])
    scenario.controller.ki = [0.0, 0.0, 0.0]
    result = run_reconfiguration(scenario, variation=variation)
    assert result.all_stages_finished, result.reason
    assert result.final_error_mm > r_error_mm
    assert not result.success
    assert "not met" in result.reason
    summary = result.summary()
    assert summary["success"] is False
    assert summary["all_stages_finished"] is True
    # The CLI's exit status follows success.
    monkeypatch.setattr(run_module, "run_reconfiguration",
                        lambda *a, **k: result)
    code = main(["sim", "--goal", "10,30,17", "--json"])
    assert code == 1
    out = capsys.readouterr().out
    assert '"all_stages_finished": true' in out and '"success": false' in out


@pytest.mark.slow
def test_twenty_sims_back_to_back_and_four_in_parallel(tmp_path):
    """Load: one process runs twenty episodes with bounded memory (Drake
    keeps ~1 MB of each episode's Python systems: a bench recycles its
    workers), and four `vib2move sim` processes run side by side."""
    import json
    import resource
    import subprocess
    import sys

    def rss_mb():
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3

    scenario = _scenario((0.0, -0.04, 0.0), (0.01, 0.03, 0.3), ideal=False)
    scenario.robot.enabled = False
    scenario.planner.time_budget = 3.0
    run_reconfiguration(scenario)
    before = rss_mb()
    for seed in range(20):
        scenario.seed = seed
        result = run_reconfiguration(scenario)
        assert result.vibration_off
    grown = rss_mb() - before
    assert grown < 60.0, f"{grown:.0f} MB for 20 episodes"
    processes = [subprocess.Popen(
        [sys.executable, "-m", "vib2move_drake.cli", "sim", "--goal",
         "10,30,17", "--no-robot", "--seed", str(seed), "--json",
         "--log", str(tmp_path / f"run{seed}.npz")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for seed in range(4)]
    outs = [p.communicate(timeout=300) for p in processes]
    for process, (out, err) in zip(processes, outs):
        assert process.returncode in (0, 1), err
        assert "Traceback" not in err
        summary = json.loads(out)
        assert process.returncode == (0 if summary["success"] else 1)
    assert all((tmp_path / f"run{seed}.npz").stat().st_size > 0
               for seed in range(4))

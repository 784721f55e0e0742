"""The bench (Table II / Table I in simulation) on a tiny run, and the
``sim`` / ``bench`` commands."""

import contextlib
import csv
import dataclasses
import io
import json
import math
import shlex

import numpy as np
import pytest

from vib2move_drake import bench
from vib2move_drake.cli import main
from vib2move_drake.planner import PlannerParams, check_goal
from vib2move_drake.plates import get_plate
from vib2move_drake.scenario import load_scenario


def test_sampled_goals_are_the_papers_and_reproducible():
    scenario = load_scenario()
    trials = bench.make_trials(scenario, 4, seed=3)
    assert len(trials) == 24 and {t.plate_id for t in trials} == set(
        range(1, 7))
    params = scenario.planner
    for t in trials:
        start, goal = np.array(t.start), np.array(t.goal)
        assert math.hypot(*(goal[:2] - start[:2])) <= bench.GOAL_DISTANCE
        assert abs(goal[2] - start[2]) <= bench.GOAL_ANGLE
        check_goal(get_plate(t.plate_id), start, goal, params)   # accepted
    again = bench.make_trials(scenario, 4, seed=3)
    assert [t.goal for t in again] == [t.goal for t in trials]
    other = bench.make_trials(scenario, 4, seed=4)
    assert [t.goal for t in other] != [t.goal for t in trials]


def test_tiny_bench_writes_table_csv_json_and_figures(tmp_path):
    scenario = load_scenario()
    result = bench.run_bench(scenario, trials=2, seed=0,
                             engine=bench.Engine(workers=0),
                             progress=False, out_dir=tmp_path,
                             plate_ids=[2])
    table = result["table"]
    assert [row["plate"] for row in table] == [2, "avg"]
    rows = result["trials"]
    assert len(rows) == 2
    errors = [r["final_error_mm"] for r in rows]
    assert table[0]["rmse_position_mm"] == pytest.approx(
        math.sqrt(np.mean(np.square(errors))))
    assert table[0]["relative_error_pct"] == pytest.approx(
        100 * table[0]["rmse_position_mm"] / 120.0)
    with open(tmp_path / "trials.csv") as f:
        csv_rows = list(csv.DictReader(f))
    assert len(csv_rows) == 2
    for column in ("plate", "trial", "seed", "goal_x_mm", "goal_phi_deg",
                   "success", "final_error_mm", "final_error_deg", "pulses",
                   "sim_time_s", "reason"):
        assert column in csv_rows[0]
    data = json.loads((tmp_path / "trials.json").read_text())
    assert data["meta"]["paper"] == bench.PAPER_TABLE_II
    assert len(data["trials"]) == 2 and data["table"][-1]["plate"] == "avg"
    for name in ("fig10_errors.png", "fig12_path.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"


def test_model_bench_is_exact_on_an_ideal_plate_and_not_on_a_perturbed_one():
    scenario = load_scenario()
    perturbed = bench.model_bench(scenario, pulses=40, seed=1)
    scenario.station.plate.variation.enabled = False
    ideal = bench.model_bench(scenario, pulses=40, seed=1)
    assert ideal["rmse_position_mm"] == pytest.approx(0.0, abs=1e-9)
    assert ideal["rmse_orientation_deg"] == pytest.approx(0.0, abs=1e-9)
    assert perturbed["rmse_position_mm"] > 0.05
    assert perturbed["rmse_orientation_deg"] > 0.1
    # The camera (1 mm noise at both ends) dominates the position error.
    assert perturbed["camera_rmse_position_mm"] > 1.0


def test_sim_command_prints_json_and_exit_status(capsys):
    status = main(["sim", "--object", "1", "--goal", "10,30,17", "--seed",
                   "3", "--json"])
    out = json.loads(capsys.readouterr().out)
    # sim and run print one result type (vib2move_drake.run.RunResult).
    # (RunResult gains fields: these at least.)
    assert set(out) >= {"success", "final_error_mm", "final_error_deg",
                        "pulses", "sim_time_s", "stages", "reason",
                        "station", "scored_on", "log"}
    assert (out["station"], out["scored_on"], out["log"]) == (
        "sim", "true pose", None)
    assert status == (0 if out["success"] else 1)
    assert out["stages"][0]["stage"] == "centre"


def test_sim_command_refuses_a_bad_goal_before_moving(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["sim", "--object", "1", "--goal", "40,0,0"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "vib2move sim: error: goal 40.0,0.0 mm puts the 30 mm pad " \
           "10.0 mm over the edge of plate 1" in err


def test_bench_command_prints_the_model_table(capsys):
    assert main(["bench", "--model", "--trials", "20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["pulses"] == 20 and out["paper"] == bench.PAPER_TABLE_I


def test_rows_stream_out_and_resume_runs_only_the_missing_trials(tmp_path):
    scenario = load_scenario()
    scenario.robot.enabled = False
    kwargs = dict(trials=2, seed=5, progress=False, plate_ids=[3])
    first = bench.run_bench(scenario, out_dir=tmp_path, **kwargs)
    lines = (tmp_path / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 2 and first["ran"] == 2
    # Interrupted during the second trial's line: half a line is left.
    (tmp_path / "trials.jsonl").write_text(lines[0] + "\n" + lines[1][:40])
    with pytest.raises(ValueError, match="--resume finishes that bench"):
        bench.run_bench(scenario, out_dir=tmp_path, **kwargs)
    again = bench.run_bench(scenario, out_dir=tmp_path, resume=True,
                            **kwargs)
    assert again["ran"] == 1
    assert bench.comparable(again["trials"]) == bench.comparable(
        first["trials"])
    assert len((tmp_path / "trials.jsonl").read_text().splitlines()) == 2
    with open(tmp_path / "trials.csv") as f:
        assert len(list(csv.DictReader(f))) == 2
    # Nothing left to run; another scenario is refused.
    assert bench.run_bench(scenario, out_dir=tmp_path, resume=True,
                           **kwargs)["ran"] == 0
    scenario.planner.r_error = 0.004
    with pytest.raises(ValueError, match="another scenario"):
        bench.run_bench(scenario, out_dir=tmp_path, resume=True, **kwargs)


def test_rows_carry_every_run_result_field_and_the_cost():
    scenario = load_scenario()
    scenario.robot.enabled = False
    (trial,) = bench.make_trials(scenario, 1, seed=0, plate_ids=[1])
    row = bench.trial_row(bench.scenario_text(scenario), trial)
    assert {"success", "final_error_mm", "final_error_deg", "pulses",
            "sim_time_s", "stages", "reason", "station", "scored_on",
            "wall_time_s", "cpu_time_s"} <= set(row)
    json.dumps(row)     # a worker sends it back as JSON
    assert bench.expected_wall_time([{"cpu_time_s": c} for c in
                                     (4, 3, 2, 1)], 2) == 5


@pytest.mark.parametrize("argv, message", [
    (["--plates", ""], "--plates = ''; accepted are plate ids [1, 2, 3, 4, "
                       "5, 6]"),
    (["--plates", "7"], "--plates: plate 7 is out of range; accepted plate "
                        "ids are [1, 2, 3, 4, 5, 6]"),
    (["--trials", "0"], "--trials = 0 is out of range; accepted range is "
                        "[1, 100000]"),
    (["--workers", "-1"], "--workers = -1 is out of range; accepted range "
                          "is [0, 1024]"),
    (["--recycle", "-2"], "--recycle = -2 is out of range"),
    (["--seed", "-1"], "--seed = -1 is out of range"),
    (["--identify", "-1"], "--identify = -1 is out of range"),
    (["--scheduler", "localhost"], "--scheduler = 'localhost'; accepted "
                                   "form is tcp://HOST:PORT"),
    (["--resume"], "--resume needs --out DIR"),
    (["--identify", "2"], "--identify fits the model to the physics plant"),
    (["--trial", "1:0"], "--trial picks the trial of DIR/fig12_path.png: "
                         "it needs --out DIR"),
    (["--trial", "one", "--out", "x"], "--trial = 'one'; accepted form is "
                                       "PLATE:N"),
    (["--plates", "1", "--trials", "2", "--trial", "2:0", "--out", "x"],
     "--trial 2:0: the bench runs plates [1], trials 0 to 1 each"),
    (["--plates", "1", "--trials", "2", "--trial", "1:2", "--out", "x"],
     "--trial 1:2: the bench runs plates [1], trials 0 to 1 each"),
    (["--model", "--resume", "--out", "x"], "--resume applies to Table II"),
    (["--model", "--trial", "1:0", "--out", "x"],
     "--trial applies to Table II"),
    (["--model", "--recycle", "3"], "--recycle applies to Table II"),
    (["--model", "--robot"], "--robot applies to Table II"),
    (["--model", "--plates", "1"], "--plates: Table I of the limit-surface "
                                   "plate draws its pulses on all six"),
    (["--fit-pulses", "5"], "--fit-pulses applies to --model --plant "
                            "physics"),
    (["--model", "--fit-pulses", "5"], "--fit-pulses applies to --model "
                                       "--plant physics"),
])
def test_bench_command_refuses_bad_options_in_one_line(capsys, argv,
                                                       message):
    with pytest.raises(SystemExit) as exit_info:
        main(["bench", "--workers", "0", *argv] if "--workers" not in argv
             else ["bench", *argv])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("vib2move bench: error: " + message)


def test_a_planner_changed_per_plate_runs_goals_both_planners_accept():
    # (The paper's planner: its goal check turns on c and the speed.)
    scenario = bench.with_planner(load_scenario(), "paper")
    changes = {2: {"c": 1.0, "slide_speed_estimate": 0.01}}
    texts = bench.plate_scenarios(scenario, changes, [1, 2])
    assert load_scenario(data=texts[1]).planner.model.c == 0.6
    changed = load_scenario(data=texts[2]).planner
    assert (changed.model.c, changed.slide_speed_estimate) == (1.0, 0.01)
    trials = bench.make_trials(scenario, 6, seed=1, plate_ids=[1, 2],
                               goal_planners=changes)
    plain = bench.make_trials(scenario, 6, seed=1, plate_ids=[1, 2])
    assert [t.goal for t in trials[:6]] == [t.goal for t in plain[:6]]
    assert [t.goal for t in trials[6:]] != [t.goal for t in plain[6:]]
    for t in trials[6:]:
        for params in (scenario.planner, changed):
            check_goal(get_plate(2), np.array(t.start), np.array(t.goal),
                       params)


def test_each_rows_command_reruns_its_trial_and_fig12_is_the_chosen_one(
        tmp_path, capsys):
    assert main(["bench", "--plates", "1", "--trials", "2", "--workers",
                 "0", "--out", str(tmp_path), "--trial", "1:1",
                 "--json"]) == 0
    files = json.loads(capsys.readouterr().out)["files"]
    with open(tmp_path / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    jsonl = [json.loads(line) for line in
             (tmp_path / "trials.jsonl").read_text().splitlines()]
    data = json.loads((tmp_path / "trials.json").read_text())
    for row, streamed, kept in zip(rows, jsonl, data["trials"]):
        assert row["command"].startswith("vib2move sim --no-robot "
                                         "--object 1 --start ")
        assert row["command"] == streamed["command"] == kept["command"]
    # The Fig. 12 trial (1:1) was recorded; the other not.
    assert "_path" in jsonl[1] and "_path" not in jsonl[0]
    assert open(files["fig12"], "rb").read(4) == b"\x89PNG"
    argv = shlex.split(rows[1]["command"])
    assert argv[:2] == ["vib2move", "sim"]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        main(argv[1:] + ["--json"])
    rerun = json.loads(out.getvalue())
    assert rerun["final_error_mm"] == float(rows[1]["final_error_mm"])
    assert rerun["pulses"] == int(rows[1]["pulses"])


def test_every_trials_command_line_parses_back_to_its_poses():
    # mm and degrees on the command line: a trial keeps the pose its text
    # parses to, so the command reruns it bit for bit.
    from vib2move_drake.cli.parsing import pose_mm_deg
    scenario = load_scenario()
    for goals in ("bench", "anywhere"):
        for trial in bench.make_trials(scenario, 20, 3, [1, 5],
                                       goals=goals):
            argv = shlex.split(bench.trial_command(trial))
            start = pose_mm_deg(argv[argv.index("--start") + 1])
            goal = pose_mm_deg(argv[argv.index("--goal") + 1])
            assert (list(start), list(goal)) == (trial.start, trial.goal)


def test_a_changed_scenario_is_in_the_command(tmp_path):
    scenario = load_scenario()
    scenario.robot.enabled = False
    scenario.planner.r_error = 0.004
    result = bench.run_bench(scenario, trials=1, seed=2, plate_ids=[2],
                             progress=False)
    (row,) = result["trials"]
    argv = shlex.split(row["command"])
    assert argv[2] == "--scenario-text"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        main(argv[1:] + ["--json"])
    assert json.loads(out.getvalue())["final_error_mm"] == \
        row["final_error_mm"]


def test_bench_model_out_writes_the_table_i_csv_and_figure(tmp_path,
                                                         capsys):
    assert main(["bench", "--model", "--trials", "20", "--workers", "0",
                 "--out", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    with open(tmp_path / "table_i_pulses.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 20 == out["pulses"]
    for column in ("pulse", "plate", "predicted_displacement_mm",
                   "observed_displacement_mm", "predicted_rotation_deg",
                   "observed_rotation_deg", "error_mm", "error_deg"):
        assert column in rows[0]
    errors = [float(r["error_mm"]) for r in rows]
    assert out["rmse_position_mm"] == pytest.approx(
        math.sqrt(np.mean(np.square(errors))))
    # The model's error is the difference of its and the plate's motion.
    r = rows[0]
    assert float(r["error_mm"]) == pytest.approx(math.hypot(
        float(r["predicted_dx_mm"]) - float(r["observed_dx_mm"]),
        float(r["predicted_dy_mm"]) - float(r["observed_dy_mm"])))
    assert (tmp_path / "table_i.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((tmp_path / "table_i.json").read_text())[
        "pulses"] == 20


def test_goals_anywhere_keep_the_pad_on_the_plate_and_angles_within_60_deg():
    from vib2move_drake.controller import check_goal as check_either
    scenario = load_scenario()
    precise = bench.with_planner(scenario, "precise").planner
    trials = bench.make_trials(scenario, 5, seed=3, goals="anywhere",
                               also=[precise])
    assert len(trials) == 30
    pad = scenario.planner.model.pad_radius
    far = 0
    for t in trials:
        plate = get_plate(t.plate_id)
        start, goal = np.array(t.start), np.array(t.goal)
        for q in (start, goal):
            assert abs(q[0]) <= plate.width / 2 - pad
            assert abs(q[1]) <= plate.height / 2 - pad
        assert abs(start[2]) <= math.radians(60.0)
        assert abs(goal[2] - start[2]) <= math.radians(60.0)
        for params in (scenario.planner, precise):     # both accept it
            check_either(plate, start, goal, params)
        far += math.hypot(*(goal[:2] - start[:2])) > bench.GOAL_DISTANCE
    assert far > 0      # not the paper's goals
    # Deterministic per (seed, plate): the same alone or with the others.
    again = bench.make_trials(scenario, 5, seed=3, plate_ids=[4],
                              goals="anywhere", also=[precise])
    assert [dataclasses.asdict(t) for t in again] == [
        dataclasses.asdict(t) for t in trials if t.plate_id == 4]
    other = bench.make_trials(scenario, 5, seed=4, goals="anywhere",
                              also=[precise])
    assert [t.goal for t in other] != [t.goal for t in trials]
    from vib2move_drake.cli import bench as bench_command
    assert bench_command.GOALS == tuple(bench.GOAL_SAMPLERS)
    # The default goals are the paper's, as before.
    assert [t.goal for t in bench.make_trials(scenario, 2, seed=3,
                                              goals="bench")] == [
        t.goal for t in bench.make_trials(scenario, 2, seed=3)]


def test_planners_run_the_same_trials_side_by_side(tmp_path, capsys):
    argv = ["bench", "--planners", "paper,precise", "--plates", "1",
            "--trials", "1", "--workers", "0", "--out", str(tmp_path)]
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["planner"] for r in out["summary"]] == ["paper", "precise"]
    assert out["paper"] == bench.PAPER_TABLE_II
    data = {name: json.loads((tmp_path / name / "trials.json").read_text())
            for name in ("paper", "precise")}
    inputs = ("plate", "trial", "seed", "start_x_mm", "start_y_mm",
              "start_phi_deg", "goal_x_mm", "goal_y_mm", "goal_phi_deg",
              "discarded_goals")
    (paper,), (precise,) = (data[n]["trials"] for n in ("paper", "precise"))
    assert {k: paper[k] for k in inputs} == {k: precise[k] for k in inputs}
    assert (paper["planner"], precise["planner"]) == ("paper", "precise")
    # The goal suits both planners.
    scenario = load_scenario()
    start = [precise["start_x_mm"] / 1e3, precise["start_y_mm"] / 1e3,
             math.radians(precise["start_phi_deg"])]
    goal = [precise["goal_x_mm"] / 1e3, precise["goal_y_mm"] / 1e3,
            math.radians(precise["goal_phi_deg"])]
    (trial,) = bench.make_trials(scenario, 1, 0, [1], also=[
        bench.with_planner(scenario, "precise").planner])
    assert trial.start == pytest.approx(start) and trial.goal == \
        pytest.approx(goal)
    # The summary is each planner's Table II average.
    with open(tmp_path / "planners.csv") as f:
        csv_rows = list(csv.DictReader(f))
    saved = json.loads((tmp_path / "planners.json").read_text())["summary"]
    assert saved == out["summary"]
    for row, csv_row in zip(out["summary"], csv_rows):
        name = row["planner"]
        average = out["planners"][name]["table"][-1]
        assert average == data[name]["table"][-1]
        for key in bench.SUMMARY_FIELDS:
            assert row[key] == average[key] == float(csv_row[key])
    assert precise["sim_time_s"] == out["summary"][1]["mean_sim_time_s"]
    # The precise row's command reruns it (the scenario swapped planner).
    rerun = io.StringIO()
    with contextlib.redirect_stdout(rerun):
        main(shlex.split(precise["command"])[1:] + ["--json"])
    assert json.loads(rerun.getvalue())["final_error_mm"] == \
        precise["final_error_mm"]
    # --resume works per planner: nothing left to run; the text output.
    assert main([*argv, "--resume"]) == 0
    text = capsys.readouterr().out
    assert text.count("0 trials run, 1 resumed") == 2
    assert "== planner precise (!PrecisePlannerParams)" in text
    assert "Planners side by side" in text
    assert text.count("RMSE position 5.91 mm, orientation 1.21 deg") == 3
    # Goals checked with another set of planners are another bench.
    with pytest.raises(SystemExit):
        main(["bench", "--planners", "paper", "--plates", "1", "--trials",
              "1", "--workers", "0", "--out", str(tmp_path), "--resume"])
    assert "another set of planners checking the goals" in \
        capsys.readouterr().err


def test_bench_goals_anywhere_runs_the_anywhere_trials(tmp_path):
    scenario = bench.with_planner(load_scenario(), "paper")
    scenario.robot.enabled = False
    result = bench.run_planners(scenario, ["paper"], trials=1, seed=2,
                                plate_ids=[3], progress=False,
                                goals="anywhere", out_dir=tmp_path)
    (row,) = result["planners"]["paper"]["trials"]
    (trial,) = bench.make_trials(scenario, 1, 2, [3], goals="anywhere")
    assert (row["seed"], row["goal_x_mm"], row["planner"]) == (
        trial.seed, trial.goal[0] * 1e3, "paper")
    assert json.loads((tmp_path / "paper" / "bench_meta.json").read_text())[
        "goals"] == "anywhere"
    with pytest.raises(ValueError, match="another goal sampler"):
        bench.run_bench(scenario, trials=1, seed=2, plate_ids=[3],
                        progress=False, out_dir=tmp_path / "paper",
                        resume=True)


def test_compared_planners_give_the_other_planner_its_own_settings():
    # E.g. the precise planner believing the load-proportional model on
    # the physics plant, the paper's keeping its limit surface at the
    # speed fitted for that.
    scenario = load_scenario("sim_physics", text=(
        "{planner: !PrecisePlannerParams {slide_speed_estimate: 0.010, "
        "model: {c: 0.9, modified: false, norm_length: 1.0e-6}}, "
        "compared_planners: {paper: !PlannerParams "
        "{slide_speed_estimate: 0.0168}}}"))
    paper = bench.with_planner(scenario, "paper").planner
    precise = bench.with_planner(scenario, "precise").planner
    assert type(paper).__name__ == "PlannerParams"
    assert paper.slide_speed_estimate == 0.0168
    assert paper.model.modified and paper.model.c == 0.6
    assert precise.slide_speed_estimate == 0.010
    assert not precise.model.modified and precise.model.c == 0.9
    # Without an entry: that type's defaults at the scenario's speed.
    del scenario.compared_planners["paper"]
    plain = bench.with_planner(scenario, "paper").planner
    assert plain.slide_speed_estimate == 0.010

"""The paper's experiments in simulation: Table II (closed-loop
reconfiguration on the six plates) and Table I (the model's single-pulse
error against the perturbed plate).

Table II: per plate, ``trials`` reconfigurations.  Starts: the finger
anywhere on the plate with the pad fully on it, the relative angle uniform
in +-``START_ANGLE``; goals sampled as the paper did: within 50 mm and
+-60 deg of the start, discarding goals the planner refuses
(:func:`vib2move_drake.planner.check_goal`: a gripper angle outside the
range, the pad off the plate, no lever arm).  Every trial has its own seed
(plate variation, step noise, camera noise) derived from the bench seed.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
import math
import multiprocessing
import time
from pathlib import Path

import numpy as np

from vib2move_drake import limit_surface
from vib2move_drake.planner import PlannerParams, check_goal
from vib2move_drake.plates import PlateSpec, load_plates
from vib2move_drake.run import run_reconfiguration
from vib2move_drake.se2 import wrap_angle
from vib2move_drake.sim_station import LimitSurfacePlate, sample_variation

#: Goals lie within this distance (m) and angle (rad) of the start (paper).
GOAL_DISTANCE = 0.05
GOAL_ANGLE = math.radians(60.0)
#: Start relative angles are uniform in +- this, rad.
START_ANGLE = math.radians(30.0)
#: The paper's Table II average and Table I figures (mm, degrees).
PAPER_TABLE_II = {"rmse_position_mm": 5.91, "rmse_orientation_deg": 1.21}
PAPER_TABLE_I = {"rmse_position_mm": 1.849, "rmse_orientation_deg": 2.189,
                 "pulses": 1564}


def sample_trial(plate: PlateSpec, rng: np.random.Generator,
                 params: PlannerParams, max_tries: int = 10000):
    """A (start, goal, discarded) triple: relative poses q_r (m, m, rad) that
    the planner accepts, and how many sampled goals were discarded."""
    pad = params.model.pad_radius
    hx, hy = plate.width / 2 - pad, plate.height / 2 - pad
    discarded = 0
    for _ in range(max_tries):
        start = np.array([rng.uniform(-hx, hx), rng.uniform(-hy, hy),
                          rng.uniform(-START_ANGLE, START_ANGLE)])
        radius = GOAL_DISTANCE * math.sqrt(rng.uniform())
        bearing = rng.uniform(-math.pi, math.pi)
        goal = start + [radius * math.cos(bearing),
                        radius * math.sin(bearing),
                        rng.uniform(-GOAL_ANGLE, GOAL_ANGLE)]
        try:
            check_goal(plate, start, goal, params)
        except ValueError:
            discarded += 1
            continue
        return start, goal, discarded
    raise RuntimeError(f"no acceptable goal for plate {plate.id} in "
                       f"{max_tries} samples")


@dataclasses.dataclass
class Trial:
    """One bench trial's inputs."""
    plate_id: int
    trial: int
    seed: int
    start: list
    goal: list
    discarded: int


def make_trials(scenario, trials: int, seed: int, plate_ids=None
                ) -> list[Trial]:
    """The bench's trials, reproducible from ``seed``."""
    params = scenario.planner.validate()
    plates = load_plates()
    out = []
    for plate_id in plate_ids or sorted(plates):
        rng = np.random.default_rng([seed, plate_id])
        for i in range(trials):
            start, goal, discarded = sample_trial(plates[plate_id], rng,
                                                  params)
            out.append(Trial(plate_id, i, int(rng.integers(2 ** 31)),
                             start.tolist(), goal.tolist(), discarded))
    return out


def _scenario_for(scenario, trial: Trial):
    s = copy.deepcopy(scenario)
    s.seed = trial.seed
    s.task.object_id = trial.plate_id
    s.task.start = list(trial.start)
    s.task.goal = list(trial.goal)
    return s


def run_trial(args) -> dict:
    """Runs one trial; returns its CSV/JSON row (mm, degrees, s)."""
    scenario, trial, record_path = args
    result = run_reconfiguration(_scenario_for(scenario, trial),
                                 record_path=record_path)
    row = {"plate": trial.plate_id, "trial": trial.trial,
           "seed": trial.seed,
           "start_x_mm": trial.start[0] * 1e3,
           "start_y_mm": trial.start[1] * 1e3,
           "start_phi_deg": math.degrees(trial.start[2]),
           "goal_x_mm": trial.goal[0] * 1e3,
           "goal_y_mm": trial.goal[1] * 1e3,
           "goal_phi_deg": math.degrees(trial.goal[2]),
           "success": result.success,
           "final_error_mm": result.final_error_mm,
           "final_error_deg": result.final_error_deg,
           "pulses": result.pulses, "sim_time_s": result.sim_time_s,
           "wall_time_s": result.wall_time_s, "reason": result.reason,
           "discarded_goals": trial.discarded}
    if record_path:
        row["_path"] = result.path.tolist()
        row["_stages"] = result.stages
    return row


def run_trials(scenario, trials: list[Trial], *, processes: int = 2,
               progress: bool = True, record_first: bool = False
               ) -> list[dict]:
    """Runs ``trials`` on ``processes`` worker processes (tqdm progress
    bar); rows in trial order.  ``record_first`` keeps the first trial's
    path (for Fig. 12)."""
    jobs = [(scenario, t, record_first and i == 0)
            for i, t in enumerate(trials)]
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(jobs), unit="trial", desc="bench")
    rows = [None] * len(jobs)
    if processes <= 1:
        for i, job in enumerate(jobs):
            rows[i] = run_trial(job)
            if bar:
                bar.update()
    else:
        context = multiprocessing.get_context("spawn")
        with context.Pool(processes) as pool:
            for i, row in enumerate(pool.imap(run_trial, jobs)):
                rows[i] = row
                if bar:
                    bar.update()
    if bar:
        bar.close()
    return rows


def is_ideal(scenario) -> bool:
    """The simulated plate is exactly the planner's model (a limit-surface
    plate with its variation off)."""
    plate = scenario.simulated_plate
    return isinstance(plate, LimitSurfacePlate) and not \
        plate.variation.enabled


def rmse(values) -> float:
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values ** 2))) if values.size else math.nan


def table_ii(rows: list[dict]) -> list[dict]:
    """Per plate and average: RMSE position (mm), relative error (% of the
    plate's longest side), RMSE orientation (deg), success rate, mean
    pulses.  Errors over all trials (failed ones included)."""
    plates = load_plates()
    table = []
    for plate_id in sorted({r["plate"] for r in rows}):
        mine = [r for r in rows if r["plate"] == plate_id]
        pos = rmse([r["final_error_mm"] for r in mine])
        table.append({
            "plate": plate_id, "name": plates[plate_id].name,
            "trials": len(mine),
            "rmse_position_mm": pos,
            "relative_error_pct": 100.0 * pos / (
                plates[plate_id].longest_side * 1e3),
            "rmse_orientation_deg": rmse([r["final_error_deg"]
                                          for r in mine]),
            "success_rate": float(np.mean([r["success"] for r in mine])),
            "mean_pulses": float(np.mean([r["pulses"] for r in mine]))})
    if table:
        keys = ("rmse_position_mm", "relative_error_pct",
                "rmse_orientation_deg", "success_rate", "mean_pulses")
        average = {"plate": "avg", "name": "average",
                   "trials": sum(t["trials"] for t in table)}
        average.update({k: float(np.mean([t[k] for t in table]))
                        for k in keys})
        table.append(average)
    return table


def format_table_ii(table: list[dict], ideal: bool) -> str:
    lines = [f"Table II in simulation ({'ideal plates' if ideal else 'plates differ from the model'}):",
             f"{'plate':>5} {'name':<16} {'n':>3} {'RMSE pos mm':>11} "
             f"{'rel %':>6} {'RMSE ori deg':>12} {'success':>7} "
             f"{'pulses':>6}"]
    for t in table:
        lines.append(
            f"{t['plate']!s:>5} {t['name']:<16} {t['trials']:>3} "
            f"{t['rmse_position_mm']:>11.2f} {t['relative_error_pct']:>6.2f} "
            f"{t['rmse_orientation_deg']:>12.2f} "
            f"{100 * t['success_rate']:>6.0f}% {t['mean_pulses']:>6.1f}")
    lines.append(f"paper (Table II average): RMSE position "
                 f"{PAPER_TABLE_II['rmse_position_mm']} mm, orientation "
                 f"{PAPER_TABLE_II['rmse_orientation_deg']} deg")
    return "\n".join(lines)


def write_outputs(rows: list[dict], table: list[dict], out_dir, *,
                  meta: dict) -> dict:
    """Writes trials.csv, trials.json (with the table and ``meta``),
    fig10_errors.png and, when a path was recorded, fig12_path.png into
    ``out_dir``; returns {name: path}."""
    from vib2move_drake.plotting import (plot_error_distribution,
                                         plot_stage_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    public = [{k: v for k, v in r.items() if not k.startswith("_")}
              for r in rows]
    files = {"csv": out / "trials.csv", "json": out / "trials.json",
             "fig10": out / "fig10_errors.png"}
    with open(files["csv"], "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(public[0]))
        writer.writeheader()
        writer.writerows(public)
    with open(files["json"], "w") as f:
        json.dump({"meta": meta, "table": table, "trials": public}, f,
                  indent=1)
    plot_error_distribution(public, files["fig10"])
    recorded = [r for r in rows if "_path" in r]
    if recorded:
        r = recorded[0]
        files["fig12"] = out / "fig12_path.png"
        goal = np.array([r["goal_x_mm"] / 1e3, r["goal_y_mm"] / 1e3,
                         math.radians(r["goal_phi_deg"])])
        plot_stage_path(np.asarray(r["_path"]), load_plates()[r["plate"]],
                        goal, files["fig12"],
                        title=f"plate {r['plate']}, trial {r['trial']}")
    return {k: str(v) for k, v in files.items()}


def run_bench(scenario, *, trials: int = 10, seed: int = 0,
              processes: int = 2, progress: bool = True, out_dir=None,
              plate_ids=None) -> dict:
    """Table II in simulation.  Returns {"table", "trials", "files",
    "wall_time_s"}."""
    wall = time.perf_counter()
    plan = make_trials(scenario, trials, seed, plate_ids)
    rows = run_trials(scenario, plan, processes=processes,
                      progress=progress, record_first=out_dir is not None)
    table = table_ii(rows)
    wall = time.perf_counter() - wall
    files = {}
    if out_dir is not None:
        files = write_outputs(rows, table, out_dir, meta={
            "seed": seed, "trials_per_plate": trials,
            "ideal": is_ideal(scenario),
            "processes": processes, "wall_time_s": wall,
            "paper": PAPER_TABLE_II})
    return {"table": table,
            "trials": [{k: v for k, v in r.items() if not k.startswith("_")}
                       for r in rows],
            "files": files, "wall_time_s": wall}


# --- Table I: the model's single-pulse error --------------------------------

def model_bench(scenario, *, pulses: int = PAPER_TABLE_I["pulses"],
                seed: int = 0, with_camera: bool = True) -> dict:
    """Table I in simulation: single pulses from random poses.

    Each pulse starts from a random finger pose on a random plate of the
    six (pad on the plate, relative angle in +-60 deg) at a random gripper
    angle in the range; the planner's model (``scenario.model``) predicts
    the pulse, the perturbed plate (a PlateVariation sampled per pulse, as
    in the closed loop, with step noise) makes it.  Returns the RMSE of the
    finger's position in the plate (mm) and of the relative angle (deg),
    model vs true plate, and -- ``with_camera`` -- vs the camera's
    measurement of the true plate (noise on both ends of the pulse).
    """
    params = scenario.planner.validate()
    model = params.model
    plate_config = scenario.simulated_plate
    if not isinstance(plate_config, LimitSurfacePlate):
        raise ValueError("Table I against the limit-surface plate needs a "
                         "station with a LimitSurfacePlate")
    plates = load_plates()
    ids = sorted(plates)
    rng = np.random.default_rng([seed, 1])
    steps = int(round(params.pulse_duration / plate_config.update_period))
    delta = plate_config.slide_speed * plate_config.update_period
    pos_err, ang_err, cam_pos, cam_ang = [], [], [], []
    sensor = scenario.station.camera
    for i in range(pulses):
        plate = plates[ids[int(rng.integers(len(ids)))]]
        pad = model.pad_radius
        hx, hy = plate.width / 2 - pad, plate.height / 2 - pad
        q = np.array([rng.uniform(-hx, hx), rng.uniform(-hy, hy),
                      rng.uniform(-GOAL_ANGLE, GOAL_ANGLE)])
        theta = rng.uniform(params.angle_min, params.angle_max)
        variation = sample_variation(plate_config.variation,
                                     int(rng.integers(2 ** 31)),
                                     plate.anisotropy)
        truth = variation.apply(model)
        factors = variation.step_factors(steps)
        predicted = limit_surface.predict_path(q, theta, model, delta,
                                               steps)[-1]
        actual = q.copy()
        for k in range(steps):
            actual = limit_surface.step(actual, theta, truth,
                                        delta * factors[k])
        pos_err.append(math.hypot(*(predicted[:2] - actual[:2])))
        ang_err.append(float(wrap_angle(predicted[2] - actual[2])))
        if with_camera:
            # The camera sees q_o; q_r follows from it and the known q_e.
            q_e = np.array([0.0, 0.0, theta])
            noise = rng.standard_normal((2, 3)) * [
                sensor.position_noise, sensor.position_noise,
                sensor.angle_noise]
            seen_start = limit_surface.finger_in_object(
                q_e, limit_surface.object_pose(q_e, q) + noise[0])
            seen_end = limit_surface.finger_in_object(
                q_e, limit_surface.object_pose(q_e, actual) + noise[1])
            # The model is run from the measured start, as on the robot.
            predicted_seen = limit_surface.predict_path(
                seen_start, theta, model, delta, steps)[-1]
            cam_pos.append(math.hypot(*(predicted_seen[:2] - seen_end[:2])))
            cam_ang.append(float(wrap_angle(predicted_seen[2]
                                            - seen_end[2])))
    out = {"pulses": pulses, "pulse_duration_s":
           scenario.planner.pulse_duration,
           "ideal": is_ideal(scenario),
           "rmse_position_mm": rmse(pos_err) * 1e3,
           "rmse_orientation_deg": math.degrees(rmse(ang_err)),
           "paper": PAPER_TABLE_I}
    if with_camera:
        out["camera_rmse_position_mm"] = rmse(cam_pos) * 1e3
        out["camera_rmse_orientation_deg"] = math.degrees(rmse(cam_ang))
    return out

"""A tuning tool for the planners: each planner on the goals it accepts
itself (the bench's Table II sampler or goals anywhere, ``bench.make_trials``),
with the correlated camera error on (``--camera``: which of the camera's
errors to keep), precise-planner fields set from the command line
(``--set``), single trials (``--only``) and the bad runs' stages and final
error along / across the goal's ray (``--verbose``).
The comparison on the same trials for both is ``vib2move bench --planners
paper,precise``.

    .venv/bin/python examples/benchmark_planners.py [--ideal] \
        [--goals bench|anywhere] [--trials 10] [--plates 1,2,3,4,5,6] \
        [--planners precise,paper] [--plant limit_surface|physics] \
        [--camera both|white|bias|none] \
        [--processes 2] [--json out.json (tables and rows)] [--set FIELD=VALUE ...]

Prints per planner and plate: RMSE position (mm) and orientation (deg),
the share of runs within 3 mm and 1 deg, the success rate, mean pulses,
mean simulated time (s), and the mean turn (deg) left where stages 2 and 3
begin (``left2``, ``left3``; true pose).  "anywhere": start anywhere
with the pad on the plate, start angle uniform in +-60 deg, goal point
anywhere with the pad on the plate, goal angle within +-60 deg of the
start's, goals the planner refuses discarded (counted).
"""

import argparse
import json
import math

import numpy as np

from vib2move_drake import bench
from vib2move_drake.physics import PhysicsPlantParams
from vib2move_drake.planner import Stage
from vib2move_drake.run import run_reconfiguration
from vib2move_drake.scenario import dump_scenario, load_scenario
from vib2move_drake.se2 import wrap_angle


def _run(job):
    text, trial = job
    scenario = load_scenario(data=text)
    scenario.seed = trial.seed
    scenario.task.object_id = trial.plate_id
    scenario.task.start = list(trial.start)
    scenario.task.goal = list(trial.goal)
    result = run_reconfiguration(scenario, record_path=True)
    return {"plate": trial.plate_id, "trial": trial.trial,
            "start_phi_deg": math.degrees(trial.start[2]),
            "goal_x_mm": trial.goal[0] * 1e3,
            "goal_y_mm": trial.goal[1] * 1e3,
            "goal_phi_deg": math.degrees(trial.goal[2]),
            "success": result.success,
            "final_error_mm": result.final_error_mm,
            "final_error_deg": result.final_error_deg,
            "pulses": result.pulses, "sim_time_s": result.sim_time_s,
            "reason": result.reason, "discarded_goals": trial.discarded,
            "stages": [(s["stage"], round(s["t_s"], 1), s["pulses"])
                       for s in result.stages],
            "final_q_mm_deg": _final(result, trial.goal),
            "left_deg": _left(result.path, trial.goal)}


def _left(path, goal):
    """|phi_g - phi| (deg) of the true pose where stages 2 and 3 begin
    (nan for a stage not reached): how much turn each stage inherits."""
    left = []
    for stage in (Stage.GOAL, Stage.ORIENTATION):
        rows = path[path[:, 4] == stage] if path is not None else ()
        left.append(round(abs(math.degrees(float(wrap_angle(
            goal[2] - rows[0, 3])))), 2) if len(rows) else math.nan)
    return left


def _final(result, goal):
    """The final finger pose minus the goal's, along and across the goal's
    ray (mm) and in angle (deg), or ()."""
    q = result.final_finger_in_object
    if len(q) != 3:
        return ()
    length = max(math.hypot(goal[0], goal[1]), 1e-9)
    ux, uy = goal[0] / length, goal[1] / length
    dx, dy = q[0] - goal[0], q[1] - goal[1]
    return (round((dx * ux + dy * uy) * 1e3, 2),
            round((-dx * uy + dy * ux) * 1e3, 2),
            round(math.degrees(q[2] - goal[2]), 2))


def run_trials(scenario, trials, processes):
    """bench.run_trial on each trial; the scenario travels as YAML."""
    import multiprocessing
    text = dump_scenario(scenario)
    jobs = [(text, t) for t in trials]
    if processes <= 1:
        return [_run(j) for j in jobs]
    with multiprocessing.get_context("spawn").Pool(processes) as pool:
        return list(pool.imap(_run, jobs))


def summarise(rows):
    pos = np.array([r["final_error_mm"] for r in rows])
    ang = np.array([r["final_error_deg"] for r in rows])
    return {"n": len(rows),
            "rmse_mm": float(np.sqrt(np.mean(pos ** 2))),
            "rmse_deg": float(np.sqrt(np.mean(ang ** 2))),
            "within_3mm_1deg": float(np.mean((pos <= 3.0) & (np.abs(ang)
                                                              <= 1.0))),
            "success": float(np.mean([r["success"] for r in rows])),
            "pulses": float(np.mean([r["pulses"] for r in rows])),
            "sim_time_s": float(np.mean([r["sim_time_s"] for r in rows])),
            "max_mm": float(pos.max()), "max_deg": float(np.abs(ang).max()),
            "left2_deg": float(np.nanmean([r["left_deg"][0] for r in rows])),
            "left3_deg": float(np.nanmean([r["left_deg"][1] for r in rows])),
            "discarded": int(sum(r["discarded_goals"] for r in rows))}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--ideal", action="store_true")
    parser.add_argument("--goals", choices=("bench", "anywhere"),
                        default="bench")
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plates", default="1,2,3,4,5,6")
    parser.add_argument("--planners", default="precise,paper")
    parser.add_argument("--plant", default="limit_surface",
                        choices=("limit_surface", "physics"))
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--json", default=None)
    parser.add_argument("--camera", default="both",
                        choices=("both", "white", "bias", "none"),
                        help="the simulated camera's errors kept: white "
                        "noise, the correlated bias, both or none")
    parser.add_argument("--verbose", action="store_true")
    parser.add_argument("--only", default="",
                        help="run only these trials: plate:trial,...")
    parser.add_argument("--set", action="append", default=[],
                        metavar="FIELD=VALUE",
                        help="set a precise-planner field (repeatable)")
    args = parser.parse_args()
    plate_ids = [int(v) for v in args.plates.split(",")]
    report = {}
    for name in args.planners.split(","):
        scenario = bench.with_planner(load_scenario(
            "sim_physics" if args.plant == "physics" else "sim"), name)
        if name == "precise":
            for item in args.set:
                field, value = item.split("=", 1)
                old = getattr(scenario.planner, field)
                setattr(scenario.planner, field, type(old)(
                    value.lower() in ("1", "true") if isinstance(old, bool)
                    else float(value)))
        scenario.robot.enabled = False
        if args.plant == "physics" and not isinstance(
                scenario.station.plate, PhysicsPlantParams):
            scenario.station.plate = PhysicsPlantParams()
        if args.ideal:
            scenario.station.plate.variation.enabled = False
        camera = scenario.station.camera
        if args.camera in ("bias", "none"):
            camera.position_noise = camera.angle_noise = 0.0
        if args.camera in ("white", "none"):
            camera.bias_position = camera.bias_angle = 0.0
        trials = bench.make_trials(scenario, args.trials, args.seed,
                                   plate_ids, goals=args.goals)
        if args.only:
            keep = {tuple(int(v) for v in item.split(":"))
                    for item in args.only.split(",")}
            trials = [t for t in trials if (t.plate_id, t.trial) in keep]
        rows = run_trials(scenario, trials, args.processes)
        plate_ids = [p for p in plate_ids if any(r["plate"] == p
                                                 for r in rows)]
        table = {pid: summarise([r for r in rows if r["plate"] == pid])
                 for pid in plate_ids}
        table["all"] = summarise(rows)
        report[name] = {"table": table, "rows": rows}
        print(f"== {name} ({args.goals} goals, "
              f"{'ideal' if args.ideal else 'plates differ'}, "
              f"{args.plant})")
        print(f"{'plate':>5} {'n':>3} {'mm':>6} {'deg':>6} {'in3/1':>6} "
              f"{'succ':>5} {'pulses':>6} {'sim s':>6} {'max mm':>6} "
              f"{'maxdeg':>6} {'disc':>5} {'left2':>5} {'left3':>5}")
        for key, t in table.items():
            print(f"{key!s:>5} {t['n']:>3} {t['rmse_mm']:6.2f} "
                  f"{t['rmse_deg']:6.2f} {100*t['within_3mm_1deg']:5.0f}% "
                  f"{100*t['success']:4.0f}% {t['pulses']:6.1f} "
                  f"{t['sim_time_s']:6.1f} {t['max_mm']:6.2f} "
                  f"{t['max_deg']:6.2f} {t['discarded']:>5} "
                  f"{t['left2_deg']:5.1f} {t['left3_deg']:5.1f}")
        if args.verbose:
            for r in rows:
                if (not r["success"] or r["final_error_mm"] > 2
                        or abs(r["final_error_deg"]) > 0.7):
                    print("  bad:", r["plate"], r["trial"],
                          f"{r['final_error_mm']:.2f} mm "
                          f"{r['final_error_deg']:.2f} deg",
                          r["goal_x_mm"], r["goal_y_mm"],
                          r["goal_phi_deg"] - r["start_phi_deg"],
                          r["reason"])
                    print("     stages (stage, t s, pulses):", r["stages"],
                          "final - goal (along, across mm; deg):",
                          r["final_q_mm_deg"])
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1, default=str)


if __name__ == "__main__":
    main()

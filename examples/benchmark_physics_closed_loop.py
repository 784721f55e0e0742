"""The closed loop on the physics plant beside the limit-surface plant.

Same goals, starts and seeds (vib2move_drake.bench.make_trials, as in
`vib2move bench`), same planner, controller and camera; only the simulated
plate differs:
  physics   the PhysicsPlate (systems/sim_physics.yaml),
  LS        the limit-surface slider perturbed as in sim.yaml,
  LS ideal  the limit-surface slider exactly the planner's model,
both LS plates sliding at the planner's estimate (the speed fitted on the
physics plant).  Prints final errors (mm, degrees), success, pulses, and the
physics plant's cost (simulated s per wall s).  The planar gripper drives
the plate directly (no iiwa) unless --robot.

    .venv/bin/python examples/benchmark_physics_closed_loop.py [--goals 1]

The physics runs are slow (~0.05-0.1 simulated s per wall s): 1 goal per
plate (6 runs, time budget 30 s) takes about 10-15 minutes on 2 cores.
"""

import argparse
import copy
import math
import time

import numpy as np

from vib2move_drake import bench
from vib2move_drake.physics import PhysicsPlantParams
from vib2move_drake.resources import systems_dir
from vib2move_drake.scenario import load_scenario
from vib2move_drake.sim_station import LimitSurfacePlate


def variants(scenario_file, time_budget, robot):
    """The three scenarios {name: Scenario} compared."""
    physics = load_scenario(scenario_file)
    physics.planner.time_budget = time_budget
    physics.robot.enabled = robot
    if not isinstance(physics.station.plate, PhysicsPlantParams):
        physics.station.plate = PhysicsPlantParams()
    perturbed = copy.deepcopy(physics)
    perturbed.station.plate = LimitSurfacePlate(
        slide_speed=physics.planner.slide_speed_estimate)
    ideal = copy.deepcopy(perturbed)
    ideal.station.plate.variation.enabled = False
    return {"physics": physics, "LS": perturbed, "LS ideal": ideal}


def memory(episodes, recycle, physics_episodes=4):
    """Resident memory (MB) of the process running the episodes: in one
    process, and through the bench with its child recycled."""
    import psutil
    process = psutil.Process()
    for name, count in (("sim", episodes), ("sim_physics",
                                            physics_episodes)):
        if not count:
            continue
        scenario = load_scenario(name)
        scenario.robot.enabled = False
        if name == "sim_physics":
            scenario.planner.time_budget = 3.0
        trials = bench.make_trials(scenario, count, 0, [1])
        text = bench.scenario_text(scenario)
        start = process.memory_info().rss / 1e6
        rss = []
        for trial in trials:
            bench.trial_row(text, trial)
            rss.append(process.memory_info().rss / 1e6)
        per = (rss[-1] - rss[0]) / max(1, len(rss) - 1)
        print(f"{name}: {count} episodes in one process: RSS {start:.0f} "
              f"MB before, {rss[0]:.0f} after the first, {rss[-1]:.0f} MB "
              f"after the last: {per:.2f} MB per episode")
        with bench.Engine(workers=1) as engine:
            rows = bench.run_trials(scenario, trials, engine=engine,
                                    recycle=recycle, progress=False)
        print(f"{name}: the same through the bench, child recycled every "
              f"{recycle} trials: RSS of the child after each trial "
              + " ".join(f"{r['rss_mb']:.0f}" for r in rows) + " MB")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--goals", type=int, default=1,
                        help="goals per plate (default 1)")
    parser.add_argument("--plates", default="1,2,3,4,5,6",
                        help="plate ids (default all six)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--time-budget", type=float, default=30.0,
                        help="simulated s per run before it fails "
                             "(default 30)")
    parser.add_argument("--workers", type=int, default=2,
                        help="local Dask workers (default 2)")
    parser.add_argument("--scheduler", default=None,
                        help="tcp://HOST:PORT of a Dask scheduler")
    parser.add_argument("--memory", type=int, default=0, metavar="N",
                        help="measure the memory over N episodes instead")
    parser.add_argument("--memory-physics", type=int, default=4,
                        metavar="N", help="with --memory: physics episodes "
                        "(3 s each; default 4)")
    parser.add_argument("--recycle", type=int,
                        default=bench.DEFAULT_RECYCLE,
                        help="with --memory: trials per child process")
    parser.add_argument("--robot", action="store_true",
                        help="the iiwa in the loop (robot.enabled)")
    parser.add_argument("--scenario",
                        default=str(systems_dir() / "sim_physics.yaml"))
    args = parser.parse_args()
    if args.memory:
        memory(args.memory, args.recycle, args.memory_physics)
        return
    plate_ids = [int(v) for v in args.plates.split(",")]
    scenarios = variants(args.scenario, args.time_budget, args.robot)
    trials = bench.make_trials(scenarios["physics"], args.goals, args.seed,
                               plate_ids)
    rows, wall = {}, {}
    engine = bench.Engine(workers=None if args.scheduler else args.workers,
                          scheduler=args.scheduler)
    with engine:
        for name, scenario in scenarios.items():
            start = time.perf_counter()
            rows[name] = bench.run_trials(scenario, trials, engine=engine,
                                          progress=name == "physics")
            wall[name] = time.perf_counter() - start
    print(f"\nClosed loop, {len(trials)} runs ({args.goals} goal(s) per "
          f"plate, seed {args.seed}, time budget {args.time_budget:g} s, "
          f"planner slide speed "
          f"{scenarios['physics'].planner.slide_speed_estimate * 1e3:.1f} "
          f"mm/s, "
          f"{'iiwa in the loop' if args.robot else 'planar gripper'})")
    print("final error of the true pose vs the goal: mm / deg, "
          "* = failed")
    header = f"{'plate':>5} {'start mm,mm,deg':>18} {'goal mm,mm,deg':>18}"
    for name in scenarios:
        header += f" | {name:>19}"
    print(header)
    for i, trial in enumerate(trials):
        line = (f"{trial.plate_id:>5} "
                f"{_pose(trial.start):>18} {_pose(trial.goal):>18}")
        for name in scenarios:
            r = rows[name][i]
            line += (f" | {r['final_error_mm']:6.2f} {r['final_error_deg']:6.2f}"
                     f"{'*' if not r['success'] else ' '} {r['pulses']:3d} p")
        print(line)
    print("RMSE over all runs (failed included), success, mean pulses:")
    for name in scenarios:
        mine = rows[name]
        print(f"  {name:>9}: {bench.rmse([r['final_error_mm'] for r in mine]):6.2f}"
              f" mm {bench.rmse([r['final_error_deg'] for r in mine]):6.2f}"
              f" deg, {100 * np.mean([r['success'] for r in mine]):3.0f} % "
              f"success, {np.mean([r['pulses'] for r in mine]):5.1f} pulses"
              f", wall {wall[name]:.0f} s")
    failed = [(t.plate_id, r["reason"]) for t, r in
              zip(trials, rows["physics"]) if not r["success"]]
    for plate_id, reason in failed:
        print(f"  physics, plate {plate_id} failed: {reason}")
    spent = bench.cost(rows["physics"])
    plant = scenarios["physics"].station.plate
    print(f"physics plant cost: {spent['sim_time_s']:.1f} simulated s in "
          f"{spent['cpu_time_s']:.0f} CPU s of the workers = "
          f"{spent['sim_per_cpu']:.3f} simulated s per CPU s (time step "
          f"{plant.time_step * 1e3:g} ms, pad mesh "
          f"{plant.pad_resolution * 1e3:g} mm); {engine.describe()}")
    print(f"paper (Table II average, hardware): "
          f"{bench.PAPER_TABLE_II['rmse_position_mm']} mm, "
          f"{bench.PAPER_TABLE_II['rmse_orientation_deg']} deg")


def _pose(q):
    return f"{q[0] * 1e3:.0f},{q[1] * 1e3:.0f},{math.degrees(q[2]):.0f}"


if __name__ == "__main__":
    main()

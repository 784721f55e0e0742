"""Loopback vs simulation: the same scenario and seed on the simulated
station and on the hardware station against simulated drivers (memq://).

Prints, per seed, the final errors of both (true pose vs goal: mm,
degrees), whether each met the goal, the distance between their final
finger poses in the plate (mm, degrees), and the CPU time of each episode
(``time.process_time``, s) with the loopback/sim ratio; then the means.
The bench's setting: no iiwa in the simulated loop (``robot.enabled``
false; the loopback's hardware station always drives the arm).  Run:
    python examples/benchmark_loopback.py [--seeds N] [--goal X,Y,DEG]
                                          [--start X,Y,DEG] [--robot]
                                          [--arm-too]
With ``--arm-too`` each seed also runs the simulated station with the iiwa
(``robot.enabled`` true, as the loopback always has it) and the last line
gives the loopback's CPU relative to that run as well.
"""

import argparse
import math
import time

import numpy as np

from vib2move_drake.cli.parsing import pose_mm_deg
from vib2move_drake.run import run_reconfiguration
from vib2move_drake.scenario import load_scenario

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--seeds", type=int, default=4)
parser.add_argument("--first-seed", type=int, default=0)
parser.add_argument("--goal", type=pose_mm_deg, default=(0.01, 0.03, 0.3),
                    help="X,Y,DEG (mm, mm, degrees); default 10,30,17.2")
parser.add_argument("--start", type=pose_mm_deg, default=None,
                    help="X,Y,DEG (mm, mm, degrees); default the scenario's")
parser.add_argument("--object", type=int, default=1)
parser.add_argument("--robot", action="store_true",
                    help="keep the iiwa in the simulated loop too")
parser.add_argument("--arm-too", action="store_true",
                    help="also time the simulated station with the iiwa")
args = parser.parse_args()


def episode(station, seed, robot=None):
    """(RunResult, CPU s) of one episode (``robot``: robot.enabled, default
    --robot)."""
    scenario = load_scenario(station)
    scenario.seed = seed
    scenario.robot.enabled = args.robot if robot is None else robot
    scenario.task.object_id = args.object
    scenario.task.goal = list(args.goal)
    if args.start is not None:
        scenario.task.start = list(args.start)
    cpu = time.process_time()
    result = run_reconfiguration(scenario)
    return result, time.process_time() - cpu


episode("sim", 0)
episode("loopback", 0)       # (imports and first builds not counted)
if args.arm_too:
    episode("sim", 0, robot=True)
arm_cpu = []
print("seed | sim: mm, deg, met | loopback: mm, deg, met | final q_r apart: "
      "mm, deg | CPU s: sim, loopback, ratio | per simulated s: ratio")
rows = []
for seed in range(args.first_seed, args.first_seed + args.seeds):
    (sim, sim_cpu), (loop, loop_cpu) = episode("sim", seed), episode(
        "loopback", seed)
    a, b = np.array(sim.final_finger_in_object), np.array(
        loop.final_finger_in_object)
    apart_mm = math.hypot(*(a[:2] - b[:2])) * 1e3
    apart_deg = abs(math.degrees(a[2] - b[2]))
    per_s = (loop_cpu / loop.sim_time_s) / (sim_cpu / sim.sim_time_s)
    if args.arm_too:
        arm_cpu.append(episode("sim", seed, robot=True)[1])
    rows.append((sim.final_error_mm, sim.final_error_deg, loop.final_error_mm,
                 loop.final_error_deg, apart_mm, apart_deg, sim.success,
                 loop.success, sim_cpu, loop_cpu, per_s))
    print(f"{seed:4d} | {sim.final_error_mm:5.2f} {sim.final_error_deg:5.2f} "
          f"{'y' if sim.success else 'n'} | {loop.final_error_mm:5.2f} "
          f"{loop.final_error_deg:5.2f} {'y' if loop.success else 'n'} | "
          f"{apart_mm:5.2f} {apart_deg:5.2f} | {sim_cpu:5.2f} {loop_cpu:5.2f} "
          f"{loop_cpu / sim_cpu:5.1f}x | {per_s:4.1f}x  ({sim.sim_time_s:.1f}"
          f" / {loop.sim_time_s:.1f} s simulated)", flush=True)
r = np.array(rows, dtype=float)
print(f"RMSE sim {math.sqrt(np.mean(r[:, 0]**2)):.2f} mm "
      f"{math.sqrt(np.mean(r[:, 1]**2)):.2f} deg, loopback "
      f"{math.sqrt(np.mean(r[:, 2]**2)):.2f} mm "
      f"{math.sqrt(np.mean(r[:, 3]**2)):.2f} deg; goal met sim "
      f"{int(r[:, 6].sum())}/{len(r)}, loopback {int(r[:, 7].sum())}/{len(r)}")
ratio = r[:, 9].sum() / r[:, 8].sum()
print(f"CPU per episode: sim {r[:, 8].mean():.3f} s, loopback "
      f"{r[:, 9].mean():.3f} s, loopback/sim {ratio:.1f}x (per simulated "
      f"second {np.mean(r[:, 10]):.1f}x)")
if arm_cpu:
    arm = float(np.mean(arm_cpu))
    print(f"CPU per episode of the sim with the iiwa: {arm:.3f} s, "
          f"loopback/sim-with-iiwa {r[:, 9].sum() / sum(arm_cpu):.1f}x")

"""The cost of the iiwa in the closed loop: one episode with and without the
arm (same scenario and seed), where the extra time goes, and the sizes of
the HTML replay and the .npz log.

Run:  python examples/benchmark_robot_loop.py [--repeats 3]
Times are process CPU seconds (less disturbed by other processes than wall
time), the minimum over the repeats.
"""

import argparse
import math
import tempfile
import time
from pathlib import Path

from vib2move_drake.run import run_reconfiguration
from vib2move_drake.robot import systems
from vib2move_drake.scenario import load_scenario


def scenario(robot: bool):
    s = load_scenario()                       # systems/sim.yaml, seed 0
    s.task.goal = [0.01, 0.03, math.radians(17.0)]   # make demo's goal
    s.robot.enabled = robot
    return s


def timed_systems():
    """Wraps the arm's IK update and FK calc with CPU-time counters."""
    spent = {"ik": 0.0, "fk": 0.0, "ik_calls": 0, "fk_calls": 0}
    update, calc = (systems.PlanarPoseToJoints._update,
                    systems.JointsToPlanarPose._calc)

    def timed_update(self, *args):
        start = time.process_time()
        try:
            return update(self, *args)
        finally:
            spent["ik"] += time.process_time() - start
            spent["ik_calls"] += 1

    def timed_calc(self, *args):
        start = time.process_time()
        try:
            return calc(self, *args)
        finally:
            spent["fk"] += time.process_time() - start
            spent["fk_calls"] += 1

    systems.PlanarPoseToJoints._update = timed_update
    systems.JointsToPlanarPose._calc = timed_calc
    return spent


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    best = {}
    for _ in range(args.repeats):
        for robot in (False, True):
            start = time.process_time()
            result = run_reconfiguration(scenario(robot))
            cpu = time.process_time() - start
            key = "robot" if robot else "planar"
            if key not in best or cpu < best[key][0]:
                best[key] = (cpu, result)
    for key, (cpu, result) in best.items():
        print(f"{key:6s}: {cpu:.3f} s CPU for {result.sim_time_s:.2f} s "
              f"simulated, {result.pulses} pulses, final error "
              f"{result.final_error_mm:.2f} mm, "
              f"{result.final_error_deg:.2f} deg ({result.reason})")
    ratio = best["robot"][0] / best["planar"][0]
    print(f"robot / planar: {ratio:.2f}x (aim <= 2x)")

    spent = timed_systems()
    runs = []
    for _ in range(args.repeats):
        for key in spent:
            spent[key] = 0
        start = time.process_time()
        run_reconfiguration(scenario(True))
        runs.append((time.process_time() - start, dict(spent)))
    total, spent = min(runs, key=lambda run: run[0])
    extra = total - best["planar"][0]
    print(f"one robot episode, instrumented: {total:.3f} s CPU; extra over "
          f"planar {extra:.3f} s:")
    print(f"  IK (PlanarPoseToJoints updates, {spent['ik_calls']} at 200 Hz;"
          f" Gauss-Newton, SNOPT fallback): {spent['ik']:.3f} s")
    print(f"  FK (JointsToPlanarPose, {spent['fk_calls']} evaluations): "
          f"{spent['fk']:.3f} s")
    print(f"  the rest (build, the extra 5 ms simulator steps, events): "
          f"{extra - spent['ik'] - spent['fk']:.3f} s")

    with tempfile.TemporaryDirectory() as folder:
        html, log = Path(folder) / "demo.html", Path(folder) / "demo.npz"
        start = time.perf_counter()
        result = run_reconfiguration(scenario(True), html_path=html, log_path=log)
        wall = time.perf_counter() - start
        print(f"with --html and --log: {wall:.2f} s wall; HTML "
              f"{html.stat().st_size / 1e6:.2f} MB for "
              f"{result.sim_time_s:.1f} s, log {log.stat().st_size / 1e3:.0f}"
              f" kB ({len(result.recording)} samples)")


if __name__ == "__main__":
    main()

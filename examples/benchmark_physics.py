"""The physics plant's figures: hold drift, Table-I-style model check, c and
pad-pressure sweep, cost against the time step.  Prints mm, degrees, s.

    .venv/bin/python examples/benchmark_physics.py [--quick]

About 3 minutes on one core (--quick: under 1 minute).
"""

import argparse
import dataclasses
import math
import time

import numpy as np
from pydrake.systems.analysis import Simulator

from vib2move_drake.physics import (PhysicsPlate, PhysicsPlantParams,
                                    physics_model_bench, planar_twist,
                                    run_pulses)


def hold_drift(seconds):
    """Drift of q_r (mm, deg) over ``seconds`` without vibration."""
    plate = PhysicsPlate(1)
    context = plate.CreateDefaultContext()
    plate.GetInputPort("gripper_pose").FixValue(context, [0, 0, 0.35])
    plate.GetInputPort("vibration").FixValue(context, [0.0])
    plate.set_state(context, (0, 0, 0.35), (0.02, 0.03, 0.1))
    simulator = Simulator(plate, context)
    simulator.AdvanceTo(0.05)
    port = plate.GetOutputPort("finger_in_object")
    start = port.Eval(context).copy()
    wall = time.perf_counter()
    simulator.AdvanceTo(0.05 + seconds)
    wall = time.perf_counter() - wall
    diff = port.Eval(context) - start
    return np.hypot(diff[0], diff[1]) * 1e3, math.degrees(diff[2]), wall


def print_bench(title, result):
    print(f"\n{title}: plate {result['plate_id']}, {result['fit_pulses']} "
          f"fit + {result['pulses']} test pulses of "
          f"{result['duration'] * 1e3:.0f} ms, time step "
          f"{result['time_step'] * 1e3:.2f} ms")
    patch = result["patch"]
    print(f"  pad patch: area {patch['area'] * 1e6:.0f} mm^2, c from "
          f"mean radius (limit surface) {patch['c_limit_surface']:.3f}, "
          f"from gyration radius (vibration-averaged) "
          f"{patch['c_gyration']:.3f}")
    pos, ang = result["baseline"]
    print(f"  no-motion baseline RMSE: {pos * 1e3:.3f} mm, "
          f"{math.degrees(ang):.3f} deg")
    print("      c   slide speed   RMSE pos   RMSE ang   (paper 1.849 mm, "
          "2.189 deg)")
    for row in result["rows"]:
        print(f"  {row['c']:5.3f}  {row['slide_speed'] * 1e3:7.2f} mm/s "
              f"{row['rmse_position'] * 1e3:7.3f} mm {math.degrees(row['rmse_orientation']):7.3f} deg")
    print(f"  best c (position): {result['best_c']:.3f}; sim s per wall s: "
          f"{result['sim_per_wall']:.3f}")


def time_step_sweep(steps, duration=0.1):
    """The same pulses at several time steps: displacement vs the finest."""
    starts = [((0.02, 0.03, 0.0), 0.0), ((0.0, 0.03, 0.0), 0.5)]
    table = {}
    for dt in steps:
        plate = PhysicsPlate(1, PhysicsPlantParams(time_step=dt))
        pulses = run_pulses(plate, starts, duration)
        xis = [planar_twist(p.q_r_before, p.q_r_after) for p in pulses]
        table[dt] = (xis, sum(p.sim_time for p in pulses)
                     / sum(p.wall_time for p in pulses))
    finest = table[min(steps)][0]
    print("\nTime step (2 pulses of 100 ms): twist mm, mm, deg; difference "
          "to the finest step; sim s per wall s")
    for dt in steps:
        xis, speed = table[dt]
        diff = max(np.hypot(*(a - b)[:2]) * 1e3 for a, b in zip(xis, finest))
        dang = max(abs(math.degrees((a - b)[2])) for a, b in zip(xis, finest))
        print(f"  {dt * 1e3:.3f} ms: " + "; ".join(
            np.array2string(x * [1e3, 1e3, 180 / math.pi], precision=3)
            for x in xis) + f"  diff {diff:.3f} mm {dang:.3f} deg  "
              f"speed {speed:.3f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    pulses, fit = (6, 4) if args.quick else (24, 8)

    pos, ang, wall = hold_drift(1.0 if args.quick else 3.0)
    print(f"Hold without vibration ({1 if args.quick else 3} s, q_r = (20, "
          f"30 mm, 5.7 deg), gripper 20 deg): drift {pos * 1e3:.2f} um, "
          f"{ang * 1e3:.4f} mdeg ({wall:.1f} s wall)")

    print_bench("Cylinder pad (uniform pressure)",
                physics_model_bench(1, pulses=pulses, fit_pulses=fit))
    if not args.quick:
        dome = dataclasses.replace(PhysicsPlantParams(), pad_shape="dome",
                                   pad_modulus=5e4, pad_thickness=0.006)
        print_bench("Dome pad (pressure falls to 0 at the rim)",
                    physics_model_bench(1, pulses=pulses, fit_pulses=fit,
                                        params=dome,
                                        c_values=(0.3, 0.4, 0.5, 0.6, 0.7)))
        time_step_sweep((1e-4, 2e-4, 4e-4))


if __name__ == "__main__":
    main()

"""Convergence study of the physics plant: the slide per pulse against the
pads' mesh resolution and the time step, and what each setting costs.

The same single pulses (random held poses on several plates, 100 ms of
vibration between 20 ms holds, vib2move_drake.physics.run_pulses) run at
every (pad_resolution, time_step); each pulse's slide (the finger's
displacement in the plate over the pulse: mm, degrees) is compared with the
finest setting's.  Prints, per setting, the RMS and largest residual per
pulse against the finest setting (mm, degrees), the mean slide, and the
cost in simulated seconds per CPU second of this process.

    .venv/bin/python examples/physics_convergence.py [--quick] [--json FILE]

About 10 minutes on one core (--quick: about 2).
"""

import argparse
import dataclasses
import json
import math
import time

import numpy as np

from vib2move_drake.physics import (PhysicsPlate, PhysicsPlantParams,
                                    run_pulses, sample_pulse_starts)

#: Resolutions (m) and time steps (s) of the full study; the first of each
#: is the reference.
RESOLUTIONS = (0.002, 0.003, 0.004, 0.005, 0.006, 0.0075, 0.01, 0.015)
TIME_STEPS = (1e-4, 2e-4, 4e-4)


def slides(pulses):
    """(n, 3): each pulse's slide q_r_after - q_r_before (m, m, rad)."""
    return np.array([p.q_r_after - p.q_r_before for p in pulses])


def run_setting(starts, params, duration):
    """Pulses from ``starts`` (plate_id, q_r, theta_e) with ``params``;
    (slides (n, 3), simulated s, CPU s).  The plates' construction (and
    their 20 ms settle) is not counted."""
    out, sim, cpu = [], 0.0, 0.0
    for plate_id in sorted({s[0] for s in starts}):
        plate = PhysicsPlate(plate_id, params)
        mine = [(q, th) for p, q, th in starts if p == plate_id]
        start = time.process_time()
        pulses = run_pulses(plate, mine, duration)
        cpu += time.process_time() - start
        sim += sum(p.sim_time for p in pulses)
        out.append(slides(pulses))
    return np.concatenate(out), sim, cpu


def study(resolutions, time_steps, pulses, duration, seed, plate_ids):
    base = PhysicsPlantParams()
    starts = sample_pulse_starts(plate_ids, base, pulses, seed)
    # Order the starts by plate so they line up with run_setting's output.
    starts = sorted(starts, key=lambda s: s[0])
    rows = []
    for dt in time_steps:
        for res in resolutions:
            params = dataclasses.replace(base, pad_resolution=res,
                                         time_step=dt).validate()
            s, sim, cpu = run_setting(starts, params, duration)
            rows.append(dict(pad_resolution=res, time_step=dt, slides=s,
                             sim_per_cpu=sim / cpu))
            print(f"  done: {res * 1e3:g} mm, {dt * 1e3:g} ms: "
                  f"{sim / cpu:.3f} sim s per CPU s", flush=True)
    ref = rows[0]["slides"]
    for row in rows:
        d = row["slides"] - ref
        pos = np.hypot(d[:, 0], d[:, 1]) * 1e3
        ang = np.degrees(np.abs(d[:, 2]))
        row.update(
            rms_residual_mm=float(np.sqrt(np.mean(pos ** 2))),
            max_residual_mm=float(pos.max()),
            rms_residual_deg=float(np.sqrt(np.mean(ang ** 2))),
            max_residual_deg=float(ang.max()),
            mean_slide_mm=float(np.mean(np.hypot(row["slides"][:, 0],
                                                 row["slides"][:, 1])) * 1e3),
            mean_turn_deg=float(np.mean(np.degrees(
                np.abs(row["slides"][:, 2])))))
    return rows, starts


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="3 resolutions x 2 time steps, 3 pulses")
    parser.add_argument("--pulses", type=int, default=8)
    parser.add_argument("--duration", type=float, default=0.1,
                        help="vibration per pulse, s (default 0.1)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--plates", default="1,3,5")
    parser.add_argument("--json", metavar="FILE", default=None,
                        help="also write the rows as JSON")
    args = parser.parse_args()
    resolutions, time_steps, pulses = RESOLUTIONS, TIME_STEPS, args.pulses
    if args.quick:
        resolutions, time_steps, pulses = (0.003, 0.0075, 0.01), \
            (2e-4, 4e-4), 3
    plate_ids = [int(v) for v in args.plates.split(",")]
    print(f"Convergence study: {pulses} pulses of {args.duration * 1e3:g} ms "
          f"on plates {plate_ids} (seed {args.seed}); reference "
          f"{resolutions[0] * 1e3:g} mm, {time_steps[0] * 1e3:g} ms",
          flush=True)
    wall = time.perf_counter()
    rows, _ = study(resolutions, time_steps, pulses, args.duration,
                    args.seed, plate_ids)
    wall = time.perf_counter() - wall
    default = PhysicsPlantParams()
    print(f"\nSlide per pulse vs the finest setting ({resolutions[0] * 1e3:g}"
          f" mm, {time_steps[0] * 1e3:g} ms); mean slide {rows[0]['mean_slide_mm']:.2f}"
          f" mm, {rows[0]['mean_turn_deg']:.2f} deg per pulse there")
    print(f"{'res mm':>6} {'dt ms':>5} | {'RMS mm':>7} {'max mm':>7} "
          f"{'RMS deg':>7} {'max deg':>7} | {'slide mm':>8} {'turn deg':>8}"
          f" | {'sim s/CPU s':>11}")
    for r in rows:
        mark = " <- default" if (
            math.isclose(r["pad_resolution"], default.pad_resolution)
            and math.isclose(r["time_step"], default.time_step)) else ""
        print(f"{r['pad_resolution'] * 1e3:>6.1f} {r['time_step'] * 1e3:>5.2f}"
              f" | {r['rms_residual_mm']:>7.3f} {r['max_residual_mm']:>7.3f} "
              f"{r['rms_residual_deg']:>7.3f} {r['max_residual_deg']:>7.3f} | "
              f"{r['mean_slide_mm']:>8.2f} {r['mean_turn_deg']:>8.2f} | "
              f"{r['sim_per_cpu']:>11.3f}{mark}")
    print(f"wall time {wall:.0f} s")
    if args.json:
        with open(args.json, "w") as f:
            json.dump([{k: (v.tolist() if isinstance(v, np.ndarray) else v)
                        for k, v in r.items()} for r in rows], f, indent=1)


if __name__ == "__main__":
    main()

"""Figures of the robot part: IK time per pose, the robot's cost per
control step, and the size of an HTML recording.

Run:  .venv/bin/python examples/benchmark_robot.py
"""

import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator

from vib2move_drake.robot.config import RobotConfig
from vib2move_drake.robot.kinematics import ArmKinematics
from vib2move_drake.robot.preview import build_preview
from vib2move_drake.robot.systems import ik_step
from vib2move_drake.robot.visualizer import export_html, start_recording


def ik_times(kinematics):
    """Per-pose IK times (s) over the working area x angle grid: warm
    (seeded from the neighbouring pose, as in a run) and cold (from home)."""
    x0, x1, y0, y1 = kinematics.config.working_area
    thetas = np.linspace(*kinematics.config.angle_range, 28)
    warm, cold = [], []
    for x in np.linspace(x0, x1, 3):
        for y in np.linspace(y0, y1, 3):
            q = kinematics.inverse([x, y, 0.0])
            for theta in thetas:
                start = time.perf_counter()
                q = kinematics.inverse([x, y, theta], q_seed=q)
                warm.append(time.perf_counter() - start)
            for theta in thetas[::4]:
                start = time.perf_counter()
                kinematics.inverse([x, y, theta])
                cold.append(time.perf_counter() - start)
    return np.array(warm), np.array(cold)


def step_times(kinematics, period=0.005, steps=400):
    """Time (s) of one PlanarPoseToJoints step while the gripper turns at
    0.6 rad/s (a solve inside the velocity box each step) and of a forward
    kinematics evaluation."""
    max_step = kinematics.config.velocity_fraction * period \
        * kinematics.v_upper
    q = kinematics.inverse([0.0, 0.0, 0.0])
    solve = []
    for i in range(steps):
        q_e = [0.0, 0.0, 0.6 * np.sin(0.6 * i * period)]
        start = time.perf_counter()
        q, _ = ik_step(kinematics, q, q_e, max_step)
        solve.append(time.perf_counter() - start)
    start = time.perf_counter()
    for _ in range(steps):
        kinematics.forward(q)
    fk = (time.perf_counter() - start) / steps
    return np.array(solve), fk


def run_time(meshcat, duration, record=False, html=None):
    preview = build_preview(meshcat)
    simulator = Simulator(preview.diagram)
    simulator.Initialize()
    if record:
        start_recording(meshcat)
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    elapsed = time.perf_counter() - start
    size = export_html(meshcat, html) if html else None
    return elapsed, size


def main():
    kinematics = ArmKinematics(RobotConfig())
    warm, cold = ik_times(kinematics)
    print(f"IK per pose, warm-started (n={warm.size}): median "
          f"{np.median(warm) * 1e3:.2f} ms, 95% {np.percentile(warm, 95) * 1e3:.2f} ms,"
          f" max {warm.max() * 1e3:.2f} ms")
    print(f"IK per pose, from home (n={cold.size}): median "
          f"{np.median(cold) * 1e3:.2f} ms, max {cold.max() * 1e3:.2f} ms")
    solve, fk = step_times(kinematics)
    print(f"control step (IK + velocity clip, 5 ms period, turning): "
          f"median {np.median(solve) * 1e3:.2f} ms; FK {fk * 1e3:.3f} ms")
    duration = 2.0
    bare, _ = run_time(None, duration)
    meshcat = Meshcat()
    drawn, _ = run_time(meshcat, duration)
    with tempfile.TemporaryDirectory() as folder:
        html = Path(folder) / "preview.html"
        recorded, size = run_time(meshcat, duration, True, html)
        empty = Meshcat()
        empty_size = Path(folder) / "empty.html"
        empty_size.write_text(empty.StaticHtml(), encoding="utf-8")
        base = empty_size.stat().st_size
    steps = duration / kinematics.config.command_period
    print(f"{duration:g} s preview loop (IK every 5 ms, slider every 2 ms):"
          f" no drawing {bare:.2f} s ({bare / steps * 1e3:.2f} ms per 5 ms "
          f"step), Meshcat {drawn:.2f} s, Meshcat + recording "
          f"{recorded:.2f} s")
    print(f"HTML of a {duration:g} s recording at 32 fps: {size / 1e6:.2f} MB"
          f" (an empty Meshcat page: {base / 1e6:.2f} MB)")


if __name__ == "__main__":
    main()

"""Speed of the sliding model: prints steps per second (no assertions).

    python examples/benchmark_model.py

Compares the single-state paths (one ``step`` call per step, and
``predict_path`` of one state, the scalar fast path the planner's rollouts
use), the batch path (10,000 states) and the LimitSurfaceSlider LeafSystem
in a Simulator against a plain-Python loop of the paper's equations (numpy
3-vectors and the 3x3 matrix A, one state at a time), and prints the ratios.
"""

import time

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from vib2move_drake import limit_surface as ls
from vib2move_drake.limit_surface import LimitSurfaceParams
from vib2move_drake.slider import LimitSurfaceSlider

PARAMS = LimitSurfaceParams()
DELTA = 1e-3


def paper_step(q_r, theta_e, params):
    """The paper's update written plainly, as a baseline (Euler step)."""
    x, y, phi = q_r
    R = lambda a: np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    p_eo = -R(-phi) @ np.array([x, y]) - np.array(params.pressure_centre)
    d = (R(theta_e) @ p_eo)[0]
    w = np.concatenate([R(-theta_e) @ np.array([0.0, -1.0]), [-d]])
    A = np.diag([1 / params.a1 ** 2, 1 / params.a2 ** 2,
                 1 / params.torsion_radius ** 2])
    aw = A @ w
    norm = np.linalg.norm(aw * np.array([1, 1, params.norm_length]))
    xi = aw / norm * DELTA / (w @ aw)
    p_new = R(xi[2]) @ p_eo + xi[:2] + np.array(params.pressure_centre)
    phi_new = phi - xi[2]
    return np.concatenate([-R(phi_new) @ p_new, [phi_new]])


def rate(function, count, repeat=3):
    """Best calls per second of ``function`` run ``count`` times."""
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return count / best


def main():
    rng = np.random.default_rng(0)
    n = 10_000
    q_r = np.column_stack([rng.uniform(-0.04, 0.04, n),
                           rng.uniform(-0.06, 0.06, n),
                           rng.uniform(-1, 1, n)])
    theta = rng.uniform(-1.2, 1.5, n)
    loops = 2_000

    def baseline():
        for i in range(loops):
            paper_step(q_r[i], theta[i], PARAMS)

    def single():
        for i in range(loops):
            ls.step(q_r[i], theta[i], PARAMS, DELTA)

    path_steps = 50                     # a 0.1 s pulse at the slider's 2 ms

    def single_path():
        for i in range(loops // path_steps):
            ls.predict_path(q_r[i], theta[i], PARAMS, DELTA, path_steps)

    def batch():
        ls.step(q_r, theta, PARAMS, DELTA)

    check = np.array([paper_step(q_r[i], theta[i], PARAMS) for i in range(50)])
    agree = np.abs(check - ls.step(q_r[:50], theta[:50], PARAMS, DELTA)).max()

    updates = 20_000
    builder = DiagramBuilder()
    slider = builder.AddSystem(LimitSurfaceSlider(update_period=0.002))
    pose = builder.AddSystem(ConstantVectorSource([0.0, 0.0, 0.3]))
    vib = builder.AddSystem(ConstantVectorSource([1.0]))
    builder.Connect(pose.get_output_port(), slider.GetInputPort("gripper_pose"))
    builder.Connect(vib.get_output_port(), slider.GetInputPort("vibration"))
    simulator = Simulator(builder.Build())
    slider.set_finger_in_object(
        slider.GetMyContextFromRoot(simulator.get_mutable_context()),
        [0.0, 0.02, 0.0])
    simulator.Initialize()

    def leaf():
        simulator.AdvanceTo(simulator.get_context().get_time()
                            + updates * 0.002)

    base_rate = rate(baseline, loops)
    single_rate = rate(single, loops)
    path_rate = rate(single_path, loops // path_steps * path_steps)
    batch_rate = rate(batch, n)
    leaf_rate = rate(leaf, updates)
    print(f"plain-Python loop of the paper's equations: {base_rate:12,.0f} "
          f"state-steps/s (baseline; agrees with ours to {agree:.1e} m, "
          f"an Euler vs exact-exponential difference)")
    print(f"single state (vib2move_drake.limit_surface.step): "
          f"{single_rate:12,.0f} steps/s  ({single_rate / base_rate:6.1f}x)")
    print(f"single state, predict_path of {path_steps} steps:     "
          f"{path_rate:12,.0f} steps/s  ({path_rate / base_rate:6.1f}x)")
    print(f"batch of {n:,} states:                     "
          f"{batch_rate:12,.0f} state-steps/s  ({batch_rate / base_rate:6.1f}x)")
    print(f"LimitSurfaceSlider in a Simulator:          "
          f"{leaf_rate:12,.0f} updates/s  ({leaf_rate / base_rate:6.1f}x)")


if __name__ == "__main__":
    main()

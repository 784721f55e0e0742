"""What one planar episode costs in Drake against its floor: the same pure
functions in a plain Python loop, in Drake's update order.

The loop runs the paper planner's episode of ``vib2move sim`` (systems/
sim.yaml, planar gripper, seed 0) without a Simulator: at each event time
the planner's unrestricted update first, then the discrete updates of the
gripper actuator, the plate, the camera and the PI, each on the state
before it -- the order Drake's Simulator applies them.  It prints both CPU
times, their ratio, and whether the two runs agree bit for bit (final q_r,
pulses, stage history).

Run:  python examples/benchmark_episode.py [--repeats 5]
"""

import argparse
import math
import time

import numpy as np

from vib2move_drake import limit_surface
from vib2move_drake.controller import carries_integral, pi_integrate, pi_output
from vib2move_drake.planner import (Phase, PlannerMemory, PlannerParams,
                                    Stage, planner_step, start_memory)
from vib2move_drake.plates import get_plate
from vib2move_drake.run import run_reconfiguration
from vib2move_drake.scenario import load_scenario
from vib2move_drake.sim_station import (PoseSensor, rate_limited_step,
                                        scenario_variation, seeds)


def episode_scenario():
    scenario = load_scenario("sim")
    if type(scenario.planner) is not PlannerParams:
        scenario.planner = PlannerParams()        # the paper's planner
    scenario.task.goal = [0.01, 0.03, 0.3]
    scenario.robot.enabled = False
    return scenario


class _Periodic:
    """A periodic event's times as Drake's LeafSystem computes them."""

    def __init__(self, period: float):
        self.period = period
        self.k = 0

    @property
    def next(self) -> float:
        return self.k * self.period


def plain_loop(scenario):
    """The episode as a plain loop.  Returns (q_r, pulses, history)."""
    planner = scenario.planner
    plate_config = scenario.station.plate
    plate = get_plate(scenario.task.object_id)
    goal = tuple(scenario.task.goal)
    pi = scenario.controller
    angle_range = (planner.angle_min, planner.angle_max)
    act = scenario.actuator
    variation = scenario_variation(scenario)
    true_params = variation.apply(planner.model)
    factors = variation.step_factors().tolist()
    step = plate_config.slide_speed * plate_config.update_period
    sensor = PoseSensor(scenario.station.camera,
                        seed=seeds(scenario.seed)["sensor"])
    camera = scenario.station.camera
    slots = sensor.slots

    q_e = [float(v) for v in scenario.task.gripper_start]
    q_r = [float(v) for v in scenario.task.start]
    count = 0                                     # plate steps
    images = 0
    buffer = [(None, -math.inf)] * slots          # (pose, capture time)
    integral, last_sample, last_stage = 0.0, 0.0, 0.0
    memory = start_memory(PlannerMemory(), 0.0, q_e)
    events = {"planner": _Periodic(planner.update_period),
              "actuator": _Periodic(act.update_period),
              "plate": _Periodic(plate_config.update_period),
              "camera": _Periodic(1.0 / camera.rate),
              "pi": _Periodic(planner.update_period)}
    horizon = planner.time_budget + 5.0
    while True:
        t = min(e.next for e in events.values())
        if t > horizon:
            break
        due = {name for name, e in events.items() if e.next == t}
        for name in due:
            events[name].k += 1
        vibrating = memory.phase == Phase.PULSE and memory.stage < Stage.DONE
        if "planner" in due:
            cutoff = t - camera.latency + 1e-9
            newest = max((entry for entry in buffer
                          if entry[1] <= cutoff), key=lambda e: e[1],
                         default=(None, -math.inf))
            q_o = newest[0] or [0.0, 0.0, 0.0]
            age = t - newest[1] if newest[0] is not None else math.inf
            stage = int(memory.stage)
            integral_now = (integral if carries_integral(int(last_stage),
                                                         stage) else 0.0)
            angle = pi_output(memory.error, memory.feedforward, integral_now,
                              stage, pi, angle_range, memory.gain)
            memory = planner_step(memory, t, q_e, q_o, age, angle, plate,
                                  goal, planner, vibrating)
        command = [memory.hold_xy[0], memory.hold_xy[1],
                   memory.target_angle]
        vibrate = memory.phase == Phase.PULSE and memory.stage < Stage.DONE
        q_e_before, q_r_before = q_e, q_r
        if "actuator" in due and q_e != command:
            q_e = rate_limited_step(q_e, command, act.max_turn_rate,
                                    act.max_speed, act.update_period)
        if "plate" in due and vibrate:
            q_r = list(limit_surface.step(
                q_r_before, q_e_before[2], true_params,
                step * factors[count % len(factors)]))
            count += 1
        if "camera" in due:
            true = limit_surface.object_pose(q_e_before, q_r_before)
            buffer[images % slots] = (sensor.image(true, images), t)
            images += 1
        if "pi" in due and memory.sample != last_sample:
            stage = int(memory.stage)
            integral_now = (integral if carries_integral(int(last_stage),
                                                         stage) else 0.0)
            integral = pi_integrate(memory.error, memory.feedforward,
                                    integral_now, stage, pi, angle_range,
                                    memory.gain)
            last_sample, last_stage = memory.sample, stage
        if memory.stage >= Stage.DONE:
            break
    return q_r, memory.pulses, memory.history


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    scenario = episode_scenario()
    run_reconfiguration(scenario)            # warm-up (imports, caches)
    drake = plain = math.inf
    for _ in range(args.repeats):
        start = time.process_time()
        result = run_reconfiguration(episode_scenario())
        drake = min(drake, time.process_time() - start)
        start = time.process_time()
        q_r, pulses, history = plain_loop(episode_scenario())
        plain = min(plain, time.process_time() - start)
    same = (list(map(float, q_r)) == result.final_finger_in_object
            and pulses == result.pulses
            and [(s, round(t, 4), p) for s, t, p in history]
            == [(Stage[s["stage"].upper()], s["t_s"], s["pulses"])
                for s in result.stages])
    print(f"one planar episode ({result.pulses} pulses, "
          f"{result.sim_time_s:.2f} s simulated), min of {args.repeats}:")
    print(f"  Drake Simulator (run_reconfiguration): {drake:.3f} s CPU")
    print(f"  plain Python loop, same functions:     {plain:.3f} s CPU")
    print(f"  ratio: {drake / plain:.1f}x; bit-identical: {same}")
    if not same:
        print(f"  (final q_r {np.array(q_r)} vs "
              f"{np.array(result.final_finger_in_object)}; pulses {pulses} "
              f"vs {result.pulses})")


if __name__ == "__main__":
    main()

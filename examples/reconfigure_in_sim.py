"""One in-hand reconfiguration, built from the public API.

The station the scenario names (here the simulated one) is made by the one
station factory; the controller (stage planner + PI) is connected to it by
port name only, as it is to the hardware station
(examples/swap_to_hardware.py differs from this file in one line).
Run:  python examples/reconfigure_in_sim.py
(`vib2move sim` / `vib2move run` add the log, the views and the safe stop.)
"""

import math

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from vib2move_drake import (build_controller, connect_by_port_name,
                            get_plate, load_scenario, make_station)

scenario = load_scenario("sim")            # a bundled scenario or a file
scenario.task.object_id = 1                # the 90 x 150 mm acrylic plate
scenario.task.start = [0.0, -0.04, 0.0]    # finger in the plate: m, m, rad
scenario.task.goal = [0.01, 0.03, math.radians(20)]

builder = DiagramBuilder()
station = builder.AddSystem(make_station(scenario))
controller = builder.AddSystem(build_controller(
    get_plate(scenario.task.object_id), scenario.task.goal,
    scenario.planner, scenario.controller))
print(f"{station.get_name()}; connected:",
      connect_by_port_name(builder, station, controller))
diagram = builder.Build()

simulator = Simulator(diagram)
context = simulator.get_mutable_context()
station.prepare(context)      # LCM stations: start where the arm is
simulator.Initialize()
# The planner ends the simulation itself when it is done or has failed.
status = simulator.AdvanceTo(scenario.planner.time_budget + 5.0)
print(f"t = {context.get_time():.1f} s: {status.FormatMessage()}")

port = ("finger_in_object_true" if station.has_truth else None)
if port:
    q_r = station.GetOutputPort(port).Eval(
        station.GetMyContextFromRoot(context))
    goal = scenario.task.goal
    print(f"finger in plate: {q_r[0]*1e3:.1f}, {q_r[1]*1e3:.1f} mm, "
          f"{math.degrees(q_r[2]):.1f} deg (goal {goal[0]*1e3:.0f}, "
          f"{goal[1]*1e3:.0f} mm, {math.degrees(goal[2]):.0f} deg)")
    print(f"error: {math.hypot(q_r[0]-goal[0], q_r[1]-goal[1])*1e3:.2f} mm, "
          f"{abs(math.degrees(q_r[2]-goal[2])):.2f} deg")

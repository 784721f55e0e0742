"""``vib2move sim``: one reconfiguration in simulation (closed loop).

The same run path as ``vib2move run`` (vib2move_drake.cli.running), with
the default scenario ``sim`` and switches for the simulated station.
"""

from __future__ import annotations

from vib2move_drake.cli.running import (add_run_arguments,  # noqa: F401
                                        keep_meshcat_open, run_command)

HELP = ("Run one reconfiguration in simulation: the stage planner and PI "
        "controller on the simulated station.")


def add_arguments(parser):
    # Nothing is written unasked: a bare --log name stays in the current
    # directory unless --out-dir says otherwise (as before --out-dir).
    add_run_arguments(parser, default_scenario="sim", default_out_dir=".")
    parser.add_argument("--ideal", action="store_true",
                        help="the simulated plate is exactly the planner's "
                             "model (camera noise stays)")
    parser.add_argument("--plant", choices=("limit_surface", "physics"),
                        default=None,
                        help="the simulated plate (default the "
                             "scenario's); physics: contact mechanics, "
                             "~0.1x real time")
    parser.add_argument("--no-robot", action="store_true",
                        help="the planar gripper drives the plate directly "
                             "(robot.enabled false): no iiwa in the loop")


def run(args) -> int:
    def adjust(scenario):
        # Drake-free parser (see cli.running); the schema is loaded here.
        from vib2move_drake.physics import PhysicsPlantParams
        from vib2move_drake.sim_station import LimitSurfacePlate

        station = scenario.station
        if scenario.station_kind != "sim":
            raise ValueError(f"--scenario {args.scenario!r} names a "
                             f"{scenario.station_kind} station; `vib2move "
                             f"sim` simulates (use `vib2move run`)")
        if args.plant == "physics" and not isinstance(
                station.plate, PhysicsPlantParams):
            station.plate = PhysicsPlantParams()
        if args.plant == "limit_surface" and not isinstance(
                station.plate, LimitSurfacePlate):
            station.plate = LimitSurfacePlate()
        if args.ideal:
            if not isinstance(station.plate, LimitSurfacePlate):
                raise ValueError("--ideal applies to the limit-surface "
                                 "plate only (the physics plate has no "
                                 "model differences to turn off)")
            station.plate.variation.enabled = False
        if args.no_robot:
            scenario.robot.enabled = False
    return run_command(args, adjust)

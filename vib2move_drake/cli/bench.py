"""``vib2move bench``: the paper's Table II (or, --model, Table I) in
simulation."""

from __future__ import annotations

import json
import os

from vib2move_drake.cli.parsing import positive_int

#: --plant's values: the simulated plates (the station's plate configs).
PLANTS = ("limit_surface", "physics")

HELP = ("The paper's experiment in simulation: Table II (reconfigurations "
        "on the six plates) or, with --model, Table I (single pulses).")


def add_arguments(parser):
    parser.add_argument("--trials", type=positive_int, default=None,
                        help="trials per plate (default 10); with --model "
                             "the number of pulses (default 1564)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the sampled goals and plates "
                             "(default 0)")
    parser.add_argument("--ideal", action="store_true",
                        help="simulated plates exactly the planner's model")
    parser.add_argument("--json", action="store_true",
                        help="print the table as JSON")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="write trials.csv, trials.json, "
                             "fig10_errors.png and fig12_path.png here")
    parser.add_argument("--model", action="store_true",
                        help="Table I: the model's single-pulse error "
                             "against the perturbed plate")
    parser.add_argument("--processes", type=positive_int,
                        default=min(2, os.cpu_count() or 1),
                        help="worker processes (default 2)")
    parser.add_argument("--plates", default=None, metavar="1,2,...",
                        help="only these plate ids (default all six)")
    parser.add_argument("--scenario", metavar="NAME|FILE.yaml",
                        default="sim",
                        help="a bundled scenario or a YAML file with a "
                             "simulated station (default sim)")
    parser.add_argument("--scenario-text", metavar="YAML", default=None,
                        help="YAML applied on top of the scenario")
    parser.add_argument("--plant", choices=PLANTS, default=None,
                        help="the simulated plate (sets plate.model; "
                             "default the scenario's, limit_surface in "
                             "systems/sim.yaml); physics is slow (~0.1x "
                             "real time): with --model, --trials test "
                             "pulses (default 120) after --fit-pulses")
    parser.add_argument("--robot", action="store_true",
                        help="keep the iiwa in the loop as the scenario "
                             "says; by default the bench drives the plate "
                             "with the planar gripper, 1.8x faster, since "
                             "the arm's kinematics change no planner "
                             "decision (tests/test_robot_station.py)")
    parser.add_argument("--fit-pulses", type=positive_int, default=40,
                        metavar="N",
                        help="--model --plant physics: pulses the slide "
                             "speed is fitted on (default 40)")


def run(args) -> int:
    # Drake is imported here: the parser must build without it (the Pi).
    from vib2move_drake import bench
    from vib2move_drake.physics import PhysicsPlantParams
    from vib2move_drake.scenario import load_scenario
    from vib2move_drake.sim_station import LimitSurfacePlate

    scenario = load_scenario(args.scenario, text=args.scenario_text)
    station = scenario.station
    if not hasattr(station, "plate") or scenario.station_kind != "sim":
        raise ValueError(f"--scenario {args.scenario!r} names a "
                         f"{scenario.station_kind} station; the bench "
                         f"simulates (a !SimStation)")
    if args.plant == "physics" and not isinstance(station.plate,
                                                  PhysicsPlantParams):
        station.plate = PhysicsPlantParams()
    if args.plant == "limit_surface" and not isinstance(station.plate,
                                                        LimitSurfacePlate):
        station.plate = LimitSurfacePlate()
    if args.ideal:
        if not isinstance(station.plate, LimitSurfacePlate):
            raise ValueError("--ideal applies to the limit-surface plate "
                             "only")
        station.plate.variation.enabled = False
    if not args.robot:
        scenario.robot.enabled = False
    if args.model and isinstance(station.plate, PhysicsPlantParams):
        return _physics_model(scenario, args)
    if args.model:
        pulses = args.trials or bench.PAPER_TABLE_I["pulses"]
        result = bench.model_bench(scenario, pulses=pulses, seed=args.seed)
        if args.json:
            print(json.dumps(result))
        else:
            paper = bench.PAPER_TABLE_I
            print(f"Table I in simulation: {result['pulses']} single pulses "
                  f"of {result['pulse_duration_s']:g} s, planner's model vs "
                  f"{'ideal' if result['ideal'] else 'perturbed'} plate")
            print(f"  model vs true plate:   RMSE position "
                  f"{result['rmse_position_mm']:.3f} mm, orientation "
                  f"{result['rmse_orientation_deg']:.3f} deg")
            print(f"  model vs camera:       RMSE position "
                  f"{result['camera_rmse_position_mm']:.3f} mm, orientation "
                  f"{result['camera_rmse_orientation_deg']:.3f} deg")
            print(f"  paper (Table I, {paper['pulses']} pulses): RMSE "
                  f"position {paper['rmse_position_mm']} mm, orientation "
                  f"{paper['rmse_orientation_deg']} deg")
        return 0
    plate_ids = _plate_ids(args)
    result = bench.run_bench(
        scenario, trials=args.trials or 10, seed=args.seed,
        processes=args.processes, progress=not args.json,
        out_dir=args.out, plate_ids=plate_ids)
    if args.json:
        print(json.dumps({"table": result["table"],
                          "wall_time_s": result["wall_time_s"],
                          "files": result["files"]}))
    else:
        print(bench.format_table_ii(result["table"],
                                    bench.is_ideal(scenario)))
        print(f"wall time {result['wall_time_s']:.1f} s on "
              f"{args.processes} processes")
        for name, path in result["files"].items():
            print(f"wrote {name}: {path}")
    return 0


def _plate_ids(args):
    """--plates as a list of plate ids (checked), or None."""
    from vib2move_drake.plates import get_plate
    if not args.plates:
        return None
    try:
        plate_ids = [int(v) for v in args.plates.split(",")]
    except ValueError:
        raise ValueError(f"--plates must be ids like 1,2,3, got "
                         f"{args.plates!r}") from None
    for plate_id in plate_ids:
        get_plate(plate_id)
    return plate_ids


def _physics_model(scenario, args) -> int:
    """Table I against the physics plant (--model --plant physics)."""
    import math

    from vib2move_drake import bench
    from vib2move_drake.physics import physics_table_i

    plate_ids = _plate_ids(args) or range(1, 7)
    model = scenario.planner.model
    result = physics_table_i(
        model, plate_ids=plate_ids, pulses=args.trials or 120,
        fit_pulses=args.fit_pulses,
        duration=scenario.planner.pulse_duration, seed=args.seed,
        params=scenario.station.plate, processes=args.processes,
        progress=not args.json)
    if args.json:
        print(json.dumps({k: v for k, v in result.items()}))
        return 0
    paper = bench.PAPER_TABLE_I
    print(f"Table I on the physics plant: {result['pulses']} test pulses "
          f"of {result['duration']:g} s (slide speed fitted on "
          f"{result['fit_pulses']} others), planner's model (c = "
          f"{result['c']:g}) vs physics plate")
    print(f"  fitted slide speed:    {result['slide_speed'] * 1e3:.2f} mm/s "
          f"(planner's estimate in the scenario: "
          f"{scenario.planner.slide_speed_estimate * 1e3:.2f} mm/s)")
    print(f"  model vs physics:      RMSE position "
          f"{result['rmse_position'] * 1e3:.3f} mm, orientation "
          f"{math.degrees(result['rmse_orientation']):.3f} deg")
    print(f"  no-motion baseline:    RMSE position "
          f"{result['baseline'][0] * 1e3:.3f} mm, orientation "
          f"{math.degrees(result['baseline'][1]):.3f} deg")
    print(f"  paper (Table I, {paper['pulses']} pulses, hardware): RMSE "
          f"position {paper['rmse_position_mm']} mm, orientation "
          f"{paper['rmse_orientation_deg']} deg")
    print(f"  per plate: {'plate':>5} {'n':>4} {'pos mm':>7} {'ori deg':>7} "
          f"{'own fit mm/s':>12} (on n fit pulses)")
    for row in result["per_plate"]:
        print(f"             {row['plate']:>5} {row['pulses']:>4} "
              f"{row['rmse_position'] * 1e3:>7.3f} "
              f"{math.degrees(row['rmse_orientation']):>7.3f} "
              f"{row['slide_speed'] * 1e3:>12.2f} ({row['fit_pulses']})")
    print(f"  cost: {result['sim_per_wall']:.3f} simulated s per wall s per "
          f"process (time step {result['time_step'] * 1e3:g} ms), "
          f"{args.processes} processes")
    return 0

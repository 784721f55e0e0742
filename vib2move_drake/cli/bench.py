"""``vib2move bench``: the paper's Table II (or, --model, Table I) in
simulation."""

from __future__ import annotations

import json
import os
import re


#: --plant's values: the simulated plates (the station's plate configs).
PLANTS = ("limit_surface", "physics")

HELP = ("The paper's experiment in simulation: Table II (reconfigurations "
        "on the six plates) or, with --model, Table I (single pulses).")


#: --goals' values: bench.GOAL_SAMPLERS' names.
GOALS = ("bench", "anywhere")

#: Accepted ranges of the integer options: (low, high).
RANGES = {"trials": (1, 100000), "seed": (0, 2 ** 31 - 1),
          "workers": (0, 1024), "recycle": (0, 100000),
          "fit_pulses": (1, 100000), "identify": (0, 10000)}


def add_arguments(parser):
    parser.add_argument("--trials", type=int, default=None,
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
                        help="stream each finished trial to "
                             "DIR/trials.jsonl and trials.csv (each row "
                             "with the `vib2move sim` command that reruns "
                             "it); at the end write trials.json, "
                             "fig10_errors.png and fig12_path.png; with "
                             "--model: table_i_pulses.csv (a row per "
                             "pulse), table_i.json and table_i.png")
    parser.add_argument("--trial", metavar="PLATE:N", default=None,
                        help="with --out: the trial of fig12_path.png, "
                             "plate PLATE's trial N (0 is the first; "
                             "default the bench's first trial)")
    parser.add_argument("--resume", action="store_true",
                        help="with --out: run only the trials missing from "
                             "DIR/trials.jsonl (same scenario and seed)")
    parser.add_argument("--model", action="store_true",
                        help="Table I: the model's single-pulse error "
                             "against the perturbed plate")
    parser.add_argument("--workers", "--processes", dest="workers",
                        type=int, default=None, metavar="N",
                        help="local Dask worker processes, one thread each "
                             "(default: one per CPU, here "
                             f"{os.cpu_count() or 1}); 0 runs everything in "
                             "this process")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        default=None,
                        help="run on this Dask scheduler's workers instead "
                             "of a local cluster (`dask scheduler` on one "
                             "machine, `dask worker tcp://HOST:PORT` on "
                             "others with the project installed)")
    parser.add_argument("--recycle", type=int, default=None, metavar="N",
                        help="a worker runs its trials in a child process "
                             "replaced every N trials, so memory stays "
                             "bounded (default 25; 0: in the worker "
                             "itself)")
    parser.add_argument("--plates", default=None, metavar="1,2,...",
                        help="only these plate ids (default all six)")
    parser.add_argument("--scenario", metavar="NAME|FILE.yaml",
                        default="sim",
                        help="a bundled scenario or a YAML file with a "
                             "simulated station (default sim)")
    parser.add_argument("--scenario-text", metavar="YAML", default=None,
                        help="YAML applied on top of the scenario")
    parser.add_argument("--plant", choices=PLANTS, default=None,
                        help="the simulated plate (default the "
                             "scenario's, limit_surface in systems/sim.yaml"
                             "); physics is slow (~0.16 simulated s per CPU "
                             "s): with --model, --trials test pulses "
                             "(default 120) after --fit-pulses")
    parser.add_argument("--robot", action="store_true",
                        help="keep the iiwa in the loop as the scenario "
                             "says; by default the bench drives the plate "
                             "with the planar gripper, 1.8x faster, since "
                             "the arm's kinematics change no planner "
                             "decision (tests/test_robot_station.py)")
    parser.add_argument("--identify", type=int, default=0, metavar="N",
                        help="physics plant: first fit the planner's model "
                             "(c, and the slide speed per plate) to N "
                             "single pulses per plate, then run the closed "
                             "loop with it (default 0: the scenario's "
                             "planner)")
    parser.add_argument("--identify-goals-only", action="store_true",
                        help="with --identify: keep the scenario's planner, "
                             "only sample the goals the identified one "
                             "accepts too (the 'before' of the same goals)")
    parser.add_argument("--planners", default=None, metavar="NAME,...",
                        help="Table II of each planner on the same trials "
                             "(goals every one accepts), then a summary "
                             "side by side: paper (!PlannerParams), precise "
                             "(!PrecisePlannerParams); with --out, each in "
                             "DIR/NAME/ and the summary in "
                             "DIR/planners.json and planners.csv (default: "
                             "the scenario's planner alone)")
    parser.add_argument("--goals", choices=GOALS, default=None,
                        help="bench (default): the paper's goals, within "
                             "50 mm and 60 deg of a start within 30 deg; "
                             "anywhere: start and goal anywhere with the "
                             "pad on the plate, start within 60 deg, goal "
                             "within 60 deg of it")
    parser.add_argument("--fit-pulses", type=int, default=None,
                        metavar="N",
                        help="--model --plant physics: pulses the slide "
                             "speed is fitted on (default 40)")


def check_arguments(args):
    """ValueError naming the first option out of its accepted range."""
    for name, (low, high) in RANGES.items():
        value = getattr(args, name)
        if value is not None and not low <= value <= high:
            raise ValueError(f"--{name.replace('_', '-')} = {value} is out "
                             f"of range; accepted range is [{low}, {high}]")
    if args.scheduler is not None and (
            not re.match(r"^(tcp|tls|ws|wss|inproc)://[^\s:/]+(:\d+)?$",
                         args.scheduler)):
        raise ValueError(f"--scheduler = {args.scheduler!r}; accepted "
                         f"form is tcp://HOST:PORT")
    if args.scheduler is not None and args.workers is not None:
        raise ValueError("--workers sizes the local cluster; with "
                         "--scheduler the scheduler's workers run the bench")
    if args.identify_goals_only and not args.identify:
        raise ValueError("--identify-goals-only needs --identify N")
    if args.resume and args.out is None:
        raise ValueError("--resume needs --out DIR (the bench to finish)")
    if args.trial is not None:
        parse_trial(args.trial)
        if args.out is None:
            raise ValueError("--trial picks the trial of DIR/fig12_path.png:"
                             " it needs --out DIR")
    if args.model:
        for name, given in (("--resume", args.resume),
                            ("--identify", args.identify),
                            ("--identify-goals-only",
                             args.identify_goals_only),
                            ("--trial", args.trial is not None),
                            ("--recycle", args.recycle is not None),
                            ("--robot", args.robot),
                            ("--planners", args.planners is not None),
                            ("--goals", args.goals is not None)):
            if given:
                raise ValueError(f"{name} applies to Table II (without "
                                 f"--model)")
    elif args.fit_pulses is not None:
        raise ValueError("--fit-pulses applies to --model --plant physics")


def parse_planners(text: str, known) -> list[str]:
    """--planners NAME,... as a list of the planner names ``known`` (each
    once, at least one)."""
    accepted = (f"accepted planner names are {', '.join(known)}, "
                f"comma-separated, e.g. {','.join(known)}")
    names = [name.strip() for name in text.split(",")]
    if names == [""]:
        raise ValueError(f"--planners = {text!r} names no planner; "
                         f"{accepted}")
    for name in names:
        if name not in known:
            raise ValueError(f"--planners: planner {name!r} is unknown; "
                             f"{accepted}")
        if names.count(name) > 1:
            raise ValueError(f"--planners = {text!r} names planner "
                             f"{name!r} twice; {accepted}")
    return names


def parse_trial(text: str) -> tuple[int, int]:
    """--trial PLATE:N as (plate, trial)."""
    match = re.match(r"^\s*(\d+)\s*:\s*(\d+)\s*$", text)
    if not match:
        raise ValueError(f"--trial = {text!r}; accepted form is PLATE:N, "
                         f"e.g. 1:0 (plate 1's first trial)")
    return int(match.group(1)), int(match.group(2))


def sim_command_prefix(args) -> list[str]:
    """The `vib2move sim` options that load the scenario this bench runs
    (its --scenario, --scenario-text, --plant, --ideal, --robot)."""
    prefix = ["vib2move", "sim"]
    if args.scenario != "sim":
        prefix += ["--scenario", args.scenario]
    if args.scenario_text:
        prefix += ["--scenario-text", args.scenario_text]
    if args.plant:
        prefix += ["--plant", args.plant]
    if args.ideal:
        prefix.append("--ideal")
    if not args.robot:
        prefix.append("--no-robot")
    return prefix


def make_engine(args):
    """The bench.Engine of --workers / --scheduler."""
    from vib2move_drake import bench
    return bench.Engine(workers=args.workers, scheduler=args.scheduler)


def run(args) -> int:
    check_arguments(args)
    plate_ids = _plate_ids(args)
    if args.trial is not None:
        plate, trial = parse_trial(args.trial)
        plates = plate_ids or list(range(1, 7))
        trials = args.trials or 10
        if plate not in plates or trial >= trials:
            raise ValueError(f"--trial {args.trial}: the bench runs plates "
                             f"{plates}, trials 0 to {trials - 1} each")
    # Drake is imported here: the parser must build without it (the Pi).
    from vib2move_drake import bench
    from vib2move_drake.physics import PhysicsPlantParams
    from vib2move_drake.scenario import load_scenario
    from vib2move_drake.sim_station import LimitSurfacePlate

    names = (None if args.planners is None
             else parse_planners(args.planners, bench.PLANNERS))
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
    engine = make_engine(args)
    physics = isinstance(station.plate, PhysicsPlantParams)
    if args.fit_pulses is not None and not physics:
        raise ValueError("--fit-pulses applies to --model --plant physics")
    if args.model and physics:
        if args.out is not None:
            raise ValueError("--out with --model writes the limit-surface "
                             "plate's Table I; --plant physics prints its "
                             "table only")
        return _physics_model(scenario, args, engine, plate_ids)
    if args.model:
        if plate_ids is not None:
            raise ValueError("--plates: Table I of the limit-surface plate "
                             "draws its pulses on all six plates")
        pulses = args.trials or bench.PAPER_TABLE_I["pulses"]
        result = bench.model_bench(scenario, pulses=pulses, seed=args.seed,
                                   engine=engine, progress=not args.json,
                                   out_dir=args.out)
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
            for name, path in result.get("files", {}).items():
                print(f"wrote {name}: {path}")
        return 0
    recycle = bench.DEFAULT_RECYCLE if args.recycle is None else \
        args.recycle
    identified = None
    with engine:
        if args.identify:
            if not isinstance(station.plate, PhysicsPlantParams):
                raise ValueError("--identify fits the model to the physics "
                                 "plant: use it with --plant physics")
            identified = _identify(scenario, args, engine, plate_ids)
        options = dict(
            trials=args.trials or 10, seed=args.seed,
            engine=engine, recycle=recycle, progress=not args.json,
            out_dir=args.out, resume=args.resume, plate_ids=plate_ids,
            planner_by_plate=(None if args.identify_goals_only
                              else identified),
            goal_planners=identified, command=sim_command_prefix(args),
            figure_trial=(parse_trial(args.trial) if args.trial
                          else None),
            goals=args.goals or "bench")
        if names is None:
            result = bench.run_bench(scenario, **options)
        else:
            result = bench.run_planners(scenario, names, **options)
    if names is not None:
        return _print_planners(result, scenario, identified, args.json)
    if args.json:
        print(json.dumps(_json_result(result, identified)))
        return 0
    _print_bench(result, scenario)
    return 0


def _json_result(result, identified) -> dict:
    """The --json fields of one bench.run_bench result."""
    return {"table": result["table"], "identified": identified,
            "wall_time_s": result["wall_time_s"],
            "engine": result["engine"], "cost": result["cost"],
            "ran": result["ran"], "files": result["files"]}


def _print_planners(result, scenario, identified, as_json: bool) -> int:
    """Prints bench.run_planners' result: each planner's Table II, then the
    summary side by side (or it all as JSON)."""
    from vib2move_drake import bench
    if as_json:
        print(json.dumps({
            "summary": result["summary"], "paper": bench.PAPER_TABLE_II,
            "planners": {name: _json_result(r, identified)
                         for name, r in result["planners"].items()},
            "identified": identified, "wall_time_s": result["wall_time_s"],
            "files": result["files"]}))
        return 0
    for name, r in result["planners"].items():
        print(f"== planner {name} (!{bench.PLANNERS[name].__name__})")
        _print_bench(r, scenario)
    print(bench.format_planners(result["summary"]))
    print(f"wall time {result['wall_time_s']:.1f} s")
    for name, path in result["files"].items():
        print(f"wrote {name}: {path}")
    return 0


def _print_bench(result, scenario):
    """Prints one bench.run_bench result: Table II, time, cost, files."""
    from vib2move_drake import bench
    spent = result["cost"]
    print(bench.format_table_ii(result["table"], bench.is_ideal(scenario)))
    print(f"wall time {result['wall_time_s']:.1f} s on {result['engine']} "
          f"({result['ran']} trials run, "
          f"{len(result['trials']) - result['ran']} resumed)")
    print(f"cost: {spent['sim_time_s']:.0f} simulated s in "
          f"{spent['cpu_time_s']:.0f} CPU s = {spent['sim_per_cpu']:.3g} "
          f"simulated s per CPU s; expected wall time on N workers: " +
          ", ".join(f"{n}: {bench.expected_wall_time(result['trials'], n):.0f}"
                    f" s" for n in (1, 2, 8, 32)) +
          f"; largest trial process {spent['max_rss_mb']:.0f} MB")
    for name, path in result["files"].items():
        print(f"wrote {name}: {path}")


def _plate_ids(args):
    """--plates as a list of plate ids (checked), or None."""
    from vib2move_drake.plates import load_plates
    if args.plates is None:
        return None
    known = sorted(load_plates())
    try:
        plate_ids = [int(v) for v in args.plates.split(",")]
    except ValueError:
        raise ValueError(f"--plates = {args.plates!r}; accepted are plate "
                         f"ids {known}, comma-separated, e.g. 1,2,3"
                         ) from None
    for plate_id in plate_ids:
        if plate_id not in known:
            raise ValueError(f"--plates: plate {plate_id} is out of range; "
                             f"accepted plate ids are {known}")
    if len(set(plate_ids)) != len(plate_ids):
        raise ValueError(f"--plates = {args.plates!r} names a plate twice")
    return plate_ids


def _identify(scenario, args, engine, plate_ids) -> dict:
    """--identify: the planner's c and per-plate slide speed fitted to the
    physics plant; {plate_id: {"c", "slide_speed_estimate"}}."""
    import math

    from vib2move_drake.physics import identify_model
    result = identify_model(
        scenario.planner.model, plate_ids=plate_ids or range(1, 7),
        pulses_per_plate=args.identify,
        duration=scenario.planner.pulse_duration, seed=args.seed,
        params=scenario.station.plate, engine=engine,
        progress=not args.json)
    if not args.json:
        print(f"Identified on the physics plant ({args.identify} pulses per "
              f"plate): c = {result['c']:g} (planner's "
              f"{scenario.planner.model.c:g}); per plate: slide speed mm/s, "
              f"RMSE mm / deg (no-motion baseline)")
        for plate_id, fit in sorted(result["plates"].items()):
            print(f"  plate {plate_id}: {fit['slide_speed'] * 1e3:6.2f} mm/s"
                  f"  {fit['rmse_position'] * 1e3:.3f} mm "
                  f"{math.degrees(fit['rmse_orientation']):.3f} deg "
                  f"({fit['baseline'][0] * 1e3:.3f} mm "
                  f"{math.degrees(fit['baseline'][1]):.3f} deg)")
    return {plate_id: {"c": result["c"],
                       "slide_speed_estimate": fit["slide_speed"]}
            for plate_id, fit in result["plates"].items()}


def _physics_model(scenario, args, engine, plate_ids) -> int:
    """Table I against the physics plant (--model --plant physics)."""
    import math

    from vib2move_drake import bench
    from vib2move_drake.physics import physics_table_i

    plate_ids = plate_ids or range(1, 7)
    model = scenario.planner.model
    result = physics_table_i(
        model, plate_ids=plate_ids, pulses=args.trials or 120,
        fit_pulses=args.fit_pulses or 40,
        duration=scenario.planner.pulse_duration, seed=args.seed,
        params=scenario.station.plate, engine=engine,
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
    print(f"  cost: {result['sim_per_cpu']:.3f} simulated s per CPU s of "
          f"a worker (time step {result['time_step'] * 1e3:g} ms, pad mesh "
          f"{scenario.station.plate.pad_resolution * 1e3:g} mm), on "
          f"{engine.describe()}")
    return 0

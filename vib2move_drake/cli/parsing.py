"""Argument types shared by the subcommands (people type mm and degrees)."""

from __future__ import annotations

import argparse
import math


def pose_mm_deg(text: str) -> tuple[float, float, float]:
    """Parses ``X,Y,DEG`` (mm, mm, degrees) into SI (m, m, rad)."""
    parts = text.split(",")
    try:
        if len(parts) != 3:
            raise ValueError
        x_mm, y_mm, deg = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected X,Y,DEG (mm, mm, degrees), e.g. 0,40,0; got {text!r}")
    if not all(math.isfinite(v) for v in (x_mm, y_mm, deg)):
        raise argparse.ArgumentTypeError(f"pose must be finite, got {text!r}")
    return x_mm / 1000.0, y_mm / 1000.0, math.radians(deg)


def positive_int(text: str) -> int:
    """Parses an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}")
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def finite_float(text: str) -> float:
    """Parses a finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}")
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


#: The seeds accepted (what every seeded generator takes).
SEED_RANGE = (0, 2 ** 31 - 1)


def seed_int(text: str) -> int:
    """Parses a seed: an integer in SEED_RANGE."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}")
    low, high = SEED_RANGE
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(
            f"{value} is out of range; accepted range is [{low}, {high}]")
    return value


def plate_id(text: str) -> int:
    """Parses a plate id (an integer; which ids exist is checked later)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a plate id (an integer such as 1), got {text!r}")


def add_task_arguments(parser, *, object_required: bool):
    """The task options every run command takes: --object, --goal, --start,
    --seed (read back by :func:`scenario_with_task`)."""
    parser.add_argument("--object", type=plate_id, required=object_required,
                        default=None if object_required else 1, metavar="N",
                        help="plate id 1-6 from models/plates.yaml" + (
                            "" if object_required else " (default 1)"))
    parser.add_argument("--goal", type=pose_mm_deg, required=True,
                        metavar="X,Y,DEG",
                        help="goal: the finger's pose in the plate frame "
                             "(mm, mm, degrees)")
    parser.add_argument("--start", type=pose_mm_deg, default=None,
                        metavar="X,Y,DEG",
                        help="start pose of the finger in the plate frame "
                             "(mm, mm, degrees; default the scenario's, "
                             "0,-40,0 in systems/sim.yaml). On hardware: "
                             "where the plate is actually held")
    parser.add_argument("--seed", type=seed_int, default=None,
                        help="seed of the simulated plate's differences, "
                             "step noise and camera noise (default the "
                             "scenario's)")


def scenario_with_task(args):
    """The scenario of ``args.scenario`` (a bundled name or a file) with
    ``args.scenario_text`` on top and the task options every run command
    takes applied: ``--object``, ``--goal``, ``--start`` and ``--seed``
    (poses already in SI)."""
    # Drake is imported here, not at the top: the parser of every
    # subcommand must build without Drake (`vib2move relay` on a Pi).
    from vib2move_drake.plates import get_plate
    from vib2move_drake.scenario import load_scenario

    text = getattr(args, "scenario_text", None)
    try:
        scenario = load_scenario(args.scenario, text=text)
    except AssertionError as error:
        # pydrake's yaml_load_typed asserts on some shapes (a mapping where
        # a list goes): still bad input, named.
        raise ValueError(
            f"--scenario {args.scenario!r}" + (" with --scenario-text" if text
                                               else "")
            + f": a field has the wrong shape (a list expected? near "
            f"{str(error)!r})") from None
    if args.object is not None:
        try:
            get_plate(args.object)      # ValueError naming the known ids
        except ValueError as error:
            raise ValueError(f"--object: {error}") from None
        scenario.task.object_id = args.object
    scenario.task.goal = list(args.goal)
    if args.start is not None:
        scenario.task.start = list(args.start)
    if args.seed is not None:
        scenario.seed = args.seed
    return scenario


"""What ``vib2move sim`` and ``vib2move run`` share: their options, the one
run path (vib2move_drake.run.run_reconfiguration), the outputs and the exit
status.

Exit status (``--dry-run``: 0 when its poses were all reached, else 1):
0 goal reached (``RunResult.success``: every stage finished
and the final pose within the planner's tolerances), 1 not reached (the
planner failed, or finished outside the tolerances), 2 bad input (nothing
moved), 3 the run was stopped by an error (a silent status channel, a
refused command, another error), 130 Ctrl-C / SIGTERM.  Every stop leaves
the vibration off and writes the log and HTML recorded so far.

Signals: while a command runs, SIGINT and SIGTERM only ask the run to stop
(:class:`StopSignals`); the run checks between short steps and stops the
same way as for any other reason, so no signal is lost inside Drake and
none interrupts the writing of the files.  A second signal raises
KeyboardInterrupt at once (the clean-up still runs).

Drake is imported inside :func:`run_command` only: the ``vib2move`` parser
imports every subcommand module, and ``vib2move relay`` runs on a Raspberry
Pi without Drake.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

from vib2move_drake.cli.parsing import (add_task_arguments, finite_float,
                                        scenario_with_task)

#: Exit status when the run was stopped by an error (not the planner).
EXIT_STOPPED = 3
#: Exit status after Ctrl-C or SIGTERM.
EXIT_INTERRUPTED = 130
#: Where ``vib2move run`` writes its log unless --out-dir / --log say
#: otherwise (``vib2move sim``: the current directory, as before).
DEFAULT_OUT_DIR = "out"
#: Pulse slots of ``--dry-run`` without a number (run.DRY_RUN_POSES; here
#: too because this module is imported without Drake).
DRY_RUN_POSES = 5


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that the run stops the same way."""


class StopSignals:
    """A context manager: SIGINT and SIGTERM set a flag instead of raising
    (``requested()``: "Ctrl-C", "SIGTERM" or None); a second one raises
    KeyboardInterrupt (Terminated for SIGTERM).  Restores the previous
    handlers on exit.  Outside the main thread it does nothing."""

    NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM"}

    def __init__(self):
        self.reason = None
        self._previous = {}

    def requested(self):
        return self.reason

    def _handle(self, signum, frame):
        if self.reason is None:
            self.reason = self.NAMES.get(signum, f"signal {signum}")
            return
        if signum == signal.SIGTERM:
            raise Terminated("SIGTERM")
        raise KeyboardInterrupt(self.NAMES.get(signum, ""))

    def __enter__(self):
        try:
            for signum in self.NAMES:
                self._previous[signum] = signal.signal(signum, self._handle)
        except ValueError:          # not the main thread
            pass
        return self

    def __exit__(self, *exc):
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        return False


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is less than 1")
    return value


def add_run_arguments(parser, *, default_scenario: str | None,
                      default_out_dir: str = DEFAULT_OUT_DIR):
    """The options of a run: scenario, overlay, task, outputs.
    ``default_out_dir``: where a bare --log name (and the default LCM log)
    goes ("." for ``vib2move sim``, which writes nothing unasked)."""
    parser.add_argument(
        "--scenario", metavar="NAME|FILE.yaml", default=default_scenario,
        required=default_scenario is None,
        help="a bundled scenario (sim, sim_physics, loopback, hardware) or "
             "a YAML file; its `station` picks the station" + (
                 f" (default {default_scenario})" if default_scenario
                 else ""))
    parser.add_argument(
        "--scenario-text", metavar="YAML", default=None,
        help="YAML applied on top of the scenario, e.g. "
             "'{seed: 3, planner: {r_error: 0.004}}'; a station's fields "
             "need its tag: '{station: !LoopbackStation {devices: [iiwa]}}'")
    add_task_arguments(parser, object_required=default_scenario is None)
    parser.add_argument("--json", action="store_true",
                        help="print the result as JSON")
    parser.add_argument("--meshcat", action="store_true",
                        help="show the run live in Drake's Meshcat "
                             "(localhost; the URL is printed), at real time")
    parser.add_argument("--realtime-rate", type=finite_float, default=None,
                        metavar="R",
                        help="simulated seconds per wall second (default 1 "
                             "with --meshcat, else the scenario's "
                             "simulator.target_realtime_rate; hardware: 1)")
    parser.add_argument("--html", metavar="OUT.html", default=None,
                        help="record the drawing and write it as a "
                             "standalone HTML file that plays it offline")
    parser.add_argument("--log", metavar="RUN.npz|RUN.lcmlog", default=None,
                        help="the run's log: .npz (every signal of a "
                             "simulated-station run) or .lcmlog (the LCM "
                             "bus of a loopback or hardware run, always "
                             "written; default vib2move-run-<date>-<time>"
                             ".lcmlog); a bare name goes into --out-dir, a "
                             "path with a folder is used as given; "
                             "`vib2move replay` shows either")
    parser.add_argument("--out-dir", metavar="DIR", default=default_out_dir,
                        help="the folder of the run's log when --log is a "
                             "bare name or not given (made if missing; "
                             f"default {default_out_dir}" + (
                                 "/" if default_out_dir != "." else
                                 ": the current directory") + ")")
    parser.add_argument(
        "--dry-run", metavar="N", nargs="?", type=positive_int,
        const=DRY_RUN_POSES, default=None,
        help="vibration disabled at the source (the relay is never switched "
             "on: every vibration command and heartbeat sent is OFF): the "
             "arm goes through the plan's first N poses (pulse slots, "
             f"default {DRY_RUN_POSES}) to check reachability and "
             "clearances, then the run ends with 'dry run: N poses "
             "reached, vibration never on' and exit 0 (1 if the planner "
             "failed or a pose was unreachable before N)")
    parser.add_argument("--dump-scenario", action="store_true",
                        help="print the whole scenario (every field, as "
                             "YAML) and exit without running")


def check_output(option: str, path: str, suffix: str):
    """ValueError naming ``option`` unless ``path`` ends in ``suffix`` and
    can be written (not a directory, its folder exists, and a file can be
    opened there: tried, so /proc or a read-only mount are caught before
    anything runs; an existing file is not changed)."""
    target = Path(path)
    if not str(path).strip():
        raise ValueError(f"{option}: an empty file name")
    if target.suffix != suffix:
        raise ValueError(f"{option} {path!r} must end in {suffix}")
    if target.is_dir():
        raise ValueError(f"{option} {path!r} is a directory; give a file")
    folder = target.parent
    if not folder.is_dir():
        raise ValueError(f"{option} {path!r}: folder {str(folder)!r} does "
                         f"not exist")
    existed = target.exists()
    try:
        with open(target, "ab"):
            pass
    except OSError as error:
        raise ValueError(f"{option} {path!r}: cannot be written "
                         f"({error.strerror or error})") from None
    if not existed:
        try:
            target.unlink()
        except OSError:
            pass


def out_dir(path: str) -> Path:
    """The output folder ``path`` (--out-dir), made if missing; ValueError
    naming --out-dir if it is a file, cannot be made or cannot be
    written (tried: a temporary file is opened and removed)."""
    if not str(path).strip():
        raise ValueError("--out-dir: an empty folder name")
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"--out-dir {path!r} is a file; give a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"--out-dir {path!r}: cannot be made "
                         f"({error.strerror or error})") from None
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise ValueError(f"--out-dir {path!r}: cannot be written "
                         f"({error.strerror or error})") from None
    return folder


def _in_out_dir(args, name: str) -> str:
    """``name`` if it names a folder, else ``name`` in --out-dir (made if
    missing; "." stays the current directory)."""
    if os.path.dirname(name) or not str(name).strip():
        return name
    where = getattr(args, "out_dir", DEFAULT_OUT_DIR)
    if where is None or where == ".":
        return name
    return str(out_dir(where) / name)


def _check_suffix(option: str, path: str, suffix: str):
    if not str(path).strip():
        raise ValueError(f"{option}: an empty file name")
    if Path(path).suffix != suffix:
        raise ValueError(f"{option} {path!r} must end in {suffix}")


def _log_path(args, lcm_station: bool):
    """The log file the run writes (checked), or None: --log (a bare name
    in --out-dir), else on LCM stations a dated .lcmlog in --out-dir."""
    if lcm_station:
        path = args.log
        if path is None:
            path = time.strftime("vib2move-run-%Y%m%d-%H%M%S.lcmlog")
        else:
            _check_suffix("--log", path, ".lcmlog")
        path = _in_out_dir(args, path)
        check_output("--log", path, ".lcmlog")
        return path
    if args.log is not None:
        if Path(args.log).suffix == ".lcmlog":
            raise ValueError(f"--log {args.log!r}: an .lcmlog records the "
                             f"LCM bus of a loopback or hardware run; the "
                             f"sim station has none (give a .npz)")
        _check_suffix("--log", args.log, ".npz")
        path = _in_out_dir(args, args.log)
        check_output("--log", path, ".npz")
        return path
    return args.log


def run_command(args, adjust=None) -> int:
    """Loads the scenario of ``args`` (``adjust(scenario)`` may change it),
    checks every input and output path, runs it and prints the outcome;
    returns the exit status.  SIGINT and SIGTERM only ask the run to stop
    from the start of the command on (StopSignals), so one that comes
    while the scenario loads or the diagram builds stops the run before it
    moves anything."""
    with StopSignals() as signals:
        status = _run_command(args, adjust, signals)
    if args.meshcat and status in (0, 1):
        keep_meshcat_open()
    return status


def _run_command(args, adjust, signals) -> int:
    from vib2move_drake.hardware.lcm_systems import StatusTimeoutError
    from vib2move_drake.planner import Stage
    from vib2move_drake.run import RunInputError, run_reconfiguration
    from vib2move_drake.scenario import dump_scenario, validate

    scenario = scenario_with_task(args)
    if adjust is not None:
        adjust(scenario)
    validate(scenario)
    if scenario.station_kind == "loopback":
        from vib2move_drake.hardware.faults import validate_faults
        from vib2move_drake.hardware.loopback import driver_channels
        validate_faults(scenario.station.faults,
                        list(driver_channels(scenario.hardware)))
    if args.dump_scenario:
        print(dump_scenario(scenario), end="")
        return 0
    if args.realtime_rate is not None and args.realtime_rate < 0:
        raise ValueError(f"--realtime-rate = {args.realtime_rate:g}; "
                         "accepted range is [0, inf) (0: as fast as "
                         "possible)")
    if args.html is not None:
        check_output("--html", args.html, ".html")
    kind = scenario.station_kind
    log_path = _log_path(args, kind != "sim")
    out = sys.stderr if args.json else sys.stdout   # keep the JSON clean
    meshcat = None
    if args.meshcat:
        from pydrake.geometry import Meshcat
        meshcat = Meshcat()
        print(f"Meshcat: {meshcat.web_url()}  (open it in a browser)",
              file=out, flush=True)
    # Progress goes to the log (stderr, timestamped: runs are unattended);
    # the outcome below stays print.
    from vib2move_drake.devices.console import configure_logging
    log = configure_logging().getChild("run")
    where = ("simulating" if kind == "sim" else
             f"station {kind}, LCM {scenario.hardware.lcm_url}")
    log.info(f"{where}; Ctrl-C stops the run, vibration off, and keeps the "
             f"log/HTML recorded so far" + (f" ({log_path})" if log_path
                                            else ""))
    last = {"stage": None, "t": 0.0}
    # The physics plate runs at ~0.15x real time: say how far it is.
    slow = type(scenario.simulated_plate).__name__ == "PhysicsPlantParams"

    def progress(t, stage):
        if args.json:
            return
        if stage != last["stage"] or (slow and t - last["t"] >= 5.0):
            last["stage"], last["t"] = stage, t
            name = (Stage(stage).name.lower() if stage in set(
                Stage.__members__.values()) else str(stage))
            log.info(f"t = {t:6.2f} s  stage {name}")

    try:
        result = run_reconfiguration(
            scenario, log_path=log_path, meshcat=meshcat,
            html_path=args.html, realtime_rate=args.realtime_rate,
            progress=progress if kind != "sim" or slow else None,
            stop_requested=signals.requested, dry_run=args.dry_run)
    except KeyboardInterrupt as stop:
        what = "SIGTERM" if isinstance(stop, Terminated) else "Ctrl-C"
        _stopped(args, f"interrupted ({what})", log_path,
                 interrupted=True)
        return EXIT_INTERRUPTED
    except StatusTimeoutError as error:
        _stopped(args, str(error), log_path)
        return EXIT_STOPPED
    except RunInputError:
        raise                   # refused before anything ran: exit 2
    except (RuntimeError, OSError, ArithmeticError, ValueError) as error:
        # (a ValueError here comes from the run, not from the input,
        # which is all checked above: the run was stopped.)
        _stopped(args, f"{type(error).__name__}: {error}", log_path)
        return EXIT_STOPPED
    if result.interrupted is not None:
        if args.json:
            print(json.dumps(result.summary()))
        _stopped(args, f"interrupted ({result.interrupted})", log_path,
                 interrupted=True, quiet_json=True)
        return EXIT_INTERRUPTED
    if args.json:
        print(json.dumps(result.summary()))
    else:
        print_outcome(result)
    report_files(args, log_path)
    if result.dry_run is not None:
        return 0 if result.dry_run["complete"] else 1
    return 0 if result.success else 1


def print_outcome(result):
    """The summary lines of a run: outcome and reason, final error (mm,
    degrees) of the pose it is scored on, pulses and timing, stages, and
    on LCM stations what was rejected and whether the relay confirmed
    off."""
    if result.dry_run is not None:
        print(result.reason if result.dry_run["complete"]
              else f"FAILED: {result.reason}")
    else:
        print(f"{'success' if result.success else 'FAILED'}: "
              f"{result.reason}")
    if not result.success and result.all_stages_finished:
        print("all stages finished, but the goal is not within the "
              "planner's tolerances")
    print(f"final error ({result.scored_on} vs goal): "
          f"{result.final_error_mm:.2f} mm, {result.final_error_deg:.2f} deg")
    print(f"pulses {result.pulses}, simulated time {result.sim_time_s:.2f} "
          f"s, wall {result.wall_time_s:.2f} s")
    print("stages: " + ", ".join(
        f"{s['stage']} at {s['t_s']:.2f} s" for s in result.stages))
    if result.station != "sim":
        print("rejected: " + ("none" if not result.rejected else "; ".join(
            f"{channel} " + ", ".join(f"{n} {kind}" for kind, n in
                                      counts.items())
            for channel, counts in result.rejected.items())))
        if result.relay_off is False:
            print("WARNING: the relay did not confirm off; check it "
                  "(it switches off by itself without heartbeats)")


def _stopped(args, reason: str, log_path, interrupted: bool = False,
             quiet_json: bool = False):
    """Prints why the run stopped (vibration off was sent, log closed)."""
    if args.json:
        if not quiet_json:
            print(json.dumps({"success": False, "stopped": True,
                              "reason": reason, "log": log_path}))
    elif interrupted:
        print(f"{reason}: vibration off", file=sys.stderr)
    else:
        print(f"STOPPED: {reason}", file=sys.stderr)
        print("vibration off sent" + (f"; log: {log_path}" if log_path
                                      else ""), file=sys.stderr)
    report_files(args, log_path)


def report_files(args, log_path):
    """Prints where the log and HTML file are, with their sizes."""
    out = sys.stderr if args.json else sys.stdout
    if log_path is not None and Path(log_path).is_file():
        print(f"log: {log_path} ({Path(log_path).stat().st_size / 1e3:.0f} "
              f"kB); replay it with: vib2move replay {log_path}", file=out)
    if args.html is not None and Path(args.html).is_file():
        size = Path(args.html).stat().st_size
        print(f"HTML replay: {args.html} ({size / 1e6:.2f} MB), open it in "
              "a browser (works offline)", file=out)


def keep_meshcat_open():
    """In a terminal, keeps the Meshcat server (and so the browser's view)
    up until Enter is pressed; returns at once otherwise."""
    if sys.stdin is not None and sys.stdin.isatty():
        try:
            input("press Enter to close Meshcat ")
        except (EOFError, KeyboardInterrupt):
            pass

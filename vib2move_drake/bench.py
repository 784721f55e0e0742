"""The paper's experiments in simulation: Table II (closed-loop
reconfiguration on the six plates) and Table I (the model's single-pulse
error against the perturbed plate), run on Dask distributed.

Table II: per plate, ``trials`` reconfigurations.  Starts: the finger
anywhere on the plate with the pad fully on it, the relative angle uniform
in +-``START_ANGLE``; goals sampled as the paper did: within 50 mm and
+-60 deg of the start, discarding goals the planner refuses
(:func:`vib2move_drake.controller.check_goal`: a gripper angle outside the
range, the pad off the plate, no lever arm).  Every trial has its own seed
(plate variation, step noise, camera noise) derived from the bench seed.
Goals "anywhere" (:func:`sample_anywhere`): start and goal anywhere with
the pad on the plate, within +-60 deg.  :func:`run_planners` runs Table II
for each planner of PLANNERS on the same trials (the goals all accept) and
summarises them side by side.

Each trial is a pure function of the scenario's YAML text and its
:class:`Trial` (:func:`trial_row`), so a worker on another machine with the
project installed can run it, and a bench's rows are the same whether it ran
in this process, on a local cluster of 1 or 8 workers or on a remote
scheduler.  :class:`Engine` is where the trials run: in this process
(``workers=0``), on a ``distributed.LocalCluster`` of processes (one thread
each) or on an existing scheduler (``scheduler="tcp://HOST:PORT"``).  Drake
keeps every Python system ever added to a diagram alive, so a worker runs
its trials in a child process it replaces every ``recycle`` trials
(:func:`serve`); memory stays bounded.  Rows stream to ``out_dir`` as they
finish (trials.jsonl, trials.csv) and ``resume`` runs only the missing
trials.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import hashlib
import json
import math
import os
import shlex
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from vib2move_drake import limit_surface
from vib2move_drake.cli.parsing import pose_mm_deg
from vib2move_drake.controller import check_goal
from vib2move_drake.engine import PROGRESS_TOPIC, Engine
from vib2move_drake.planner import PlannerParams
from vib2move_drake.plotting import (plot_error_distribution,
                                     plot_model_errors, plot_stage_path)
from vib2move_drake.plates import PlateSpec, load_plates
from vib2move_drake.run import planner_for, run_reconfiguration
from vib2move_drake.scenario import PLANNER_NAMES, load_scenario
from vib2move_drake.se2 import wrap_angle
from vib2move_drake.sim_station import LimitSurfacePlate, sample_variation

#: Goals lie within this distance (m) and angle (rad) of the start (paper).
GOAL_DISTANCE = 0.05
GOAL_ANGLE = math.radians(60.0)
#: Start relative angles are uniform in +- this, rad (the paper's goals;
#: goals anywhere: ANYWHERE_START_ANGLE).
START_ANGLE = math.radians(30.0)
ANYWHERE_START_ANGLE = math.radians(60.0)
#: The paper's Table II average and Table I figures (mm, degrees).
PAPER_TABLE_II = {"rmse_position_mm": 5.91, "rmse_orientation_deg": 1.21}
PAPER_TABLE_I = {"rmse_position_mm": 1.849, "rmse_orientation_deg": 2.189,
                 "pulses": 1564}


def _pad_box(plate: PlateSpec, params) -> tuple[float, float]:
    """Half width and half height (m) of the box the pad's centre stays in
    for the pad to be on ``plate``."""
    pad = params.model.pad_radius
    return plate.width / 2 - pad, plate.height / 2 - pad


def _first_accepted(plate: PlateSpec, draw, planners, max_tries: int):
    """(start, goal, discarded): the first pair ``draw()`` returns that every
    planner params of ``planners`` accepts
    (:func:`vib2move_drake.controller.check_goal`), and how many were
    discarded."""
    for discarded in range(max_tries):
        start, goal = draw()
        try:
            for p in planners:
                check_goal(plate, start, goal, p)
        except ValueError:
            continue
        return start, goal, discarded
    raise RuntimeError(f"no acceptable goal for plate {plate.id} in "
                       f"{max_tries} samples")


def sample_trial(plate: PlateSpec, rng: np.random.Generator,
                 params: PlannerParams, max_tries: int = 10000,
                 also=()):
    """A (start, goal, discarded) triple: relative poses q_r (m, m, rad) that
    the planner accepts (and every planner params of ``also``), and how many
    sampled goals were discarded.  The paper's goals: within GOAL_DISTANCE
    and GOAL_ANGLE of the start."""
    hx, hy = _pad_box(plate, params)

    def draw():
        start = np.array([rng.uniform(-hx, hx), rng.uniform(-hy, hy),
                          rng.uniform(-START_ANGLE, START_ANGLE)])
        radius = GOAL_DISTANCE * math.sqrt(rng.uniform())
        bearing = rng.uniform(-math.pi, math.pi)
        goal = start + [radius * math.cos(bearing),
                        radius * math.sin(bearing),
                        rng.uniform(-GOAL_ANGLE, GOAL_ANGLE)]
        return start, goal

    return _first_accepted(plate, draw, (params, *also), max_tries)


def sample_anywhere(plate: PlateSpec, rng: np.random.Generator,
                    params, max_tries: int = 10000, also=()):
    """As :func:`sample_trial`, goals anywhere: the start anywhere with the
    pad on the plate, its relative angle uniform in +-ANYWHERE_START_ANGLE;
    the goal point anywhere with the pad on the plate, its angle within
    +-GOAL_ANGLE of the start's (m, m, rad)."""
    hx, hy = _pad_box(plate, params)

    def draw():
        start = np.array([rng.uniform(-hx, hx), rng.uniform(-hy, hy),
                          rng.uniform(-ANYWHERE_START_ANGLE,
                                      ANYWHERE_START_ANGLE)])
        goal = np.array([rng.uniform(-hx, hx), rng.uniform(-hy, hy),
                         start[2] + rng.uniform(-GOAL_ANGLE, GOAL_ANGLE)])
        return start, goal

    return _first_accepted(plate, draw, (params, *also), max_tries)


#: make_trials' goal samplers: name -> (sampler, the words added to the
#: rng's seed [seed, plate id] so that each sampler has its own stream).
GOAL_SAMPLERS = {"bench": (sample_trial, ()),
                 "anywhere": (sample_anywhere, (1,))}


@dataclasses.dataclass
class Trial:
    """One bench trial's inputs."""
    plate_id: int
    trial: int
    seed: int
    start: list
    goal: list
    discarded: int


def make_trials(scenario, trials: int, seed: int, plate_ids=None,
                goal_planners: dict | None = None, also=(),
                goals: str = "bench") -> list[Trial]:
    """The bench's trials, reproducible from (``seed``, plate id), sampled
    by the GOAL_SAMPLERS ``goals``; the goals are those the scenario's
    planner accepts and every planner params of ``also`` too; with
    ``goal_planners`` ({plate_id: planner changes}, see
    :func:`plate_scenarios`) also those planners so changed (so a bench with
    a changed planner and one without run the same goals)."""
    if goals not in GOAL_SAMPLERS:
        raise ValueError(f"goals = {goals!r}; accepted are "
                         f"{', '.join(GOAL_SAMPLERS)}")
    sampler, stream = GOAL_SAMPLERS[goals]
    # (Each as the run will use it: run.planner_for.)
    params = planner_for(scenario).validate()
    also = tuple(planner_for(scenario, p) for p in also)
    plates = load_plates()
    out = []
    for plate_id in plate_ids or sorted(plates):
        rng = np.random.default_rng([seed, plate_id, *stream])
        others = also
        if goal_planners and goal_planners.get(plate_id):
            others += tuple(_changed_planner(p, goal_planners[plate_id])
                            for p in (params, *also))
        for i in range(trials):
            start, goal, discarded = sampler(plates[plate_id], rng, params,
                                             also=others)
            out.append(Trial(plate_id, i, int(rng.integers(2 ** 31)),
                             command_pose(start), command_pose(goal),
                             discarded))
    return out


def command_pose(q) -> list[float]:
    """The pose (m, m, rad) that ``q``'s text on a trial's command line
    (:func:`trial_command`: mm, mm, degrees) parses back to.  A trial keeps
    that pose, so its command reruns it bit for bit: not every float in
    metres is some float in millimetres divided by 1000, and the precise
    planner's path parts from the last bit."""
    return list(pose_mm_deg(_pose_text([float(v) for v in q])))


# --- One trial: a pure function of (scenario YAML, Trial) -------------------

#: Row fields that depend on the machine, not on the trial: left out when
#: benches are compared (:func:`comparable`).
TIMING_FIELDS = ("wall_time_s", "cpu_time_s", "rss_mb")
#: Wall seconds between two progress reports of a running trial.
PROGRESS_INTERVAL = 1.0
#: Trials a worker's child process runs before it is replaced (see
#: :func:`serve`): Drake keeps every Python system of every diagram, about
#: 2.4 MB per limit-surface episode and 3.6 MB per physics episode
#: (examples/benchmark_physics_closed_loop.py --memory).
DEFAULT_RECYCLE = 25


def scenario_text(scenario) -> str:
    """The scenario as the YAML text the workers load."""
    return yaml_dump_typed(scenario)


def trial_scenario(text: str, trial: Trial):
    """The Scenario of one trial: ``text`` (YAML) with the trial's seed,
    plate, start and goal."""
    scenario = load_scenario(data=text)
    scenario.seed = trial.seed
    scenario.task.object_id = trial.plate_id
    scenario.task.start = list(trial.start)
    scenario.task.goal = list(trial.goal)
    return scenario


def _number_text(value: float, to_si, from_si) -> str:
    """The shortest repr near ``from_si(value)`` that ``to_si`` maps back to
    ``value`` exactly (the command line's mm / degrees parse to the trial's
    own floats); the plain repr if none of the neighbours does."""
    guess = from_si(value)
    candidate = guess
    for _ in range(8):
        if to_si(float(repr(candidate))) == value:
            return repr(candidate)
        candidate = float(np.nextafter(candidate, math.inf if to_si(
            candidate) < value else -math.inf))
    return repr(guess)


def _pose_text(q) -> str:
    x = _number_text(q[0], lambda v: v / 1000.0, lambda v: v * 1e3)
    y = _number_text(q[1], lambda v: v / 1000.0, lambda v: v * 1e3)
    phi = _number_text(q[2], math.radians, math.degrees)
    return f"{x},{y},{phi}"


#: The `vib2move sim` options of the bench's default scenario (the bundled
#: sim with the planar gripper).
DEFAULT_COMMAND = ("vib2move", "sim", "--no-robot")


def trial_command(trial: Trial, prefix=DEFAULT_COMMAND) -> str:
    """The `vib2move sim` command line that runs ``trial`` alone:
    ``prefix`` (the program and the scenario's options) with the trial's
    plate, start, goal (mm, mm, degrees, exact) and seed."""
    return shlex.join([*prefix, "--object", str(trial.plate_id),
                       "--start", _pose_text(trial.start),
                       "--goal", _pose_text(trial.goal),
                       "--seed", str(trial.seed)])


def command_prefix(text: str) -> list[str]:
    """`vib2move sim` options that load the scenario YAML ``text`` (up to
    the trial's seed and task): DEFAULT_COMMAND (or it with the robot) when
    ``text`` is the bundled sim scenario, else the whole YAML as
    --scenario-text."""
    probe = Trial(1, 0, 0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0)
    mine = scenario_text(trial_scenario(text, probe))
    for prefix in (DEFAULT_COMMAND, ("vib2move", "sim")):
        default = load_scenario("sim")
        if "--no-robot" in prefix:
            default.robot.enabled = False
        if scenario_text(trial_scenario(scenario_text(default),
                                        probe)) == mine:
            return list(prefix)
    return ["vib2move", "sim", "--scenario-text", text]


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


def trial_row(text: str, trial, record_path: bool = False,
              progress=None) -> dict:
    """Runs one trial of the scenario YAML ``text``; its row (mm, degrees,
    s): the trial's inputs, then every field of ``RunResult.summary()``
    (but the log path), ``wall_time_s`` and ``cpu_time_s``; with
    ``record_path`` also ``_path`` and ``_stages``.  ``progress(t)`` is
    called with the simulated time about every 0.5 s of it."""
    if isinstance(trial, dict):
        trial = Trial(**trial)
    cpu = time.process_time()
    result = run_reconfiguration(
        trial_scenario(text, trial), record_path=record_path,
        progress=lambda t, stage: progress and progress(t))
    row = {"plate": trial.plate_id, "trial": trial.trial,
           "seed": trial.seed,
           "start_x_mm": trial.start[0] * 1e3,
           "start_y_mm": trial.start[1] * 1e3,
           "start_phi_deg": math.degrees(trial.start[2]),
           "goal_x_mm": trial.goal[0] * 1e3,
           "goal_y_mm": trial.goal[1] * 1e3,
           "goal_phi_deg": math.degrees(trial.goal[2]),
           "discarded_goals": trial.discarded}
    for key, value in result.summary().items():
        if key != "log":
            row.setdefault(key, _jsonable(value))
    row["wall_time_s"] = result.wall_time_s
    row["cpu_time_s"] = time.process_time() - cpu
    if record_path and result.path is not None:
        row["_path"] = result.path.tolist()
        row["_stages"] = result.stages
    return row


def comparable(rows) -> list[dict]:
    """``rows`` without the TIMING_FIELDS and the recorded path ("_"
    fields), in (plate, trial) order."""
    return [{k: v for k, v in r.items() if k not in TIMING_FIELDS
             and not k.startswith("_")}
            for r in sorted(rows, key=lambda r: (r["plate"], r["trial"]))]


def _rss_mb() -> float:
    try:
        import psutil
        return psutil.Process().memory_info().rss / 1e6
    except ImportError:     # psutil comes with distributed
        return math.nan


def serve(argv=None):
    """A worker's child process: reads one JSON job a line on stdin
    ({"text", "trial", "record_path"}), runs :func:`trial_row`, writes
    {"t": simulated s} lines while it runs and then {"row": row} (or
    {"error": traceback}) on its stdout.  Whatever else prints goes to
    stderr.  Exits at end of input or when its parent dies."""
    out = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(2.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()
    for line in sys.stdin:
        job = json.loads(line)
        last = [0.0]

        def progress(t):
            now = time.monotonic()
            if now - last[0] >= PROGRESS_INTERVAL:
                last[0] = now
                out.write(json.dumps({"t": t}) + "\n")

        try:
            row = trial_row(job["text"], job["trial"], job["record_path"],
                            progress)
            row["rss_mb"] = _rss_mb()
            out.write(json.dumps({"row": row}) + "\n")
        except BaseException:   # noqa: BLE001 -- reported to the parent
            out.write(json.dumps({"error": traceback.format_exc()}) + "\n")


class _Child:
    """The child process (:func:`serve`) a worker thread runs its trials
    in, replaced after ``recycle`` trials (one per thread: a worker with
    several threads runs several children)."""

    _local = threading.local()

    def __init__(self):
        self.process = subprocess.Popen(
            [sys.executable, "-c",
             "from vib2move_drake.bench import serve; serve()"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
            bufsize=1)
        self.trials = 0

    @classmethod
    def get(cls, recycle: int) -> "_Child":
        child = getattr(cls._local, "child", None)
        if child is not None and (child.trials >= recycle
                                  or child.process.poll() is not None):
            child.close()
            child = None
        if child is None:
            child = cls._local.child = _Child()
        return child

    def run(self, job: dict, progress) -> dict:
        self.trials += 1
        self.process.stdin.write(json.dumps(job) + "\n")
        self.process.stdin.flush()
        for line in self.process.stdout:
            message = json.loads(line)
            if "t" in message:
                progress(message["t"])
            elif "row" in message:
                return message["row"]
            else:
                raise RuntimeError(f"trial {job['trial']} failed in the "
                                   f"child process:\n{message['error']}")
        raise RuntimeError(f"the child process running trial "
                           f"{job['trial']} died (exit status "
                           f"{self.process.wait()})")

    def close(self):
        try:
            self.process.stdin.close()
            self.process.wait(timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            self.process.kill()
        if getattr(_Child._local, "child", None) is self:
            _Child._local.child = None


def run_trial_task(text: str, trial: dict, record_path: bool = False,
                   recycle: int = DEFAULT_RECYCLE) -> dict:
    """What a Dask worker runs for one trial: :func:`trial_row` in its
    child process (``recycle`` > 0) or in itself (0), reporting the
    simulated time on PROGRESS_TOPIC."""
    key = (trial["plate_id"], trial["trial"])
    try:
        from distributed import get_worker
        worker = get_worker()
    except (ImportError, ValueError):
        worker = None
    last = [0.0]

    def progress(t):
        now = time.monotonic()
        if worker is not None and now - last[0] >= PROGRESS_INTERVAL:
            last[0] = now
            worker.log_event(PROGRESS_TOPIC, {"key": key, "t": t})

    if recycle <= 0:
        row = trial_row(text, trial, record_path, progress)
        row["rss_mb"] = _rss_mb()
        return row
    return _Child.get(recycle).run(
        {"text": text, "trial": trial, "record_path": record_path},
        progress)


# --- Streaming the rows ---------------------------------------------------------

#: bench_meta.json fields a resumed bench must share: field -> (what it
#: names, its value in a bench written before the field existed).
RESUME_FIELDS = {"scenario_sha1": ("scenario", None), "seed": ("seed", None),
                 "goals": ("goal sampler", "bench"),
                 "also_sha1": ("set of planners checking the goals", None)}


class TrialLog:
    """The rows of a bench in ``out_dir``, appended as they finish:
    trials.jsonl (every field, one JSON row a line: what ``resume`` reads)
    and trials.csv (the public fields), with bench_meta.json saying what
    was run."""

    def __init__(self, out_dir, *, meta: dict, resume: bool = False):
        self.dir = Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.jsonl = self.dir / "trials.jsonl"
        self.csv = self.dir / "trials.csv"
        meta_file = self.dir / "bench_meta.json"
        self.rows = self._read() if self.jsonl.exists() else []
        if self.rows and not resume:
            raise ValueError(
                f"--out {str(self.dir)!r} already holds {len(self.rows)} "
                f"trials; --resume finishes that bench, or choose another "
                f"directory")
        if resume and meta_file.exists():
            old = json.loads(meta_file.read_text())
            for key, (what, before) in RESUME_FIELDS.items():
                if old.get(key, before) != meta.get(key, before):
                    raise ValueError(
                        f"--resume: {str(self.dir)!r} holds a bench with "
                        f"another {what} ({old.get(key, before)!r}, "
                        f"now {meta.get(key, before)!r})")
        meta_file.write_text(json.dumps(meta, indent=1))
        # A line cut by an interruption is dropped: rewrite the good ones.
        with open(self.jsonl, "w") as f:
            for row in self.rows:
                f.write(json.dumps(row) + "\n")
        self._write_csv(self.rows)

    def _read(self) -> list[dict]:
        rows = []
        for line in self.jsonl.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                continue
        return rows

    @property
    def done(self) -> set:
        """The (plate, trial, seed) keys already run."""
        return {(r["plate"], r["trial"], r["seed"]) for r in self.rows}

    def append(self, row: dict):
        self.rows.append(row)
        with open(self.jsonl, "a") as f:
            f.write(json.dumps(row) + "\n")
        fields = self._fields(self.rows[:1])
        new = not self.csv.exists() or self.csv.stat().st_size == 0
        with open(self.csv, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fields,
                                    extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow(_csv_row(row))

    @staticmethod
    def _fields(rows) -> list[str]:
        fields = []
        for r in rows:
            fields += [k for k in r if not k.startswith("_")
                       and k not in fields]
        return fields

    def _write_csv(self, rows):
        write_csv(self.csv, rows)


def write_csv(path, rows):
    """``rows``' public fields (not starting with "_") as CSV; lists and
    dicts as JSON text."""
    with open(path, "w", newline="") as f:
        if not rows:
            return
        writer = csv.DictWriter(f, fieldnames=TrialLog._fields(rows),
                                extrasaction="ignore")
        writer.writeheader()
        writer.writerows(_csv_row(r) for r in rows)


def _csv_row(row: dict) -> dict:
    return {k: (json.dumps(v) if isinstance(v, (list, dict)) else v)
            for k, v in row.items() if not k.startswith("_")}


class _Progress:
    """tqdm bar over trials; its postfix shows the running trials'
    simulated time (physics runs take minutes each)."""

    def __init__(self, total: int, enabled: bool, desc: str = "bench",
                 unit: str = "trial", initial: int = 0):
        self.bar = None
        self.running = {}
        self.lock = threading.Lock()
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=total, unit=unit, desc=desc,
                            initial=initial)

    def sim_time(self, key, t):
        if self.bar is None:
            return
        with self.lock:
            self.running[tuple(key)] = t
            self.bar.set_postfix_str(", ".join(
                f"plate {p} #{i}: {s:.1f} s" for (p, i), s in
                sorted(self.running.items())[:4]) + " simulated")

    def done(self, key=None):
        if self.bar is None:
            return
        with self.lock:
            self.running.pop(tuple(key) if key else None, None)
            self.bar.update()

    def close(self):
        if self.bar is not None:
            self.bar.close()


def plate_scenarios(scenario, planner_by_plate: dict | None, plate_ids
                    ) -> dict:
    """{plate_id: scenario YAML text}: ``scenario`` with, for each plate in
    ``planner_by_plate``, those planner fields changed ({"c": ...} sets
    the model's torque factor, other keys PlannerParams fields)."""
    base = scenario_text(scenario)
    texts = {}
    for plate_id in plate_ids:
        changes = (planner_by_plate or {}).get(plate_id)
        if not changes:
            texts[plate_id] = base
            continue
        s = copy.deepcopy(scenario)
        s.planner = _changed_planner(scenario.planner, changes)
        texts[plate_id] = scenario_text(s)
    return texts


def _changed_planner(planner, changes: dict):
    """A copy of the planner params ``planner`` with ``changes`` (see
    :func:`plate_scenarios`)."""
    planner = copy.deepcopy(planner)
    for key, value in changes.items():
        if key == "c":
            planner.model.c = float(value)
        else:
            setattr(planner, key, value)
    return planner.validate()


def run_trials(scenario, trials: list[Trial], *, engine: Engine | None =
               None, recycle: int = DEFAULT_RECYCLE, progress: bool = True,
               record_first: bool = False, on_row=None, initial: int = 0,
               planner_by_plate: dict | None = None,
               record=(), desc: str = "bench") -> list[dict]:
    """Runs ``trials`` of ``scenario`` on ``engine`` (default: a local
    cluster, one worker per CPU); rows in trial order.  ``on_row(row)`` is
    called as each finishes; ``record_first`` keeps the first trial's path
    (for Fig. 12), as do the (plate, trial) keys in ``record``;
    ``recycle``: see :func:`run_trial_task`;
    ``planner_by_plate``: see :func:`plate_scenarios`; ``desc`` names the
    progress bar."""
    texts = plate_scenarios(scenario, planner_by_plate,
                            sorted({t.plate_id for t in trials}))
    jobs = [(texts[t.plate_id], dataclasses.asdict(t),
             (record_first and i == 0)
             or (t.plate_id, t.trial) in set(map(tuple, record)), recycle)
            for i, t in enumerate(trials)]
    bar = _Progress(len(jobs) + initial, progress, desc=desc,
                    initial=initial)

    def finished(i, row):
        bar.done((row["plate"], row["trial"]))
        if on_row:
            on_row(row)

    def local(i):
        key = (trials[i].plate_id, trials[i].trial)
        return lambda t: bar.sim_time(key, t)

    engine = engine or Engine()
    try:
        engine.__enter__()
        if engine.in_process:
            # Here the trial runs in this process: no child, no events.
            rows = engine.map(
                lambda text, trial, rec, _, progress=None: _local_row(
                    text, trial, rec, progress),
                jobs, on_result=finished, local_progress=local)
        else:
            rows = engine.map(run_trial_task, jobs, on_result=finished,
                              on_progress=lambda m: bar.sim_time(m["key"],
                                                                 m["t"]))
    finally:
        engine.__exit__(None, None, None)
        bar.close()
    return rows


def _local_row(text, trial, record_path, progress):
    row = trial_row(text, trial, record_path, progress)
    row["rss_mb"] = _rss_mb()
    return row


def is_ideal(scenario) -> bool:
    """The simulated plate is exactly the planner's model (a limit-surface
    plate with its variation off)."""
    plate = scenario.simulated_plate
    return isinstance(plate, LimitSurfacePlate) and not \
        plate.variation.enabled


def rmse(values) -> float:
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values ** 2))) if values.size else math.nan


#: The tolerance every run should meet (mm, degrees): the share of runs
#: within it is a column of Table II.
WITHIN_MM = 3.0
WITHIN_DEG = 1.0


def table_ii(rows: list[dict]) -> list[dict]:
    """Per plate and average: RMSE position (mm), relative error (% of the
    plate's longest side), RMSE orientation (deg), the share of runs that
    finished all stages, that met the goal (success) and that ended within
    WITHIN_MM and WITHIN_DEG, mean pulses and simulated time (s).  Errors
    over all trials (failed ones included)."""
    plates = load_plates()
    table = []
    for plate_id in sorted({r["plate"] for r in rows}):
        mine = [r for r in rows if r["plate"] == plate_id]
        pos = rmse([r["final_error_mm"] for r in mine])
        table.append({
            "plate": plate_id, "name": plates[plate_id].name,
            "trials": len(mine),
            "rmse_position_mm": pos,
            "relative_error_pct": 100.0 * pos / (
                plates[plate_id].longest_side * 1e3),
            "rmse_orientation_deg": rmse([r["final_error_deg"]
                                          for r in mine]),
            "finished_rate": float(np.mean([
                r.get("all_stages_finished", r["success"]) for r in mine])),
            "success_rate": float(np.mean([r["success"] for r in mine])),
            "within_rate": float(np.mean([
                r["final_error_mm"] <= WITHIN_MM
                and r["final_error_deg"] <= WITHIN_DEG for r in mine])),
            "mean_pulses": float(np.mean([r["pulses"] for r in mine])),
            "mean_sim_time_s": float(np.mean([r["sim_time_s"]
                                              for r in mine]))})
    if table:
        keys = ("rmse_position_mm", "relative_error_pct",
                "rmse_orientation_deg", "finished_rate", "success_rate",
                "within_rate", "mean_pulses", "mean_sim_time_s")
        average = {"plate": "avg", "name": "average",
                   "trials": sum(t["trials"] for t in table)}
        average.update({k: float(np.mean([t[k] for t in table]))
                        for k in keys})
        table.append(average)
    return table


def format_table_ii(table: list[dict], ideal: bool) -> str:
    lines = [f"Table II in simulation ({'ideal plates' if ideal else 'plates differ from the model'}):",
             f"{'plate':>5} {'name':<16} {'n':>3} {'RMSE pos mm':>11} "
             f"{'rel %':>6} {'RMSE ori deg':>12} {'finished':>8} "
             f"{'success':>7} {'<=3mm&1deg':>10} {'pulses':>6} "
             f"{'sim s':>6}"]
    for t in table:
        lines.append(
            f"{t['plate']!s:>5} {t['name']:<16} {t['trials']:>3} "
            f"{t['rmse_position_mm']:>11.2f} {t['relative_error_pct']:>6.2f} "
            f"{t['rmse_orientation_deg']:>12.2f} "
            f"{100 * t['finished_rate']:>7.0f}% "
            f"{100 * t['success_rate']:>6.0f}% "
            f"{100 * t['within_rate']:>9.0f}% {t['mean_pulses']:>6.1f} "
            f"{t['mean_sim_time_s']:>6.1f}")
    lines.append(f"paper (Table II average): {_paper_figures()}")
    return "\n".join(lines)


def _paper_figures() -> str:
    return (f"RMSE position {PAPER_TABLE_II['rmse_position_mm']} mm, "
            f"orientation {PAPER_TABLE_II['rmse_orientation_deg']} deg")


def cost(rows: list[dict]) -> dict:
    """The bench's cost from its rows: ``cpu_time_s`` and ``sim_time_s``
    summed, ``sim_per_cpu`` (simulated s per CPU s of a worker),
    ``longest_cpu_s`` (the longest trial) and ``max_rss_mb`` (the largest
    resident memory a trial's process reached)."""
    cpu = sum(r.get("cpu_time_s", math.nan) for r in rows)
    sim = sum(r["sim_time_s"] for r in rows)
    return {"cpu_time_s": cpu, "sim_time_s": sim,
            "sim_per_cpu": sim / cpu if cpu else math.nan,
            "longest_cpu_s": max((r.get("cpu_time_s", 0.0) for r in rows),
                                 default=0.0),
            "max_rss_mb": max((r.get("rss_mb", 0.0) for r in rows),
                              default=0.0)}


def expected_wall_time(rows: list[dict], workers: int) -> float:
    """The wall time the trials of ``rows`` would take on ``workers``
    workers, s: their CPU time shared out (greedy, longest first)."""
    loads = [0.0] * max(1, workers)
    for c in sorted((r.get("cpu_time_s", 0.0) for r in rows), reverse=True):
        loads[loads.index(min(loads))] += c
    return max(loads)


def write_outputs(rows: list[dict], table: list[dict], out_dir, *,
                  meta: dict, figure_trial=None) -> dict:
    """Writes trials.csv, trials.json (with the table and ``meta``),
    fig10_errors.png and, when a path was recorded, fig12_path.png (of
    the (plate, trial) ``figure_trial``, default the first recorded) into
    ``out_dir``; returns {name: path}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    public = [{k: v for k, v in r.items() if not k.startswith("_")}
              for r in rows]
    files = {"csv": out / "trials.csv", "json": out / "trials.json",
             "jsonl": out / "trials.jsonl",
             "fig10": out / "fig10_errors.png"}
    write_csv(files["csv"], rows)
    with open(files["json"], "w") as f:
        json.dump({"meta": meta, "table": table, "trials": public}, f,
                  indent=1)
    plot_error_distribution(public, files["fig10"])
    recorded = [r for r in rows if "_path" in r and (
        figure_trial is None
        or (r["plate"], r["trial"]) == tuple(figure_trial))]
    if recorded:
        r = recorded[0]
        files["fig12"] = out / "fig12_path.png"
        goal = np.array([r["goal_x_mm"] / 1e3, r["goal_y_mm"] / 1e3,
                         math.radians(r["goal_phi_deg"])])
        plot_stage_path(np.asarray(r["_path"]), load_plates()[r["plate"]],
                        goal, files["fig12"],
                        title=f"plate {r['plate']}, trial {r['trial']}: "
                              f"final error {r['final_error_mm']:.2f} mm, "
                              f"{r['final_error_deg']:.2f} deg",
                        command=r.get("command"))
    if not files["jsonl"].exists():
        del files["jsonl"]
    return {k: str(v) for k, v in files.items()}


def run_bench(scenario, *, trials: int = 10, seed: int = 0,
              engine: Engine | None = None, recycle: int = DEFAULT_RECYCLE,
              progress: bool = True, out_dir=None, resume: bool = False,
              plate_ids=None, planner_by_plate: dict | None = None,
              goal_planners: dict | None = None, command=None,
              figure_trial=None, goals: str = "bench", also=(),
              planner: str | None = None) -> dict:
    """Table II in simulation on ``engine`` (default: this process).

    With ``out_dir`` the rows stream to trials.jsonl / trials.csv there as
    they finish and trials.json and the figures are written at the end;
    ``resume`` runs only the trials of the plan missing from trials.jsonl
    (same scenario and seed).  ``planner_by_plate`` changes the planner
    per plate (:func:`plate_scenarios`, e.g. a model identified on the
    plant); its goals are those it accepts too, as are those of
    ``goal_planners`` (same form; the planner run is not changed by it).
    Every row's ``command`` is the `vib2move sim` command line that runs
    that trial alone (:func:`trial_command`): ``command`` is its prefix
    (program and scenario options, e.g. from the bench's own options;
    default :func:`command_prefix` of the scenario), used on plates whose
    planner ``planner_by_plate`` leaves alone.  ``figure_trial`` (plate,
    trial) is the trial of Fig. 12 (default the first); ValueError if it is
    not in the bench.  ``goals`` and ``also``: the sampler and the other
    planners' params the goals must suit (:func:`make_trials`);
    ``planner`` is the rows' ``planner`` column (none without it).
    Returns {"table", "trials", "files", "wall_time_s", "cost", "ran",
    "engine"}."""
    wall = time.perf_counter()
    plan = make_trials(scenario, trials, seed, plate_ids,
                       goal_planners=goal_planners or planner_by_plate,
                       also=also, goals=goals)
    texts = plate_scenarios(scenario, planner_by_plate,
                            sorted({t.plate_id for t in plan}))
    text = "".join(texts[p] for p in sorted(texts))
    keys = [(t.plate_id, t.trial) for t in plan]
    if figure_trial is None:
        figure_trial = keys[0]
    figure_trial = tuple(figure_trial)
    if figure_trial not in keys:
        raise ValueError(
            f"--trial {figure_trial[0]}:{figure_trial[1]} is not in the "
            f"bench; accepted are plates "
            f"{sorted({p for p, _ in keys})} and trials 0 to "
            f"{trials - 1}")
    commands = {}
    for t in plan:
        if (planner_by_plate or {}).get(t.plate_id) or command is None:
            prefix = command_prefix(texts[t.plate_id])
        else:
            prefix = command
        commands[(t.plate_id, t.trial)] = trial_command(t, prefix)
    engine = engine or Engine(workers=0)
    meta = {"seed": seed, "trials_per_plate": trials,
            "plates": sorted({t.plate_id for t in plan}),
            "ideal": is_ideal(scenario),
            "scenario_sha1": hashlib.sha1(text.encode()).hexdigest(),
            "planner_by_plate": {str(k): v for k, v in
                                 (planner_by_plate or {}).items()},
            "goals": goals, "also_sha1": _planners_sha1(also),
            "paper": PAPER_TABLE_II}
    log = None
    done = {}
    if out_dir is not None:
        log = TrialLog(out_dir, meta=dict(
            meta, scenario=scenario_text(scenario)), resume=resume)
        done = {(r["plate"], r["trial"], r["seed"]): r for r in log.rows}
    elif resume:
        raise ValueError("resume needs an output directory (--out)")
    todo = [t for t in plan if (t.plate_id, t.trial, t.seed) not in done]

    def labelled(row):
        row["command"] = commands[(row["plate"], row["trial"])]
        if planner is not None:
            row["planner"] = planner
        return row

    def with_command(row):
        labelled(row)
        if log:
            log.append(row)

    with engine:
        new = run_trials(scenario, todo, engine=engine, recycle=recycle,
                         progress=progress,
                         record=[figure_trial] if out_dir is not None
                         else (),
                         on_row=with_command,
                         initial=len(plan) - len(todo),
                         planner_by_plate=planner_by_plate,
                         desc=planner or "bench")
        described = engine.describe()
    by_key = dict(done)
    by_key.update({(r["plate"], r["trial"], r["seed"]): r for r in new})
    rows = [by_key[(t.plate_id, t.trial, t.seed)] for t in plan]
    for r in rows:
        labelled(r)
    if out_dir is not None:
        # A resumed bench may hold the figure's trial without its path:
        # the trial is a pure function of its inputs, so it is run again.
        i = keys.index(figure_trial)
        if "_path" not in rows[i]:
            path_row = trial_row(texts[plan[i].plate_id], plan[i],
                                 record_path=True)
            rows[i] = dict(rows[i], _path=path_row["_path"],
                           _stages=path_row["_stages"])
    table = table_ii(rows)
    wall = time.perf_counter() - wall
    spent = cost(rows)
    files = {}
    if out_dir is not None:
        files = write_outputs(rows, table, out_dir, meta=dict(
            meta, engine=described, recycle=recycle,
            wall_time_s=wall, ran=len(todo), cost=spent),
            figure_trial=figure_trial)
    return {"table": table,
            "trials": [{k: v for k, v in r.items() if not k.startswith("_")}
                       for r in rows],
            "files": files, "wall_time_s": wall, "cost": spent,
            "ran": len(todo), "engine": described}


# --- Several planners on the same trials ------------------------------------

#: The planners of :func:`run_planners` (`vib2move bench --planners`): name
#: -> the scenario's ``planner:`` type.
PLANNERS = PLANNER_NAMES
#: The Table II average fields of the planners' summary (mm, degrees,
#: shares 0..1, pulses, simulated s).
SUMMARY_FIELDS = ("rmse_position_mm", "rmse_orientation_deg", "within_rate",
                  "success_rate", "mean_pulses", "mean_sim_time_s")


def _planners_sha1(planners) -> str | None:
    """The SHA-1 of the planner params ``planners`` (type and YAML), None
    for none."""
    if not planners:
        return None
    text = "".join(f"{type(p).__name__}\n{yaml_dump_typed(p)}"
                   for p in planners)
    return hashlib.sha1(text.encode()).hexdigest()


def with_planner(scenario, name: str):
    """A copy of ``scenario`` whose planner is the PLANNERS ``name``: the
    scenario's own if it is of that type, else its ``compared_planners``
    entry of that name, else that type's defaults with the scenario
    planner's ``slide_speed_estimate`` (m/s, fitted per plant)."""
    kind = PLANNERS[name]
    out = copy.deepcopy(scenario)
    if type(out.planner) is not kind:
        speed = out.planner.slide_speed_estimate
        out.planner = out.compared_planners.get(name) or kind(
            slide_speed_estimate=speed)
    out.planner.validate()
    return out


def run_planners(scenario, names, *, out_dir=None, command=None,
                 **options) -> dict:
    """Table II of each planner of ``names`` (PLANNERS keys, see
    :func:`with_planner`) on the same trials (starts, goals, seeds): the
    goals every one of them accepts.  ``options`` are :func:`run_bench`'s;
    ``command`` is the rows' command prefix for the scenario's own planner
    type (another type's rows carry the whole scenario).  With ``out_dir``
    each planner's files go to out_dir/<name>/ (``resume`` there) and the
    summary to planners.json and planners.csv.  Returns {"planners":
    {name: run_bench result}, "summary": :func:`planners_summary`,
    "files", "wall_time_s"}."""
    wall = time.perf_counter()
    scenarios = {name: with_planner(scenario, name) for name in names}
    results = {}
    for name in names:
        own = type(scenarios[name].planner) is type(scenario.planner)
        results[name] = run_bench(
            scenarios[name], planner=name,
            also=[scenarios[n].planner for n in names if n != name],
            command=command if own else None,
            out_dir=None if out_dir is None else Path(out_dir) / name,
            **options)
    summary = planners_summary(results)
    files = {}
    if out_dir is not None:
        files = {"planners_json": str(Path(out_dir) / "planners.json"),
                 "planners_csv": str(Path(out_dir) / "planners.csv")}
        with open(files["planners_json"], "w") as f:
            json.dump({"summary": summary, "paper": PAPER_TABLE_II,
                       "goals": options.get("goals", "bench"),
                       "files": {n: r["files"] for n, r in
                                 results.items()}}, f, indent=1)
        write_csv(files["planners_csv"], summary)
    return {"planners": results, "summary": summary, "files": files,
            "wall_time_s": time.perf_counter() - wall}


def planners_summary(results: dict) -> list[dict]:
    """A row per planner of ``results`` ({name: run_bench result}): its
    name, its trials and its Table II average's SUMMARY_FIELDS."""
    rows = []
    for name, result in results.items():
        average = result["table"][-1]
        rows.append({"planner": name, "trials": average["trials"],
                     **{k: average[k] for k in SUMMARY_FIELDS}})
    return rows


def format_planners(summary: list[dict]) -> str:
    """The planners' summary side by side, and the paper's figures."""
    lines = ["Planners side by side (Table II averages, the same trials):",
             f"{'planner':<8} {'n':>3} {'RMSE pos mm':>11} "
             f"{'RMSE ori deg':>12} {'<=3mm&1deg':>10} {'success':>7} "
             f"{'pulses':>6} {'sim s':>6}"]
    for r in summary:
        lines.append(
            f"{r['planner']:<8} {r['trials']:>3} "
            f"{r['rmse_position_mm']:>11.2f} "
            f"{r['rmse_orientation_deg']:>12.2f} "
            f"{100 * r['within_rate']:>9.0f}% "
            f"{100 * r['success_rate']:>6.0f}% {r['mean_pulses']:>6.1f} "
            f"{r['mean_sim_time_s']:>6.1f}")
    lines.append(f"the paper's planner on hardware (Table II average): "
                 f"{_paper_figures()}")
    return "\n".join(lines)


# --- Table I: the model's single-pulse error --------------------------------

#: Pulses per Table I task.
MODEL_CHUNK = 200


def model_pulse_errors(text: str, seed: int, first: int, stop: int,
                       with_camera: bool = True) -> list:
    """Pulses ``first`` .. ``stop - 1`` of :func:`model_bench` for the
    scenario YAML ``text``: per pulse (position error m, angle error rad,
    camera position error m, camera angle error rad) -- model vs true plate
    and vs the camera, then the pulse: plate id, start q_r (m, m, rad),
    gripper angle (rad), the model's predicted and the true plate's change
    of q_r (dx m, dy m, dphi rad each).  Pulse i is drawn from its own
    seed [seed, 1, i]."""
    scenario = load_scenario(data=text)
    params = scenario.planner.validate()
    model = params.model
    plate_config = scenario.simulated_plate
    plates = load_plates()
    ids = sorted(plates)
    steps = int(round(params.pulse_duration / plate_config.update_period))
    delta = plate_config.slide_speed * plate_config.update_period
    sensor = scenario.station.camera
    out = []
    for i in range(first, stop):
        rng = np.random.default_rng([seed, 1, i])
        plate = plates[ids[int(rng.integers(len(ids)))]]
        hx, hy = _pad_box(plate, params)
        q = np.array([rng.uniform(-hx, hx), rng.uniform(-hy, hy),
                      rng.uniform(-GOAL_ANGLE, GOAL_ANGLE)])
        theta = rng.uniform(params.angle_min, params.angle_max)
        variation = sample_variation(plate_config.variation,
                                     int(rng.integers(2 ** 31)),
                                     plate.anisotropy)
        truth = variation.apply(model)
        factors = variation.step_factors(steps)
        predicted = limit_surface.predict_path(q, theta, model, delta,
                                               steps)[-1]
        actual = q.copy()
        for k in range(steps):
            actual = limit_surface.step(actual, theta, truth,
                                        delta * factors[k])
        row = [math.hypot(*(predicted[:2] - actual[:2])),
               float(wrap_angle(predicted[2] - actual[2])), math.nan,
               math.nan]
        if with_camera:
            # The camera sees q_o; q_r follows from it and the known q_e.
            q_e = np.array([0.0, 0.0, theta])
            noise = rng.standard_normal((2, 3)) * [
                sensor.position_noise, sensor.position_noise,
                sensor.angle_noise]
            seen_start = limit_surface.finger_in_object(
                q_e, limit_surface.object_pose(q_e, q) + noise[0])
            seen_end = limit_surface.finger_in_object(
                q_e, limit_surface.object_pose(q_e, actual) + noise[1])
            # The model is run from the measured start, as on the robot.
            predicted_seen = limit_surface.predict_path(
                seen_start, theta, model, delta, steps)[-1]
            row[2] = math.hypot(*(predicted_seen[:2] - seen_end[:2]))
            row[3] = float(wrap_angle(predicted_seen[2] - seen_end[2]))
        row += [plate.id, *map(float, q), float(theta),
                *map(float, predicted[:2] - q[:2]),
                float(wrap_angle(predicted[2] - q[2])),
                *map(float, actual[:2] - q[:2]),
                float(wrap_angle(actual[2] - q[2]))]
        out.append(row)
    return out


def model_bench(scenario, *, pulses: int = PAPER_TABLE_I["pulses"],
                seed: int = 0, with_camera: bool = True,
                engine: Engine | None = None, progress: bool = False,
                out_dir=None) -> dict:
    """Table I in simulation: single pulses from random poses, on
    ``engine`` (default this process), MODEL_CHUNK pulses a task.

    Each pulse starts from a random finger pose on a random plate of the
    six (pad on the plate, relative angle in +-60 deg) at a random gripper
    angle in the range; the planner's model (``scenario.model``) predicts
    the pulse, the perturbed plate (a PlateVariation sampled per pulse, as
    in the closed loop, with step noise) makes it.  Returns the RMSE of the
    finger's position in the plate (mm) and of the relative angle (deg),
    model vs true plate, and -- ``with_camera`` -- vs the camera's
    measurement of the true plate (noise on both ends of the pulse).
    With ``out_dir`` writes there table_i_pulses.csv (a row per pulse,
    :func:`pulse_rows`), table_i.json (the result) and table_i.png
    (predicted against observed displacement and rotation,
    :func:`vib2move_drake.plotting.plot_model_errors`); their paths in
    "files".
    """
    scenario.planner.validate()
    if not isinstance(scenario.simulated_plate, LimitSurfacePlate):
        raise ValueError("Table I against the limit-surface plate needs a "
                         "station with a LimitSurfacePlate")
    text = scenario_text(scenario)
    jobs = [(text, seed, k, min(pulses, k + MODEL_CHUNK), with_camera)
            for k in range(0, pulses, MODEL_CHUNK)]
    engine = engine or Engine(workers=0)
    bar = _Progress(pulses, progress, desc="Table I", unit="pulse")

    def finished(i, rows):
        if bar.bar is not None:
            bar.bar.update(len(rows))

    with engine:
        chunks = engine.map(model_pulse_errors, jobs, on_result=finished)
    bar.close()
    errors = np.array([row for chunk in chunks for row in chunk])
    out = {"pulses": pulses, "pulse_duration_s":
           scenario.planner.pulse_duration,
           "ideal": is_ideal(scenario),
           "rmse_position_mm": rmse(errors[:, 0]) * 1e3,
           "rmse_orientation_deg": math.degrees(rmse(errors[:, 1])),
           "paper": PAPER_TABLE_I}
    if with_camera:
        out["camera_rmse_position_mm"] = rmse(errors[:, 2]) * 1e3
        out["camera_rmse_orientation_deg"] = math.degrees(rmse(
            errors[:, 3]))
    if out_dir is not None:
        out["files"] = write_model_outputs(pulse_rows(errors), out, out_dir)
    return out


def pulse_rows(errors) -> list[dict]:
    """Table I's pulses (rows of :func:`model_pulse_errors`) as dicts (mm,
    degrees): pulse, plate, start, gripper angle, the model's predicted
    and the true plate's observed displacement (the finger's, in the plate)
    and rotation (of the relative angle), and the model's errors against
    the true plate and against the camera."""
    rows = []
    for i, e in enumerate(np.asarray(errors, dtype=float)):
        rows.append({
            "pulse": i, "plate": int(e[4]),
            "start_x_mm": e[5] * 1e3, "start_y_mm": e[6] * 1e3,
            "start_phi_deg": math.degrees(e[7]),
            "gripper_angle_deg": math.degrees(e[8]),
            "predicted_dx_mm": e[9] * 1e3, "predicted_dy_mm": e[10] * 1e3,
            "predicted_displacement_mm": math.hypot(e[9], e[10]) * 1e3,
            "predicted_rotation_deg": math.degrees(e[11]),
            "observed_dx_mm": e[12] * 1e3, "observed_dy_mm": e[13] * 1e3,
            "observed_displacement_mm": math.hypot(e[12], e[13]) * 1e3,
            "observed_rotation_deg": math.degrees(e[14]),
            "error_mm": e[0] * 1e3, "error_deg": math.degrees(e[1]),
            "camera_error_mm": e[2] * 1e3,
            "camera_error_deg": math.degrees(e[3])})
    return rows


def write_model_outputs(rows: list[dict], result: dict, out_dir) -> dict:
    """Table I's table_i_pulses.csv, table_i.json and table_i.png in
    ``out_dir``; {name: path}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {"csv": out / "table_i_pulses.csv",
             "json": out / "table_i.json", "figure": out / "table_i.png"}
    write_csv(files["csv"], rows)
    files["json"].write_text(json.dumps(
        {k: v for k, v in result.items() if k != "files"}, indent=1))
    plot_model_errors(rows, files["figure"],
                      rmse_position_mm=result["rmse_position_mm"],
                      rmse_orientation_deg=result["rmse_orientation_deg"])
    return {k: str(v) for k, v in files.items()}

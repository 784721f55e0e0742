"""Bad input to every subcommand, as a hostile user would give it: each case
gets exit status 2, one short line naming the option, field or file, and
no traceback; output paths are refused before anything is simulated.

The table below is meant to grow: add a row per case found.  A case that
still fails and needs a fix in a module this file's owner does not edit is
marked ``xfail(strict=True)`` with the module to fix in its reason.
"""

import subprocess
import sys

import pytest

from vib2move_drake.cli import main

GOAL = ["--goal", "0,40,0"]
LOOP = ["run", "--scenario", "loopback", "--object", "1", *GOAL]


def _loopback_text(yaml):
    return [*LOOP, "--scenario-text", f"{{station: !LoopbackStation {yaml}}}"]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Bad files of every kind, in a folder the cases run in."""
    root = tmp_path_factory.mktemp("bad")
    for name in ("adir", "adir.npz", "adir.html", "adir.lcmlog"):
        (root / name).mkdir()
    (root / "afile").write_text("not a folder\n")
    (root / "typo.yaml").write_text("hardwre:\n  lcm_url: 'memq://'\n")
    (root / "broken.yaml").write_text("seed: [1,\n")
    (root / "binary.yaml").write_bytes(bytes(range(128, 256)))
    (root / "garbage.npz").write_bytes(b"PK\x03\x04" + bytes(200))
    (root / "garbage.lcmlog").write_bytes(bytes(range(256)))
    (root / "empty.lcmlog").write_bytes(b"")
    (root / "wrongtype.yaml").write_text("seed: [1, 2]\n")
    (root / "badfault.yaml").write_text(
        "station: !LoopbackStation\n  faults:\n    - {channel: NOPE, "
        "kind: drop, start_s: 0, duration_s: 1}\n")
    return root


#: (argv, what the one error line must name).  Run in the files' folder.
CASES = [
    # sim: outputs, checked before anything is simulated
    (["sim", *GOAL, "--html", "/proc/x.html"], "--html '/proc/x.html'"),
    (["sim", *GOAL, "--html", "adir.html"], "is a directory"),
    (["sim", *GOAL, "--html", "x.htm"], "must end in .html"),
    (["sim", *GOAL, "--html", ""], "--html"),
    (["sim", *GOAL, "--log", "x.lcmlog"], "--log 'x.lcmlog'"),
    (["sim", *GOAL, "--log", "/nonexistent/x.npz"], "does not exist"),
    (["sim", *GOAL, "--log", "adir.npz"], "is a directory"),
    (["sim", *GOAL, "--log", "/proc/x.npz"], "--log '/proc/x.npz'"),
    # sim: options
    (["sim", "--goal", "abc"], "--goal"),
    (["sim", "--goal", "0,40"], "--goal"),
    (["sim", "--goal", "0,40,nan"], "--goal"),
    (["sim", "--goal", "1000,0,0"], "over the edge"),
    (["sim", *GOAL, "--start", "0,40,0"], "stage 1"),
    (["sim", *GOAL, "--object", "99"], "--object"),
    (["sim", *GOAL, "--object", "x"], "--object"),
    (["sim", *GOAL, "--realtime-rate", "-1"], "--realtime-rate"),
    (["sim", *GOAL, "--realtime-rate", "inf"], "--realtime-rate"),
    (["sim", *GOAL, "--seed", "-5"], "--seed"),
    (["sim", *GOAL, "--seed", "99999999999999999999999"], "--seed"),
    (["sim", *GOAL, "--plant", "physics", "--ideal"], "--ideal"),
    (["sim", *GOAL, "--bogus"], "--bogus"),
    # sim: scenarios (files and overlays)
    (["sim", *GOAL, "--scenario", "loopback"], "--scenario 'loopback'"),
    (["sim", *GOAL, "--scenario", "/nope.yaml"], "/nope.yaml"),
    (["sim", *GOAL, "--scenario", "adir"], "'adir' is a directory"),
    (["sim", *GOAL, "--scenario", "binary.yaml"], "binary.yaml"),
    (["sim", *GOAL, "--scenario", "broken.yaml"], "broken.yaml"),
    (["sim", *GOAL, "--scenario", "typo.yaml"], "hardwre"),
    (["sim", *GOAL, "--scenario", "wrongtype.yaml"], "wrongtype.yaml"),
    (["sim", *GOAL, "--scenario-text", "{seed: [1"], "YAML"),
    (["sim", *GOAL, "--scenario-text", "{planner: {r_error: -1}}"],
     "planner.r_error"),
    (["sim", *GOAL, "--scenario-text", "{plannr: {}}"], "plannr"),
    (["sim", *GOAL, "--scenario-text", "{seed: abc}"], "--scenario-text"),
    (["sim", *GOAL, "--scenario-text", "{task: {goal: {a: 1}}}"],
     "task.goal must be a list, not a mapping"),
    (["sim", *GOAL, "--scenario-text", "{planner: {model: {pressure_centre: "
      "{a: 1}}}}"], "planner.model.pressure_centre must be a list"),
    (["sim", *GOAL, "--scenario-text", "{station: {plate: !LimitSurfacePlate "
      "{variation: [1]}}}"], "station.plate.variation must be a mapping, "
     "not a list"),
    (["sim", *GOAL, "--scenario-text", "[1, 2]"], "--scenario-text"),
    (["bench", "--scenario-text", "{compared_planners: {paper: "
      "!PrecisePlannerParams {}}}"],
     "compared_planners.paper: accepted are paper: !PlannerParams, "
     "precise: !PrecisePlannerParams"),
    # run: scenarios, stations, LCM URLs, faults, logs
    (["run", "--scenario", "/nope.yaml", "--object", "1", *GOAL],
     "/nope.yaml"),
    (["run", "--scenario", "typo.yaml", "--object", "1", *GOAL], "hardwre"),
    (["run", "--object", "1", *GOAL], "--scenario"),
    (["run", "--scenario", "sim", *GOAL], "--object"),
    ([*LOOP, "--log", "x.npz"], "--log 'x.npz' must end in .lcmlog"),
    ([*LOOP, "--log", "/proc/x.lcmlog"], "--log '/proc/x.lcmlog'"),
    ([*LOOP, "--log", "./adir.lcmlog"], "is a directory"),
    ([*LOOP, "--out-dir", ".", "--log", "adir.lcmlog"], "is a directory"),
    # --out-dir: a file, a folder that cannot be made or written, empty
    ([*LOOP, "--out-dir", "afile"], "--out-dir 'afile' is a file"),
    ([*LOOP, "--out-dir", "afile/sub"], "--out-dir 'afile/sub'"),
    ([*LOOP, "--out-dir", "/proc/x"], "--out-dir '/proc/x': cannot be made"),
    ([*LOOP, "--out-dir", "/proc"], "--out-dir '/proc': cannot be written"),
    ([*LOOP, "--out-dir", ""], "--out-dir"),
    ([*LOOP, "--out-dir", "afile", "--log", "x.lcmlog"], "is a file"),
    (["sim", *GOAL, "--out-dir", "afile", "--log", "x.npz"], "is a file"),
    (["run", "--scenario", "sim", "--object", "1", *GOAL, "--out-dir",
      "/proc/x", "--log", "x.npz"], "--out-dir '/proc/x'"),
    ([*LOOP, "--dry-run", "0"], "--dry-run"),
    ([*LOOP, "--dry-run", "-3"], "--dry-run"),
    (["run", "--scenario", "sim", "--object", "1", *GOAL, "--log",
      "x.lcmlog"], "the sim station has none"),
    (_loopback_text("{interface: {lcm_url: bogus}}"),
     "station.interface.lcm_url"),
    (["run", "--scenario", "hardware", "--object", "1", *GOAL,
      "--scenario-text", "{station: !HardwareStation {interface: "
      "{lcm_url: 'file:///nonexistent/x.log?mode=r'}}}"],
     "station.interface.lcm_url"),
    (["run", "--scenario", "hardware", "--object", "1", *GOAL,
      "--scenario-text", "{station: !HardwareStation {interface: "
      "{lcm_url: 'udpmx://239.1.1.1:7667'}}}"], "station.interface.lcm_url"),
    (["run", "--scenario", "hardware", "--object", "1", *GOAL,
      "--scenario-text", "{station: !HardwareStation {interface: "
      "{lcm_url: 'udpm://239.1.1.999:7667'}}}"], "station.interface.lcm_url"),
    (_loopback_text("{interface: {grasp_force: 900}}"),
     "station.interface.grasp_force"),
    (_loopback_text("{interface: {plate_pose_confirm_frames: 0.5}}"),
     "plate_pose_confirm_frames"),
    (_loopback_text("{interface: {plate_pose_max_age: -1}}"),
     "plate_pose_max_age"),
    (_loopback_text("{devices: [iiwa, robot]}"), "robot"),
    (["run", "--scenario", "badfault.yaml", "--object", "1", *GOAL],
     "station.faults[0].channel"),
    (_loopback_text("{faults: [{channel: IIWA_STATUS, kind: melt, "
                    "start_s: 0, duration_s: 1}]}"),
     "station.faults[0].kind"),
    (_loopback_text("{faults: [{channel: IIWA_STATUS, kind: drop, "
                    "start_s: -1, duration_s: 1}]}"),
     "station.faults[0].start_s"),
    (_loopback_text("{faults: [{channel: IIWA_STATUS, kind: drop, "
                    "start_s: 0, duration: 1}]}"), "duration"),
    (_loopback_text("{faults: [{channel: IIWA_STATUS, kind: jump, "
                    "start_s: 0, duration_s: 1, value: 0.01}]}"),
     "station.faults[0].kind"),
    (_loopback_text("{faults: {channel: IIWA_STATUS}}"), "--scenario"),
    # predict
    (["predict", "--finger", "0,-30,0", "--gripper-angle", "nan", "--steps",
      "10"], "--gripper-angle"),
    (["predict", "--finger", "0,-30,0", "--gripper-angle", "10", "--steps",
      "0"], "--steps"),
    (["predict", "--finger", "0,-30,0", "--gripper-angle", "10", "--steps",
      "10", "--step-mm", "0"], "--step-mm"),
    (["predict", "--finger", "0,-30,0", "--gripper-angle", "10", "--steps",
      "10", "--object", "0"], "object 0"),
    (["predict", "--finger", "0,-30,0", "--gripper-angle", "10", "--steps",
      "10", "--plot", "/proc/x.png"], "/proc/x.png"),
    (["predict", "--finger", "0,-30,0", "--gripper-angle", "10", "--steps",
      "10", "--plot", "x.txt"], "txt"),
    # bench
    (["bench", "--plates", "1,x"], "--plates"),
    (["bench", "--plates", "9"], "--plates"),
    (["bench", "--plates", ""], "--plates"),
    (["bench", "--trials", "0"], "--trials"),
    (["bench", "--scenario", "loopback"], "--scenario 'loopback'"),
    (["bench", "--scenario", "/nope.yaml"], "/nope.yaml"),
    (["bench", "--planners", "fast"], "--planners: planner 'fast' is "
     "unknown; accepted planner names are paper, precise"),
    (["bench", "--planners", ""], "--planners = '' names no planner; "
     "accepted planner names are paper, precise"),
    (["bench", "--planners", "paper,"], "--planners: planner '' is "
     "unknown; accepted planner names are paper, precise"),
    (["bench", "--planners", "precise,paper,precise"],
     "--planners = 'precise,paper,precise' names planner 'precise' twice; "
     "accepted planner names are paper, precise"),
    (["bench", "--model", "--planners", "paper,precise"],
     "--planners applies to Table II"),
    (["bench", "--goals", "everywhere"], "--goals"),
    (["bench", "--model", "--goals", "anywhere"], "--goals applies to "
                                                  "Table II"),
    # replay
    (["replay", "/nope.npz"], "/nope.npz"),
    (["replay", "x.txt"], "x.txt"),
    (["replay", "adir.npz", "--html", "o.html"], "adir.npz"),
    (["replay", "garbage.npz", "--html", "o.html"], "garbage.npz"),
    (["replay", "garbage.lcmlog", "--html", "o.html"], "garbage.lcmlog"),
    (["replay", "empty.lcmlog", "--html", "o.html"], "empty.lcmlog"),
    (["replay", "garbage.npz", "--realtime-rate", "-1"], "--realtime-rate"),
    (["replay", "garbage.npz", "--html", "o.htm"], "--html"),
    # calibrate, tracker, relay (files and values)
    (["calibrate", "--images", "adir", "--poses", "/nope.csv",
      "--intrinsics", "1,2,3,4", "--out", "c.yaml"], "/nope.csv"),
    (["calibrate", "--images", "adir", "--poses", "typo.yaml",
      "--intrinsics", "1,2", "--out", "c.yaml"], "--intrinsics"),
    (["tracker", "--source", "adir", "--calibration", "/nope.yaml",
      "--object", "1", "--lcm-url", "memq://"], "/nope.yaml"),
    (["tracker", "--source", "adir", "--calibration", "broken.yaml",
      "--object", "1", "--lcm-url", "memq://"], "broken.yaml"),
    (["tracker", "--source", "adir", "--calibration", "typo.yaml",
      "--object", "1", "--lcm-url", "memq://"], "typo.yaml"),
    (["tracker", "--write-tags", "/proc/x", "--object", "1"], "/proc/x"),
    (["tracker", "--write-tags", "adir", "--object", "99"], "--object 99"),
    (["relay", "--scenario", "/nope.yaml", "--lcm-url", "memq://",
      "--duration", "0.1"], "/nope.yaml"),
    (["relay", "--lcm-url", "memq://", "--timeout", "-1", "--duration",
      "0.1"], "heartbeat_timeout"),
    (["relay", "--lcm-url", "memq://", "--pin", "99", "--duration", "0.1"],
     "gpio_pin"),
]

#: Cases found failing in modules of other owners, fixed since.
FIXED_LATER = [
    (["predict", "--finger", "0,-30,0", "--gripper-angle", "10",
      "--steps", "10", "--plot", "adir"], "adir"),
    (["calibrate", "--images", "adir", "--poses", "binary.yaml",
      "--intrinsics", "1,2,3,4", "--out", "c.yaml"], "binary.yaml"),
    (["tracker", "--source", "adir", "--calibration", "binary.yaml",
      "--object", "1", "--lcm-url", "memq://"], "binary.yaml"),
]


def _check(argv, names, capsys, monkeypatch, files):
    monkeypatch.chdir(files)
    with pytest.raises(SystemExit) as exit_:
        main(list(argv))
    captured = capsys.readouterr()
    err = captured.err
    assert exit_.value.code == 2, (exit_.value.code, err)
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()
             and not line.startswith(("usage:", " "))]
    assert lines, err
    line = lines[-1]
    assert line.startswith((f"vib2move {argv[0]}: error: ",
                            "vib2move: error: ")), err
    assert len(line) < 400, line
    assert names in line, line


@pytest.mark.parametrize("argv, names", CASES + FIXED_LATER,
                         ids=lambda v: " ".join(v)[:70]
                         if isinstance(v, list) else None)
def test_bad_input_is_one_line_and_exit_2(argv, names, capsys, monkeypatch,
                                          files):
    _check(argv, names, capsys, monkeypatch, files)


def test_output_paths_are_checked_before_anything_is_simulated(
        tmp_path, monkeypatch, capsys):
    from vib2move_drake import run as run_module

    def must_not_run(*args, **kwargs):
        raise AssertionError("simulated before checking the outputs")
    monkeypatch.setattr(run_module, "run_reconfiguration", must_not_run)
    for argv in (["sim", *GOAL, "--html", "/proc/x.html"],
                 ["sim", *GOAL, "--log", "/proc/x.npz"],
                 [*LOOP, "--log", "/proc/x.lcmlog"]):
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        assert exit_.value.code == 2
    assert "Traceback" not in capsys.readouterr().err
    # An existing output file is not changed by the check.
    existing = tmp_path / "keep.html"
    existing.write_text("old")
    from vib2move_drake.cli.running import check_output
    check_output("--html", str(existing), ".html")
    assert existing.read_text() == "old"
    check_output("--html", str(tmp_path / "new.html"), ".html")
    assert not (tmp_path / "new.html").exists()


def _piped_into_head(argv, bytes_read=10):
    """Runs ``vib2move argv`` with its stdout read for a few bytes, then
    closed (as ``| head -c N`` does).  Returns (exit code, stderr)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "vib2move_drake.cli", *argv],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        process.stdout.read(bytes_read)
        process.stdout.close()
        _, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    return process.returncode, err.decode()


def test_output_piped_into_head_is_one_line_not_a_traceback():
    # (more output than a pipe holds, so that the writer sees it closed)
    code, err = _piped_into_head(
        ["predict", "--finger", "0,-30,0", "--gripper-angle", "10",
         "--steps", "20000", "--json"])
    assert "Traceback" not in err and "Exception ignored" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, (code, err)
    assert lines[0].startswith("vib2move predict: error: standard output "
                               "was closed")


def test_predict_refuses_an_absurd_step_count_at_once():
    try:
        process = subprocess.run(
            [sys.executable, "-m", "vib2move_drake.cli", "predict",
             "--finger", "0,-30,0", "--gripper-angle", "10", "--steps",
             "10000000000"], capture_output=True, text=True, timeout=5)
    except subprocess.TimeoutExpired:
        pytest.fail("still computing after 5 s")
    assert process.returncode == 2 and "--steps" in process.stderr

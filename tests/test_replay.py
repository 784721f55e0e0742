"""Recording a run (.npz), replaying it into the robot scene, and the
``vib2move sim --log/--html`` and ``vib2move replay`` commands."""

import math
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from vib2move_drake.cli import main
from vib2move_drake.run import build_run_diagram, recording_of
from vib2move_drake.recording import (
    FINAL_HOLD, SIGNALS, Recording, build_replay_diagram,
    plate_pose_in_scene, scenario_of)
from vib2move_drake.robot.scene import plate_pose
from vib2move_drake.scenario import load_scenario

#: Sample times (s) where the run's and the replay's scenes are compared:
#: in stage 1, through pulses and turns.
TIMES = (0.5, 1.23, 2.0, 2.71, 3.5)


def _scenario():
    scenario = load_scenario()
    scenario.seed = 3
    scenario.task.goal = [0.01, 0.03, math.radians(17.0)]
    return scenario


@pytest.fixture(scope="module")
def run():
    """The first 3.5 s of a robot run with its scene: the scene's plate
    and link-7 poses at TIMES, and the Recording of that run."""
    scenario = _scenario()
    built = build_run_diagram(scenario, recording_period=0.01,
                                  scene=True)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    poses = []
    for t in TIMES:
        simulator.AdvanceTo(t)
        poses.append((plate_pose_in_scene(built.scene, context),
                      _link7(built.scene, context)))
    return scenario, poses, recording_of(built, context, scenario,
                                         reason="test")


def _link7(scene, context):
    plant = scene.plant
    query = scene.scene_graph.get_query_output_port().Eval(
        scene.scene_graph.GetMyContextFromRoot(context))
    body = plant.GetBodyByName("iiwa_link_7")
    return RigidTransform(query.GetPoseInWorld(
        plant.GetBodyFrameIdOrThrow(body.index())))


def _random_recording(n=50, iiwa=True, seed=1):
    rng = np.random.default_rng(seed)
    fields = {name: (rng.standard_normal(n) if width is None
                     else rng.standard_normal((n, width)))
              for name, width in SIGNALS.items()}
    if not iiwa:
        fields["iiwa_position"] = None
    return Recording(t=np.sort(rng.uniform(0, 5, n)), goal=[0.01, 0.02, 0.3],
                     object_id=4, scenario_yaml="seed: 7\n", seed=7,
                     source="lcmlog", pressure_centre=[0.001, -0.002],
                     reason="goal reached", **fields)


def _assert_same(a: Recording, b: Recording):
    for name in ("t", "goal", "pressure_centre", *SIGNALS):
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            assert x is None and y is None, name
        else:
            np.testing.assert_array_equal(x, y, err_msg=name)
    for name in ("object_id", "scenario_yaml", "seed", "source", "reason"):
        assert getattr(a, name) == getattr(b, name), name


@pytest.mark.parametrize("iiwa", [True, False])
def test_npz_round_trips_every_field(tmp_path, iiwa):
    recording = _random_recording(iiwa=iiwa)
    size = recording.save(tmp_path / "r.npz")
    assert size == (tmp_path / "r.npz").stat().st_size > 0
    _assert_same(Recording.load(tmp_path / "r.npz"), recording)


def test_a_run_recording_round_trips_and_holds_the_scenario(run, tmp_path):
    scenario, _, recording = run
    recording.save(tmp_path / "run.npz")
    loaded = Recording.load(tmp_path / "run.npz")
    _assert_same(loaded, recording)
    assert loaded.seed == 3 and loaded.object_id == scenario.task.object_id
    again = scenario_of(loaded)
    assert again.seed == 3 and again.robot.enabled
    assert again.task.goal == pytest.approx(scenario.task.goal)
    # Sampled every 10 ms from 0, the present state appended.
    np.testing.assert_allclose(loaded.t[:-1], np.arange(len(loaded) - 1)
                               * 0.01, atol=1e-9)
    assert loaded.t[-1] == pytest.approx(TIMES[-1])
    assert loaded.iiwa_position.shape == (len(loaded), 7)
    assert set(np.unique(loaded.vibration)) == {0.0, 1.0}   # it pulsed
    # q_o is q_e and q_r composed, as the limit-surface model says.
    from vib2move_drake.limit_surface import object_pose
    np.testing.assert_allclose(
        [object_pose(e, r) for e, r in zip(loaded.gripper_pose,
                                            loaded.finger_in_object)],
        loaded.object_pose, atol=1e-9)


def test_replay_drives_the_same_poses_into_the_scene(run):
    _, poses, recording = run
    built = build_replay_diagram(recording)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    assert built.recording_end == pytest.approx(TIMES[-1])
    assert built.end_time == pytest.approx(TIMES[-1] + FINAL_HOLD)
    for t, (plate_run, link7_run) in zip(TIMES, poses):
        simulator.AdvanceTo(t)
        plate = plate_pose_in_scene(built.scene, context)
        link7 = _link7(built.scene, context)
        for replayed, original in ((plate, plate_run), (link7, link7_run)):
            np.testing.assert_allclose(replayed.GetAsMatrix4(),
                                       original.GetAsMatrix4(), atol=1e-9)
    # The plate moved between the compared times (the check can fail).
    first, last = poses[0][0], poses[-1][0]
    assert np.linalg.norm(first.translation() - last.translation()) > 1e-3


def test_replay_ends_on_the_last_sample_and_holds_it(run):
    """The last sample (a run's final stage, "done") is what the replay
    shows from the recording's end on, for FINAL_HOLD s: a zero-order hold
    alone would show the sample before it."""
    _, _, recording = run
    from dataclasses import replace
    stage = recording.stage.copy()
    stage[-1] = 4.0                       # as a run that reached the goal
    done = replace(recording, stage=stage)
    built = build_replay_diagram(done)
    source = built.diagram.GetSubsystemByName("stage")
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()

    def shown(t):
        simulator.AdvanceTo(t)
        return source.get_output_port().Eval(
            source.GetMyContextFromRoot(context))[0]

    assert shown(built.recording_end - 0.02) == recording.stage[-2]
    assert shown(built.recording_end) == 4.0
    assert shown(built.end_time) == 4.0
    plate = built.diagram.GetSubsystemByName("object_pose")
    np.testing.assert_allclose(plate.get_output_port().Eval(
        plate.GetMyContextFromRoot(context)), recording.object_pose[-1])
    with pytest.raises(ValueError, match="final_hold"):
        build_replay_diagram(done, final_hold=0.0)


def test_a_recording_of_another_schema_still_replays(run, caplog):
    """A recording outlives its scenario's schema: fields this version
    does not know are dropped (with a warning), the robot's kept."""
    _, _, recording = run
    from dataclasses import replace
    text = recording.scenario_yaml.replace(
        "plane_position:", "plane_position: [0.0, 0.61, 0.25]\n  old_plane:",
        1).replace("planner:\n", "planner:\n  retired_gain: 3.0\n", 1)
    assert "retired_gain" in text and "old_plane" in text
    older = replace(recording, scenario_yaml=text)
    with caplog.at_level("WARNING", logger="vib2move.replay"):
        scenario = scenario_of(older)
    assert "does not load with this version" in caplog.text
    assert scenario.robot.plane_position == [0.0, 0.61, 0.25]
    assert scenario.seed == recording.seed
    built = build_replay_diagram(older)
    assert np.allclose(built.scene.X_WP.translation(), [0.0, 0.61, 0.25])
    # Not even the station's tag known: the robot section alone is kept.
    assert "\nstation:\n" in text
    alien = replace(recording, scenario_yaml=text.replace(
        "\nstation:\n", "\nstation: !RetiredStation\n", 1))
    with caplog.at_level("WARNING", logger="vib2move.replay"):
        scenario = scenario_of(alien)
    assert "replaying with its robot section" in caplog.text
    assert scenario.robot.plane_position == [0.0, 0.61, 0.25]


def test_replay_without_joints_uses_the_ik_of_the_gripper_pose(run):
    _, _, recording = run
    from dataclasses import replace
    without = replace(recording, iiwa_position=None)
    built = build_replay_diagram(without)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    simulator.AdvanceTo(TIMES[2])
    # The plate is where the log says; the arm puts E at the logged q_e
    # (the same planar pose through the IK, to 0.01 mm).
    i = int(round(TIMES[2] / 0.01))
    expected = plate_pose(recording.object_pose[i], built.scene.X_WP)
    np.testing.assert_allclose(
        plate_pose_in_scene(built.scene, context).GetAsMatrix4(),
        expected.GetAsMatrix4(), atol=1e-9)
    from vib2move_drake.robot.kinematics import ArmKinematics
    kinematics = ArmKinematics(scenario_of(recording).robot)
    q = built.scene.positions.GetInputPort("iiwa_position").Eval(
        built.scene.positions.GetMyContextFromRoot(context))
    fk = kinematics.forward(q)
    assert np.hypot(*(fk[:2] - recording.gripper_pose[i, :2])) < 1e-5


def _cli(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    return exit_info.value.code, capsys.readouterr().err


def test_replay_live_in_meshcat(run, tmp_path, capsys):
    """`vib2move replay FILE` without --html draws in a live Meshcat (and
    returns at once when stdin is no terminal)."""
    _, _, recording = run
    recording.save(tmp_path / "run.npz")
    assert main(["replay", str(tmp_path / "run.npz"), "--realtime-rate",
                 "0"]) == 0
    out = capsys.readouterr().out
    assert "Meshcat: http://localhost:" in out and "replaying" in out


def test_replay_of_a_missing_or_malformed_file_is_a_clean_error(
        tmp_path, capsys):
    missing = tmp_path / "missing.npz"
    code, err = _cli(["replay", str(missing)], capsys)
    assert code == 2
    assert err == (f"vib2move replay: error: recording {str(missing)!r} "
                   "does not exist\n")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file")
    code, err = _cli(["replay", str(garbage)], capsys)
    assert code == 2 and "is not a .npz file" in err
    # A real .npz that is not a recording names the missing fields.
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    code, err = _cli(["replay", str(tmp_path / "other.npz")], capsys)
    assert code == 2 and "lacks the field(s)" in err and "gripper_pose" in err
    # A field of the wrong shape is named.
    bad = _random_recording()
    bad.save(tmp_path / "bad.npz")
    with np.load(tmp_path / "bad.npz") as data:
        arrays = dict(data)
    arrays["object_pose"] = arrays["object_pose"][:, :2]
    np.savez(tmp_path / "bad.npz", **arrays)
    code, err = _cli(["replay", str(tmp_path / "bad.npz")], capsys)
    assert code == 2 and "field object_pose has shape (50, 2)" in err
    code, err = _cli(["replay", str(tmp_path / "run.csv")], capsys)
    assert code == 2 and "replay reads .npz or .lcmlog files" in err


@pytest.mark.slow
def test_sim_html_and_log_then_replay_html(tmp_path, capsys):
    html, log = tmp_path / "run.html", tmp_path / "run.npz"
    code = main(["sim", "--goal", "10,30,17", "--html", str(html),
                 "--log", str(log)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"HTML replay: {html}" in out and f"log: {log}" in out
    text = html.read_text(encoding="utf-8")
    assert text.lstrip().lower().startswith(("<!doctype html", "<html"))
    assert '<script src="http' not in text       # plays offline
    recording = Recording.load(log)
    assert recording.reason == "goal reached"
    again = tmp_path / "again.html"
    assert main(["replay", str(log), "--html", str(again)]) == 0
    out = capsys.readouterr().out
    assert f"HTML replay: {again}" in out
    # The replay's HTML holds the same animation as the run's, give or take
    # the frames of the run's last instants.
    assert abs(again.stat().st_size - html.stat().st_size) < \
        0.05 * html.stat().st_size
    _screenshot_shows_the_scene(html, tmp_path)


def _screenshot_shows_the_scene(html, tmp_path):
    """The run's HTML in headless Chromium frames the work: the plate
    covers a set share of the window, the arm is in the picture (the
    checks of tests/test_meshcat_html.py)."""
    sys.path.insert(0, str(Path(__file__).parent))
    try:
        from test_meshcat_html import assert_frames_the_work, screenshot
    finally:
        sys.path.pop(0)
    rgb = screenshot(html, tmp_path / "shot.png", tmp_path / "profile")
    assert_frames_the_work(rgb)


@pytest.mark.slow
def test_loopback_run_html_and_its_lcm_log_replay_show_the_same_picture(
        tmp_path, capsys):
    """`vib2move run` on the loopback draws the shared view (--html, as
    --meshcat draws it live), and its LCM log replays to the same
    picture: at the end both show the plate where it stopped and the lamp
    of the final stage."""
    sys.path.insert(0, str(Path(__file__).parent))
    try:
        from test_meshcat_html import (assert_frames_the_work, plate_pixels,
                                       screenshot)
    finally:
        sys.path.pop(0)
    html, log = tmp_path / "run.html", tmp_path / "run.lcmlog"
    code = main(["run", "--scenario", "loopback", "--object", "1", "--goal",
                 "0,0,0", "--html", str(html), "--log", str(log),
                 "--scenario-text", "{planner: {time_budget: 1.5}}"])
    assert code in (0, 1), capsys.readouterr()
    again = tmp_path / "replay.html"
    assert main(["replay", str(log), "--html", str(again)]) == 0
    capsys.readouterr()
    # Both at their ends.
    run_rgb = screenshot(html, tmp_path / "run.png", tmp_path / "p1")
    replay_rgb = screenshot(again, tmp_path / "replay.png", tmp_path / "p2")
    assert_frames_the_work(run_rgb)
    assert_frames_the_work(replay_rgb)
    # The same picture: the plate's pixels agree to a few percent (the
    # log's plate pose is the loopback's truth, sampled every 10 ms).
    a, b = plate_pixels(run_rgb), plate_pixels(replay_rgb)
    assert np.count_nonzero(a ^ b) < 0.05 * np.count_nonzero(a | b)
    assert np.abs(run_rgb - replay_rgb).mean() < 0.02


@pytest.mark.parametrize("signum, name", [(signal.SIGINT, "Ctrl-C"),
                                          (signal.SIGTERM, "SIGTERM")])
def test_ctrl_c_stops_vib2move_sim_and_keeps_the_log(tmp_path, signum, name):
    # SIGINT and SIGTERM alike: vibration off, the .npz and the .html
    # recorded so far written, exit 130.
    log, html = tmp_path / "run.npz", tmp_path / "run.html"
    process = subprocess.Popen(
        [sys.executable, "-m", "vib2move_drake.cli", "sim", "--goal",
         "10,30,17", "--realtime-rate", "1", "--log", str(log),
         "--html", str(html)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # Logged (stderr, timestamped) as the run starts.
        lines = []
        while not lines or ("simulating; Ctrl-C stops the run" not in
                            lines[-1] and lines[-1]):
            lines.append(process.stderr.readline())
        assert re.search(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d{3} INFO +"
                         r"vib2move\.run: simulating; Ctrl-C stops the run",
                         lines[-1]), lines
        import time
        time.sleep(1.5)
        process.send_signal(signum)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, (out, err)
    assert f"interrupted ({name}): vibration off" in err
    assert "Traceback" not in err
    assert f"log: {log}" in out
    assert f"HTML replay: {html}" in out and html.stat().st_size > 1000
    saved = Recording.load(log)
    assert saved.reason.startswith("interrupted at t = ")
    assert 0.5 < saved.t[-1] < 10.0
    assert saved.vibration[-1] == 0.0
    assert os.path.getsize(log) > 0

"""Recording a run (.npz), replaying it into the robot scene, and the
``vib2move sim --log/--html`` and ``vib2move replay`` commands."""

import math
import os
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
    SIGNALS, Recording, build_replay_diagram, plate_pose_in_scene,
    scenario_of)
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
    assert built.end_time == pytest.approx(TIMES[-1])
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
    """The run's HTML in headless Chromium shows the plate and the arm
    (the check of tests/test_meshcat_html.py)."""
    sys.path.insert(0, str(Path(__file__).parent))
    try:
        from test_meshcat_html import CHROMIUM, CHROMIUM_FLAGS, _pixels
    finally:
        sys.path.pop(0)
    if CHROMIUM is None:
        pytest.skip("chromium is not installed")
    from vib2move_drake.robot.models import PLATE_COLOURS
    shot, profile = tmp_path / "shot.png", tmp_path / "profile"
    profile.mkdir()
    subprocess.run(
        [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
         "--window-size=800,600", "--virtual-time-budget=6000",
         f"--screenshot={shot}", html.as_uri()],
        check=True, timeout=90, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL)
    rgb = _pixels(shot)
    assert rgb.std(axis=(0, 1)).max() > 0.05
    plate = np.array(PLATE_COLOURS["acrylic"][:3])
    blue = ((rgb[..., 2] > rgb[..., 0] + 0.3)
            & (rgb[..., 2] > rgb[..., 1] + 0.1))
    near = np.linalg.norm(rgb / np.maximum(rgb.max(axis=2, keepdims=True),
                                           1e-6) - plate / plate.max(),
                          axis=2) < 0.25
    assert np.count_nonzero(blue & near) > 300
    orange = ((rgb[..., 0] > 0.6) & (rgb[..., 1] > 0.15)
              & (rgb[..., 1] < 0.55) & (rgb[..., 2] < 0.2))
    assert np.count_nonzero(orange) > 300


def test_ctrl_c_stops_vib2move_sim_and_keeps_the_log(tmp_path):
    log = tmp_path / "run.npz"
    process = subprocess.Popen(
        [sys.executable, "-m", "vib2move_drake.cli", "sim", "--goal",
         "10,30,17", "--realtime-rate", "1", "--log", str(log)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()     # printed as the run starts
        assert line.startswith("simulating; Ctrl-C stops the run"), line
        import time
        time.sleep(1.5)
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, (out, err)
    assert "interrupted (Ctrl-C): vibration off" in err
    assert f"log: {log}" in out
    saved = Recording.load(log)
    assert saved.reason.startswith("interrupted at t = ")
    assert 0.5 < saved.t[-1] < 10.0
    assert saved.vibration[-1] == 0.0
    assert os.path.getsize(log) > 0

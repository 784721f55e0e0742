"""The robot scene in Meshcat: the default view frames the work (headless
Chromium screenshots of exported HTML), the goal's outline, the legend, the
last state drawn at the end, and the overlay's trail logic."""

import math
import types

import numpy as np
import pytest
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator

import headless_chromium
from vib2move_drake import limit_surface
from vib2move_drake.plates import get_plate
from vib2move_drake.recording import FINAL_HOLD, Recording, replay
from vib2move_drake.robot.config import RobotConfig
from vib2move_drake.robot.kinematics import plane_pose
from vib2move_drake.robot.models import PLATE_COLOURS, PLATE_THICKNESS
from vib2move_drake.robot.preview import build_preview
from vib2move_drake.robot.visualizer import (
    LAMP_POSITION, LEGEND_CENTRE, LEGEND_DEPTH, STAGE_COLOURS, STAGE_NAMES,
    VIEW_FIELD, Vib2MoveOverlay, camera_pose, export_html, goal_outline_bars,
    legend_entries, legend_image, start_recording, static_html)

CHROMIUM = headless_chromium.CHROMIUM
#: The screenshots' window, px.
WINDOW = (800, 600)
#: The share of a screenshot's pixels in the plate's colour that the
#: default view must reach.  Measured on this machine: 6 to 8 % (the view of
#: before: 0.2 %, the plate a few dozen pixels beside a large arm).
PLATE_SHARE = 0.04


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat()


@pytest.fixture(scope="module")
def recording(meshcat, tmp_path_factory):
    """A 0.5 s recording of the preview loop with plate 1, as HTML."""
    preview = build_preview(meshcat, plate=1, stage=0.0)
    simulator = Simulator(preview.diagram)
    start_recording(meshcat)
    simulator.AdvanceTo(0.5)
    path = tmp_path_factory.mktemp("html") / "run.html"
    size = export_html(meshcat, path)
    return path, size, preview, simulator


def test_export_writes_a_standalone_html(recording, meshcat):
    path, size, _, _ = recording
    text = path.read_text(encoding="utf-8")
    assert size == path.stat().st_size
    assert text.lstrip().lower().startswith("<!doctype html") or \
        text.lstrip().lower().startswith("<html")
    # The viewer is inlined: no script is loaded from elsewhere.
    assert "<script src=\"http" not in text
    assert size > 100_000
    # The camera looks at the work in the file too (Meshcat's own static
    # HTML would look at the world's origin, the arm's base).
    camera, target = camera_pose(plane_pose(RobotConfig().plane_position))
    x, y, z = target
    assert (f"viewer.set_camera_target([{x:.6f}, {z:.6f}, {-y:.6f}]);"
            in text)
    assert static_html(meshcat).count("set_camera_target([") == 1


# The view, geometrically --------------------------------------------------

def project(point, camera, target, size=WINDOW, field=VIEW_FIELD):
    """The pixel (column, row) where Meshcat's perspective camera at
    ``camera`` looking at ``target`` (W, z up) draws ``point``."""
    forward = np.asarray(target) - camera
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = np.asarray(point) - camera
    depth = d @ forward
    half = math.tan(math.radians(field) / 2.0)
    ndc = np.array([d @ right / (depth * half * size[0] / size[1]),
                    d @ up / (depth * half)])
    return ((ndc[0] + 1) / 2 * size[0], (1 - ndc[1]) / 2 * size[1])


def test_default_view_looks_along_the_normal_from_the_side_away_from_the_arm():
    X_WP = plane_pose(RobotConfig().plane_position)
    camera, target = camera_pose(X_WP)
    normal = X_WP.rotation().col(2)        # P_z, towards the arm
    view = (target - camera) / np.linalg.norm(target - camera)
    # Along the normal (within 15 degrees), from the far side: the arm's
    # base (W's origin) is behind the plane, seen from the camera.
    assert math.degrees(math.acos(view @ normal)) < 15.0
    assert (camera - target) @ normal < 0 < (np.zeros(3) - target) @ normal
    # The plate (plate 1, 150 mm high, hanging at P's origin) spans a good
    # part of the window's height; the lamp and the legend are in view.
    plate = get_plate(1)
    top = project(X_WP @ np.array([0.0, plate.height / 2, 0.0]), camera,
                  target)
    bottom = project(X_WP @ np.array([0.0, -plate.height / 2, 0.0]),
                     camera, target)
    assert (bottom[1] - top[1]) / WINDOW[1] > 0.4
    for point in (np.array([*LAMP_POSITION, 0.0]),
                  np.array([*LEGEND_CENTRE, LEGEND_DEPTH])):
        column, row = project(X_WP @ point, camera, target)
        assert 0 < column < WINDOW[0] and 0 < row < WINDOW[1]


def test_goal_outline_shares_no_face_with_the_plate():
    plate = get_plate(1)
    w, h, th = plate.width, plate.height, PLATE_THICKNESS
    plate_faces = [{-w / 2, w / 2}, {-h / 2, h / 2}, {-th / 2, th / 2}]
    bars = goal_outline_bars(w, h, th)
    assert len(bars) == 4
    for name, size, centre in bars:
        for axis in range(3):
            for face in (centre[axis] - size[axis] / 2,
                         centre[axis] + size[axis] / 2):
                assert min(abs(face - f) for f in plate_faces[axis]) > 1e-4, (
                    name, axis)
        # Each bar covers its edge: the edge lies inside the bar.
        assert size[2] > th
    # Together they outline the plate: the corners are inside the bars.
    for x, y in plate.outline():
        assert any(all(abs(p - c) <= s / 2 for p, c, s in
                       zip((x, y), centre, size)) for _, size, centre in bars)


def test_legend_says_what_every_lamp_colour_and_the_trail_mean(tmp_path):
    rows = legend_entries()
    lamps = [(colour, text) for kind, colour, text in rows if kind == "lamp"]
    assert lamps == list(zip(STAGE_COLOURS, STAGE_NAMES))
    assert {"done", "failed"} <= set(STAGE_NAMES)
    assert any(kind == "dot" and "trail" in text for kind, _, text in rows)
    assert any(kind == "bar" and "goal" in text for kind, _, text in rows)
    path = legend_image(tmp_path / "legend.png")
    from PIL import Image
    with Image.open(path) as image:
        assert image.size[1] > image.size[0] > 200
        rgb = np.asarray(image.convert("RGB"), dtype=float) / 255.0
    # Every lamp colour is drawn in it.
    for colour in STAGE_COLOURS:
        assert np.any(np.linalg.norm(rgb - colour[:3], axis=2) < 0.05)


class FakeMeshcat:
    """Records what the overlay draws: the last "visible" of each path."""

    def __init__(self):
        self.visible = {}

    def Delete(self, path):
        pass

    def SetObject(self, path, shape, rgba=None):
        pass

    def SetTransform(self, path, X, time_in_recording=None):
        pass

    def SetProperty(self, path, name, value, time_in_recording=None):
        if name == "visible":
            self.visible[path] = value


def _overlay(meshcat):
    config = RobotConfig()
    scene = types.SimpleNamespace(X_WP=plane_pose(config.plane_position),
                                  plate=get_plate(1),
                                  thickness=PLATE_THICKNESS)
    return Vib2MoveOverlay(meshcat, scene, goal=(0.0, 0.03, 0.2),
                           legend=False)


@pytest.mark.parametrize("stage, lamp", [(4.0, 4), (5.0, 5), (3.0, 3),
                                         (math.nan, 6), (9.0, 6)])
def test_a_forced_publish_draws_the_last_stage(stage, lamp):
    """run.py and replay draw the end with ForcedPublish: the lamp of the
    final stage ("done", "failed") must be what it leaves on screen."""
    fake = FakeMeshcat()
    overlay = _overlay(fake)
    context = overlay.CreateDefaultContext()
    q_e = np.zeros(3)
    overlay.GetInputPort("gripper_pose").FixValue(context, q_e)
    overlay.GetInputPort("object_pose").FixValue(
        context, limit_surface.object_pose(q_e, [0.0, -0.04, 0.0]))
    overlay.GetInputPort("vibration").FixValue(context, [0.0])
    overlay.GetInputPort("stage").FixValue(context, [stage])
    overlay.ForcedPublish(context)
    shown = [k for k in range(len(STAGE_COLOURS) + 1)
             if fake.visible[f"/vib2move/stage/{k}"]]
    assert shown == [lamp]
    assert fake.visible["/vib2move/goal"] is True


# Screenshots --------------------------------------------------------------

#: True once the page's Meshcat animation, if any, has played to its end
#: (it stops on its last frame).
ANIMATION_ENDED = "!viewer.animator.playing"


def screenshot(html, png, profile, tries=3):
    """Headless Chromium's screenshot (WINDOW) of ``html`` once its
    animation, if any, has ended.  A try the browser does not finish within
    a minute is made again, with a fresh profile."""
    if CHROMIUM is None:
        pytest.skip("chromium is not installed")
    for attempt in range(tries):
        folder = profile.with_name(f"{profile.name}-{attempt}")
        folder.mkdir(exist_ok=True)
        try:
            headless_chromium.screenshot(html, png, folder, WINDOW,
                                          until=ANIMATION_ENDED)
            return _pixels(png)
        except headless_chromium.ChromiumError:
            continue
    pytest.fail(f"headless Chromium did not answer {tries} times on "
                f"{html.name}")


def _pixels(png):
    from PIL import Image
    with Image.open(png) as image:
        return np.asarray(image.convert("RGB"), dtype=float) / 255.0


def plate_pixels(rgb, material="acrylic"):
    """The mask of pixels in the plate's colour (shaded: the hue)."""
    plate = np.array(PLATE_COLOURS[material][:3])
    hue_like = ((rgb[..., 2] > rgb[..., 0] + 0.3)
                & (rgb[..., 2] > rgb[..., 1] + 0.1))
    near = np.linalg.norm(rgb / np.maximum(rgb.max(axis=2, keepdims=True),
                                           1e-6) - plate / plate.max(),
                          axis=2) < 0.25
    return hue_like & near


def orange_pixels(rgb):
    """The mask of pixels in the iiwa's orange."""
    return ((rgb[..., 0] > 0.6) & (rgb[..., 1] > 0.15)
            & (rgb[..., 1] < 0.55) & (rgb[..., 2] < 0.2))


def assert_frames_the_work(rgb):
    """The checks of the default view: not blank, the plate covers at least
    PLATE_SHARE of the window, the arm is in the picture."""
    assert rgb.shape == (WINDOW[1], WINDOW[0], 3)
    assert rgb.std(axis=(0, 1)).max() > 0.05
    share = np.count_nonzero(plate_pixels(rgb)) / rgb[..., 0].size
    assert share >= PLATE_SHARE, f"plate covers {share:.2%} of the window"
    assert np.count_nonzero(orange_pixels(rgb)) > 300
    return share


@pytest.mark.slow
def test_html_opened_in_headless_chromium_frames_the_plate(recording,
                                                           tmp_path):
    path, _, _, _ = recording
    rgb = screenshot(path, tmp_path / "shot.png", tmp_path / "profile")
    assert_frames_the_work(rgb)


def _done_recording(duration=1.5, n=31):
    """A short made-up run that ends in "done": the gripper turns by 0.3
    rad, the finger creeps on the plate, stages 1 to 3 then 4 at the
    end."""
    t = np.linspace(0.0, duration, n)
    theta = 0.3 * t / duration
    q_e = np.column_stack([np.zeros(n), np.zeros(n), theta])
    q_r = np.column_stack([0.01 * t / duration, -0.04 + 0.02 * t / duration,
                           0.1 * t / duration])
    q_o = np.array([limit_surface.object_pose(e, r)
                    for e, r in zip(q_e, q_r)])
    stage = np.minimum(1 + (3 * t / duration).astype(int), 3).astype(float)
    stage[-1] = 4.0
    return Recording(t=t, gripper_pose=q_e, object_pose=q_o,
                     finger_in_object=q_r, object_pose_measured=q_o,
                     vibration=(np.arange(n) % 4 < 2).astype(float),
                     stage=stage, iiwa_position=None, goal=q_r[-1],
                     object_id=1, reason="goal reached")


@pytest.mark.slow
def test_replay_html_frames_the_work_and_ends_on_the_done_lamp(tmp_path):
    recording = _done_recording()
    html = tmp_path / "replay.html"
    replay(recording, html=html)
    # At the end: the animation stops on its last frame.
    rgb = screenshot(html, tmp_path / "end.png", tmp_path / "profile")
    assert_frames_the_work(rgb)
    X_WP = plane_pose(RobotConfig().plane_position)
    camera, target = camera_pose(X_WP)
    column, row = project(X_WP @ np.array([*LAMP_POSITION, 0.0]), camera,
                          target)
    patch = rgb[int(row) - 3:int(row) + 4, int(column) - 3:int(column) + 4]
    colour = patch.reshape(-1, 3).mean(axis=0)
    hue = colour / colour.max()
    done = np.array(STAGE_COLOURS[4][:3])
    orientation = np.array(STAGE_COLOURS[3][:3])
    assert np.linalg.norm(hue - done / done.max()) < \
        np.linalg.norm(hue - orientation / orientation.max()), colour
    assert colour[1] > colour[0] + 0.2 and colour[1] > colour[2] + 0.2
    # The legend panel (light grey) is where it should be.
    column, row = project(X_WP @ np.array([*LEGEND_CENTRE, LEGEND_DEPTH]),
                          camera, target)
    assert rgb[int(row), int(column)].min() > 0.75


def test_trail_adds_a_dot_every_spacing_and_wraps(recording):
    _, _, preview, simulator = recording
    overlay = preview.overlay
    trail = (0, np.full((overlay._length, 2), np.nan))
    trail = overlay.next_trail(trail, np.array([0.0, 0.0]))
    assert trail[0] == 1
    same = overlay.next_trail(trail, np.array([0.001, 0.0]))   # < 2 mm
    assert same is trail
    moved = overlay.next_trail(trail, np.array([0.0025, 0.0]))
    assert moved[0] == 2
    np.testing.assert_allclose(moved[1][1], [0.0025, 0.0])
    for i in range(overlay._length):
        moved = overlay.next_trail(moved, np.array([0.0, 0.003 * (i + 1)]))
    assert moved[0] == overlay._length + 2   # the oldest dots are reused
    # In the recorded run the plate slid while vibrating: the trail, in the
    # plate frame, spans more than one spacing.
    context = overlay.GetMyContextFromRoot(simulator.get_context())
    count, points = context.get_abstract_state(0).get_value()
    assert count >= 2
    span = np.nanmax(points, axis=0) - np.nanmin(points, axis=0)
    assert np.hypot(*span) >= 0.002

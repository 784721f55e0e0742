"""The AprilTag plate tracker on synthetic images of tag36h11 tags (OpenCV's
drawing), seen by a known pinhole camera."""

import math
import subprocess
import sys

import lcm
import numpy as np
import pytest

from vib2move_drake.devices import messages
from vib2move_drake.devices.calibration import (Calibration,
                                                save_calibration)
from vib2move_drake.hardware.log import read_lcm_log
from vib2move_drake.devices.synthetic import (look_at, render_tags,
                                              tag_placements)
from vib2move_drake.devices.tags import (CameraModel, TagDetector,
                                         fit_planar_pose, load_tag_layouts,
                                         pixels_to_plane, plane_to_pixels,
                                         planar_to_plane, plate_layout)
from vib2move_drake.devices.tracker import (PlateTracker, pose_message,
                                            run_tracker)

CAMERA = CameraModel(920.0, 920.0, 639.5, 359.5, 1280, 720)  # D415 at 720p
# Camera 0.38 m in front of the plane, 12 deg off its normal.
R_CP, p_CP = look_at([0.06, 0.05, 0.38], [0.0, 0.0, 0.0])
CALIBRATION = Calibration(CAMERA, R_CP, p_CP)


def _image(layout, pose, tags=None, seed=0, extra=()):
    placements = [p for p in tag_placements(layout, pose)
                  if tags is None or p[0].id in tags] + list(extra)
    return render_tags(CAMERA, R_CP, p_CP, placements, noise_sigma=2.0,
                       seed=seed)


def _errors(estimate, pose):
    dx = math.hypot(estimate.pose[0] - pose[0], estimate.pose[1] - pose[1])
    dtheta = abs(math.remainder(estimate.pose[2] - pose[2], 2 * math.pi))
    return dx, dtheta


def test_plane_geometry_round_trips():
    points = np.array([[0.01, -0.02], [0.05, 0.04], [-0.06, 0.0]])
    pixels = plane_to_pixels(CAMERA, R_CP, p_CP,
                             np.column_stack([points, np.full(3, 0.002)]))
    np.testing.assert_allclose(
        pixels_to_plane(CAMERA, R_CP, p_CP, pixels, 0.002), points,
        atol=1e-12)
    pose = (0.01, -0.03, 0.7)
    body = np.array([[0.0, 0.0], [0.02, 0.0], [0.0, 0.03], [-0.01, 0.02]])
    fitted, rms = fit_planar_pose(body, planar_to_plane(pose, body))
    np.testing.assert_allclose(fitted, pose, atol=1e-12)
    assert rms < 1e-12


@pytest.mark.parametrize("plate_id, pose", [
    (1, (0.0, 0.0, 0.0)),
    (1, (0.021, -0.034, math.radians(25.0))),
    (6, (-0.015, 0.02, math.radians(-40.0))),
])
def test_plate_pose_recovered_within_1_mm_and_half_a_degree(plate_id, pose):
    layout = plate_layout(plate_id)
    tracker = PlateTracker(CALIBRATION, layout)
    estimate = tracker.estimate(_image(layout, pose, seed=plate_id))
    assert not estimate.stale, estimate.reason
    assert sorted(estimate.tag_ids) == sorted(t.id for t in layout.tags)
    dx, dtheta = _errors(estimate, pose)
    assert dx < 1e-3
    assert math.degrees(dtheta) < 0.5


def test_one_visible_tag_is_enough():
    layout = plate_layout(1)
    pose = (-0.01, 0.015, math.radians(10.0))
    tracker = PlateTracker(CALIBRATION, layout)
    estimate = tracker.estimate(_image(layout, pose, tags={12}))
    assert estimate.tag_ids == (12,)
    dx, dtheta = _errors(estimate, pose)
    assert dx < 1e-3 and math.degrees(dtheta) < 0.5


def test_frame_without_a_plate_tag_is_stale():
    layouts = load_tag_layouts()
    gripper = layouts["gripper"]
    # Only the gripper's tag (not the plate's) is in view.
    image = render_tags(CAMERA, R_CP, p_CP,
                        tag_placements(gripper, (0.0, 0.0, 0.0)),
                        noise_sigma=2.0)
    tracker = PlateTracker(CALIBRATION, layouts[1])
    estimate = tracker.estimate(image)
    assert estimate.stale and estimate.pose is None
    assert "no tag of plate 1" in estimate.reason
    utime, x, y, theta = messages.decode_plate_pose(
        pose_message(estimate, 123))
    assert utime == 123 and all(math.isnan(v) for v in (x, y, theta))


def test_wrong_tag_geometry_is_stale_not_a_wrong_pose():
    # A plate's tag seen where the layout cannot put it (a second copy of
    # tag 10 far away) makes the fit residual large: report stale.
    layout = plate_layout(1)
    pose = (0.0, 0.0, 0.0)
    copy = (layout.by_id()[11], (0.05, 0.0, 0.0), layout.face_z)
    tracker = PlateTracker(CALIBRATION, layout)
    estimate = tracker.estimate(_image(layout, pose, tags={10, 11},
                                       extra=[copy]))
    assert estimate.stale
    assert "residual" in estimate.reason


def test_tracker_publishes_each_frame_with_its_time():
    layout = plate_layout(2)
    pose = (0.005, 0.01, math.radians(-5.0))

    class Frame:
        def __init__(self, image, t):
            self.image, self.time, self.name = image, t, ""

    frames = [Frame(_image(layout, pose), 100.25),
              Frame(render_tags(CAMERA, R_CP, p_CP, []), 100.30)]
    bus = lcm.LCM("memq://")
    got = []
    bus.subscribe("POSE", lambda c, d: got.append(
        messages.decode_plate_pose(d)))
    tracker = PlateTracker(CALIBRATION, layout)
    assert run_tracker(frames, tracker, bus, "POSE") == 2
    while bus.handle_timeout(0) > 0:
        pass
    assert [g[0] for g in got] == [100_250_000, 100_300_000]
    assert math.hypot(got[0][1] - pose[0], got[0][2] - pose[1]) < 1e-3
    assert math.isnan(got[1][1])


def test_tracker_cli_on_a_folder_of_images(tmp_path):
    import cv2
    layout = plate_layout(1)
    pose = (0.012, -0.008, math.radians(15.0))
    folder = tmp_path / "frames"
    folder.mkdir()
    cv2.imwrite(str(folder / "0001.png"), _image(layout, pose))
    cv2.imwrite(str(folder / "0002.png"),
                render_tags(CAMERA, R_CP, p_CP, []))
    calibration = tmp_path / "calibration.yaml"
    save_calibration(calibration, CALIBRATION)
    log = tmp_path / "poses.lcmlog"
    done = subprocess.run(
        [sys.executable, "-m", "vib2move_drake.cli", "tracker",
         "--source", str(folder), "--calibration", str(calibration),
         "--object", "1", "--lcm-url", f"file://{log}?mode=w"],
        capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "0002.png: STALE" in done.stdout
    events = [messages.decode_plate_pose(data)
              for _, channel, data in read_lcm_log(log)
              if channel == "VIB2MOVE_PLATE_POSE"]
    assert len(events) == 2
    assert math.hypot(events[0][1] - pose[0], events[0][2] - pose[1]) < 1e-3
    assert abs(events[0][3] - pose[2]) < math.radians(0.5)
    assert math.isnan(events[1][1])


def test_unknown_plate_is_refused_naming_the_accepted_ones():
    with pytest.raises(ValueError, match=r"plate 9 .*accepted: \[1, 2, 3"):
        plate_layout(9)


def test_write_tags_makes_printable_tags_the_detector_reads(tmp_path):
    import cv2
    from vib2move_drake.cli import main
    assert main(["tracker", "--write-tags", str(tmp_path), "--object", "6",
                 "--dpi", "300"]) == 0
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == ["tag36h11_000_30mm.png", "tag36h11_060_16mm.png",
                       "tag36h11_061_16mm.png", "tag36h11_062_16mm.png",
                       "tag36h11_063_16mm.png"]
    image = cv2.imread(str(tmp_path / "tag36h11_061_16mm.png"),
                       cv2.IMREAD_GRAYSCALE)
    image = cv2.copyMakeBorder(image, 20, 20, 20, 20, cv2.BORDER_CONSTANT,
                               value=255)
    detections = TagDetector().detect(image)
    assert [d.id for d in detections] == [61]
    # detection order starts at the tag's top-right corner (tag frame +x,+y)
    c = detections[0].corners
    assert c[0][0] > c[1][0] and c[0][1] < c[2][1]


def test_save_frames_without_calibration_only_captures(tmp_path):
    import cv2
    from vib2move_drake.cli import main
    folder = tmp_path / "in"
    folder.mkdir()
    image = render_tags(CAMERA, R_CP, p_CP, [])
    for name in ("a.png", "b.png", "c.png"):
        cv2.imwrite(str(folder / name), image)
    out = tmp_path / "out"
    assert main(["tracker", "--source", str(folder), "--save-frames",
                 str(out), "--max-frames", "2"]) == 0
    saved = sorted(out.iterdir())
    assert [p.name for p in saved] == ["frame_000000.png", "frame_000001.png"]
    np.testing.assert_array_equal(
        cv2.imread(str(saved[0]), cv2.IMREAD_GRAYSCALE), image)

"""Camera-to-plane calibration from synthetic views of the gripper's tag."""

import math

import numpy as np
import pytest

from vib2move_drake.devices.calibration import (Calibration,
                                                estimate_camera_to_plane,
                                                load_calibration,
                                                rotation_angle_between,
                                                save_calibration)
from vib2move_drake.devices.synthetic import (look_at, render_tags,
                                              tag_placements)
from vib2move_drake.devices.tags import (CameraModel, TagDetector,
                                         load_tag_layouts, plate_layout)
from vib2move_drake.devices.tracker import PlateTracker

CAMERA = CameraModel(920.0, 920.0, 639.5, 359.5, 1280, 720)
# The true camera: 0.4 m from the plane, 17 deg off its normal.
R_TRUE, P_TRUE = look_at([0.11, 0.04, 0.37], [0.0, 0.01, 0.0])
GRIPPER = load_tag_layouts()["gripper"]
# Gripper poses q_e (m, m, rad) the robot would be sent to.
POSES = [(-0.06, -0.07, 0.0), (0.06, -0.07, math.radians(20)),
         (0.06, 0.0, math.radians(-25)), (-0.06, 0.0, math.radians(10)),
         (0.0, -0.04, math.radians(35)), (0.0, -0.10, math.radians(-10))]


def _views(poses=POSES, seed=0):
    detector = TagDetector()
    views = []
    for k, q_e in enumerate(poses):
        image = render_tags(CAMERA, R_TRUE, P_TRUE,
                            tag_placements(GRIPPER, q_e), noise_sigma=2.0,
                            seed=seed + k)
        views.append((q_e, detector.detect(image)))
    return views


@pytest.fixture(scope="module")
def views():
    return _views()


def test_calibration_recovers_the_camera_to_plane_transform(views):
    result = estimate_camera_to_plane(CAMERA, GRIPPER, views)
    assert result.num_views == 6 and result.num_points == 24
    angle = rotation_angle_between(result.R_CP, R_TRUE)
    assert math.degrees(angle) < 0.2
    eye_error = np.linalg.norm(result.R_CP.T @ result.p_CP
                               - R_TRUE.T @ P_TRUE)
    assert eye_error < 2e-3  # the camera centre in P, m
    assert result.rms_px < 0.3


def test_plate_tracked_with_the_estimated_calibration(views):
    calibration = estimate_camera_to_plane(CAMERA, GRIPPER, views)
    layout = plate_layout(1)
    pose = (0.015, -0.02, math.radians(12.0))
    image = render_tags(CAMERA, R_TRUE, P_TRUE,
                        tag_placements(layout, pose), noise_sigma=2.0,
                        seed=99)
    estimate = PlateTracker(calibration, layout).estimate(image)
    assert math.hypot(estimate.pose[0] - pose[0],
                      estimate.pose[1] - pose[1]) < 1e-3
    assert abs(math.degrees(estimate.pose[2] - pose[2])) < 0.5


def test_too_few_views_or_no_spread_is_refused(views):
    with pytest.raises(ValueError, match="at least 3 views; it was found in 2"):
        estimate_camera_to_plane(CAMERA, GRIPPER, views[:2])
    same = [(POSES[0], views[0][1])] * 4
    with pytest.raises(ValueError, match="span only 0.0 mm"):
        estimate_camera_to_plane(CAMERA, GRIPPER, same)


def test_calibration_file_round_trip(tmp_path):
    original = Calibration(CAMERA, R_TRUE, P_TRUE, 0.12, 6, 24)
    path = tmp_path / "calibration.yaml"
    save_calibration(path, original)
    loaded = load_calibration(path)
    np.testing.assert_allclose(loaded.R_CP, R_TRUE, atol=1e-15)
    np.testing.assert_allclose(loaded.p_CP, P_TRUE, atol=1e-15)
    assert loaded.camera == CAMERA
    path.write_text(path.read_text().replace("R_CP:", "R_XX:"))
    with pytest.raises(ValueError, match="not a calibration file"):
        load_calibration(path)


def test_calibrate_cli_writes_a_calibration(tmp_path):
    import cv2
    from vib2move_drake.cli import main
    folder = tmp_path / "views"
    folder.mkdir()
    rows = ["image,x_mm,y_mm,deg"]
    for k, q_e in enumerate(POSES[:4]):
        name = f"view{k}.png"
        cv2.imwrite(str(folder / name), render_tags(
            CAMERA, R_TRUE, P_TRUE, tag_placements(GRIPPER, q_e),
            noise_sigma=2.0, seed=k))
        rows.append(f"{name},{q_e[0] * 1e3:.3f},{q_e[1] * 1e3:.3f},"
                    f"{math.degrees(q_e[2]):.4f}")
    poses = tmp_path / "poses.csv"
    poses.write_text("\n".join(rows) + "\n")
    out = tmp_path / "calibration.yaml"
    assert main(["calibrate", "--images", str(folder), "--poses", str(poses),
                 "--intrinsics", "920,920,639.5,359.5",
                 "--out", str(out)]) == 0
    result = load_calibration(out)
    assert math.degrees(rotation_angle_between(result.R_CP, R_TRUE)) < 0.3
    assert result.num_views == 4


def test_calibrate_cli_rejects_bad_intrinsics(tmp_path, capsys):
    from vib2move_drake.cli import main
    poses = tmp_path / "poses.csv"
    poses.write_text("image,x_mm,y_mm,deg\nview0.png,0,0,0\n")
    with pytest.raises(SystemExit) as raised:
        main(["calibrate", "--images", str(tmp_path), "--poses", str(poses),
              "--intrinsics", "920,920", "--out", str(tmp_path / "c.yaml")])
    assert raised.value.code == 2
    assert "--intrinsics '920,920': expected 4" in capsys.readouterr().err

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


# Capturing the views with the arm's own pose (IIWA_STATUS) -----------------

def _iiwa_status(q, velocity=None):
    from drake import lcmt_iiwa_status
    status = lcmt_iiwa_status()
    status.num_joints = 7
    status.joint_position_measured = [float(v) for v in q]
    status.joint_velocity_estimated = list(velocity if velocity is not None
                                           else [0.0] * 7)
    for name in ("joint_position_commanded", "joint_position_ipo",
                 "joint_torque_measured", "joint_torque_commanded",
                 "joint_torque_external"):
        setattr(status, name, [0.0] * 7)
    return status.encode()


class _Driver:
    """A bus on which drake-iiwa-driver streams the status of joints ``q``
    (one message before each wait for one, as at 200 Hz)."""

    def __init__(self, bus, q):
        self._bus, self._data = bus, _iiwa_status(q)

    def Subscribe(self, channel, handler):
        self._channel = channel
        return self._bus.Subscribe(channel, handler)

    def HandleSubscriptions(self, timeout_millis):
        self._bus.Publish(self._channel, self._data)
        return self._bus.HandleSubscriptions(timeout_millis)


def test_capture_views_writes_the_images_and_the_poses(tmp_path):
    """The Drake-free loop: prompt, pose, frame (after the settle frames);
    poses.csv rewritten after every view; the operator stops it."""
    from vib2move_drake.cli.calibrate import read_poses
    from vib2move_drake.devices.calibration import (POSES_COLUMNS,
                                                    capture_views)
    from vib2move_drake.devices.camera import Frame
    frames = (Frame(np.full((8, 8), i, np.uint8), float(i)) for i in
              range(100))
    poses = iter(POSES)
    lines = []
    views = capture_views(
        frames, lambda: (next(poses), np.arange(7) * 0.1), tmp_path / "cap",
        views=10, prompt=lambda k: k < 3, settle_frames=2,
        echo=lines.append, check=lambda image: f"mean {image.mean():.0f}")
    assert [v.image for v in views] == ["view_00.png", "view_01.png",
                                        "view_02.png"]
    import cv2
    # Frames 0, 1 dropped, 2 kept; 3, 4 dropped, 5 kept; ...
    assert [int(cv2.imread(str(tmp_path / "cap" / v.image), 0)[0, 0])
            for v in views] == [2, 5, 8]
    header = (tmp_path / "cap" / "poses.csv").read_text().splitlines()[0]
    assert header.split(",") == list(POSES_COLUMNS)
    read = read_poses(tmp_path / "cap" / "poses.csv")
    for name, q_e in zip(read, POSES):
        np.testing.assert_allclose(read[name], q_e, atol=1e-6)
    assert "view 2: view_02.png, gripper at x 60.0 mm" in lines[-1]
    assert lines[-1].endswith("; mean 8")


@pytest.fixture(scope="module")
def cell():
    """The hardware scenario's robot (this cell's geometry) and the joints
    that put the gripper at each of POSES."""
    from vib2move_drake.robot.kinematics import ArmKinematics
    from vib2move_drake.scenario import load_scenario
    kinematics = ArmKinematics(load_scenario("hardware").robot)
    joints, q = [], None
    for q_e in POSES[:4]:
        q = kinematics.inverse(q_e, q_seed=q)
        joints.append(q)
    return kinematics, joints


def test_calibrate_capture_takes_the_poses_from_iiwa_status(
        tmp_path, monkeypatch, capsys, cell):
    """`vib2move calibrate --capture`: no hand-written CSV; each view's
    gripper pose is the FK of the IIWA_STATUS where the arm stands."""
    import builtins
    import cv2
    from pydrake.lcm import DrakeLcm
    import vib2move_drake.cli.calibrate as calibrate
    from vib2move_drake.cli import main
    kinematics, joints = cell
    camera = tmp_path / "camera"          # what the camera will see
    camera.mkdir()
    for k, q_e in enumerate(POSES[:4]):
        cv2.imwrite(str(camera / f"frame_{k}.png"), render_tags(
            CAMERA, R_TRUE, P_TRUE, tag_placements(GRIPPER, q_e),
            noise_sigma=2.0, seed=k))
    bus = DrakeLcm("memq://")
    monkeypatch.setattr(calibrate, "open_bus", lambda url: bus)
    asked = []

    def operator(text):
        """Jogs the arm to the next pose (its driver publishes the
        status: moving first, then still), or stops."""
        k = len(asked)
        asked.append(text)
        if k == len(joints):
            return "q"
        bus.Publish("IIWA_STATUS", _iiwa_status(joints[k], [0.3] * 7))
        bus.Publish("IIWA_STATUS", _iiwa_status(joints[k]))
        return ""

    monkeypatch.setattr(builtins, "input", operator)
    out = tmp_path / "calibration.yaml"
    capture = tmp_path / "views"
    assert main(["calibrate", "--capture", str(capture), "--source",
                 str(camera), "--lcm-url", "memq://", "--intrinsics",
                 "920,920,639.5,359.5", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert len(asked) == 5 and "press Enter" in asked[0]
    assert "4 views captured" in printed and "gripper tag seen" in printed
    from vib2move_drake.cli.calibrate import read_poses
    recorded = read_poses(capture / "poses.csv")
    assert sorted(recorded) == [f"view_{k:02d}.png" for k in range(4)]
    for k, q_e in enumerate(POSES[:4]):
        got = recorded[f"view_{k:02d}.png"]
        assert np.hypot(got[0] - q_e[0], got[1] - q_e[1]) < 1e-5
        assert abs(got[2] - q_e[2]) < 1e-4
    result = load_calibration(out)
    assert result.num_views == 4
    assert math.degrees(rotation_angle_between(result.R_CP, R_TRUE)) < 0.3


def test_calibrate_capture_without_an_arm_names_the_channel(
        tmp_path, monkeypatch, capsys):
    import builtins
    from pydrake.lcm import DrakeLcm
    import vib2move_drake.cli.calibrate as calibrate
    from vib2move_drake.cli import main
    camera = tmp_path / "camera"
    camera.mkdir()
    (camera / "frame.png").write_bytes(b"")
    monkeypatch.setattr(calibrate, "open_bus",
                        lambda url: DrakeLcm("memq://"))
    monkeypatch.setattr(builtins, "input", lambda text: "")
    with pytest.raises(SystemExit) as stop:
        main(["calibrate", "--capture", str(tmp_path / "views"), "--source",
              str(camera), "--lcm-url", "memq://", "--status-timeout", "0.2",
              "--intrinsics", "920,920,639.5,359.5", "--out",
              str(tmp_path / "c.yaml")])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "no IIWA status of a still arm on IIWA_STATUS within 0.2 s" in err
    with pytest.raises(SystemExit):
        main(["calibrate", "--capture", str(tmp_path / "views"), "--images",
              str(camera), "--intrinsics", "1,1,1,1", "--out", "x.yaml"])
    assert "without --images and --poses" in capsys.readouterr().err


def test_calibrate_cell_prints_the_plane_position_and_home(
        monkeypatch, capsys):
    """`vib2move calibrate --cell`: the arm stands with the gripper down at
    the working area's centre; its status gives robot.plane_position and
    robot.home for the scenario file."""
    import yaml
    from pydrake.lcm import DrakeLcm
    import vib2move_drake.cli.calibrate as calibrate
    from vib2move_drake.cli import main
    from vib2move_drake.robot.config import RobotConfig
    from vib2move_drake.robot.kinematics import ArmKinematics
    # A cell other than the one the scenario file says.
    measured = [0.02, 0.62, 0.27]
    q = ArmKinematics(RobotConfig(plane_position=measured)).inverse(
        [0.0, 0.0, 0.0])
    monkeypatch.setattr(calibrate, "open_bus",
                        lambda url: _Driver(DrakeLcm("memq://"), q))
    assert main(["calibrate", "--cell", "--lcm-url", "memq://"]) == 0
    printed = capsys.readouterr().out
    robot = yaml.safe_load(printed)["robot"]
    np.testing.assert_allclose(robot["plane_position"], measured, atol=1e-4)
    np.testing.assert_allclose(robot["home"], q, atol=1e-4)
    assert "WARNING" not in printed
    # The printed fields load as the scenario's robot section.
    config = RobotConfig(**robot).validate()
    assert config.plane_position == robot["plane_position"]

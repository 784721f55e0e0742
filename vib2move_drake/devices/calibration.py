"""Camera-to-plane calibration from a tag on the gripper (``vib2move calibrate``).

The robot holds the gripper at several known planar poses q_e in P (from
its kinematics); the camera sees the gripper's tag at each.  Every tag
corner is then a point known in P (on the plane z = face_z) and seen in the
image, and X_CP is the pose that best reprojects them all (OpenCV's planar
PnP, IPPE, refined by Levenberg-Marquardt).  Frames and units as in
``tags``; the intrinsics come from the camera (RealSense factory values) or
the user.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vib2move_drake.devices.tags import (CameraModel, TagLayout,
                                         plane_to_pixels, planar_to_plane)


@dataclasses.dataclass(frozen=True)
class Calibration:
    """The camera and X_CP: p_C = R_CP p_P + p_CP (m).  ``rms_px``: RMS
    reprojection error of the calibration points."""
    camera: CameraModel
    R_CP: np.ndarray
    p_CP: np.ndarray
    rms_px: float = math.nan
    num_views: int = 0
    num_points: int = 0


def tag_points_in_plane(layout: TagLayout, q_e, ids) -> np.ndarray:
    """(4 n, 3) corners in P of the tags ``ids`` of ``layout`` on a body at
    planar pose q_e."""
    corners = planar_to_plane(q_e, layout.corners_in_body(ids))
    return np.column_stack([corners, np.full(len(corners), layout.face_z)])


def estimate_camera_to_plane(camera: CameraModel, layout: TagLayout, views,
                             min_views: int = 3) -> Calibration:
    """X_CP from ``views``: [(q_e (x, y, theta) in P, [Detection, ...])].

    Uses the detections of the layout's tags; ValueError if fewer than
    ``min_views`` views show one, or if the views do not span the plane
    (all gripper poses within 10 mm of each other).
    """
    import cv2  # optional (hardware extra): imported on use
    known = layout.by_id()
    object_pts, image_pts, positions = [], [], []
    for q_e, detections in views:
        used = [d for d in detections if d.id in known]
        if not used:
            continue
        object_pts.append(tag_points_in_plane(layout, q_e,
                                              [d.id for d in used]))
        image_pts.append(np.concatenate([d.corners for d in used]))
        positions.append(np.asarray(q_e[:2], dtype=float))
    if len(object_pts) < min_views:
        raise ValueError(f"calibration needs the gripper tag in at least "
                         f"{min_views} views; it was found in "
                         f"{len(object_pts)}")
    spread = np.ptp(np.array(positions), axis=0).max()
    if spread < 0.01:
        raise ValueError(f"the gripper poses span only {spread * 1e3:.1f} "
                         f"mm; move the gripper over at least 10 mm "
                         f"(better: the whole working area)")
    obj = np.concatenate(object_pts).astype(np.float64)
    img = np.concatenate(image_pts).astype(np.float64)
    dist = camera.dist if len(camera.distortion) else np.zeros(5)
    ok, rvec, tvec = cv2.solvePnP(obj, img, camera.K, dist,
                                  flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise ValueError("calibration failed: OpenCV's solvePnP found no "
                         "camera pose for the tag corners")
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, camera.K, dist, rvec, tvec)
    R_CP = cv2.Rodrigues(rvec)[0]
    p_CP = tvec.reshape(3)
    residual = plane_to_pixels(camera, R_CP, p_CP, obj) - img
    rms = float(np.sqrt(np.mean(np.sum(residual ** 2, axis=1))))
    return Calibration(camera, R_CP, p_CP, rms, len(object_pts), len(obj))


def rotation_angle_between(R_a, R_b) -> float:
    """The angle (rad) of the rotation taking R_a to R_b."""
    R = np.asarray(R_a).T @ np.asarray(R_b)
    return math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0)))


def save_calibration(path, calibration: Calibration):
    """Writes the calibration as YAML (m, px)."""
    import yaml  # optional (hardware extra): imported on use
    c = calibration.camera
    data = {
        "camera": {"fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy,
                   "width": c.width, "height": c.height,
                   "distortion": [float(v) for v in c.distortion]},
        "R_CP": [[float(v) for v in row] for row in calibration.R_CP],
        "p_CP": [float(v) for v in calibration.p_CP],
        "rms_px": calibration.rms_px,
        "num_views": calibration.num_views,
        "num_points": calibration.num_points,
    }
    with open(path, "w") as f:
        f.write("# Camera-to-plane calibration (vib2move calibrate): "
                "p_C = R_CP p_P + p_CP, metres;\n# camera intrinsics in "
                "pixels (pixel centres at integers).\n")
        yaml.safe_dump(data, f, sort_keys=False)


def load_calibration(path) -> Calibration:
    """Reads a calibration written by ``save_calibration``; ValueError if
    R_CP is not a rotation."""
    import yaml  # optional (hardware extra): imported on use
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a calibration file (not text)") \
            from None
    except yaml.YAMLError as error:
        raise ValueError(f"{path}: not a calibration file (YAML: "
                         f"{str(error).splitlines()[0]})") from None
    except OSError as error:
        raise ValueError(f"{path}: cannot read it ({error.strerror})") \
            from None
    try:
        cam = data["camera"]
        camera = CameraModel(float(cam["fx"]), float(cam["fy"]),
                             float(cam["cx"]), float(cam["cy"]),
                             int(cam["width"]), int(cam["height"]),
                             tuple(float(v) for v in cam.get("distortion",
                                                             [])))
        R = np.array(data["R_CP"], dtype=float).reshape(3, 3)
        p = np.array(data["p_CP"], dtype=float).reshape(3)
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: not a calibration file ({error})") from None
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or \
            np.linalg.det(R) < 0:
        raise ValueError(f"{path}: R_CP is not a rotation matrix")
    return Calibration(camera, R, p, float(data.get("rms_px", math.nan)),
                       int(data.get("num_views", 0)),
                       int(data.get("num_points", 0)))


# Capturing the calibration views ---------------------------------------------

#: The poses file of a capture (and of a hand-written set of views).
POSES_FILE = "poses.csv"
#: Its columns: the image, q_e in P (mm, mm, degrees), and the joint
#: positions (rad) the pose was computed from (a record; not read back).
POSES_COLUMNS = ("image", "x_mm", "y_mm", "deg") + tuple(
    f"q{i}_rad" for i in range(1, 8))


@dataclasses.dataclass(frozen=True)
class CapturedView:
    """One captured view: the image's file name, the gripper's pose q_e in
    P (m, m, rad) and the joint positions it came from (rad, or empty)."""
    image: str
    q_e: tuple
    joints: tuple = ()


def capture_views(frames, read_pose, folder, views: int, prompt,
                  settle_frames: int = 0, echo=print, check=None) -> list:
    """Records up to ``views`` calibration views into ``folder``.

    For each view ``prompt(k)`` asks the operator to move the arm and
    returns False to stop early; then ``read_pose()`` gives the gripper's
    pose where the arm now stands, ``(q_e, joints)`` (m, m, rad in P;
    rad), and the next frame of ``frames`` (an iterator of
    camera.Frame), after ``settle_frames`` dropped ones (a live camera's
    queue still holds frames from while the arm moved), is saved as
    ``view_NN.png``.  ``folder/poses.csv`` (POSES_COLUMNS) is rewritten
    after every view, so an interrupted capture keeps what it recorded.
    ``check(image)``, if given, returns a remark on the view that is echoed
    with it (e.g. whether the gripper's tag is seen).  Returns the
    CapturedViews.  Drake-free: the caller reads the pose
    (IIWA_STATUS and the arm's kinematics).
    """
    import csv

    import cv2  # optional (hardware extra): imported on use
    from pathlib import Path

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    frames = iter(frames)
    captured = []
    for k in range(int(views)):
        if not prompt(k):
            break
        q_e, joints = read_pose()
        try:
            for _ in range(int(settle_frames)):
                next(frames)
            frame = next(frames)
        except StopIteration:
            echo(f"the camera gave no more frames; {len(captured)} views "
                 f"captured")
            break
        name = f"view_{k:02d}.png"
        if not cv2.imwrite(str(folder / name), frame.image):
            raise ValueError(f"cannot write {folder / name}")
        view = CapturedView(name, tuple(float(v) for v in q_e),
                            tuple(float(v) for v in joints))
        captured.append(view)
        with open(folder / POSES_FILE, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(POSES_COLUMNS)
            for v in captured:
                x, y, theta = v.q_e
                joints_out = list(v.joints) + [""] * (7 - len(v.joints))
                writer.writerow([v.image, f"{x * 1e3:.4f}", f"{y * 1e3:.4f}",
                                 f"{math.degrees(theta):.5f}",
                                 *[f"{q:.6f}" if q != "" else ""
                                   for q in joints_out]])
        x, y, theta = view.q_e
        remark = f"; {check(frame.image)}" if check is not None else ""
        echo(f"view {k}: {name}, gripper at x {x * 1e3:.1f} mm  y "
             f"{y * 1e3:.1f} mm  theta {math.degrees(theta):.1f} deg"
             f"{remark}")
    return captured

"""``vib2move calibrate``: the camera-to-plane transform from a gripper tag."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from vib2move_drake.cli.parsing import positive_int
from vib2move_drake.devices.calibration import (estimate_camera_to_plane,
                                                save_calibration)
from vib2move_drake.devices.camera import RealSenseSource
from vib2move_drake.devices.tags import (CameraModel, TagDetector,
                                         load_tag_layouts)

HELP = ("Estimate the camera-to-plane transform X_CP from images of the "
        "gripper's tag at known gripper poses.")


def add_arguments(parser):
    parser.add_argument("--images", required=True, metavar="DIR",
                        help="folder with one image per gripper pose")
    parser.add_argument("--poses", required=True, metavar="CSV",
                        help="columns image,x_mm,y_mm,deg: the gripper pose "
                             "q_e in the plane P for each image")
    parser.add_argument("--intrinsics", required=True,
                        metavar="FX,FY,CX,CY",
                        help="camera intrinsics in pixels (pixel centres at "
                             "integers), or 'realsense' to read the "
                             "connected D415's factory values")
    parser.add_argument("--distortion", metavar="K1,K2,P1,P2[,K3]",
                        help="OpenCV distortion coefficients (default none)")
    parser.add_argument("--out", required=True, metavar="FILE.yaml",
                        help="where to write the calibration")
    parser.add_argument("--min-views", type=positive_int, default=3,
                        help="views that must show the tag (default 3)")


def _floats(text, count, flag):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in count or not all(map(math.isfinite, values)):
        raise ValueError(f"{flag} {text!r}: expected "
                         f"{' or '.join(map(str, count))} comma-separated "
                         f"numbers")
    return values


def read_poses(path):
    """{image name: (x, y, theta)} in SI from the poses CSV (mm, deg)."""
    poses = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            try:
                poses[row["image"].strip()] = (
                    float(row["x_mm"]) / 1e3, float(row["y_mm"]) / 1e3,
                    math.radians(float(row["deg"])))
            except (KeyError, TypeError, ValueError):
                raise ValueError(f"{path}: each row needs image,x_mm,y_mm,"
                                 f"deg; got {row}") from None
    if not poses:
        raise ValueError(f"{path}: no poses")
    return poses


def run(args) -> int:
    import cv2  # optional (hardware extra): imported on use

    distortion = tuple(_floats(args.distortion, (4, 5, 8), "--distortion")
                       ) if args.distortion else ()
    intrinsics = (None if args.intrinsics == "realsense" else
                  _floats(args.intrinsics, (4,), "--intrinsics"))
    poses = read_poses(args.poses)
    folder = Path(args.images)
    images = {}
    for name in poses:
        image = cv2.imread(str(folder / name), cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise ValueError(f"--poses names {name!r}, not readable in "
                             f"{folder}")
        images[name] = image
    height, width = next(iter(images.values())).shape
    if intrinsics is None:
        source = RealSenseSource(width, height)
        camera = source.camera_model()
        source.close()
    else:
        fx, fy, cx, cy = intrinsics
        camera = CameraModel(fx, fy, cx, cy, width, height, distortion)
    layout = load_tag_layouts()["gripper"]
    detector = TagDetector()
    views = []
    for name, image in images.items():
        detections = detector.detect(image)
        found = [d.id for d in detections if d.id in layout.by_id()]
        print(f"{name}: gripper tag {'found' if found else 'NOT found'}")
        views.append((poses[name], detections))
    result = estimate_camera_to_plane(camera, layout, views, args.min_views)
    save_calibration(args.out, result)
    eye_P = -result.R_CP.T @ result.p_CP
    axis = result.R_CP.T @ np.array([0.0, 0.0, 1.0])
    tilt = math.degrees(math.acos(min(1.0, abs(axis[2]))))
    print(f"{result.num_views} views, {result.num_points} corners, "
          f"reprojection RMS {result.rms_px:.3f} px")
    print(f"camera centre in P: x {eye_P[0] * 1e3:.1f} mm  y "
          f"{eye_P[1] * 1e3:.1f} mm  z {eye_P[2] * 1e3:.1f} mm; optical "
          f"axis {tilt:.1f} deg off the plane normal")
    print(f"calibration written to {args.out}")
    return 0

"""``vib2move calibrate``: the camera-to-plane transform from a gripper tag,
and (``--cell``) the cell's geometry read from where the arm stands.

Two ways to give the views (one image per gripper pose q_e in P):

- ``--images DIR --poses CSV``: images taken beforehand and a CSV of the
  poses written by hand (image,x_mm,y_mm,deg);
- ``--capture DIR``: the views are recorded here.  For each, the operator
  jogs the arm and presses Enter; the gripper's pose is read from the
  arm's own IIWA_STATUS (forward kinematics of the scenario's robot:
  ``robot.plane_position``, ``robot.home``) and a frame is grabbed from
  ``--source``; DIR gets ``view_NN.png`` and ``poses.csv`` (the same
  columns, plus the joints), and the calibration is computed from them.
"""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

import numpy as np

from vib2move_drake.cli.parsing import finite_float, positive_int
from vib2move_drake.devices.calibration import (POSES_FILE, capture_views,
                                                estimate_camera_to_plane,
                                                save_calibration)
from vib2move_drake.devices.camera import RealSenseSource
from vib2move_drake.devices.config import CameraConfig
from vib2move_drake.devices.tags import (CameraModel, TagDetector,
                                         load_tag_layouts)

HELP = ("Estimate the camera-to-plane transform X_CP from images of the "
        "gripper's tag at known gripper poses (given, or captured with the "
        "arm's IIWA_STATUS).")

#: Joint speed (rad/s) under which the arm counts as standing still.
STILL_SPEED = 0.01
#: The most queued messages read to reach the newest status (a few seconds
#: of drake-iiwa-driver's 200 Hz).
DRAIN = 2000


def add_arguments(parser):
    parser.add_argument("--images", metavar="DIR",
                        help="folder with one image per gripper pose (with "
                             "--poses)")
    parser.add_argument("--poses", metavar="CSV",
                        help="columns image,x_mm,y_mm,deg: the gripper pose "
                             "q_e in the plane P for each image")
    parser.add_argument("--capture", metavar="DIR",
                        help="instead of --images/--poses: record the views "
                             "into DIR, the gripper pose of each from "
                             "IIWA_STATUS (press Enter at each pose)")
    parser.add_argument("--source", default=CameraConfig().source,
                        help="--capture's camera: realsense, opencv:N, a "
                             "folder of images or a video file (default "
                             "%(default)s)")
    parser.add_argument("--scenario", metavar="NAME|FILE.yaml",
                        default="hardware",
                        help="--capture, --cell: the station's scenario, "
                             "for the robot's geometry (robot.plane_position, "
                             "robot.home) and the LCM URL and IIWA status "
                             "channel of station.interface (default "
                             "%(default)s)")
    parser.add_argument("--lcm-url", metavar="URL", default=None,
                        help="--capture, --cell: the bus of drake-iiwa-driver "
                             "(default: the scenario's)")
    parser.add_argument("--views", type=positive_int, default=8,
                        help="--capture: at most this many views (default "
                             "%(default)s; answer q to stop earlier)")
    parser.add_argument("--settle-frames", type=int, default=None,
                        metavar="N",
                        help="--capture: camera frames dropped before each "
                             "view's (default 2 for a live camera, 0 for a "
                             "folder or a video)")
    parser.add_argument("--status-timeout", type=finite_float, default=2.0,
                        metavar="S",
                        help="--capture, --cell: seconds to wait for a still "
                             "arm's "
                             "IIWA_STATUS (default %(default)s)")
    parser.add_argument("--cell", action="store_true",
                        help="instead of the camera: read where the arm "
                             "stands (IIWA_STATUS) and print the cell's "
                             "geometry, robot.plane_position and robot.home, "
                             "for the scenario file (hold the plate, "
                             "gripper pointing straight down, at the "
                             "working area's centre)")
    parser.add_argument("--intrinsics", metavar="FX,FY,CX,CY",
                        help="camera intrinsics in pixels (pixel centres at "
                             "integers), or 'realsense' to read the "
                             "connected D415's factory values")
    parser.add_argument("--distortion", metavar="K1,K2,P1,P2[,K3]",
                        help="OpenCV distortion coefficients (default none)")
    parser.add_argument("--out", metavar="FILE.yaml",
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
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except UnicodeDecodeError:
        raise ValueError(f"--poses {path}: not a text CSV file") from None
    except OSError as error:
        raise ValueError(f"--poses {path}: cannot read it "
                         f"({error.strerror})") from None
    for row in rows:
        try:
            poses[row["image"].strip()] = (
                float(row["x_mm"]) / 1e3, float(row["y_mm"]) / 1e3,
                math.radians(float(row["deg"])))
        except (KeyError, TypeError, ValueError, AttributeError):
            raise ValueError(f"{path}: each row needs image,x_mm,y_mm,"
                             f"deg; got {row}") from None
    if not poses:
        raise ValueError(f"{path}: no poses")
    return poses


def open_bus(url):
    """The LCM bus of --capture (a DrakeLcm; tests replace this)."""
    from pydrake.lcm import DrakeLcm
    return DrakeLcm(url)


class IiwaPoseReader:
    """The gripper pose where the arm stands: the forward kinematics of the
    newest still lcmt_iiwa_status on ``channel`` (pumping ``lcm``).  Called
    with no argument; returns (q_e (3,), joints (7,)).  ValueError naming
    the channel when no status, or none of a still arm, comes within
    ``timeout`` s."""

    def __init__(self, lcm, channel, kinematics, timeout: float = 2.0,
                 still_speed: float = STILL_SPEED):
        from drake import lcmt_iiwa_status
        self._decode = lcmt_iiwa_status.decode
        self._lcm, self._channel = lcm, channel
        self.kinematics = kinematics
        self._timeout, self._still = float(timeout), float(still_speed)
        self._latest = None
        lcm.Subscribe(channel, self._on_status)

    def _on_status(self, data):
        self._latest = self._decode(data)

    def _still_status(self):
        status, self._latest = self._latest, None
        if status is None:
            return None
        if status.num_joints != 7:
            raise ValueError(f"{self._channel}: the iiwa status has "
                             f"{status.num_joints} joints; expected 7")
        speed = max((abs(v) for v in status.joint_velocity_estimated),
                    default=0.0)
        return status if speed <= self._still else None

    def __call__(self):
        self._latest = None
        for _ in range(DRAIN):                       # the newest queued
            if self._lcm.HandleSubscriptions(0) <= 0:
                break
        status = self._still_status()
        start = time.monotonic()
        while status is None:
            if time.monotonic() - start > self._timeout:
                raise ValueError(
                    f"no IIWA status of a still arm on {self._channel} "
                    f"within {self._timeout:g} s: is drake-iiwa-driver "
                    f"running on the same LCM URL, and has the arm stopped?")
            self._lcm.HandleSubscriptions(10)
            status = self._still_status()
        q = np.asarray(status.joint_position_measured, dtype=float)
        return np.asarray(self.kinematics.forward(q)), q


def _operator_prompt(k) -> bool:
    try:
        answer = input(f"view {k}: jog the arm to a new gripper pose (spread "
                       f"them over the working area, some rotated), then "
                       f"press Enter; q + Enter to finish: ")
    except EOFError:
        return False
    return answer.strip().lower() not in ("q", "quit")


def _capture(args) -> tuple[Path, Path]:
    """--capture: records the views; returns (images folder, poses CSV)."""
    from vib2move_drake.devices.camera import open_source

    scenario, reader, url, channel = _bus_and_reader(args)
    folder = Path(args.capture)
    source = open_source(args.source, fps=None)
    settle = args.settle_frames
    if settle is None:
        settle = 0 if Path(args.source).exists() else 2
    try:
        print(f"capturing up to {args.views} views into {folder}: gripper "
              f"poses from {channel} on {url}, the "
              f"robot of {args.scenario} (plane at "
              f"{[round(v, 4) for v in scenario.robot.plane_position]} m)",
              flush=True)
        layout, detector = load_tag_layouts()["gripper"], TagDetector()

        def check(image):
            seen = [d.id for d in detector.detect(image)
                    if d.id in layout.by_id()]
            return ("gripper tag seen" if seen else "gripper tag NOT seen: "
                    "this view will not count")

        views = capture_views(source, reader, folder, args.views,
                              _operator_prompt, settle_frames=settle,
                              check=check)
    finally:
        source.close()
    print(f"{len(views)} views captured; poses in {folder / POSES_FILE}")
    return folder, folder / POSES_FILE


def _bus_and_reader(args):
    """(scenario, IiwaPoseReader) of --capture and --cell: the scenario's
    robot and station.interface, the bus of --lcm-url or the scenario."""
    from vib2move_drake.hardware.config import HardwareConfig
    from vib2move_drake.robot.kinematics import ArmKinematics
    from vib2move_drake.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    interface = scenario.hardware or HardwareConfig()
    url = args.lcm_url or interface.lcm_url
    if "://" not in url:
        raise ValueError(f"--lcm-url {url!r} is not an LCM URL")
    reader = IiwaPoseReader(open_bus(url), interface.iiwa_status_channel,
                            ArmKinematics(scenario.robot),
                            args.status_timeout)
    return scenario, reader, url, interface.iiwa_status_channel


def cell_geometry(kinematics, q):
    """(plane_position, home, tilt_deg, turn_deg) for the arm standing at
    joints ``q`` (rad) with the gripper pointing straight down at the
    working area's centre: p_WP is then the contact centre E's position
    (m, in W), home is q; ``tilt_deg`` is how far E's pad normal is from
    P's (-W_y) and ``turn_deg`` how far E's y axis (to the wrist) is from
    W_z, both 0 for a pose the plane convention holds."""
    X_WE = kinematics.contact_pose(q)
    R = X_WE.rotation().matrix()

    def angle(a, b):
        return math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b)))))

    return ([float(v) for v in X_WE.translation()], [float(v) for v in q],
            angle(R[:, 2], np.array([0.0, -1.0, 0.0])),
            angle(R[:, 1], np.array([0.0, 0.0, 1.0])))


def _measure_cell(args) -> int:
    scenario, reader, url, channel = _bus_and_reader(args)
    _, q = reader()
    plane, home, tilt, turn = cell_geometry(reader.kinematics, q)
    print(f"# the cell's geometry from {channel} on {url}: the arm stands "
          f"with E at p_WE, the gripper pointing down")
    print("robot:")
    print(f"  plane_position: [{', '.join(f'{v:.4f}' for v in plane)}]")
    print(f"  home: [{', '.join(f'{v:.4f}' for v in home)}]")
    print(f"# pad normal {tilt:.1f} deg from -W_y, wrist axis {turn:.1f} deg "
          f"from W_z (both should be under 1 deg)")
    if max(tilt, turn) > 1.0:
        print("# WARNING: not the plane convention (P vertical, parallel to "
              "W_x): square the gripper or the cell and read again")
    return 0


def run(args) -> int:
    if args.cell:
        return _measure_cell(args)
    import cv2  # optional (hardware extra): imported on use

    missing = [flag for flag, value in (("--intrinsics", args.intrinsics),
                                        ("--out", args.out)) if value is None]
    if missing:
        raise ValueError(f"the camera calibration needs "
                         f"{' and '.join(missing)}")
    given = (args.images is not None, args.poses is not None)
    if args.capture is not None:
        if any(given):
            raise ValueError("--capture records the views: give it without "
                             "--images and --poses")
    elif not all(given):
        raise ValueError("give --images DIR and --poses CSV, or --capture "
                         "DIR to record the views")
    distortion = tuple(_floats(args.distortion, (4, 5, 8), "--distortion")
                       ) if args.distortion else ()
    intrinsics = (None if args.intrinsics == "realsense" else
                  _floats(args.intrinsics, (4,), "--intrinsics"))
    if args.capture is not None:
        folder, poses_file = _capture(args)
    else:
        folder, poses_file = Path(args.images), args.poses
    poses = read_poses(poses_file)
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

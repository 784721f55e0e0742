"""AprilTag layouts (models/tags.yaml) and the plane geometry of the tracker.

Frames: P the working plane (x horizontal, y up, z = x cross y, towards the
camera); C the camera (OpenCV: x right, y down, z forward); O the plate
(centre of mass); E the gripper (finger contact centre); T a tag (x right,
y up seen from the front).  ``X_CP = (R_CP, p_CP)``: p_C = R_CP p_P + p_CP.
Pixels: OpenCV's convention, pixel centres at integer coordinates.  SI.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from vib2move_drake.resources import models_dir

TAG_FAMILY = "tag36h11"
# Tag corners in T in the order the detector reports them, in units of the
# tag size (edge of the black square).
UNIT_CORNERS_T = np.array([[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5],
                           [0.5, -0.5]])


def rot2(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


@dataclasses.dataclass(frozen=True)
class TagPlacement:
    """A tag on a rigid body: centre (x, y) m and angle rad in the body's
    frame, size m (edge of the black square)."""
    id: int
    size: float
    x: float
    y: float
    theta: float

    def corners(self) -> np.ndarray:
        """(4, 2) corners in the body frame, detection order."""
        return (UNIT_CORNERS_T * self.size) @ rot2(self.theta).T \
            + [self.x, self.y]


@dataclasses.dataclass(frozen=True)
class TagLayout:
    """The tags of one body (a plate or the gripper); ``face_z`` m is the
    height of their surface above P along P's z."""
    name: str
    face_z: float
    tags: tuple

    def by_id(self) -> dict:
        return {t.id: t for t in self.tags}

    def corners_in_body(self, ids) -> np.ndarray:
        """(4 n, 2) corners of the tags ``ids`` in the body frame."""
        table = self.by_id()
        return np.concatenate([table[i].corners() for i in ids])


def planar_to_plane(pose, points_body) -> np.ndarray:
    """Body points (n, 2) -> P (n, 2) for a planar body pose (x, y, theta)."""
    x, y, theta = pose
    return np.asarray(points_body) @ rot2(theta).T + [x, y]


def _placement(entry) -> TagPlacement:
    size = float(entry["size_mm"]) / 1e3
    if not 0.002 <= size <= 0.5:
        raise ValueError(f"tag {entry.get('id')}: size_mm = "
                         f"{entry['size_mm']} out of range [2, 500] mm")
    return TagPlacement(int(entry["id"]), size, float(entry["x_mm"]) / 1e3,
                        float(entry["y_mm"]) / 1e3,
                        math.radians(float(entry.get("deg", 0.0))))


def _layout(name, entry) -> TagLayout:
    tags = tuple(_placement(t) for t in entry["tags"])
    if not tags:
        raise ValueError(f"{name}: no tags in the layout")
    return TagLayout(name, float(entry.get("face_z_mm", 0.0)) / 1e3, tags)


def load_tag_layouts(path=None) -> dict:
    """{plate id: TagLayout, 'gripper': TagLayout} from models/tags.yaml.
    ValueError if a tag id is used twice."""
    import yaml  # optional (hardware extra): imported on use
    path = path or models_dir() / "tags.yaml"
    with open(path) as f:
        data = yaml.safe_load(f)
    if data.get("family", TAG_FAMILY) != TAG_FAMILY:
        raise ValueError(f"{path}: family {data['family']!r}; only "
                         f"{TAG_FAMILY} is supported")
    layouts = {int(p["id"]): _layout(f"plate {p['id']}", p)
               for p in data.get("plates", [])}
    if "gripper" in data:
        layouts["gripper"] = _layout("gripper", data["gripper"])
    seen = {}
    for key, layout in layouts.items():
        for tag in layout.tags:
            if tag.id in seen:
                raise ValueError(f"{path}: tag id {tag.id} is used by "
                                 f"{seen[tag.id]} and {layout.name}")
            seen[tag.id] = layout.name
    return layouts


def plate_layout(plate_id: int, path=None) -> TagLayout:
    layouts = load_tag_layouts(path)
    plates = sorted(k for k in layouts if k != "gripper")
    if plate_id not in layouts:
        raise ValueError(f"plate {plate_id} has no tag layout in tags.yaml; "
                         f"accepted: {plates}")
    return layouts[plate_id]


@dataclasses.dataclass(frozen=True)
class CameraModel:
    """Pinhole intrinsics (px) and OpenCV distortion coefficients."""
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    distortion: tuple = ()

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy],
                         [0, 0, 1.0]])

    @property
    def dist(self) -> np.ndarray:
        return np.asarray(self.distortion, dtype=float)

    def normalized(self, pixels) -> np.ndarray:
        """Pixels (n, 2) -> undistorted normalised coordinates (n, 2)."""
        pixels = np.asarray(pixels, dtype=float).reshape(-1, 2)
        if len(self.distortion):
            import cv2  # optional (hardware extra): imported on use
            return cv2.undistortPoints(pixels.reshape(-1, 1, 2), self.K,
                                       self.dist).reshape(-1, 2)
        return (pixels - [self.cx, self.cy]) / [self.fx, self.fy]

    def project(self, points_C) -> np.ndarray:
        """Camera-frame points (n, 3) -> pixels (n, 2)."""
        points_C = np.asarray(points_C, dtype=float).reshape(-1, 3)
        if len(self.distortion):
            import cv2  # optional (hardware extra): imported on use
            pixels, _ = cv2.projectPoints(points_C, np.zeros(3), np.zeros(3),
                                          self.K, self.dist)
            return pixels.reshape(-1, 2)
        n = points_C[:, :2] / points_C[:, 2:3]
        return n * [self.fx, self.fy] + [self.cx, self.cy]


def plane_to_pixels(camera: CameraModel, R_CP, p_CP, points_P) -> np.ndarray:
    """Points in P (n, 3) -> pixels (n, 2)."""
    points_C = np.asarray(points_P) @ np.asarray(R_CP).T + p_CP
    return camera.project(points_C)


def pixels_to_plane(camera: CameraModel, R_CP, p_CP, pixels, z_P: float):
    """Back-projects pixels (n, 2) onto the plane z = z_P of P: (n, 2)."""
    R = np.asarray(R_CP, dtype=float)
    n = np.column_stack([camera.normalized(pixels), np.ones(len(pixels))])
    rays_P = n @ R                       # R^T n, each row
    origin_P = -R.T @ np.asarray(p_CP, dtype=float)  # camera centre in P
    scale = (z_P - origin_P[2]) / rays_P[:, 2]
    if np.any(scale <= 0):
        raise ValueError("a tag corner's ray does not meet the plane in "
                         "front of the camera (calibration wrong?)")
    return (origin_P + scale[:, None] * rays_P)[:, :2]


def fit_planar_pose(points_body, points_P):
    """The planar pose (x, y, theta) of a body best mapping its points
    (n, 2) onto measured points in P (n, 2) (least squares, 2-D Kabsch),
    and the RMS residual (m)."""
    a = np.asarray(points_body, dtype=float)
    b = np.asarray(points_P, dtype=float)
    if len(a) < 2 or a.shape != b.shape:
        raise ValueError("need at least 2 matching points")
    a0, b0 = a.mean(axis=0), b.mean(axis=0)
    da, db = a - a0, b - b0
    theta = math.atan2(np.sum(da[:, 0] * db[:, 1] - da[:, 1] * db[:, 0]),
                       np.sum(da[:, 0] * db[:, 0] + da[:, 1] * db[:, 1]))
    t = b0 - rot2(theta) @ a0
    residual = b - planar_to_plane((t[0], t[1], theta), a)
    rms = float(np.sqrt(np.mean(np.sum(residual ** 2, axis=1))))
    return (float(t[0]), float(t[1]), theta), rms


@dataclasses.dataclass(frozen=True)
class Detection:
    """One tag seen in an image: corners (4, 2) px, detection order."""
    id: int
    corners: np.ndarray
    decision_margin: float


_DETECTORS = {}


def _shared_detector(threads: int):
    """One pupil-apriltags Detector per process, never destroyed: its
    destructor can crash (segfault seen with pupil-apriltags 1.0.4 when a
    second detector is freed), and one detector serves every tracker."""
    if threads not in _DETECTORS:
        try:  # optional (the hardware extra): imported on use
            from pupil_apriltags import Detector
        except ImportError as error:
            raise ImportError("the tracker needs pupil-apriltags: pip "
                              "install 'vib2move-drake[hardware]'") from error

        class _KeptDetector(Detector):
            def __del__(self):
                pass

        _DETECTORS[threads] = _KeptDetector(
            families=TAG_FAMILY, nthreads=threads, quad_decimate=1.0,
            refine_edges=True, decode_sharpening=0.25)
    return _DETECTORS[threads]


class TagDetector:
    """pupil-apriltags (tag36h11), corners converted to OpenCV's pixel
    convention (AprilTag puts pixel centres at +0.5)."""

    def __init__(self, min_decision_margin: float = 20.0, threads: int = 1):
        self._detector = _shared_detector(threads)
        self._min_margin = min_decision_margin

    def detect(self, gray) -> list:
        gray = np.ascontiguousarray(gray, dtype=np.uint8)
        out = []
        for r in self._detector.detect(gray):
            if r.hamming > 1 or r.decision_margin < self._min_margin:
                continue
            out.append(Detection(int(r.tag_id),
                                 np.asarray(r.corners, dtype=float) - 0.5,
                                 float(r.decision_margin)))
        return out

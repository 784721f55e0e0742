"""Planar poses: angle wrapping and SE(2) composition, in one place.

A pose is ``(x, y, theta)`` (m, m, rad): the frame B in a frame A, i.e. the
transform X_AB = (R(theta), (x, y)) that maps coordinates in B to A.  Every
function takes one pose, shape (3,), or a batch, shape (..., 3), and returns
the same form (a numpy array).  A single pose is computed with Python's
``math`` on floats, a batch with numpy, from the same formulas.  Conventions
of the project (frames P, E, O): ``docs/model.md``.
"""

import math

import numpy as np

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle):
    """The angle in [-pi, pi), rad: pi maps to -pi.

    A Python float for a scalar ``angle``, an array for an array.
    """
    if np.ndim(angle) == 0:
        wrapped = (float(angle) + math.pi) % _TWO_PI - math.pi
        # Rounding can land a value just below -pi on +pi; keep [-pi, pi).
        return wrapped - _TWO_PI if wrapped >= math.pi else wrapped
    wrapped = (np.asarray(angle, dtype=float) + math.pi) % _TWO_PI - math.pi
    return np.where(wrapped >= math.pi, wrapped - _TWO_PI, wrapped)


def _poses(*poses):
    """The poses as float arrays and whether all are single (shape (3,))."""
    arrays = [np.asarray(q, dtype=float) for q in poses]
    for q in arrays:
        if q.ndim == 0 or q.shape[-1] != 3:
            raise ValueError(
                f"a pose must have shape (3,) or (..., 3), got {q.shape}")
    return arrays, all(q.ndim == 1 for q in arrays)


def matrix(pose) -> np.ndarray:
    """The 3x3 homogeneous matrix of one pose (x, y, theta)."""
    x, y, theta = (float(v) for v in pose)
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def compose(a, b):
    """X_AC = X_AB X_BC for a = X_AB and b = X_BC: (m, m, rad)."""
    (a, b), single = _poses(a, b)
    if single:
        ax, ay, at = (float(v) for v in a)
        bx, by, bt = (float(v) for v in b)
        c, s = math.cos(at), math.sin(at)
        return np.array([ax + c * bx - s * by, ay + s * bx + c * by,
                         at + bt])
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([a[..., 0] + c * b[..., 0] - s * b[..., 1],
                     a[..., 1] + s * b[..., 0] + c * b[..., 1],
                     a[..., 2] + b[..., 2]], axis=-1)


def inverse(a):
    """X_BA for a = X_AB: (-R(-theta) p, -theta)."""
    (a,), single = _poses(a)
    if single:
        x, y, t = (float(v) for v in a)
        c, s = math.cos(t), math.sin(t)
        return np.array([-(c * x + s * y), s * x - c * y, -t])
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x, y = a[..., 0], a[..., 1]
    return np.stack([-(c * x + s * y), s * x - c * y, -a[..., 2]], axis=-1)


def relative(a, b):
    """X_BC = X_AB^-1 X_AC for a = X_AB and b = X_AC: the pose b expressed
    in the frame a (e.g. the finger in the plate from both in P)."""
    (a, b), single = _poses(a, b)
    if single:
        ax, ay, at = (float(v) for v in a)
        bx, by, bt = (float(v) for v in b)
        c, s = math.cos(at), math.sin(at)
        dx, dy = bx - ax, by - ay
        return np.array([c * dx + s * dy, -s * dx + c * dy, bt - at])
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy,
                     b[..., 2] - a[..., 2]], axis=-1)


def compose_inverse(a, b):
    """X_AC = X_AB X_CB^-1 for a = X_AB and b = X_CB (e.g. the plate in P
    from the finger in P and the finger in the plate)."""
    (a, b), single = _poses(a, b)
    if single:
        ax, ay, at = (float(v) for v in a)
        bx, by, bt = (float(v) for v in b)
        t = at - bt
        c, s = math.cos(t), math.sin(t)
        return np.array([ax - (c * bx - s * by), ay - (s * bx + c * by), t])
    t = a[..., 2] - b[..., 2]
    c, s = np.cos(t), np.sin(t)
    return np.stack([a[..., 0] - (c * b[..., 0] - s * b[..., 1]),
                     a[..., 1] - (s * b[..., 0] + c * b[..., 1]), t],
                    axis=-1)


def point_in_frame(pose, point):
    """A point (x, y) given in frame A, expressed in the frame B of ``pose``
    = X_AB: R(-theta) (p - (x, y)).  Shape (2,) or (..., 2), m."""
    (pose,), single = _poses(pose)
    p = np.asarray(point, dtype=float)
    if single and p.ndim == 1:
        x, y, t = (float(v) for v in pose)
        c, s = math.cos(t), math.sin(t)
        dx, dy = float(p[0]) - x, float(p[1]) - y
        return np.array([c * dx + s * dy, -s * dx + c * dy])
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    dx, dy = p[..., 0] - pose[..., 0], p[..., 1] - pose[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def point_from_frame(pose, point):
    """A point (x, y) given in the frame B of ``pose`` = X_AB, expressed in
    A: (x, y) + R(theta) p.  Shape (2,) or (..., 2), m."""
    (pose,), single = _poses(pose)
    p = np.asarray(point, dtype=float)
    if single and p.ndim == 1:
        x, y, t = (float(v) for v in pose)
        c, s = math.cos(t), math.sin(t)
        px, py = float(p[0]), float(p[1])
        return np.array([x + c * px - s * py, y + s * px + c * py])
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    return np.stack([pose[..., 0] + c * p[..., 0] - s * p[..., 1],
                     pose[..., 1] + s * p[..., 0] + c * p[..., 1]], axis=-1)

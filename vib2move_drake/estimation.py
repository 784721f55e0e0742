"""Identification of the plate's sliding parameters from its own pulses.

The precise planner (:mod:`vib2move_drake.precise_planner`) plans with the
limit-surface model of ``docs/model.md`` but does not trust the nominal
parameters: after every pulse it refits them to *every* pulse so far, by
regularised (Gauss-Newton) least squares of the measured pulse ends
against model rollouts from the measured starts.

The estimated vector ``x`` (SI, dimensionless logs):

=====  ==================================================================
x[0]   bx: the pressure centre's x offset from the nominal one, in E, m
x[1]   by: its y offset, m
x[2]   ln of the scale on r c (the torsion radius)
x[3]   ln of the scale on the sliding speed
x[4]   ln of the scale on a2 (anisotropy along the plate's y; a1 is kept)
=====  ==================================================================

Why it is identifiable: a pulse that slides the finger by s turns the plate
by (d - b) s / (r c)^2, d the lever arm the gripper angle sets and b the
pressure-centre offset across the slide (``limit_surface.swept_area_turn``);
pulses at two tilts (stage 1's zig-zag of +-``zigzag_tilt``) separate b from
r c, the slide's length gives the speed and its direction in the plate the
anisotropy.  The pulse's start and end are measured close together, so the
camera's correlated error (``PoseSensorConfig.bias_*``) mostly cancels in
their difference.
"""

import dataclasses
import math

import numpy as np

from vib2move_drake import limit_surface
from vib2move_drake.limit_surface import LimitSurfaceParams
from vib2move_drake.se2 import wrap_angle

#: Number of estimated parameters.
SIZE = 5


@dataclasses.dataclass(frozen=True)
class PulseRecord:
    """One pulse as the planner saw it: the measured finger pose in the
    plate before and after (m, m, rad), the gripper angle during it (rad)
    and its length (s)."""
    start: tuple
    theta: float
    duration: float
    end: tuple


@dataclasses.dataclass
class FitWeights:
    """Noise and prior of the fit (SI).

    Attributes:
        position_sigma: std of a pulse end's measured position, m.
        angle_sigma: std of its measured relative angle, rad.
        prior: std of each parameter's prior around the nominal (m, m,
            and ln-scales).
        iterations: Gauss-Newton iterations per fit.
        step: the rollouts' time step, s.
        lower, upper: the physically plausible box of x (projected
            Gauss-Newton keeps the estimate in it): by default the
            pressure-centre offset within +-2.5 mm per axis, r c scale in
            [0.7, 1.3], speed scale in [0.5, 2], a2 scale in [0.33, 3].
        forgetting: pulse i of n weighs ``forgetting ** (n - 1 - i)`` (at
            least ``min_weight``): recent pulses count most (1: all
            alike).
    """
    position_sigma: float = 0.0006
    angle_sigma: float = math.radians(0.35)
    prior: list = dataclasses.field(
        default_factory=lambda: [0.0025, 0.0025, 0.15, 0.15, 0.15])
    iterations: int = 4
    step: float = 0.005
    lower: list = dataclasses.field(default_factory=lambda: [
        -0.0025, -0.0025, math.log(0.7), math.log(0.5), math.log(1 / 3)])
    upper: list = dataclasses.field(default_factory=lambda: [
        0.0025, 0.0025, math.log(1.3), math.log(2.0), math.log(3.0)])
    forgetting: float = 1.0
    min_weight: float = 0.2


def record_weights(count: int, weights: "FitWeights") -> np.ndarray:
    """The weight of each of ``count`` pulses, oldest first."""
    age = np.arange(count - 1, -1, -1, dtype=float)
    return np.maximum(weights.forgetting ** age, weights.min_weight)


def estimated_model(base: LimitSurfaceParams, x) -> LimitSurfaceParams:
    """``base`` with the estimate ``x`` applied (see the module
    docstring)."""
    cx, cy = base.pressure_centre
    bound = 0.9 * base.pad_radius
    return dataclasses.replace(
        base,
        pressure_centre=[min(max(cx + float(x[0]), -bound), bound),
                         min(max(cy + float(x[1]), -bound), bound)],
        c=min(max(base.c * math.exp(float(x[2])), 0.06), 1.0),
        a2=min(max(base.a2 * math.exp(float(x[4])), 0.06), 19.0))


def estimated_speed(speed: float, x) -> float:
    """The sliding speed, m/s, for the nominal ``speed`` and estimate x."""
    return speed * math.exp(float(x[3]))


def pulse_end(start, theta: float, duration: float,
              model: LimitSurfaceParams, speed: float, step: float):
    """The model's finger pose (x, y, phi) after a pulse of ``duration`` s
    at gripper angle ``theta`` from ``start``: steps of ``step`` s (the
    last one shortened) of ``speed * step`` m."""
    count = int(duration / step + 1e-9)
    q = limit_surface.predict_path_floats(start, theta, model, speed * step,
                                          count)[-1]
    rest = duration - count * step
    if rest > 1e-9:
        q = limit_surface.predict_path_floats(q, theta, model, speed * rest,
                                              1)[-1]
    return q


def _residuals(records, base, speed, x, weights):
    model = estimated_model(base, x)
    v = estimated_speed(speed, x)
    out = []
    scale = np.sqrt(record_weights(len(records), weights))
    for r, w in zip(records, scale):
        end = pulse_end(r.start, r.theta, r.duration, model, v, weights.step)
        out.append(w * (end[0] - r.end[0]) / weights.position_sigma)
        out.append(w * (end[1] - r.end[1]) / weights.position_sigma)
        out.append(w * float(wrap_angle(end[2] - r.end[2]))
                   / weights.angle_sigma)
    return np.array(out)


def fit(records, base: LimitSurfaceParams, speed: float, x0=None,
        weights: FitWeights | None = None, free=None) -> np.ndarray:
    """The estimate x (shape (5,)) that best explains ``records`` (a list of
    :class:`PulseRecord`): Gauss-Newton with forward-difference Jacobians on
    the residuals of every pulse (recent ones weighted most,
    ``weights.forgetting``) plus the prior (zero mean, std
    ``weights.prior``), projected onto the plausible box ``weights.lower``
    .. ``weights.upper`` after every step, from ``x0`` (default 0: the nominal model).
    ``free``: booleans, which parameters are estimated (the others stay at
    x0)."""
    weights = weights or FitWeights()
    x = np.zeros(SIZE) if x0 is None else np.array(x0, dtype=float)
    free = np.ones(SIZE, bool) if free is None else np.asarray(free, bool)
    prior = np.asarray(weights.prior, dtype=float)
    lower = np.asarray(weights.lower, dtype=float)
    upper = np.asarray(weights.upper, dtype=float)
    x = np.clip(x, lower, upper)
    if not records:
        return x
    eps = np.array([1e-5, 1e-5, 1e-4, 1e-4, 1e-4])
    index = np.flatnonzero(free)
    for _ in range(weights.iterations):
        r0 = _residuals(records, base, speed, x, weights)
        jac = np.empty((r0.size, index.size))
        for j, i in enumerate(index):
            xp = x.copy()
            xp[i] += eps[i]
            jac[:, j] = (_residuals(records, base, speed, xp, weights)
                         - r0) / eps[i]
        p = 1.0 / prior[index]
        h = jac.T @ jac + np.diag(p ** 2)
        g = jac.T @ r0 + p ** 2 * x[index]
        dx = -np.linalg.solve(h, g)
        # Keep each step sensible (the model is only locally linear).
        limit = np.array([0.002, 0.002, 0.3, 0.3, 0.3])[index]
        scale = min(1.0, float(np.min(limit / np.maximum(np.abs(dx),
                                                         1e-15))))
        x[index] += scale * dx
        x = np.clip(x, lower, upper)
        if np.all(np.abs(dx) < 1e-3 * limit):
            break
    return x


def covariance(records, base, speed, x, weights=None) -> np.ndarray:
    """The fit's (5, 5) covariance at ``x`` (Gauss-Newton, prior
    included)."""
    weights = weights or FitWeights()
    prior = np.asarray(weights.prior, dtype=float)
    r0 = _residuals(records, base, speed, x, weights)
    eps = np.array([1e-5, 1e-5, 1e-4, 1e-4, 1e-4])
    jac = np.empty((r0.size, SIZE))
    for i in range(SIZE):
        xp = np.array(x, dtype=float)
        xp[i] += eps[i]
        jac[:, i] = (_residuals(records, base, speed, xp, weights)
                     - r0) / eps[i]
    return np.linalg.inv(jac.T @ jac + np.diag(1.0 / prior ** 2))

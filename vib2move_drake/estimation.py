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
their difference; but it shifts the finger's measured place, which the
offset is reckoned from, so :func:`fit_with_poses` can estimate that error
too (:class:`CameraBias`).
"""

import dataclasses
import math

import numpy as np

from vib2move_drake import limit_surface, se2
from vib2move_drake.limit_surface import LimitSurfaceParams
from vib2move_drake.se2 import wrap_angle

#: Number of estimated parameters.
SIZE = 5


@dataclasses.dataclass(frozen=True)
class PulseRecord:
    """One pulse as the planner saw it: the measured finger pose in the
    plate before and after (m, m, rad), the gripper angle during it (rad)
    and its length (s); optionally the gripper's pose q_e in P (m, m, rad)
    when the start and the end were observed (for :class:`CameraBias`)."""
    start: tuple
    theta: float
    duration: float
    end: tuple
    start_gripper: tuple = ()
    end_gripper: tuple = ()


@dataclasses.dataclass(frozen=True)
class CameraBias:
    """What :func:`fit_with_poses` believes of the camera's correlated
    error: an error b(q_o) on the measured plate pose q_o in P that is a
    smooth random field of q_o, RMS ``position`` (m) on x and y and
    ``angle`` (rad) on theta, with squared-exponential correlation
    exp(-|s - s'|^2 / 2), s = (x / ``length``, y / ``length``, theta /
    ``angle_length``) (m, m, rad).  Two images of nearby poses share it, so
    averaging does not remove it; poses far apart in P have independent
    errors."""
    position: float = 0.0005
    angle: float = math.radians(0.25)
    length: float = 0.02
    angle_length: float = 0.3
    #: The share of each error's variance taken as independent per pose
    #: (keeps the correlation matrix invertible).
    jitter: float = 0.02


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


def observed_poses(records):
    """The distinct observed poses of ``records`` (a pulse's end is the
    next one's start when they are the same observation), shape (m, 3),
    and per pulse the indices of its start and end among them."""
    index, poses, pairs = {}, [], []
    for r in records:
        ends = []
        for q in (tuple(r.start), tuple(r.end)):
            if q not in index:
                index[q] = len(poses)
                poses.append(q)
            ends.append(index[q])
        pairs.append(tuple(ends))
    return np.array(poses, dtype=float), pairs


def observed_grippers(records, measured):
    """The gripper pose q_e (m, m, rad) when each of ``measured`` (the
    rows of :func:`observed_poses`) was observed, or None where a record
    lacks it."""
    found = {}
    for r in records:
        for q, g in ((r.start, r.start_gripper), (r.end, r.end_gripper)):
            if len(g) == 3:
                found.setdefault(tuple(q), tuple(float(v) for v in g))
    return [found.get(tuple(z)) for z in measured]


def bias_terms(measured, grippers, camera: CameraBias):
    """The camera error's part of :func:`fit_with_poses` for observations
    ``measured`` (q_r, shape (m, 3)) seen with the gripper at ``grippers``
    (q_e each): per observation the Jacobian (3, 3) of q_r = X_OE by the
    error on q_o, and the error's prior precision (3 m, 3 m) in the order
    (observation, component)."""
    m = len(measured)
    q_o = np.array([se2.compose_inverse(g, z) for g, z in
                    zip(grippers, measured)], dtype=float).reshape(m, 3)
    jacobians = []
    eps = 1e-6
    for g, qo, z in zip(grippers, q_o, measured):
        jac = np.zeros((3, 3))
        for c in range(3):
            moved = qo.copy()
            moved[c] += eps
            jac[:, c] = _pose_difference(se2.relative(moved, g), z) / eps
        jacobians.append(jac)
    diff = q_o[:, None, :] - q_o[None, :, :]
    diff[..., 2] = np.remainder(diff[..., 2] + math.pi, 2.0 * math.pi) - \
        math.pi
    diff /= np.array([camera.length, camera.length, camera.angle_length])
    corr = np.exp(-0.5 * np.sum(diff ** 2, axis=-1))
    corr = (1.0 - camera.jitter) * corr + camera.jitter * np.eye(m)
    inv = np.linalg.inv(corr)
    precision = np.zeros((3 * m, 3 * m))
    for c, sigma in enumerate((camera.position, camera.position,
                               camera.angle)):
        precision[c::3, c::3] = inv / sigma ** 2
    return jacobians, precision


def solve_spd(a, b) -> np.ndarray:
    """x with a x = b for a symmetric positive definite ``a`` (n, n), by
    Cholesky, in einsum's own loops rather than BLAS / LAPACK: the same
    sums in the same order whatever the process's BLAS threads.  (Dask's
    workers run one; the threaded LAPACK rounds differently, and a run's
    decisions, which follow the fit, then differ from the same run in
    this process.)"""
    a = np.asarray(a, dtype=float)
    n = len(b)
    low = np.zeros_like(a)
    for j in range(n):
        v = a[j:, j] - np.einsum("ij,j->i", low[j:, :j], low[j, :j])
        low[j:, j] = v / math.sqrt(v[0])
    y = np.zeros(n)
    for i in range(n):
        y[i] = (b[i] - np.einsum("j,j->", low[i, :i], y[:i])) / low[i, i]
    x = np.zeros(n)
    for i in range(n - 1, -1, -1):
        x[i] = (y[i] - np.einsum("j,j->", low[i + 1:, i], x[i + 1:])) \
            / low[i, i]
    return x


def _pose_difference(a, b) -> np.ndarray:
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d[2] = math.remainder(d[2], 2.0 * math.pi)
    return d


def fit_with_poses(records, base: LimitSurfaceParams, speed: float,
                   x0=None, weights: FitWeights | None = None, free=None,
                   model_sigma=(0.0003, math.radians(0.3)),
                   window: int = 30, guess=None,
                   camera: CameraBias | None = None):
    """:func:`fit` with the true poses of the last ``window`` pulses
    estimated too: (x, measured, estimated).

    :func:`fit` rolls each pulse out from its *measured* start, so a start's
    camera error enters the predicted turn like a pressure-centre offset
    (1 mm beside the line to the centre of mass is a 1 mm offset); and the
    planner chose the pulse's angle from that same measurement.  Here each
    observed pose p_j of the last ``window`` pulses is an unknown beside x,
    with residuals: its measurement, (z_j - p_j) / (``weights``
    position_sigma, angle_sigma); each of those pulses' model end,
    (rollout(p_start; x) - p_end) / ``model_sigma`` (m, rad: the model's
    own error over a pulse), weighted by ``weights.forgetting`` as in
    :func:`fit`; the older pulses' residuals of :func:`fit`; and x's prior.
    Gauss-Newton from ``x0`` and the measurements, x projected onto the
    plausible box.  Poses are (x, y, phi) in the plate frame, m, m, rad:
    ``measured`` and ``estimated``, shape (m, 3) each, row by row the same
    observation, in the order of :func:`observed_poses` (the last pulse's
    end last).  ``guess``: a mapping from a measured pose (tuple) to an
    earlier estimate of it, where the estimates start.

    With ``camera``, each of those observations' camera error b_j on q_o
    (:class:`CameraBias`) is an unknown too, with its correlated prior, and
    its measurement residual is z_j - (p_j + J_j b_j): a bias shared by
    nearby poses is then not taken for a pressure-centre offset (which
    turns with the plate where the bias does not).  Needs the records'
    gripper poses; without them, or without ``camera``, no bias."""
    weights = weights or FitWeights()
    x = np.zeros(SIZE) if x0 is None else np.array(x0, dtype=float)
    free = np.ones(SIZE, bool) if free is None else np.asarray(free, bool)
    lower = np.asarray(weights.lower, dtype=float)
    upper = np.asarray(weights.upper, dtype=float)
    x = np.clip(x, lower, upper)
    records = list(records)
    split = max(0, len(records) - int(window))
    older, recent = records[:split], records[split:]
    measured, pairs = observed_poses(recent)
    guess = guess or {}
    poses = np.array([guess.get(tuple(z), z) for z in measured],
                     dtype=float).reshape(-1, 3)
    if not records:
        return x, measured, poses
    index = np.flatnonzero(free)
    k, m, n = index.size, len(poses), len(records)
    grippers = observed_grippers(recent, measured) if camera else []
    with_bias = bool(grippers) and all(g is not None for g in grippers)
    if with_bias:
        bias_jac, bias_precision = bias_terms(measured, grippers, camera)
    bias = np.zeros(3 * m)
    extra = 3 * m if with_bias else 0
    meas_sigma = np.array([weights.position_sigma, weights.position_sigma,
                           weights.angle_sigma])
    pulse_sigma = np.array([model_sigma[0], model_sigma[0], model_sigma[1]])
    scale = np.sqrt(record_weights(n, weights))
    prior = np.asarray(weights.prior, dtype=float)[index]
    eps_x = np.array([1e-5, 1e-5, 1e-4, 1e-4, 1e-4])
    eps_q = np.array([1e-5, 1e-5, 1e-4])
    limit_x = np.array([0.002, 0.002, 0.3, 0.3, 0.3])[index]
    limit_q = np.array([0.002, 0.002, 0.05])

    def ends(xv, starts):
        """Each pulse's model end from ``starts`` (one per pulse)."""
        model, v = estimated_model(base, xv), estimated_speed(speed, xv)
        return [np.array(pulse_end(q, r.theta, r.duration, model, v,
                                   weights.step)) for q, r in
                zip(starts, records)]

    for _ in range(weights.iterations):
        starts = [r.start for r in older] + [poses[a] for a, _ in pairs]
        targets = [r.end for r in older] + [poses[b] for _, b in pairs]
        sigma = [meas_sigma] * len(older) + [pulse_sigma] * len(recent)
        base_ends = ends(x, starts)
        jac = np.zeros((3 * m + 3 * n + k, k + 3 * m + extra))
        res = np.zeros(jac.shape[0])
        for j in range(m):
            seen = poses[j] + (bias_jac[j] @ bias[3 * j:3 * j + 3]
                               if with_bias else 0.0)
            res[3 * j:3 * j + 3] = _pose_difference(seen, measured[j]) \
                / meas_sigma
            jac[3 * j:3 * j + 3, k + 3 * j:k + 3 * j + 3] = np.diag(
                1.0 / meas_sigma)
            if with_bias:
                jac[3 * j:3 * j + 3, k + 3 * m + 3 * j:k + 3 * m + 3 * j
                    + 3] = bias_jac[j] / meas_sigma[:, None]
        rows = slice(3 * m, 3 * m + 3 * n)
        w = np.concatenate([scale[i] / sigma[i] for i in range(n)])
        res[rows] = w * np.concatenate([_pose_difference(e, t) for e, t in
                                        zip(base_ends, targets)])
        for col, p in enumerate(index):
            xp = x.copy()
            xp[p] += eps_x[p]
            jac[rows, col] = w * np.concatenate([
                _pose_difference(e, e0) for e, e0 in
                zip(ends(xp, starts), base_ends)]) / eps_x[p]
        model, v = estimated_model(base, x), estimated_speed(speed, x)
        for i, (a, b) in enumerate(pairs):
            row, r = 3 * m + 3 * (split + i), recent[i]
            wi = w[row - 3 * m:row - 3 * m + 3]
            for c in range(3):
                q0 = poses[a].copy()
                q0[c] += eps_q[c]
                end = pulse_end(q0, r.theta, r.duration, model, v,
                                weights.step)
                jac[row:row + 3, k + 3 * a + c] += wi * _pose_difference(
                    end, base_ends[split + i]) / eps_q[c]
            jac[row:row + 3, k + 3 * b:k + 3 * b + 3] -= np.diag(wi)
        res[-k:] = x[index] / prior
        jac[-k:, :k] = np.diag(1.0 / prior)
        normal = np.einsum("ij,ik->jk", jac, jac)
        gradient = np.einsum("ij,i->j", jac, res)
        if with_bias:
            normal[k + 3 * m:, k + 3 * m:] += bias_precision
            gradient[k + 3 * m:] += bias_precision @ bias
        step = -solve_spd(normal, gradient)
        dx, dq = step[:k], step[k:k + 3 * m].reshape(m, 3)
        shrink = min(1.0, float(np.min(limit_x / np.maximum(
            np.abs(dx), 1e-15))), float(np.min(limit_q / np.maximum(
                np.abs(dq), 1e-15))))
        x[index] += shrink * dx
        x = np.clip(x, lower, upper)
        poses += shrink * dq
        if with_bias:
            bias += shrink * step[k + 3 * m:]
        if np.all(np.abs(dx) < 1e-2 * limit_x) and np.all(
                np.abs(dq) < 1e-2 * limit_q):
            break
    return x, measured, poses

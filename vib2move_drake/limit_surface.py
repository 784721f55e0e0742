"""The quasi-static sliding model of Vib2Move: an ellipsoidal limit surface.

Conventions (``docs/model.md`` describes them and the equations):

* P is the vertical working plane, x horizontal, y up, gravity along -y.
* ``q_r = (x, y, phi)`` is the finger (gripper contact frame E) in the plate
  frame O: ``X_OE = (R(phi), (x, y))``.  ``theta_e`` is the gripper angle in P.
* C is the pressure centre of the finger pad, offset from E's origin by
  ``pressure_centre`` (m, in E).  The contact frame C has E's axes.
* Loads are normalised by m g: a force is in units of m g (dimensionless), a
  torque in units of m g * m, i.e. metres.  The limit-surface matrix is
  ``A = diag(1/a1^2, 1/a2^2, 1/(r c)^2)`` with r, c in metres.  The step
  length ``delta`` is in metres.
* The paper's normalisation ``||A w||`` mixes 1 (force rows) and 1/m (torque
  row), so taken literally its result depends on the length unit.  We make
  that unit an explicit parameter, ``norm_length`` (m): the norm is
  ``||(Aw_x, Aw_y, Aw_tau * norm_length)||``.  The default, 1 mm, is the
  paper's unit (its plates, steps and errors are in mm) and gives the paper's
  behaviour: a step of delta moves the plate's points near the pad by about
  delta whether it translates or turns.  ``norm_length = 1`` evaluates the
  formula literally in SI, where a turning step is about 1000 times smaller.
  Everything else is SI.

While vibrating, the plate's twist at C, in C, is parallel to ``A w``
(maximum dissipation).  One step is ``xi = A w / ||A w|| * delta * k`` with
``k = 1 / (w^T A w)`` (the paper's modified update) or ``k = 1`` (plain), and
the plate moves by the SE(2) exponential of ``xi``, i.e. exactly about the
instantaneous centre of rotation for that step.

Every function takes a batch (arrays of shape (n, 3) and (n,)) as well as a
single state (shape (3,) and a scalar); the single state is computed with
Python's ``math`` on floats, the batch with numpy, from the same formulas.
:func:`step` and :func:`predict_path` have a scalar fast path for a single
state (:func:`predict_path_floats`), which the planner's rollouts use.
"""

import dataclasses
import math
from typing import Callable

import numpy as np

from vib2move_drake import se2
from vib2move_drake.validation import check_range


@dataclasses.dataclass
class LimitSurfaceParams:
    """Parameters of the fingertip patch and of the sliding update (SI).

    A plain mutable dataclass (``yaml_load_typed`` fills it); call
    :meth:`validate` after changing it.  The model functions read the
    attributes on every call, so a changed value takes effect at once.

    Attributes:
        pad_radius: r, radius of the pad's contact patch, m (paper: 0.015).
        c: the limit surface's torque factor; r c is the patch's effective
            torsional radius.  Uniform pressure gives 2/3, Hertzian 3 pi/16;
            the paper uses 0.6.
        a1, a2: force semi-axes of the limit surface along the plate's x and
            y axes (isotropic friction: 1, 1).  The anisotropy belongs to the
            plate's surface, so its axes turn with the plate.
        pressure_centre: [x, y] of the pressure centre C in the gripper
            contact frame E, m (paper: the pad's geometric centre, [0, 0]).
        modified: True for the paper's modified update k = 1/(w^T A w),
            False for the plain update k = 1.
        norm_length: the length, m, that weighs the torque row in the
            normalisation ||A w|| (module docstring); 1e-3 is the paper's mm.
    """

    pad_radius: float = 0.015
    c: float = 0.6
    a1: float = 1.0
    a2: float = 1.0
    pressure_centre: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0])
    modified: bool = True
    norm_length: float = 1e-3

    def validate(self) -> "LimitSurfaceParams":
        """Returns self; ValueError naming the first field out of its range."""
        check_range("pad_radius", self.pad_radius, 1e-4, 0.1, "m")
        check_range("c", self.c, 0.05, 1.0, "")
        check_range("a1", self.a1, 0.05, 20.0, "")
        check_range("a2", self.a2, 0.05, 20.0, "")
        check_range("norm_length", self.norm_length, 1e-6, 10.0, "m")
        try:
            count = len(self.pressure_centre)
        except TypeError:
            count = None
        if count != 2:
            raise ValueError(
                f"pressure_centre must be an [x, y] pair in metres, got "
                f"{self.pressure_centre!r}")
        for name, value in zip(("x", "y"), self.pressure_centre):
            check_range(f"pressure_centre {name}", value,
                        -self.pad_radius, self.pad_radius, "m")
        return self

    @property
    def torsion_radius(self) -> float:
        """r c, the effective torsional radius of the patch, m."""
        return self.pad_radius * self.c


class _ScalarMath:
    """The few functions the formulas need, on Python floats (fast path)."""
    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    sqrt = staticmethod(math.sqrt)

    @staticmethod
    def sinc(x):
        return math.sin(x) / x if x != 0.0 else 1.0


class _ArrayMath:
    """The same functions on numpy arrays (batch path)."""
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sqrt = staticmethod(np.sqrt)

    @staticmethod
    def sinc(x):
        return np.sinc(x / np.pi)


def _split(q_r, theta_e):
    """Returns (x, y, phi, theta, math namespace, is_single) for either form."""
    q = np.asarray(q_r, dtype=float)
    if q.shape[-1:] != (3,) or q.ndim not in (1, 2):
        raise ValueError(
            f"q_r must have shape (3,) or (n, 3), got {q.shape}")
    if q.ndim == 1:
        if np.ndim(theta_e) != 0:
            raise ValueError("a single q_r needs a scalar theta_e")
        x, y, phi = (float(v) for v in q)
        return x, y, phi, float(theta_e), _ScalarMath, True
    theta = np.broadcast_to(np.asarray(theta_e, dtype=float), q.shape[:1])
    return q[:, 0], q[:, 1], q[:, 2], theta, _ArrayMath, False


def _load_and_surface(x, y, phi, theta, params, m):
    """The load wrench w at C, in C, and A w, for the split state.

    Returns (cox, coy, w, aw) with (cox, coy) the offset of the centre of mass
    from C in E, w = (fx, fy, tau) and aw = A w, each a tuple of components.
    """
    cphi, sphi = m.cos(phi), m.sin(phi)
    # Centre of mass in E: p_EO = -R(-phi) p_r.
    eox = -(cphi * x + sphi * y)
    eoy = -(-sphi * x + cphi * y)
    cx, cy = params.pressure_centre
    cox, coy = eox - cx, eoy - cy
    cth, sth = m.cos(theta), m.sin(theta)
    d = cth * cox - sth * coy          # horizontal offset x_o - x_C in P
    fx, fy, tau = -sth, -cth, -d       # gravity (0, -1) expressed in C
    # Force block of A in C: R_EO diag(1/a1^2, 1/a2^2) R_EO^T, R_EO = R(-phi).
    ia1, ia2 = 1.0 / params.a1 ** 2, 1.0 / params.a2 ** 2
    axx = cphi * cphi * ia1 + sphi * sphi * ia2
    ayy = sphi * sphi * ia1 + cphi * cphi * ia2
    axy = -cphi * sphi * (ia1 - ia2)
    awx = axx * fx + axy * fy
    awy = axy * fx + ayy * fy
    awt = tau / params.torsion_radius ** 2
    return cox, coy, (fx, fy, tau), (awx, awy, awt)


def _pack(columns, single):
    if single:
        return np.array(columns, dtype=float)
    return np.stack(np.broadcast_arrays(*columns), axis=-1)


def load_wrench(q_r, theta_e, params: LimitSurfaceParams):
    """The gravity load on the plate about the pressure centre C, in C.

    Args:
        q_r: finger pose in the plate frame, (3,) or (n, 3): m, m, rad.
        theta_e: gripper angle in P, rad, scalar or (n,).
    Returns:
        w = (fx, fy, tau): force in units of m g, torque in units of m g * m
        (i.e. metres), shape (3,) or (n, 3).  In plane axes it is (0, -1, -d)
        with d = x_o - x_C.
    """
    x, y, phi, theta, m, single = _split(q_r, theta_e)
    _, _, w, _ = _load_and_surface(x, y, phi, theta, params, m)
    return _pack(w, single)


def twist_direction(q_r, theta_e, params: LimitSurfaceParams):
    """Direction A w / ||A w|| of the plate's twist at C, in C.

    Components (vx, vy, omega): the velocity of the plate's material point at
    C (E axes), and its angular velocity per metre of step (rad/m).  Its norm,
    weighed by ``norm_length`` as in the module docstring, is 1.  Shape (3,)
    or (n, 3).
    """
    x, y, phi, theta, m, single = _split(q_r, theta_e)
    _, _, _, aw = _load_and_surface(x, y, phi, theta, params, m)
    norm = _norm(aw, params, m)
    return _pack([a / norm for a in aw], single)


def step_twist(q_r, theta_e, params: LimitSurfaceParams, delta):
    """The twist xi = A w / ||A w|| * delta * k of one step, at C, in C.

    ``delta`` is the nominal step, m (scalar or (n,)).  Returns (vx, vy,
    omega) in m, m, rad, shape (3,) or (n, 3).
    """
    x, y, phi, theta, m, single = _split(q_r, theta_e)
    if not single:
        delta = np.asarray(delta, dtype=float)
    _, _, w, aw = _load_and_surface(x, y, phi, theta, params, m)
    return _pack(_twist(w, aw, params, delta, m), single)


def _norm(aw, params, m):
    """||A w|| with the torque row weighed by params.norm_length."""
    return m.sqrt(aw[0] ** 2 + aw[1] ** 2 + (aw[2] * params.norm_length) ** 2)


def _twist(w, aw, params, delta, m):
    scale = delta / _norm(aw, params, m)
    if params.modified:
        scale = scale / (w[0] * aw[0] + w[1] * aw[1] + w[2] * aw[2])
    return [a * scale for a in aw]


def _constants(params: LimitSurfaceParams):
    """The parameters a step reads, as floats, taken once per call (a
    mutated ``params`` is read again on the next call)."""
    cx, cy = params.pressure_centre
    return (float(cx), float(cy), 1.0 / params.a1 ** 2, 1.0 / params.a2 ** 2,
            params.torsion_radius ** 2, params.norm_length,
            bool(params.modified))


def _step_floats(x, y, phi, theta, delta, constants):
    """One step of a single state on Python floats: (x, y, phi) after it.

    The same formulas, in the same order, as the generic path of
    :func:`_load_and_surface`, :func:`_twist` and :func:`step` (so the
    result is the same to the last bit), written out for speed.
    """
    cx, cy, ia1, ia2, rc2, norm_length, modified = constants
    cos, sin = math.cos, math.sin
    cphi, sphi = cos(phi), sin(phi)
    cox = -(cphi * x + sphi * y) - cx
    coy = -(-sphi * x + cphi * y) - cy
    cth, sth = cos(theta), sin(theta)
    tau = -(cth * cox - sth * coy)
    fx, fy = -sth, -cth
    axy = -cphi * sphi * (ia1 - ia2)
    awx = (cphi * cphi * ia1 + sphi * sphi * ia2) * fx + axy * fy
    awy = axy * fx + (sphi * sphi * ia1 + cphi * cphi * ia2) * fy
    awt = tau / rc2
    scale = delta / math.sqrt(awx ** 2 + awy ** 2 + (awt * norm_length) ** 2)
    if modified:
        scale = scale / (fx * awx + fy * awy + tau * awt)
    vx, vy, om = awx * scale, awy * scale, awt * scale
    c_om, s_om = cos(om), sin(om)
    sinc = s_om / om if om != 0.0 else 1.0
    half = 0.5 * om
    vers = half * (sin(half) / half if half != 0.0 else 1.0) ** 2
    tx = sinc * vx - vers * vy
    ty = vers * vx + sinc * vy
    eox = cx + c_om * cox - s_om * coy + tx
    eoy = cy + s_om * cox + c_om * coy + ty
    phi_new = phi - om
    c_new, s_new = cos(phi_new), sin(phi_new)
    return (-(c_new * eox - s_new * eoy), -(s_new * eox + c_new * eoy),
            phi_new)


def _single_state(q_r, theta_e):
    """(x, y, phi, theta) as floats for one state, else None (a batch)."""
    q = np.asarray(q_r, dtype=float)
    if q.shape != (3,):
        return None
    theta = np.asarray(theta_e, dtype=float)
    if theta.size != 1:
        raise ValueError("a single q_r needs a scalar theta_e")
    return float(q[0]), float(q[1]), float(q[2]), float(theta.reshape(()))


def step(q_r, theta_e, params: LimitSurfaceParams, delta):
    """One vibration step: the finger pose in the plate frame afterwards.

    The gripper is fixed; the plate moves by exp(xi) about C.  ``delta`` is
    the nominal step length, m (scalar or (n,)).  Returns q_r' with the shape
    of ``q_r``.
    """
    single = _single_state(q_r, theta_e) if np.ndim(q_r) == 1 else None
    if single is not None:
        return np.array(_step_floats(*single, float(delta),
                                     _constants(params)))
    x, y, phi, theta, m, single = _split(q_r, theta_e)
    delta = np.asarray(delta, dtype=float)
    cox, coy, w, aw = _load_and_surface(x, y, phi, theta, params, m)
    vx, vy, om = _twist(w, aw, params, delta, m)
    # SE(2) exponential of the twist at C: rotation om and translation V v,
    # V = [[sin om / om, -(1 - cos om) / om], [(1 - cos om) / om, ...]].
    c_om, s_om = m.cos(om), m.sin(om)
    sinc = m.sinc(om)
    half = 0.5 * om
    vers = half * m.sinc(half) ** 2           # (1 - cos om) / om
    tx = sinc * vx - vers * vy
    ty = vers * vx + sinc * vy
    # New centre of mass in E: C + R(om) (p_EO - C) + t.
    cx, cy = params.pressure_centre
    eox = cx + c_om * cox - s_om * coy + tx
    eoy = cy + s_om * cox + c_om * coy + ty
    phi_new = phi - om
    c_new, s_new = m.cos(phi_new), m.sin(phi_new)
    # Finger in the plate: p_r = -R(phi) p_EO.
    x_new = -(c_new * eox - s_new * eoy)
    y_new = -(s_new * eox + c_new * eoy)
    return _pack([x_new, y_new, phi_new], single)


def predict_path_floats(q_r, theta_e: float, params: LimitSurfaceParams,
                        delta: float, steps: int
                        ) -> list[tuple[float, float, float]]:
    """:func:`predict_path` of one state on Python floats (its fast path).

    ``q_r`` is one pose (x, y, phi), m, m, rad; ``theta_e`` a scalar, rad;
    ``delta`` the step, m.  Returns the list of ``steps + 1`` poses
    (x, y, phi), the start first.
    """
    x, y, phi = (float(v) for v in q_r)
    theta, delta = float(theta_e), float(delta)
    constants = _constants(params)
    path = [(x, y, phi)]
    for _ in range(int(steps)):
        x, y, phi = _step_floats(x, y, phi, theta, delta, constants)
        path.append((x, y, phi))
    return path


def predict_path(q_r, theta_e, params: LimitSurfaceParams, delta, steps,
                 stop: Callable[[np.ndarray], np.ndarray] | None = None):
    """The finger's path in the plate frame while the gripper holds still.

    Args:
        q_r: start pose(s), (3,) or (n, 3): m, m, rad.
        theta_e: gripper angle in P, rad, scalar or (n,).
        delta: nominal step length, m.
        steps: number of steps (>= 0).
        stop: optional predicate on a batch of poses, shape (n, 3) -> (n,)
            bool; a state for which it is true stops and stays put.
    Returns:
        path, shape (steps + 1, 3) or (n, steps + 1, 3); entry 0 is the start.
    """
    steps = int(steps)
    if steps < 0:
        raise ValueError(f"steps = {steps} must be >= 0")
    q = np.asarray(q_r, dtype=float)
    single = _single_state(q, theta_e) if q.ndim == 1 else None
    if single is not None:
        if stop is None:
            return np.array(predict_path_floats(q, single[3], params, delta,
                                                steps))
        x, y, phi, theta = single
        delta, constants = float(delta), _constants(params)
        path = [(x, y, phi)]
        moving = True
        for _ in range(steps):
            if moving and bool(np.asarray(stop(np.array([[x, y, phi]])),
                                          dtype=bool).reshape(-1)[0]):
                moving = False
            if moving:
                x, y, phi = _step_floats(x, y, phi, theta, delta, constants)
            path.append((x, y, phi))
        return np.array(path)
    batch = np.atleast_2d(q).copy()
    theta = np.broadcast_to(np.asarray(theta_e, dtype=float), batch.shape[:1])
    path = np.empty((batch.shape[0], steps + 1, 3))
    path[:, 0] = batch
    moving = np.ones(batch.shape[0], dtype=bool)
    for i in range(1, steps + 1):
        if stop is not None:
            moving &= ~np.asarray(stop(batch), dtype=bool)
        if moving.any():
            batch[moving] = step(batch[moving], theta[moving], params, delta)
        path[:, i] = batch
    return path[0] if q.ndim == 1 else path


def instantaneous_centre(q_r, theta_e, params: LimitSurfaceParams):
    """The plate's instantaneous centre of rotation, in the gripper frame E.

    Returns (x, y) in m, shape (2,) or (n, 2); +inf where the plate
    translates (no rotation).  It lies (r c)^2 / d from C, on the side away
    from the centre of mass.
    """
    xi = np.atleast_2d(twist_direction(q_r, theta_e, params))
    vx, vy, om = xi[:, 0], xi[:, 1], xi[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        centre = np.stack([-vy / om, vx / om], axis=-1)
    centre[om == 0.0] = np.inf
    centre += np.asarray(params.pressure_centre)
    return centre[0] if np.ndim(q_r) == 1 else centre


def object_pose(q_e, q_r):
    """The plate's pose q_o in P from the gripper pose q_e and q_r.

    theta_o = theta_e - phi and p_o = p_e - R(theta_o) p_r, i.e.
    X_PO = X_PE X_OE^-1.  Shapes (3,) or (n, 3); m, m, rad.
    """
    return se2.compose_inverse(q_e, q_r)


def finger_in_object(q_e, q_o):
    """The inverse of :func:`object_pose`: q_r = X_OE = X_PO^-1 X_PE from
    q_e and q_o (m, rad)."""
    return se2.relative(q_o, q_e)


def is_near_rotation(q_r, theta_e, params: LimitSurfaceParams):
    """True where the plate pivots: its instantaneous centre of rotation lies
    under the pad (within ``pad_radius`` of C).  Shape () or (n,)."""
    centre = instantaneous_centre(q_r, theta_e, params)
    offset = centre - np.asarray(params.pressure_centre)
    with np.errstate(invalid="ignore"):
        return np.hypot(offset[..., 0], offset[..., 1]) < params.pad_radius


def swept_area(points) -> float:
    """The signed area, m^2, that the path ``points`` ((n, 2), m, in the
    plate frame) sweeps about the centre of mass (the origin):
    sum of (p_i x p_{i+1}) / 2, positive counter-clockwise."""
    p = np.asarray(points, dtype=float)
    return float(0.5 * np.sum(p[:-1, 0] * p[1:, 1] - p[:-1, 1] * p[1:, 0]))


def swept_area_turn(area: float, params: LimitSurfaceParams) -> float:
    """The swept-area rule of the isotropic model: while the plate slides,
    its relative angle phi changes by -2 A / (r c)^2, A the signed area
    (m^2, :func:`swept_area`) that the pressure centre sweeps about the
    centre of mass in the plate frame -- for any path, tilt or speed.
    (The pressure centre moves across the plate along gravity's negative,
    at the rate the plate slides, and the plate turns by d / (r c)^2 per
    metre of that slide, d the lever arm: the areal rate is -d / 2 per
    metre.)  Returns the change of phi, rad."""
    return -2.0 * float(area) / params.torsion_radius ** 2


def pressure_centre_path(path, params: LimitSurfaceParams) -> np.ndarray:
    """The pressure centre C's positions in the plate frame, (n, 2), m,
    along a path of finger poses q_r ((n, 3)): p_r + R(phi) C_E."""
    q = np.asarray(path, dtype=float)
    cx, cy = params.pressure_centre
    c, s = np.cos(q[:, 2]), np.sin(q[:, 2])
    return np.stack([q[:, 0] + c * cx - s * cy, q[:, 1] + s * cx + c * cy],
                    axis=-1)

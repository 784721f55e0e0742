"""Planar gripper pose <-> iiwa joint positions, with Drake's kinematics.

Frames (SI):

* W: the iiwa base frame (``iiwa_link_0``), z up.
* P: the working plane, ``X_WP = (RotX(pi/2), p_WP)`` (``docs/model.md``).
* E: the gripper contact centre, midway between the two pads' contact centres.
  E_y points from the fingertips back to the wrist (the approach direction is
  -E_y), E_z is the pads' closing axis (the pad normal, -x of the WSG body),
  E_x = E_y x E_z.  A planar pose q_e = (x, y, theta) means
  ``X_PE = (RotZ(theta), (x, y, 0))``: E's origin in P and the pad normal
  along P_z.  At theta = 0 the gripper points straight down (the plate
  hangs below it), positive theta turns it counter-clockwise in P.

The WSG-50 mount on link 7 and the pad centre are the reference facts:
``X_L7,body = ((pi/2, 0, pi/2) rpy, (0, 0, 0.114))`` and the pads' midpoint at
(0, 0.108133, 0) in the gripper body, i.e. 0.222133 m along link 7's z.
"""

import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, JacobianWrtVariable
from pydrake.solvers import SnoptSolver, IpoptSolver, SolverOptions

from vib2move_drake.robot.config import RobotConfig
from vib2move_drake.resources import models_dir
from vib2move_drake.se2 import wrap_angle

#: Joint names of the iiwa, in the order of every 7-vector here.
IIWA_JOINTS = tuple(f"iiwa_joint_{i}" for i in range(1, 8))

#: X_L7,body: the WSG-50 body in iiwa_link_7 (reference mount).
X_L7_GRIPPER = RigidTransform(RollPitchYaw(math.pi / 2, 0.0, math.pi / 2),
                              [0.0, 0.0, 0.114])
#: The pads' midpoint in the WSG-50 body frame, m.
P_GRIPPER_E = np.array([0.0, 0.108133, 0.0])
#: E's axes in the gripper body: E_y = -body y (from the fingertips back to
#: the wrist, so the approach is -E_y), E_z = -body x (the fingers' sliding
#: axis, the pad normal), E_x = E_y x E_z = -body z.
R_GRIPPER_E = RotationMatrix(np.array([[0.0, 0.0, -1.0],
                                       [0.0, -1.0, 0.0],
                                       [-1.0, 0.0, 0.0]]))
#: X_GE: the contact centre E in the gripper body.
X_GRIPPER_E = RigidTransform(R_GRIPPER_E, P_GRIPPER_E)
#: X_L7E: the contact centre E in iiwa_link_7.
X_L7E = X_L7_GRIPPER @ X_GRIPPER_E

#: Name of E's frame in the kinematics plant (and in our WSG model).
CONTACT_FRAME = "grasp_centre"

#: Our iiwa model, as a package URL (models/ is package vib2move_drake).
OUR_IIWA_URL = "package://vib2move_drake/iiwa14/iiwa14_primitive.urdf"

#: IK constraint tolerance (m, per coordinate in the target frame) on E's
#: origin and on two points LEVER (m) along E_x and E_y (see solve_ik).
POSITION_TOLERANCE = 1e-6
LEVER = 0.1
#: A solve counts as found when E is within these of the target (m, rad):
#: 0.01 mm and 0.003 deg, well inside the issue's 0.1 mm and 0.01 deg.
ACCEPT_POSITION = 1e-5
ACCEPT_ANGLE = 5e-5


#: Gauss-Newton iterations ArmKinematics.solve_newton may take.
NEWTON_ITERATIONS = 8
#: solve_newton stops when its last step is below this, rad: E's pose error
#: is then ~1e-8 (m, rad), the posture within ~1e-5 rad of the optimum.
NEWTON_STEP = 5e-4

#: Step of the continuation path of ArmKinematics.inverse: (m, rad).
CONTINUATION_STEP = (0.02, 0.1)


class UnreachablePoseError(ValueError):
    """A planar gripper pose that the iiwa cannot reach within its limits."""


def plane_pose(plane_position) -> RigidTransform:
    """X_WP of the working plane at p_WP = ``plane_position`` (m)."""
    return RigidTransform(RotationMatrix.MakeXRotation(math.pi / 2),
                          np.asarray(plane_position, dtype=float))


def planar_to_spatial(q_e, X_WP: RigidTransform) -> RigidTransform:
    """X_WE of the planar pose q_e = (x, y, theta) (m, m, rad) in P."""
    x, y, theta = (float(v) for v in q_e)
    return X_WP @ RigidTransform(RotationMatrix.MakeZRotation(theta),
                                 [x, y, 0.0])


def spatial_to_planar(X_WE: RigidTransform, X_WP: RigidTransform):
    """(q_e, off_plane, tilt) of a spatial pose X_WE.

    q_e = (x, y, theta) in P (m, m, rad; theta in (-pi, pi]); off_plane is
    E's distance from the plane (m, signed along P_z) and tilt the angle
    between E_z and P_z (rad): both zero for a pose of the planar family.
    """
    X_PE = X_WP.inverse() @ X_WE
    R = X_PE.rotation().matrix()
    p = X_PE.translation()
    theta = math.atan2(R[1, 0], R[0, 0])
    tilt = math.acos(max(-1.0, min(1.0, R[2, 2])))
    return np.array([p[0], p[1], theta]), float(p[2]), tilt


def add_kinematic_iiwa(plant: MultibodyPlant):
    """Adds our iiwa, welded at W, and frame E on link 7 to ``plant``.

    Returns (model instance, frame E).  Our model has the official model's
    kinematics (tests/test_robot_models.py), so the kinematics always use it.
    """
    parser = Parser(plant)
    parser.package_map().Add("vib2move_drake", str(models_dir()))
    (iiwa,) = parser.AddModels(url=OUR_IIWA_URL)
    plant.WeldFrames(plant.world_frame(),
                     plant.GetFrameByName("base", iiwa))
    frame_E = plant.AddFrame(FixedOffsetFrame(
        CONTACT_FRAME, plant.GetFrameByName("iiwa_link_7", iiwa), X_L7E))
    return iiwa, frame_E


#: SNOPT settings: tight feasibility so solutions meet POSITION_TOLERANCE.
SNOPT_OPTIONS = {"Major feasibility tolerance": 1e-8}


def _solver():
    snopt = SnoptSolver()
    if snopt.available() and snopt.enabled():
        return snopt
    return IpoptSolver()


@dataclasses.dataclass(frozen=True)
class IkResult:
    """One IK solve: joint positions q (rad, 7) and the solver's verdict."""
    q: np.ndarray
    success: bool
    position_error: float   # m, |p_WE - target|
    tilt: float             # rad, angle of E_z off P_z
    angle_error: float      # rad, |theta - target theta|


class ArmKinematics:
    """The iiwa's forward and inverse kinematics for planar gripper poses.

    Built from a RobotConfig (the plane X_WP, the home posture).  Holds its
    own plant and a scratch context for ``forward``; IK programs are made
    per solve, so a solve has no hidden memory.
    """

    def __init__(self, config: RobotConfig | None = None):
        self.config = (config or RobotConfig()).validate()
        self.X_WP = plane_pose(self.config.plane_position)
        self.plant = MultibodyPlant(0.0)
        self.iiwa, self.frame_E = add_kinematic_iiwa(self.plant)
        self.plant.Finalize()
        self.q_lower = self.plant.GetPositionLowerLimits()
        self.q_upper = self.plant.GetPositionUpperLimits()
        self.v_upper = self.plant.GetVelocityUpperLimits()
        self.home = np.asarray(self.config.home, dtype=float)
        self._check_joints("home", self.home)
        self._solver = _solver()
        self._options = SolverOptions()
        for name, value in SNOPT_OPTIONS.items():
            self._options.SetOption(SnoptSolver.id(), name, value)
        self._context = self.plant.CreateDefaultContext()
        # forward(): R_PW and p_WP as arrays, and the last few answers
        # (the station's FK of the measured joints and the loopback arm's FK
        # see the same joints one status apart).
        self._R_PW = self.X_WP.rotation().matrix().T.tolist()
        self._p_WP = self.X_WP.translation().tolist()
        self._forward_cache = {}

    def _check_joints(self, name, q):
        bad = np.flatnonzero((q < self.q_lower) | (q > self.q_upper))
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"{name}[{i}] ({IIWA_JOINTS[i]}) = {q[i]:g} rad is out of "
                f"range; accepted range is [{self.q_lower[i]:g}, "
                f"{self.q_upper[i]:g}] rad")

    # Forward kinematics -------------------------------------------------
    def contact_pose(self, q) -> RigidTransform:
        """X_WE for joint positions q (rad, 7)."""
        self.plant.SetPositions(self._context, np.asarray(q, dtype=float))
        return self.frame_E.CalcPoseInWorld(self._context)

    def forward(self, q):
        """q_e = (x, y, theta) in P (m, m, rad) of joint positions q."""
        q = np.asarray(q, dtype=float)
        key = q.tobytes()
        cache = self._forward_cache
        found = cache.get(key)
        if found is None:
            self.plant.SetPositions(self._context, q)
            (r0, r1, r2, p0), (s0, s1, s2, p1), (t0, t1, t2, p2) = \
                self.frame_E.CalcPoseInWorld(
                    self._context).GetAsMatrix34().tolist()
            (a0, a1, a2), (b0, b1, b2) = self._R_PW[:2]
            d0, d1, d2 = p0 - self._p_WP[0], p1 - self._p_WP[1], \
                p2 - self._p_WP[2]
            found = (a0 * d0 + a1 * d1 + a2 * d2, b0 * d0 + b1 * d1 + b2 * d2,
                     math.atan2(b0 * r0 + b1 * s0 + b2 * t0,
                                a0 * r0 + a1 * s0 + a2 * t0))
            if len(cache) >= 8:
                cache.pop(next(iter(cache)))
            cache[key] = found
        return np.array(found)

    # Inverse kinematics -------------------------------------------------
    def solve_ik(self, q_e, q_seed, q_low=None, q_high=None) -> IkResult:
        """One IK solve for q_e = (x, y, theta) (m, m, rad) in P.

        Constraints: E at the target pose X_PE = (RotZ(theta), (x, y, 0))
        within ``POSITION_TOLERANCE`` (so the pad normal is along P_z),
        joint limits, and optionally the box
        [q_low, q_high] (e.g. a velocity bound around the last command).
        Cost: |q - home|^2 + |q - q_seed|^2, which picks the elbow of the
        redundant arm smoothly.  Starts from ``q_seed``.
        """
        q_seed = np.clip(np.asarray(q_seed, dtype=float), self.q_lower,
                         self.q_upper)
        X_WE = planar_to_spatial(q_e, self.X_WP)
        ik = InverseKinematics(self.plant, with_joint_limits=True)
        world = self.plant.world_frame()
        p = X_WE.translation()
        # Six independent constraints in the target frame T (= X_WE wanted):
        # E's origin at T's (3); a point LEVER along E_x on T's x axis (2);
        # a point LEVER along E_y in T's x-y plane (1).  Errors are linear in
        # the angles, and no constraint is redundant.
        tol, inf = POSITION_TOLERANCE, math.inf
        for p_EQ, low, high in (
                (np.zeros(3), [-tol, -tol, -tol], [tol, tol, tol]),
                (np.array([LEVER, 0.0, 0.0]), [-inf, -tol, -tol],
                 [inf, tol, tol]),
                (np.array([0.0, LEVER, 0.0]), [-inf, -inf, -tol],
                 [inf, inf, tol])):
            ik.AddPositionConstraint(self.frame_E, p_EQ, world, X_WE,
                                     np.array(low), np.array(high))
        prog = ik.get_mutable_prog()
        q = ik.q()
        if q_low is not None:
            low = np.maximum(self.q_lower, q_low)
            high = np.minimum(self.q_upper, q_high)
            if np.any(low > high):
                return IkResult(q_seed, False, math.inf, math.inf, math.inf)
            prog.AddBoundingBoxConstraint(low, high, q)
            q_seed = np.clip(q_seed, low, high)
        prog.AddQuadraticErrorCost(np.eye(7), self.home, q)
        prog.AddQuadraticErrorCost(np.eye(7), q_seed, q)
        result = self._solver.Solve(prog, q_seed, self._options)
        q_sol = np.asarray(result.GetSolution(q))
        X_WE_found = self.contact_pose(q_sol)
        q_found, _, tilt = spatial_to_planar(X_WE_found, self.X_WP)
        position_error = float(np.linalg.norm(
            X_WE_found.translation() - p))
        angle_error = abs(wrap_angle(q_found[2] - float(q_e[2])))
        within = bool(np.all(q_sol >= self.q_lower - 1e-9)
                      and np.all(q_sol <= self.q_upper + 1e-9))
        # The measured errors decide, not the solver's flag (which also asks
        # for optimality of the posture cost).
        ok = (within and position_error < ACCEPT_POSITION
              and tilt < ACCEPT_ANGLE and angle_error < ACCEPT_ANGLE)
        return IkResult(q_sol, ok, position_error, tilt, angle_error)

    def solve_newton(self, q_e, q_seed, iterations: int = NEWTON_ITERATIONS
                     ) -> IkResult | None:
        """solve_ik's problem without joint-limit constraints, by
        Gauss-Newton steps from ``q_seed``: the quick path for small moves.

        The cost |q - home|^2 + |q - q_seed|^2 is minimised on the pose
        constraint by projecting its gradient on the Jacobian's null space
        (each step: the least-norm correction of E's 6-D pose error plus the
        null-space pull to (home + q_seed) / 2), i.e. the same optimality
        conditions as solve_ik.  Returns the IkResult when it converges
        (a step below NEWTON_STEP, the pose then within ACCEPT_*) inside the
        joint limits, else None (use solve_ik).
        """
        q_seed = np.asarray(q_seed, dtype=float)
        X_WT = planar_to_spatial(q_e, self.X_WP)
        R_WT, p_WT = X_WT.rotation(), X_WT.translation()
        middle = 0.5 * (self.home + q_seed)
        plant, context, world = self.plant, self._context, \
            self.plant.world_frame()
        q = q_seed.copy()
        for _ in range(iterations):
            plant.SetPositions(context, q)
            X_WE = self.frame_E.CalcPoseInWorld(context)
            error = np.empty(6)
            R_err = (R_WT @ X_WE.rotation().inverse()).matrix()
            error[:3] = 0.5 * np.array([R_err[2, 1] - R_err[1, 2],
                                        R_err[0, 2] - R_err[2, 0],
                                        R_err[1, 0] - R_err[0, 1]])
            error[3:] = p_WT - X_WE.translation()
            J = plant.CalcJacobianSpatialVelocity(
                context, JacobianWrtVariable.kQDot, self.frame_E,
                np.zeros(3), world, world)
            JJt = J @ J.T
            pull = middle - q
            try:
                step = J.T @ np.linalg.solve(JJt, error - J @ pull) + pull
            except np.linalg.LinAlgError:    # singular: leave it to SNOPT
                return None
            q = q + step
            if np.max(np.abs(step)) < NEWTON_STEP:
                break
        else:
            return None
        if np.any(q < self.q_lower) or np.any(q > self.q_upper):
            return None
        X_WE = self.contact_pose(q)
        q_found, _, tilt = spatial_to_planar(X_WE, self.X_WP)
        position_error = float(np.linalg.norm(X_WE.translation() - p_WT))
        angle_error = abs(wrap_angle(q_found[2] - float(q_e[2])))
        if not (position_error < ACCEPT_POSITION and tilt < ACCEPT_ANGLE
                and angle_error < ACCEPT_ANGLE):
            return None
        return IkResult(q, True, position_error, tilt, angle_error)

    def inverse(self, q_e, q_seed=None):
        """Joint positions (rad, 7) putting E at q_e = (x, y, theta) in P.

        Seeds from ``q_seed`` (default: home); when that fails, follows a
        straight path in (x, y, theta) from home's pose to q_e in small
        steps (at most CONTINUATION_STEP), each seeded from the last, so
        the answer stays on home's branch of the redundant arm.
        UnreachablePoseError (a ValueError) names the pose, in mm and
        degrees, when no solution within the joint limits exists.
        """
        q_e = np.asarray(q_e, dtype=float)
        if q_e.shape != (3,) or not np.all(np.isfinite(q_e)):
            raise ValueError(
                f"gripper pose must be 3 finite numbers (x, y, theta), got "
                f"{q_e!r}")
        for seed in ([self.home] if q_seed is None else [q_seed, self.home]):
            result = self.solve_ik(q_e, seed)
            if result.success:
                return result.q
        start = self.forward(self.home)
        length, angle = CONTINUATION_STEP
        count = int(max(np.hypot(*(q_e[:2] - start[:2])) / length,
                        abs(q_e[2] - start[2]) / angle)) + 1
        q = self.home
        for fraction in np.linspace(0.0, 1.0, count + 1)[1:]:
            result = self.solve_ik(start + fraction * (q_e - start), q)
            if not result.success:
                break
            q = result.q
        else:
            return q
        raise UnreachablePoseError(unreachable_message(q_e, self.config))


def unreachable_message(q_e, config: RobotConfig) -> str:
    """The error text for an unreachable planar pose (mm and degrees)."""
    x0, x1, y0, y1 = config.working_area
    a0, a1 = config.angle_range
    return (
        f"gripper pose (x, y, theta) = ({q_e[0] * 1e3:.1f} mm, "
        f"{q_e[1] * 1e3:.1f} mm, {math.degrees(q_e[2]):.2f} deg) in the "
        "working plane is unreachable for the iiwa within its joint limits "
        "with the pads normal to the plane; the working area is x in "
        f"[{x0 * 1e3:g}, {x1 * 1e3:g}] mm, y in [{y0 * 1e3:g}, {y1 * 1e3:g}] "
        f"mm, theta in [{math.degrees(a0):.1f}, {math.degrees(a1):.1f}] deg")

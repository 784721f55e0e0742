"""LeafSystems between the planar gripper pose q_e and the iiwa's joints."""

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from vib2move_drake.robot.config import RobotConfig
from vib2move_drake.robot.kinematics import ArmKinematics

#: Port names of the robot systems (inside a robot station; the station
#: exports them under the names of vib2move_drake.ports).
GRIPPER_POSE = "gripper_pose"                    # q_e, (3,), m, m, rad
IIWA_POSITION_COMMAND = "iiwa_position_command"  # (7,), rad
IIWA_POSITION = "iiwa_position"                  # (7,), rad
POSE_REACHED = "pose_reached"                    # (1,), 1 or 0


def ik_step(kinematics: ArmKinematics, q_prev, q_e, max_step):
    """One joint command towards q_e from the last command q_prev (rad).

    Solves the IK seeded from q_prev (so it stays on the arm's current
    branch): Gauss-Newton first (ArmKinematics.solve_newton, the same
    optimum for small moves), SNOPT when that does not converge inside the
    joint limits, from home and along a path from home if that fails; moves
    at most ``max_step`` (rad, 7: velocity limit times period) towards the
    solution (the whole step scaled down to the fastest joint's bound).
    Returns (q, reached): reached is True when q is the solution,
    i.e. puts E at q_e.  Raises UnreachablePoseError when q_e has no
    solution within the joint limits.
    """
    q_prev = np.asarray(q_prev, dtype=float)
    result = (kinematics.solve_newton(q_e, q_prev)
              or kinematics.solve_ik(q_e, q_prev))
    q_goal = result.q if result.success else kinematics.inverse(
        q_e, q_seed=q_prev)
    step = q_goal - q_prev
    reached = bool(np.all(np.abs(step) <= max_step))
    if reached:
        return q_goal, True
    # The whole step scaled down (not each joint clipped), so that E stays
    # on its way to q_e (to first order) instead of leaving the point.
    scale = float(np.min(max_step / np.maximum(np.abs(step), 1e-300)))
    return q_prev + scale * step, False


class PlanarPoseToJoints(LeafSystem):
    """The iiwa joint command that puts the gripper at a planar pose.

    Input ports:
        gripper_pose: q_e = (x, y, theta) desired, in P (m, m, rad).
    Output ports:
        iiwa_position_command: the 7 joint positions, rad (the state).
        pose_reached: 1 when the command puts E at the input q_e, 0 while it
            is still moving there at the velocity limit.

    ``initial_pose`` (q_e, m, m, rad; optional) makes the default state the
    IK of that pose, seeded from home (UnreachablePoseError if it has none),
    so a run from there begins without a joint jump; default: home.

    Every ``config.command_period`` (s) it solves Drake's InverseKinematics
    (pads normal to P, joint limits), warm-started from the last command,
    and moves the command towards it by at most velocity_fraction * v_max *
    period per joint; an unchanged q_e, once reached, is not solved again.
    An unreachable q_e raises UnreachablePoseError (a ValueError) from the
    simulator's AdvanceTo.  State (discrete): the
    command q (7), the last q_e reached (3) and whether it was reached (1).
    """

    def __init__(self, config: RobotConfig | None = None,
                 kinematics: ArmKinematics | None = None,
                 initial_pose=None):
        super().__init__()
        self._kin = kinematics or ArmKinematics(config)
        config = self._kin.config
        self._max_step = (config.velocity_fraction * config.command_period
                          * self._kin.v_upper)
        self._q_e = self.DeclareVectorInputPort(GRIPPER_POSE, 3)
        if initial_pose is None:
            q0, target, reached = self._kin.home, np.full(3, np.nan), 0.0
        else:   # the default state starts at the IK of initial_pose
            target = np.asarray(initial_pose, dtype=float)
            q0, reached = self._kin.inverse(target), 1.0
        self._q = self.DeclareDiscreteState(q0)
        self._target = self.DeclareDiscreteState(target)
        self._reached = self.DeclareDiscreteState([reached])
        self.DeclareStateOutputPort(IIWA_POSITION_COMMAND, self._q)
        self.DeclareStateOutputPort(POSE_REACHED, self._reached)
        self.DeclarePeriodicDiscreteUpdateEvent(
            config.command_period, 0.0, self._update)

    @property
    def kinematics(self) -> ArmKinematics:
        """The kinematics this system solves with."""
        return self._kin

    def set_joints(self, context, q):
        """Sets the command state to joint positions q (rad, 7)."""
        context.SetDiscreteState(self._q, np.asarray(q, dtype=float))
        context.SetDiscreteState(self._target, np.full(3, np.nan))
        context.SetDiscreteState(self._reached, [0.0])

    def set_initial_pose(self, context, q_e):
        """Starts at the IK of q_e (m, m, rad), seeded from home, so a run
        begins without a joint jump.  Returns the joint positions."""
        q = self._kin.inverse(q_e)
        context.SetDiscreteState(self._q, q)
        context.SetDiscreteState(self._target, np.asarray(q_e, dtype=float))
        context.SetDiscreteState(self._reached, [1.0])
        return q

    def _update(self, context, discrete_state):
        q_e = self._q_e.Eval(context)
        target = context.get_discrete_state(self._target).value()
        reached = context.get_discrete_state(self._reached).GetAtIndex(0)
        if reached > 0.5 and (target == q_e).all():
            return EventStatus.DidNothing()
        q_prev = context.get_discrete_state(self._q).value()
        q, ok = ik_step(self._kin, q_prev, q_e, self._max_step)
        discrete_state.get_mutable_vector(self._q).SetFromVector(q)
        discrete_state.get_mutable_vector(self._target).SetFromVector(q_e)
        discrete_state.get_mutable_vector(self._reached).SetAtIndex(
            0, 1.0 if ok else 0.0)
        return EventStatus.Succeeded()


class JointsToPlanarPose(LeafSystem):
    """Forward kinematics: the planar gripper pose of iiwa joint positions.

    Input ports:
        iiwa_position: the 7 joint positions, rad (measured or commanded).
    Output ports:
        gripper_pose: q_e = (x, y, theta) of E in P (m, m, rad); a robot
            station exports it as ports.GRIPPER_POSE_MEASURED.

    Stateless; the plant context it computes in is scratch, overwritten
    from the input at every evaluation.
    """

    def __init__(self, config: RobotConfig | None = None,
                 kinematics: ArmKinematics | None = None):
        super().__init__()
        self._kin = kinematics or ArmKinematics(config)
        self._q = self.DeclareVectorInputPort(IIWA_POSITION, 7)
        self.DeclareVectorOutputPort(
            GRIPPER_POSE, 3, self._calc,
            prerequisites_of_calc={self._q.ticket()})

    def _calc(self, context, output: BasicVector):
        output.SetFromVector(self._kin.forward(self._q.Eval(context)))


def add_arm(builder, config: RobotConfig, gripper_pose_command,
            initial_pose=(0.0, 0.0, 0.0)):
    """Adds the arm between a planar gripper command and the gripper pose.

    ``gripper_pose_command`` (an output port of q_e, m, m, rad, in P) drives
    PlanarPoseToJoints ("iiwa_ik", starting at the IK of ``initial_pose``);
    its joint command drives JointsToPlanarPose ("iiwa_fk").  Returns (ik,
    fk): the joints are ``ik.GetOutputPort(IIWA_POSITION_COMMAND)`` (7, rad),
    the pose the arm puts the gripper at is ``fk.get_output_port()``.
    """
    ik = builder.AddNamedSystem("iiwa_ik", PlanarPoseToJoints(
        config, initial_pose=initial_pose))
    fk = builder.AddNamedSystem("iiwa_fk", JointsToPlanarPose(
        kinematics=ik.kinematics))
    builder.Connect(gripper_pose_command, ik.get_input_port())
    builder.Connect(ik.GetOutputPort(IIWA_POSITION_COMMAND),
                    fk.get_input_port())
    return ik, fk

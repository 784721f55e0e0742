"""The hardware station: the station contract over LCM.

A Diagram that exports the port names of :mod:`vib2move_drake.ports` -- the
same as the simulated station -- and behind them talks LCM to the devices
(:func:`vib2move_drake.hardware.lcm_systems.add_hardware_interfaces`):

    gripper_pose_command -> GripperActuator (planar rate limits, scenario.
        actuator) -> PlanarPoseToJoints (IK) -> IiwaPositionGuard ->
        IiwaCommandSender -> IIWA_COMMAND
    IIWA_STATUS -> IiwaStatusReceiver -> SeededJointPositions ->
        JointsToPlanarPose (FK) -> gripper_pose_measured
    vibration_command -> VibrationCommandSender (heartbeat) and
        VibrationEdgeSender (at once on a change) -> relay
    relay status -> vibration_state; tracker -> object_pose_measured, _age

Before its first step the station starts where the arm is:
:func:`prepare_hardware_station` waits for the arm's first status and seeds
the IK, the rate limiter and the measured joints with it
(vib2move_drake.station.Station.prepare calls it).  Units SI (m, rad, s);
times are station (context) time unless said otherwise.
"""

from __future__ import annotations

import re
import struct
import time

import numpy as np
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import PassThrough

from vib2move_drake import ports
from vib2move_drake.devices import messages
from vib2move_drake.hardware.lcm_systems import (HINTS,
                                                 IIWA_POSITION_COMMAND,
                                                 LcmChannelReceiver,
                                                 Rejected,
                                                 SeededJointPositions,
                                                 StatusTimeoutError,
                                                 add_hardware_interfaces,
                                                 await_relay_off,
                                                 check_iiwa_status,
                                                 send_vibration_off)
from vib2move_drake.robot.kinematics import ArmKinematics
from vib2move_drake.robot.systems import JointsToPlanarPose, PlanarPoseToJoints
from vib2move_drake.sim_station import GripperActuator

#: Heartbeat seq numbers count up from 0; the messages VibrationEdgeSender
#: sends on a change count up from here, so the relay sees each as fresh.
EDGE_SEQ_BASE = 1_000_000
#: s between VibrationEdgeSender's checks of the command.
VIBRATION_EDGE_PERIOD = 0.005

#: Names of the hardware station's subsystems that seed_hardware_station sets.
RATE_LIMITER = "gripper_rate_limiter"
IIWA_IK = "iiwa_ik"
IIWA_MEASURED = "iiwa_measured"
IIWA_FK = "iiwa_fk"


def edge_update(last_on: float, edges: float, command: float):
    """(last_on, edges, changed) after reading the command (1 on, 0 off)."""
    on = 1.0 if command > 0.5 else 0.0
    if on != last_on:
        return on, edges + 1.0, True
    return last_on, edges, False


class VibrationEdgeSender(LeafSystem):
    """Sends a vibration command at once when ``vibration_command`` changes.

    The heartbeat of VibrationCommandSender goes out every
    ``vibration_heartbeat_period`` (50 ms), so alone it would start and end
    every pulse on that grid (a 20 ms pulse could vanish).  This system
    checks the command every ``period`` s (discrete state [last on, number
    of changes, changed now]) and publishes the new value on ``channel``
    in the same step, with seq = EDGE_SEQ_BASE + the number of changes.
    """

    def __init__(self, lcm, channel: str,
                 period: float = VIBRATION_EDGE_PERIOD):
        super().__init__()
        self._lcm = lcm
        self._channel = channel
        self._command = self.DeclareVectorInputPort(ports.VIBRATION_COMMAND, 1)
        self._state = self.DeclareDiscreteState(3)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    def _update(self, context, discrete_state):
        last_on, edges, was_changed = context.get_discrete_state(
            self._state).value()
        last_on, edges, changed = edge_update(
            last_on, edges, self._command.Eval(context)[0])
        if not changed and was_changed < 0.5:
            return EventStatus.DidNothing()
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            [last_on, edges, 1.0 if changed else 0.0])
        return EventStatus.Succeeded()

    def _publish(self, context):
        on, edges, changed = context.get_discrete_state(self._state).value()
        if changed < 0.5:
            return EventStatus.DidNothing()
        command = messages.VibrationCommand(
            on > 0.5, EDGE_SEQ_BASE + int(edges),
            int(round(context.get_time() * 1000)))
        self._lcm.Publish(self._channel, command.encode(), context.get_time())
        return EventStatus.Succeeded()


class DrakeSignalPublisher(LeafSystem):
    """Publishes its vector input as an lcmt_drake_signal every ``period``
    s on ``channel`` (``coords`` names the values; timestamp: context time
    in ms).  For our own run channels (vib2move_drake.hardware.log)."""

    def __init__(self, lcm, channel: str, coords, period: float):
        super().__init__()
        self._lcm = lcm
        self._channel = channel
        self._coords = tuple(coords)
        # The bytes of encode_drake_signal, with the names encoded once.
        n = len(self._coords)
        head = messages.encode_drake_signal([0.0] * n, self._coords, 0)
        self._prefix = head[:12]
        self._names = head[12 + 8 * n:-8]
        self._values = struct.Struct(f">{n}d")
        self._input = self.DeclareVectorInputPort("signal", n)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    def _publish(self, context):
        now = context.get_time()
        self._lcm.Publish(self._channel, b"".join((
            self._prefix, self._values.pack(*self._input.Eval(context)),
            self._names, struct.pack(">q", int(round(now * 1000))))), now)


def make_kinematics(scenario) -> ArmKinematics:
    """The ArmKinematics of ``scenario.robot`` (shared by IK and FK)."""
    return ArmKinematics(scenario.robot.validate())


def build_hardware_station(scenario, lcm, *, kinematics=None,
                           add_lcm_interface: bool = False,
                           plate_clock=time.time):
    """The hardware station Diagram for ``scenario`` on the DrakeLcm ``lcm``.

    Inputs: gripper_pose_command (3: q_e desired, m, m, rad),
    vibration_command (1).  Outputs: gripper_pose_measured (FK of the
    measured joints), object_pose_measured, object_pose_age,
    vibration_state, and iiwa_position_measured (7, rad).  The gripper
    command is rate limited in the plane like the simulated gripper
    (scenario.actuator) before the IK.
    Before running, seed it from the arm's first status
    (:func:`seed_hardware_station`) so that the first joint command is where
    the arm is.  ``kinematics``: an ArmKinematics to share (default: one of
    scenario.robot).  Its receivers pump the bus themselves;
    ``add_lcm_interface`` adds Drake's LcmInterfaceSystem too (for other
    LcmSubscriberSystems on the same bus).  ``plate_clock``: the
    tracker's clock, s (default the wall clock: `vib2move tracker` stamps
    frames with it; the loopback passes None, station time), against which
    a plate pose's age is counted from its capture time.
    """
    config = scenario.hardware.validate()
    kin = kinematics or make_kinematics(scenario)
    builder = DiagramBuilder()
    hw = add_hardware_interfaces(builder, config, lcm,
                                 add_lcm_interface=add_lcm_interface,
                                 plate_clock=plate_clock, iiwa_seed=kin.home)
    limiter = builder.AddNamedSystem(RATE_LIMITER, GripperActuator(
        scenario.actuator, initial_pose=scenario.task.gripper_start))
    ik = builder.AddNamedSystem(IIWA_IK, PlanarPoseToJoints(kinematics=kin))
    measured = hw.iiwa_measured           # named IIWA_MEASURED
    fk = builder.AddNamedSystem(IIWA_FK, JointsToPlanarPose(kinematics=kin))
    builder.Connect(limiter.get_output_port(), ik.get_input_port())
    builder.Connect(ik.GetOutputPort(IIWA_POSITION_COMMAND),
                    hw.iiwa_guard.GetInputPort(IIWA_POSITION_COMMAND))
    builder.Connect(measured.get_output_port(), fk.get_input_port())

    vibration = builder.AddNamedSystem("vibration_command", PassThrough(1))
    edges = builder.AddNamedSystem("vibration_edges", VibrationEdgeSender(
        lcm, config.vibration_command_channel))
    builder.Connect(vibration.get_output_port(),
                    hw.vibration_sender.get_input_port())
    builder.Connect(vibration.get_output_port(), edges.get_input_port())

    builder.ExportInput(limiter.get_input_port(), ports.GRIPPER_POSE_COMMAND)
    builder.ExportInput(vibration.get_input_port(), ports.VIBRATION_COMMAND)
    builder.ExportOutput(fk.get_output_port(), ports.GRIPPER_POSE_MEASURED)
    for name in (ports.OBJECT_POSE_MEASURED, ports.OBJECT_POSE_AGE):
        builder.ExportOutput(hw.plate_pose_receiver.GetOutputPort(name), name)
    builder.ExportOutput(hw.vibration_status_receiver.get_output_port(),
                         ports.VIBRATION_STATE)
    builder.ExportOutput(measured.get_output_port(),
                         ports.IIWA_POSITION_MEASURED)
    diagram = builder.Build()
    diagram.set_name("hardware_station")
    return diagram


def channel_receivers(station) -> dict:
    """The LcmChannelReceivers of a hardware station Diagram (or any
    Diagram holding one), by channel."""
    found = {}
    for system in station.GetSystems():
        if isinstance(system, LcmChannelReceiver):
            found[system.channel] = system
        elif hasattr(system, "GetSystems"):
            found.update(channel_receivers(system))
    return found


def rejected_counts(station, root_context) -> dict:
    """{channel: {kind: count}} of what the station's receivers rejected
    so far (channels with no rejections left out)."""
    out = {}
    for channel, receiver in channel_receivers(station).items():
        counts = receiver.rejected(receiver.GetMyContextFromRoot(
            root_context))
        if counts:
            out[channel] = counts
    return out


def seed_hardware_station(station, station_context, q_measured):
    """Starts the hardware station where the arm is: the IK's command at
    ``q_measured`` (rad, 7), the planar rate limiter at its FK, and the
    measured-joints seed at it.  Returns that gripper pose q_e (m, m, rad).
    Call before Simulator.Initialize (the planner holds the gripper where
    it reads it at initialisation)."""
    q = np.asarray(q_measured, dtype=float)

    def sub(name):
        system = station.GetSubsystemByName(name)
        return system, station.GetMutableSubsystemContext(system,
                                                          station_context)
    ik, ik_context = sub(IIWA_IK)
    q_e = ik.kinematics.forward(q)
    ik.set_joints(ik_context, q)
    limiter, limiter_context = sub(RATE_LIMITER)
    limiter_context.SetDiscreteState(0, q_e)
    measured, measured_context = sub(IIWA_MEASURED)
    measured.set_seed(measured_context, q)
    return q_e


def wait_for_iiwa_status(lcm, config, timeout: float):
    """The measured joint positions (rad, 7) of the first valid
    lcmt_iiwa_status (7 joints, finite) on ``config.iiwa_status_channel``,
    pumping ``lcm`` for up to ``timeout`` s of wall clock; invalid ones are
    skipped.  StatusTimeoutError naming the channel when none comes."""
    got, rejected = [], {}

    def on_status(data):
        if got:
            return
        try:
            got.append(check_iiwa_status(data)[1])
        except Rejected as why:
            rejected[why.kind] = rejected.get(why.kind, 0) + 1

    lcm.Subscribe(config.iiwa_status_channel, on_status)
    start = time.monotonic()
    while not got:
        lcm.HandleSubscriptions(0)
        elapsed = time.monotonic() - start
        if got:
            break
        if elapsed >= timeout:
            raise StatusTimeoutError(
                config.iiwa_status_channel, "lcmt_iiwa_status", elapsed,
                timeout, HINTS["iiwa_status_channel"], ever=False,
                rejected=rejected)
        lcm.HandleSubscriptions(10)
    return np.asarray(got[0], dtype=float)


#: The program to check for each channel's first message, by config field.
_DRIVERS = {"iiwa_status_channel": "drake-iiwa-driver",
            "wsg_status_channel": "drake-schunk-driver",
            "vibration_status_channel": "`vib2move relay`",
            "plate_pose_channel": "`vib2move tracker`"}


def startup_error(error: RuntimeError, config):
    """Drake's LcmSubscriberSystem error for no first message within
    ``status_wait_on_start`` as a StatusTimeoutError naming the channel and
    the program to check; other errors unchanged."""
    match = re.search(r"on channel (\S+) at url", str(error))
    if not match:
        return error
    channel = match.group(1)
    program = next((p for field, p in _DRIVERS.items()
                    if getattr(config, field) == channel), "its driver")
    wait = config.status_wait_on_start
    return StatusTimeoutError(
        channel, "message", wait, wait, f"Is {program} running and on the "
        f"same LCM URL? (waited status_wait_on_start at the start)",
        ever=False)




def prepare_hardware_station(station, root_context, lcm, config, *,
                             drivers=None):
    """Starts the hardware ``station`` (in the root ``root_context``) where
    the arm is, before Simulator.Initialize: the loopback's simulated
    ``drivers`` (a Diagram in the same root) first send their status, then
    the arm's first IIWA_STATUS is awaited (``config.status_wait_on_start``
    s of wall clock, at least the iiwa status timeout) and the station is
    seeded with it (:func:`seed_hardware_station`).  Returns q_e, the
    gripper pose (m, m, rad) of the arm's joints."""
    if drivers is not None:
        drivers.ForcedPublish(drivers.GetMyContextFromRoot(root_context))
    q0 = wait_for_iiwa_status(lcm, config, max(
        config.status_wait_on_start, config.iiwa_status_timeout))
    return seed_hardware_station(
        station, station.GetMyMutableContextFromRoot(root_context), q0)



def stop_hardware_station(root_context, lcm, config, *, drivers=None,
                          wait: bool = True) -> bool:
    """The LCM side of every stop, after the simulator has stopped:
    vibration off sent, then the relay's off status awaited, so that it is
    on the bus (and in the log) before the log is closed.  The loopback's
    simulated relay (in ``drivers``) answers at once; a real relay within
    its heartbeat timeout plus one status period (``wait``: False when no
    heartbeat ever went out, so nothing to wait for).  Returns whether an
    off status arrived."""
    now = root_context.get_time()
    send_vibration_off(lcm, config, now)
    lcm.HandleSubscriptions(0)
    timeout = (config.relay.heartbeat_timeout + config.relay.status_period
               if wait else 0.0)
    if drivers is not None:
        try:
            relay = drivers.GetSubsystemByName("relay")
        except RuntimeError:           # no simulated relay: none answers
            relay = None
        if relay is not None:
            relay.respond_now(relay.GetMyMutableContextFromRoot(
                root_context))
        timeout = 0.0                  # the simulation does not go on
    return await_relay_off(lcm, config, timeout)

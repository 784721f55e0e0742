"""The loopback: simulated drivers behind the hardware station's LCM bus.

On one in-process DrakeLcm("memq://") beside the hardware station
(systems/loopback.yaml), the simulated devices speak the real drivers'
messages:

- the arm: IIWA_COMMAND -> Drake's IiwaCommandReceiver (position only) ->
  SimulatedArm (follows the commanded joints at its velocity limits) ->
  Drake's IiwaStatusSender -> IIWA_STATUS, every 5 ms (drake-iiwa-driver);
- the gripper: SCHUNK_WSG_COMMAND -> Drake's SchunkWsgCommandReceiver ->
  SimulatedWsg -> Drake's SchunkWsgStatusSender -> SCHUNK_WSG_STATUS
  (drake-schunk-driver);
- the relay: VIB2MOVE_VIBRATION_COMMAND -> SimulatedRelay (the relay's own
  logic, relay_step) -> the pads' vibration and VIB2MOVE_VIBRATION_STATUS;
- faults (``LoopbackStation.faults``, vib2move_drake.hardware.faults) on
  what the drivers publish, to rehearse broken inputs;
- the plate and camera: the FK of the simulated arm's joints drives the
  simulated plate (sim_station.build_plate: the LimitSurfaceSlider with the
  seed's PlateVariation) and the PoseSensor of the simulated station
  (same seed, same noise), whose images PlatePosePublisher publishes on
  VIB2MOVE_PLATE_POSE as the tracker would (encode_plate_pose);
- the truth (q_o, q_r) on VIB2MOVE_LOOPBACK_TRUTH, for the replay.

Units SI; times are the simulator's.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (DiagramBuilder, EventStatus,
                                       LeafSystem)
from pydrake.systems.lcm import _Serializer_
from pydrake.systems.primitives import ConstantVectorSource, Multiplexer

from drake import (lcmt_iiwa_command, lcmt_iiwa_status,
                   lcmt_schunk_wsg_command, lcmt_schunk_wsg_status)
from pydrake.manipulation import (IiwaCommandReceiver, IiwaControlMode,
                                  IiwaStatusSender, SchunkWsgCommandReceiver,
                                  SchunkWsgStatusSender, kIiwaLcmStatusPeriod)

from vib2move_drake import ports
from vib2move_drake.devices import messages
from vib2move_drake.devices.relay import RelayState, relay_step
from vib2move_drake.hardware import log as runlog
from vib2move_drake.hardware.faults import FaultInjector, validate_faults
from vib2move_drake.hardware.lcm_systems import CommandInput
from vib2move_drake.hardware.station import (DrakeSignalPublisher,
                                             make_kinematics)
from vib2move_drake.robot.models import PLATE_THICKNESS
from vib2move_drake.robot.systems import JointsToPlanarPose
from vib2move_drake.sim_station import PoseSensor, build_plate, seeds

#: The simulated devices build_loopback_drivers can add.
DEVICES = ("iiwa", "wsg", "relay", "tracker")
#: s between SCHUNK_WSG_STATUS messages of the simulated gripper.
WSG_STATUS_PERIOD = 0.02
#: s between the simulated relay's polls (the real one waits 10 ms on LCM):
#: the station's vibration edges go out on a 5 ms grid (VibrationEdgeSender),
#: so the pads are on for as long as commanded.
RELAY_POLL_PERIOD = 0.005


def follow_joints(q, command, max_step):
    """q (rad, 7) moved towards ``command`` by at most ``max_step`` (rad,
    per joint: velocity limit times period)."""
    q = np.asarray(q, dtype=float)
    return q + np.clip(np.asarray(command, dtype=float) - q, -max_step,
                       max_step)


class SimulatedArm(LeafSystem):
    """The iiwa under position control, as its driver reports it.

    Input ``position_command`` (7, rad).  Outputs ``position_measured`` (7,
    rad) and ``velocity_estimated`` (7, rad/s), both state.  Every
    ``period`` s each joint moves towards the command by at most
    ``v_max * period`` (``v_max``: rad/s, 7).
    """

    def __init__(self, initial_q, v_max, period: float = kIiwaLcmStatusPeriod):
        super().__init__()
        self._period = period
        self._max_step = np.asarray(v_max, dtype=float) * period
        self._command = self.DeclareVectorInputPort("position_command", 7)
        self._q = self.DeclareDiscreteState(np.asarray(initial_q, dtype=float))
        self._v = self.DeclareDiscreteState(7)
        self.DeclareStateOutputPort("position_measured", self._q)
        self.DeclareStateOutputPort("velocity_estimated", self._v)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _update(self, context, discrete_state):
        q = context.get_discrete_state(self._q).value()
        command = self._command.Eval(context)
        if (q == command).all() and not context.get_discrete_state(
                self._v).value().any():
            return EventStatus.DidNothing()     # holding still
        # follow_joints, inline (arrays already).
        max_step = self._max_step
        q_new = q + np.minimum(np.maximum(command - q, -max_step), max_step)
        discrete_state.get_mutable_vector(self._q).SetFromVector(q_new)
        discrete_state.get_mutable_vector(self._v).SetFromVector(
            (q_new - q) / self._period)
        return EventStatus.Succeeded()


def wsg_holding(command_width: float, force_limit: float, thickness: float):
    """(width m, force N) of the WSG-50 closing on a plate ``thickness`` m
    thick: it stops at the plate and squeezes at the force limit when the
    command is narrower, else opens to the command with no force."""
    if command_width < thickness:
        return thickness, force_limit
    return command_width, 0.0


class SimulatedWsg(LeafSystem):
    """The WSG-50 holding the plate (stateless): inputs ``position`` (m)
    and ``force_limit`` (N) from SchunkWsgCommandReceiver; outputs
    ``state`` (width m, speed 0 m/s) and ``force`` (N) for
    SchunkWsgStatusSender (see wsg_holding)."""

    def __init__(self, thickness: float):
        super().__init__()
        self._thickness = thickness
        self._position = self.DeclareVectorInputPort("position", 1)
        self._force = self.DeclareVectorInputPort("force_limit", 1)
        self.DeclareVectorOutputPort("state", 2, self._calc_state)
        self.DeclareVectorOutputPort("force", 1, self._calc_force)

    def _holding(self, context):
        return wsg_holding(self._position.Eval(context)[0],
                           self._force.Eval(context)[0], self._thickness)

    def _calc_state(self, context, output):
        output.SetFromVector([self._holding(context)[0], 0.0])

    def _calc_force(self, context, output):
        output.SetAtIndex(0, self._holding(context)[1])


@dataclasses.dataclass(frozen=True)
class RelayMemory:
    """SimulatedRelay's abstract state (immutable, so Drake's state copies
    may share it): the relay's RelayState, the last status time (s; the
    status every driver sends before the run covers t = 0) and whether a
    status goes out now."""
    relay: RelayState = RelayState()
    last_status: float = 0.0
    publish: bool = False

    def __deepcopy__(self, memo):
        return self


class SimulatedRelay(LeafSystem):
    """The vibration relay of ``vib2move relay``, in simulated time.

    Subscribes ``command_channel`` on ``lcm`` (every message, in order,
    like the real relay's LCM handler).  Every ``poll_period`` s the
    relay's logic (relay_step with ``config``, a RelayConfig) reads the
    commands that came, an unrestricted update of its RelayMemory; a
    message that is not a heartbeat is ignored, as the relay does.  Output
    ``vibration`` (1: the pads vibrate).  Its status (VibrationStatus) goes
    to ``status_channel`` through ``bus`` (default ``lcm``; the fault
    injector) every ``config.status_period`` s and on every change, as the
    real relay does; :meth:`respond_now` makes it answer at once (the
    station's stop path).
    """

    def __init__(self, config, lcm, status_channel: str,
                 poll_period: float = RELAY_POLL_PERIOD, *,
                 command_channel: str = messages.VIBRATION_COMMAND_CHANNEL,
                 bus=None):
        super().__init__()
        self._config = config.validate()
        self._lcm = lcm
        self._bus = bus or lcm
        self._channel = status_channel
        self._inbox = []
        lcm.Subscribe(command_channel, self._inbox.append)
        self._state = self.DeclareAbstractState(AbstractValue.Make(
            RelayMemory()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(poll_period, 0.0,
                                                    self._update)
        self.DeclarePeriodicPublishEvent(poll_period, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish_status)
        self.DeclareVectorOutputPort(
            "vibration", 1, self._calc_vibration,
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})

    def _step(self, memory: RelayMemory, now: float) -> RelayMemory:
        relay = memory.relay
        batch = self._inbox[:] if self._inbox else ()
        if batch:
            self._inbox.clear()
        for data in batch:
            try:
                command = messages.VibrationCommand.decode(data)
            except Exception:
                continue      # not a heartbeat: ignored, as the relay does
            relay = relay_step(relay, self._config, now, command)
        # Off and no command: only a heartbeat lapse can change the reason.
        if batch or relay.on or (
                relay.reason != messages.REASON_HEARTBEAT_LAPSE
                and now - relay.last_fresh > self._config.heartbeat_timeout
                and relay.last_fresh > -math.inf):
            relay = relay_step(relay, self._config, now)
        changed = ((relay.on, relay.reason)
                   != (memory.relay.on, memory.relay.reason))
        due = changed or (now - memory.last_status
                          >= self._config.status_period - 1e-9)
        if not due and not memory.publish and relay == memory.relay:
            return memory
        return RelayMemory(relay, now if due else memory.last_status, due)

    def _update(self, context, state):
        self._lcm.HandleSubscriptions(0)
        memory = context.get_abstract_state(self._state).get_value()
        new = self._step(memory, context.get_time())
        if new is memory:
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self._state).set_value(new)
        return EventStatus.Succeeded()

    def respond_now(self, context):
        """Reads the commands that came and sends the status at once,
        outside the simulator's steps (``context``: this system's)."""
        self._lcm.HandleSubscriptions(0)
        memory = context.get_abstract_state(self._state).get_value()
        new = self._step(memory, context.get_time())
        context.get_mutable_abstract_state(self._state).set_value(
            dataclasses.replace(new, last_status=context.get_time(),
                                publish=False))
        self._publish_status(context)

    def _publish(self, context):
        if not context.get_abstract_state(self._state).get_value().publish:
            return EventStatus.DidNothing()
        return self._publish_status(context)

    def _publish_status(self, context):
        relay = context.get_abstract_state(self._state).get_value().relay
        now = context.get_time()
        status = messages.VibrationStatus(
            on=relay.on, seq=relay.seq, reason=relay.reason,
            on_time=relay.on_time(now), command_age=relay.command_age(now),
            timestamp_ms=int(round(now * 1000)))
        self._bus.Publish(self._channel, status.encode(), now)
        return EventStatus.Succeeded()

    def _calc_vibration(self, context, output):
        relay = context.get_abstract_state(self._state).get_value().relay
        output.SetAtIndex(0, 1.0 if relay.on else 0.0)


class DriverPublisher(LeafSystem):
    """Publishes a C++ LCM message (input ``message``, e.g. of Drake's
    IiwaStatusSender) on ``channel`` through ``bus`` (the fault injector)
    every ``period`` s, and on a forced publish.  The forced publish before
    the run (Station.prepare) is the message at t = 0, so the periodic one
    there is skipped (a repeat would be a duplicate on the bus)."""

    def __init__(self, lcm_type, bus, channel: str, period: float):
        super().__init__()
        self._serializer = _Serializer_[lcm_type]()
        self._bus = bus
        self._channel = channel
        self._message = self.DeclareAbstractInputPort(
            "message", self._serializer.CreateDefaultValue())
        self.DeclarePeriodicPublishEvent(period, 0.0, self._periodic)
        self.DeclareForcedPublishEvent(self._publish)

    def _periodic(self, context):
        now = context.get_time()
        if now == 0.0:
            return EventStatus.DidNothing()
        self._bus.Publish(self._channel, self._serializer.Serialize(
            self._message.EvalAbstract(context)), now)
        return EventStatus.Succeeded()

    def _publish(self, context):
        self._bus.Publish(self._channel, self._serializer.Serialize(
            self._message.EvalAbstract(context)), context.get_time())
        return EventStatus.Succeeded()


class PlatePosePublisher(LeafSystem):
    """The tracker's side of the bus: each image of a PoseSensor, published
    as lcmt_planar_manipuland_status (encode_plate_pose; utime: the image's
    capture time, us) when the image comes out.

    Inputs ``object_pose_measured`` (3) and ``object_pose_age`` (1, s) of
    the sensor.  Publishes every ``period`` s from ``offset`` s (the
    sensor's frame period and latency, so each image once); nothing before
    the first image.  Stateless.  ``lcm``: anything with DrakeLcm's
    Publish (the fault injector)."""

    def __init__(self, lcm, channel: str, period: float, offset: float):
        super().__init__()
        self._lcm = lcm
        self._channel = channel
        self._pose = self.DeclareVectorInputPort(ports.OBJECT_POSE_MEASURED,
                                                 3)
        self._age = self.DeclareVectorInputPort(ports.OBJECT_POSE_AGE, 1)
        self.DeclarePeriodicPublishEvent(period, offset, self._publish)

    def _publish(self, context):
        age = self._age.Eval(context)[0]
        if not math.isfinite(age):
            return EventStatus.DidNothing()
        x, y, theta = self._pose.Eval(context)
        utime = int(round((context.get_time() - age) * 1e6))
        self._lcm.Publish(self._channel, messages.encode_plate_pose(
            utime, x, y, theta), context.get_time())
        return EventStatus.Succeeded()


def driver_channels(config) -> dict:
    """The channels the simulated drivers publish (those a fault may act
    on), with their kind of message: channel -> "iiwa", "wsg", "relay" or
    "plate" (the plate pose last)."""
    return {config.iiwa_status_channel: "iiwa",
            config.wsg_status_channel: "wsg",
            config.vibration_status_channel: "relay",
            config.plate_pose_channel: "plate"}


def build_loopback_drivers(scenario, lcm, *, variation=None, kinematics=None,
                           devices=None, faults=None):
    """The simulated drivers of the loopback on ``lcm`` (memq://), as a
    Diagram with no inputs: add it beside the hardware station (which adds
    the LcmInterfaceSystem); before running, they send their status once
    (vib2move_drake.hardware.station.prepare_hardware_station).

    The arm starts at the IK of ``scenario.task.gripper_start``, the plate
    at ``scenario.task.start``; ``variation`` overrides the seed's plate
    differences.  ``devices`` (default all of DEVICES) picks the simulated
    devices; a missing one stays silent (its channel then times out in the
    station).  ``faults`` (FaultConfigs, vib2move_drake.hardware.faults;
    default ``scenario.station.faults``) act on what they publish.
    Outputs: object_pose_true, finger_in_object_true (3 each),
    iiwa_position_measured (7, rad) and vibration (1).
    """
    devices = tuple(DEVICES if devices is None else devices)
    unknown = sorted(set(devices) - set(DEVICES))
    if unknown:
        raise ValueError(f"devices {unknown} unknown; accepted: "
                         f"{list(DEVICES)}")
    if kinematics is None:
        kinematics = make_kinematics(scenario)
    config = scenario.hardware.validate()
    channels = driver_channels(config)
    if faults is None:
        faults = getattr(scenario.station, "faults", [])
    faults = validate_faults(faults, list(channels))
    bus = (FaultInjector(lcm, faults, channels, seed=scenario.seed)
           if faults else lcm)
    builder = DiagramBuilder()

    def subscriber(channel, lcm_type, period):
        # Polls (and pumps) the bus every period: no LcmInterfaceSystem.
        return builder.AddNamedSystem(f"{channel} (loopback)", CommandInput(
            lcm_type, lcm, channel, period))

    def publisher(channel, lcm_type, period):
        return builder.AddNamedSystem(f"{channel} (loopback)",
                                      DriverPublisher(lcm_type, bus, channel,
                                                      period))

    # The arm behind Drake's iiwa driver systems.
    q0 = kinematics.inverse(scenario.task.gripper_start)
    arm = builder.AddNamedSystem("arm", SimulatedArm(q0, kinematics.v_upper))
    if "iiwa" in devices:
        command = subscriber(config.iiwa_command_channel, lcmt_iiwa_command,
                             kIiwaLcmStatusPeriod)
        receiver = builder.AddNamedSystem("iiwa_command_receiver",
                                          IiwaCommandReceiver(
            7, IiwaControlMode.kPositionOnly))
        builder.Connect(command.GetOutputPort("lcmt_iiwa_command"),
                        receiver.GetInputPort("lcmt_iiwa_command"))
        builder.Connect(arm.GetOutputPort("position_measured"),
                        receiver.GetInputPort("position_measured"))
        builder.Connect(receiver.GetOutputPort("position"),
                        arm.GetInputPort("position_command"))
        sender = builder.AddNamedSystem("iiwa_status_sender",
                                        IiwaStatusSender(7))
        builder.Connect(receiver.GetOutputPort("position"),
                        sender.GetInputPort("position_commanded"))
        builder.Connect(arm.GetOutputPort("position_measured"),
                        sender.GetInputPort("position_measured"))
        builder.Connect(arm.GetOutputPort("velocity_estimated"),
                        sender.GetInputPort("velocity_estimated"))
        no_torque = builder.AddNamedSystem("iiwa_torque_commanded",
                                           ConstantVectorSource(np.zeros(7)))
        builder.Connect(no_torque.get_output_port(),
                        sender.GetInputPort("torque_commanded"))
        status = publisher(config.iiwa_status_channel, lcmt_iiwa_status,
                           kIiwaLcmStatusPeriod)
        builder.Connect(sender.get_output_port(), status.get_input_port())
    else:   # no driver: the arm holds where it is
        hold = builder.AddNamedSystem("arm_hold", ConstantVectorSource(q0))
        builder.Connect(hold.get_output_port(),
                        arm.GetInputPort("position_command"))

    # The WSG-50 behind Drake's Schunk driver systems.
    if "wsg" in devices:
        command = subscriber(config.wsg_command_channel,
                             lcmt_schunk_wsg_command, WSG_STATUS_PERIOD)
        wsg_rx = builder.AddNamedSystem("wsg_command_receiver",
                                        SchunkWsgCommandReceiver())
        builder.Connect(command.GetOutputPort("lcmt_schunk_wsg_command"),
                        wsg_rx.GetInputPort("command_message"))
        wsg = builder.AddNamedSystem("wsg", SimulatedWsg(PLATE_THICKNESS))
        builder.Connect(wsg_rx.GetOutputPort("position"),
                        wsg.GetInputPort("position"))
        builder.Connect(wsg_rx.GetOutputPort("force_limit"),
                        wsg.GetInputPort("force_limit"))
        wsg_tx = builder.AddNamedSystem("wsg_status_sender",
                                        SchunkWsgStatusSender())
        builder.Connect(wsg.GetOutputPort("state"),
                        wsg_tx.get_state_input_port())
        builder.Connect(wsg.GetOutputPort("force"),
                        wsg_tx.get_force_input_port())
        status = publisher(config.wsg_status_channel, lcmt_schunk_wsg_status,
                           WSG_STATUS_PERIOD)
        builder.Connect(wsg_tx.get_output_port(), status.get_input_port())

    # The plate, moved by the arm's gripper and the relay's pads.
    fk = builder.AddNamedSystem("arm_fk", JointsToPlanarPose(
        kinematics=kinematics))
    builder.Connect(arm.GetOutputPort("position_measured"),
                    fk.get_input_port())
    plate = builder.AddNamedSystem("plate", build_plate(scenario, variation))
    builder.Connect(fk.get_output_port(), plate.GetInputPort("gripper_pose"))
    if "relay" in devices:
        relay = builder.AddNamedSystem("relay", SimulatedRelay(
            config.relay, lcm, config.vibration_status_channel,
            command_channel=config.vibration_command_channel, bus=bus))
        vibration = relay.get_output_port()
    else:
        vibration = builder.AddNamedSystem(
            "pads_off", ConstantVectorSource([0.0])).get_output_port()
    builder.Connect(vibration, plate.GetInputPort("vibration"))

    # The camera and the tracker.
    sen = scenario.station.camera
    camera = builder.AddNamedSystem("camera", PoseSensor(
        sen, seed=seeds(scenario.seed)["sensor"]))
    builder.Connect(plate.GetOutputPort("object_pose"),
                    camera.get_input_port())
    if "tracker" in devices:
        tracker = builder.AddNamedSystem("tracker", PlatePosePublisher(
            bus, config.plate_pose_channel, 1.0 / sen.rate, sen.latency))
        for name in (ports.OBJECT_POSE_MEASURED, ports.OBJECT_POSE_AGE):
            builder.Connect(camera.GetOutputPort(name),
                            tracker.GetInputPort(name))

    # The truth, for scoring and the replay (simulation only).
    truth = builder.AddNamedSystem("truth", Multiplexer([3, 3]))
    builder.Connect(plate.GetOutputPort("object_pose"),
                    truth.get_input_port(0))
    builder.Connect(plate.GetOutputPort("finger_in_object"),
                    truth.get_input_port(1))
    truth_pub = builder.AddNamedSystem("truth_publisher", DrakeSignalPublisher(
        lcm, runlog.TRUTH_CHANNEL, runlog.TRUTH_COORDS,
        scenario.planner.update_period))
    builder.Connect(truth.get_output_port(), truth_pub.get_input_port())

    builder.ExportOutput(plate.GetOutputPort("object_pose"),
                         ports.OBJECT_POSE_TRUE)
    builder.ExportOutput(plate.GetOutputPort("finger_in_object"),
                         ports.FINGER_IN_OBJECT_TRUE)
    builder.ExportOutput(arm.GetOutputPort("position_measured"),
                         ports.IIWA_POSITION_MEASURED)
    builder.ExportOutput(vibration, "vibration")
    diagram = builder.Build()
    diagram.set_name("loopback_drivers")
    return diagram


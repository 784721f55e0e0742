"""Drake systems of the hardware station: the devices behind LCM.

- iiwa: Drake's IiwaCommandSender / IiwaStatusReceiver (drake-iiwa-driver,
  position control), through ``IiwaPositionGuard`` (refuses a command that
  jumps from the measured position) and a ``GatedLcmPublisher`` (sends
  nothing before the arm has been heard from).
- WSG-50: Drake's SchunkWsgCommandSender / SchunkWsgStatusReceiver
  (drake-schunk-driver), width and force limit from HardwareConfig.
- the relay: ``VibrationCommandSender`` (heartbeat with a sequence number)
  and ``VibrationStatusReceiver`` (what the relay pin does).
- the tracker: ``PlatePoseReceiver`` -> object_pose_measured and
  object_pose_age.
- ``StatusWatchdog``: a clear error naming any status channel that falls
  silent.

``add_hardware_interfaces(builder, config, lcm)`` adds them all.  Units SI;
times are station (context) time, s.
"""

import dataclasses
import math
import typing

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (DiagramBuilder, EventStatus,
                                       LeafSystem)
from pydrake.systems.lcm import (LcmInterfaceSystem, LcmPublisherSystem,
                                 LcmSubscriberSystem, _Serializer_)
from pydrake.systems.primitives import ConstantVectorSource

from drake import (lcmt_drake_signal, lcmt_iiwa_command, lcmt_iiwa_status,
                   lcmt_planar_manipuland_status, lcmt_schunk_wsg_command,
                   lcmt_schunk_wsg_status)
from pydrake.manipulation import (IiwaCommandSender, IiwaControlMode,
                                  IiwaStatusReceiver, SchunkWsgCommandSender,
                                  SchunkWsgStatusReceiver)

from vib2move_drake import ports
from vib2move_drake.devices import messages
from vib2move_drake.hardware.config import HardwareConfig

IIWA_POSITION_COMMAND = "iiwa_position_command"  # guard input, rad (7,)


class StatusTimeoutError(RuntimeError):
    """A status channel stayed silent for longer than its timeout."""

    def __init__(self, channel: str, type_name: str, silent_for: float,
                 timeout: float, hint: str, ever: bool):
        self.channel = channel
        self.silent_for = silent_for
        since = ("since the last one" if ever else
                 "since the start; none has ever arrived")
        super().__init__(
            f"status timeout: no {type_name} on LCM channel {channel!r} for "
            f"{silent_for:.3f} s {since} (timeout {timeout:g} s). {hint}")


@dataclasses.dataclass(frozen=True)
class WatchedChannel:
    """One status channel the watchdog listens to."""
    channel: str
    lcm_type: type
    timeout: float  # s
    hint: str = ""


def _default_bytes(lcm_type) -> bytes:
    return lcm_type().encode()


def silent_channels(ages, timeouts):
    """Indices of channels whose age (s since the last new message) exceeds
    their timeout."""
    return [i for i, (age, limit) in enumerate(zip(ages, timeouts))
            if age > limit]


class StatusWatchdog(LeafSystem):
    """Raises StatusTimeoutError when a watched channel falls silent.

    One abstract input per channel (the message from a Python-typed
    LcmSubscriberSystem, named after the channel).  A message counts as new
    when its bytes differ from the last one (drivers stamp every status);
    the default-constructed message counts as "nothing yet".  Abstract
    state: per channel (last bytes, arrival time s, ever received).
    Output ``status_age``: seconds since each channel's last new message.
    """

    def __init__(self, watched: typing.Sequence[WatchedChannel],
                 period: float):
        super().__init__()
        self._watched = tuple(watched)
        self._defaults = [_default_bytes(w.lcm_type) for w in self._watched]
        for w in self._watched:
            self.DeclareAbstractInputPort(
                w.channel, AbstractValue.Make(w.lcm_type()))
        initial = tuple((d, 0.0, False) for d in self._defaults)
        self._state = self.DeclareAbstractState(AbstractValue.Make(initial))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._restart)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._check)
        self.DeclareVectorOutputPort(
            "status_age", len(self._watched), self._calc_age,
            prerequisites_of_calc={self.time_ticket(),
                                   self.abstract_state_ticket(self._state)})

    def _restart(self, context, state):
        t = context.get_time()
        fresh = tuple((d, t, False) for d in self._defaults)
        state.get_mutable_abstract_state(self._state).set_value(
            self._update(context, fresh))

    def _update(self, context, entries):
        t = context.get_time()
        out = []
        for i, (last, arrival, ever) in enumerate(entries):
            data = self.get_input_port(i).Eval(context).encode()
            if data != last:
                out.append((data, t, ever or data != self._defaults[i]))
            else:
                out.append((last, arrival, ever))
        return tuple(out)

    def _check(self, context, state):
        entries = self._update(
            context, context.get_abstract_state(self._state).get_value())
        t = context.get_time()
        ages = [t - arrival for _, arrival, _ in entries]
        silent = silent_channels(ages, [w.timeout for w in self._watched])
        if silent:
            i = silent[0]
            w = self._watched[i]
            raise StatusTimeoutError(w.channel, w.lcm_type.__name__, ages[i],
                                     w.timeout, w.hint, entries[i][2])
        state.get_mutable_abstract_state(self._state).set_value(entries)

    def _calc_age(self, context, output):
        t = context.get_time()
        entries = context.get_abstract_state(self._state).get_value()
        output.SetFromVector([t - arrival for _, arrival, _ in entries])


class GatedLcmPublisher(LeafSystem):
    """Publishes a C++-typed LCM message periodically, but only once the
    device's status (input ``status``, a Python LCM message) has arrived:
    the station never commands a device it has not heard from.

    Input ``message``: the C++ message (e.g. from IiwaCommandSender).
    """

    def __init__(self, channel: str, lcm_type, status_type, lcm,
                 period: float):
        super().__init__()
        self._channel = channel
        self._lcm = lcm
        self._serializer = _Serializer_[lcm_type]()
        self._nothing = _default_bytes(status_type)
        self.DeclareAbstractInputPort(
            "message", self._serializer.CreateDefaultValue())
        self.DeclareAbstractInputPort("status",
                                      AbstractValue.Make(status_type()))
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)

    def _publish(self, context):
        status = self.get_input_port(1).Eval(context)
        if status.encode() == self._nothing:
            return EventStatus.DidNothing()
        data = self._serializer.Serialize(
            self.get_input_port(0).EvalAbstract(context))
        self._lcm.Publish(self._channel, data, context.get_time())
        return EventStatus.Succeeded()


def check_joint_step(q_command, q_measured, max_step: float):
    """ValueError if any |q_command - q_measured| > max_step (rad)."""
    q_command = np.asarray(q_command, dtype=float)
    q_measured = np.asarray(q_measured, dtype=float)
    if q_command.shape != q_measured.shape:
        raise ValueError(f"iiwa command has {q_command.size} joints, the "
                         f"status {q_measured.size}")
    if not np.all(np.isfinite(q_command)):
        raise ValueError(f"iiwa command is not finite: {q_command}")
    step = np.abs(q_command - q_measured)
    worst = int(np.argmax(step))
    if step[worst] > max_step:
        raise ValueError(
            f"iiwa command jumps {step[worst]:.3f} rad from the measured "
            f"position on joint {worst + 1} (max_joint_step {max_step:g} "
            f"rad); refusing to send it")
    return q_command


class IiwaPositionGuard(LeafSystem):
    """Passes the joint command (rad, (7,)) through unchanged, and raises if
    it leaves max_joint_step of the measured position (input
    ``iiwa_status``, a Python lcmt_iiwa_status).  Before any status: passes
    through (the gated publisher sends nothing then)."""

    def __init__(self, max_joint_step: float, num_joints: int = 7):
        super().__init__()
        self._max_step = max_joint_step
        self._command = self.DeclareVectorInputPort(IIWA_POSITION_COMMAND,
                                                    num_joints)
        self._status = self.DeclareAbstractInputPort(
            "iiwa_status", AbstractValue.Make(lcmt_iiwa_status()))
        self.DeclareVectorOutputPort(
            "position", num_joints, self._calc,
            prerequisites_of_calc={self._command.ticket(),
                                   self._status.ticket()})

    def _calc(self, context, output):
        q = self._command.Eval(context)
        status = self._status.Eval(context)
        if status.num_joints:
            try:
                q = check_joint_step(q, status.joint_position_measured,
                                     self._max_step)
            except ValueError as error:
                raise RuntimeError(f"t = {context.get_time():.3f} s: "
                                   f"{error}") from None
        output.SetFromVector(q)


class VibrationCommandSender(LeafSystem):
    """Input vibration_command (1 on / 0 off) -> lcmt_drake_signal
    ``[on, seq]``; seq (discrete state) counts the heartbeats, one per
    ``period`` s, so each heartbeat the publisher sends is fresh."""

    def __init__(self, period: float):
        super().__init__()
        self._input = self.DeclareVectorInputPort(ports.VIBRATION_COMMAND, 1)
        self._seq = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._count)
        self.DeclareAbstractOutputPort(
            "lcmt_drake_signal", lambda: AbstractValue.Make(
                lcmt_drake_signal()), self._calc,
            prerequisites_of_calc={self._input.ticket(),
                                   self.discrete_state_ticket(self._seq),
                                   self.time_ticket()})

    def _count(self, context, discrete_state):
        seq = context.get_discrete_state(self._seq).GetAtIndex(0)
        discrete_state.get_mutable_vector(self._seq).SetAtIndex(0, seq + 1)

    def _calc(self, context, output):
        on = self._input.Eval(context)[0] > 0.5
        seq = context.get_discrete_state(self._seq).GetAtIndex(0)
        signal = lcmt_drake_signal()
        signal.dim = 2
        signal.val = [1.0 if on else 0.0, float(seq)]
        signal.coord = list(messages.VIBRATION_COMMAND_COORDS)
        signal.timestamp = int(round(context.get_time() * 1000))
        output.set_value(signal)


class VibrationStatusReceiver(LeafSystem):
    """The relay's status (lcmt_drake_signal) -> vibration_state (1: the pin
    is on, 0: off or nothing heard yet)."""

    def __init__(self):
        super().__init__()
        self._input = self.DeclareAbstractInputPort(
            "lcmt_drake_signal", AbstractValue.Make(lcmt_drake_signal()))
        self.DeclareVectorOutputPort(
            ports.VIBRATION_STATE, 1, self._calc,
            prerequisites_of_calc={self._input.ticket()})

    def _calc(self, context, output):
        status = self._input.Eval(context)
        on = status.dim >= 1 and status.val[0] > 0.5
        output.SetAtIndex(0, 1.0 if on else 0.0)


def plate_pose_update(entry, data: bytes, pose, now: float):
    """The receiver's state after reading the latest message bytes.

    ``entry`` = (last bytes, last good pose (3,) or None, arrival s, stale);
    ``pose`` = (x, y, theta) of the message.  A new message with a finite
    pose becomes the measured pose, arriving ``now``; a new NaN one marks
    the pose stale."""
    last, good, arrival, stale = entry
    if data == last:
        return entry
    if all(math.isfinite(v) for v in pose):
        return data, tuple(float(v) for v in pose), now, False
    return data, good, arrival, True


def plate_pose_age(entry, now: float) -> float:
    """s since the measured pose's message arrived; inf if none or stale."""
    _, good, arrival, stale = entry
    if good is None or stale:
        return math.inf
    return now - arrival


class PlatePoseReceiver(LeafSystem):
    """lcmt_planar_manipuland_status (the tracker) -> object_pose_measured
    (x, y, theta in P: m, m, rad; zeros before any) and object_pose_age (s
    since that message arrived; inf: none yet, or the latest frame was
    marked stale).  The age is measured on the station's clock from the
    message's arrival, so it does not depend on the tracker host's clock."""

    def __init__(self, period: float):
        super().__init__()
        self._input = self.DeclareAbstractInputPort(
            "lcmt_planar_manipuland_status",
            AbstractValue.Make(lcmt_planar_manipuland_status()))
        self._nothing = _default_bytes(lcmt_planar_manipuland_status)
        self._state = self.DeclareAbstractState(
            AbstractValue.Make((self._nothing, None, 0.0, False)))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        state_ticket = self.abstract_state_ticket(self._state)
        self.DeclareVectorOutputPort(
            ports.OBJECT_POSE_MEASURED, 3, self._calc_pose,
            prerequisites_of_calc={state_ticket})
        self.DeclareVectorOutputPort(
            ports.OBJECT_POSE_AGE, 1, self._calc_age,
            prerequisites_of_calc={state_ticket, self.time_ticket()})

    def _update(self, context, state):
        message = self._input.Eval(context)
        entry = context.get_abstract_state(self._state).get_value()
        pose = (message.position[0], message.position[1], message.theta)
        state.get_mutable_abstract_state(self._state).set_value(
            plate_pose_update(entry, message.encode(), pose,
                              context.get_time()))

    def _calc_pose(self, context, output):
        good = context.get_abstract_state(self._state).get_value()[1]
        output.SetFromVector(good if good is not None else np.zeros(3))

    def _calc_age(self, context, output):
        entry = context.get_abstract_state(self._state).get_value()
        output.SetAtIndex(0, plate_pose_age(entry, context.get_time()))


@dataclasses.dataclass
class HardwareInterfaces:
    """The systems ``add_hardware_interfaces`` added, to connect by name.

    To connect: ``iiwa_guard`` input ``iiwa_position_command`` (rad, (7,),
    from the planar-pose IK) and ``vibration_sender`` input
    ``vibration_command``.  To read: ``iiwa_status_receiver``
    (position_measured, rad), ``wsg_status_receiver`` (state: width m,
    speed m/s; force N), ``vibration_status_receiver`` (vibration_state),
    ``plate_pose_receiver`` (object_pose_measured, object_pose_age) and
    ``watchdog`` (status_age, s, in the order of ``watched``).
    """
    iiwa_status_subscriber: LcmSubscriberSystem
    iiwa_status_receiver: IiwaStatusReceiver
    iiwa_guard: IiwaPositionGuard
    iiwa_command_sender: IiwaCommandSender
    iiwa_command_publisher: GatedLcmPublisher
    wsg_status_subscriber: LcmSubscriberSystem
    wsg_status_receiver: SchunkWsgStatusReceiver
    wsg_width: ConstantVectorSource
    wsg_force_limit: ConstantVectorSource
    wsg_command_sender: SchunkWsgCommandSender
    wsg_command_publisher: GatedLcmPublisher
    vibration_sender: VibrationCommandSender
    vibration_publisher: LcmPublisherSystem
    vibration_status_receiver: VibrationStatusReceiver
    plate_pose_receiver: PlatePoseReceiver
    watchdog: StatusWatchdog
    watched: typing.Tuple[WatchedChannel, ...]
    python_subscribers: typing.Dict[str, LcmSubscriberSystem]
    lcm_interface: typing.Optional[LcmInterfaceSystem] = None

    def export_station_ports(self, builder: DiagramBuilder):
        """Exports the station ports that need no kinematics:
        vibration_command, vibration_state, object_pose_measured and
        object_pose_age (names from vib2move_drake.ports)."""
        builder.ExportInput(self.vibration_sender.get_input_port(),
                            ports.VIBRATION_COMMAND)
        builder.ExportOutput(self.vibration_status_receiver.get_output_port(),
                             ports.VIBRATION_STATE)
        for name in (ports.OBJECT_POSE_MEASURED, ports.OBJECT_POSE_AGE):
            builder.ExportOutput(
                self.plate_pose_receiver.GetOutputPort(name), name)


def add_hardware_interfaces(builder: DiagramBuilder, config: HardwareConfig,
                            lcm, add_lcm_interface: bool = True
                            ) -> HardwareInterfaces:
    """Adds the LCM systems of the hardware station to ``builder``.

    ``lcm``: a DrakeLcm on ``config.lcm_url``.  With ``add_lcm_interface``
    an LcmInterfaceSystem is added so that a Simulator pumps the bus (add
    only one per DrakeLcm).  Subscribers wait up to
    ``config.status_wait_on_start`` s (wall clock) for a first message when
    the Simulator initialises.
    """
    config.validate()
    c = config
    wait = c.status_wait_on_start
    interface = (builder.AddSystem(LcmInterfaceSystem(lcm))
                 if add_lcm_interface else None)

    def subscriber(channel, lcm_type, cpp):
        system = builder.AddSystem(LcmSubscriberSystem.Make(
            channel, lcm_type, lcm, use_cpp_serializer=cpp,
            wait_for_message_on_initialization_timeout=wait))
        system.set_name(f"{channel} ({'C++' if cpp else 'Python'})")
        return system

    watched = (
        WatchedChannel(c.iiwa_status_channel, lcmt_iiwa_status,
                       c.iiwa_status_timeout,
                       "Is drake-iiwa-driver running (FRI connected) and on "
                       "the same LCM URL?"),
        WatchedChannel(c.wsg_status_channel, lcmt_schunk_wsg_status,
                       c.wsg_status_timeout,
                       "Is drake-schunk-driver running and on the same LCM "
                       "URL?"),
        WatchedChannel(c.vibration_status_channel, lcmt_drake_signal,
                       c.vibration_status_timeout,
                       "Is `vib2move relay` running on the Raspberry Pi and "
                       "reachable on this LCM URL (multicast ttl=1)?"),
        WatchedChannel(c.plate_pose_channel, lcmt_planar_manipuland_status,
                       c.plate_pose_timeout,
                       "Is `vib2move tracker` running?"),
    )
    python_subscribers = {w.channel: subscriber(w.channel, w.lcm_type, False)
                          for w in watched}
    watchdog = builder.AddSystem(StatusWatchdog(watched, c.watchdog_period))
    watchdog.set_name("status_watchdog")
    for w in watched:
        builder.Connect(python_subscribers[w.channel].get_output_port(),
                        watchdog.GetInputPort(w.channel))

    # iiwa, position control.
    iiwa_sub = subscriber(c.iiwa_status_channel, lcmt_iiwa_status, True)
    iiwa_rx = builder.AddSystem(IiwaStatusReceiver())
    builder.Connect(iiwa_sub.get_output_port(), iiwa_rx.get_input_port())
    iiwa_status_py = python_subscribers[c.iiwa_status_channel].get_output_port()
    guard = builder.AddSystem(IiwaPositionGuard(c.max_joint_step))
    builder.Connect(iiwa_status_py, guard.GetInputPort("iiwa_status"))
    iiwa_tx = builder.AddSystem(
        IiwaCommandSender(control_mode=IiwaControlMode.kPositionOnly))
    builder.Connect(guard.get_output_port(),
                    iiwa_tx.get_position_input_port())
    # Stamp each command with the robot's time of the latest status.
    builder.Connect(iiwa_rx.get_time_measured_output_port(),
                    iiwa_tx.get_time_input_port())
    iiwa_pub = builder.AddSystem(GatedLcmPublisher(
        c.iiwa_command_channel, lcmt_iiwa_command, lcmt_iiwa_status, lcm,
        c.iiwa_command_period))
    iiwa_pub.set_name(f"{c.iiwa_command_channel} (gated)")
    builder.Connect(iiwa_tx.get_output_port(), iiwa_pub.GetInputPort("message"))
    builder.Connect(iiwa_status_py, iiwa_pub.GetInputPort("status"))

    # WSG-50: hold the plate at the grasp force.
    wsg_sub = subscriber(c.wsg_status_channel, lcmt_schunk_wsg_status, True)
    wsg_rx = builder.AddSystem(SchunkWsgStatusReceiver())
    builder.Connect(wsg_sub.get_output_port(), wsg_rx.get_input_port())
    wsg_tx = builder.AddSystem(SchunkWsgCommandSender(c.grasp_force))
    width = builder.AddSystem(ConstantVectorSource([c.grasp_width]))
    width.set_name("wsg_grasp_width")
    force = builder.AddSystem(ConstantVectorSource([c.grasp_force]))
    force.set_name("wsg_grasp_force")
    builder.Connect(width.get_output_port(), wsg_tx.GetInputPort("position"))
    builder.Connect(force.get_output_port(),
                    wsg_tx.GetInputPort("force_limit"))
    wsg_pub = builder.AddSystem(GatedLcmPublisher(
        c.wsg_command_channel, lcmt_schunk_wsg_command,
        lcmt_schunk_wsg_status, lcm, c.wsg_command_period))
    wsg_pub.set_name(f"{c.wsg_command_channel} (gated)")
    builder.Connect(wsg_tx.get_output_port(), wsg_pub.GetInputPort("message"))
    builder.Connect(
        python_subscribers[c.wsg_status_channel].get_output_port(),
        wsg_pub.GetInputPort("status"))

    # Vibration relay: heartbeat out, pin state back.
    vib_tx = builder.AddSystem(
        VibrationCommandSender(c.vibration_heartbeat_period))
    vib_pub = builder.AddSystem(LcmPublisherSystem.Make(
        c.vibration_command_channel, lcmt_drake_signal, lcm,
        publish_period=c.vibration_heartbeat_period))
    builder.Connect(vib_tx.get_output_port(), vib_pub.get_input_port())
    vib_rx = builder.AddSystem(VibrationStatusReceiver())
    builder.Connect(
        python_subscribers[c.vibration_status_channel].get_output_port(),
        vib_rx.get_input_port())

    # Plate pose from the tracker.
    plate_rx = builder.AddSystem(PlatePoseReceiver(c.plate_pose_poll_period))
    builder.Connect(python_subscribers[c.plate_pose_channel].get_output_port(),
                    plate_rx.get_input_port())

    return HardwareInterfaces(
        iiwa_status_subscriber=iiwa_sub, iiwa_status_receiver=iiwa_rx,
        iiwa_guard=guard, iiwa_command_sender=iiwa_tx,
        iiwa_command_publisher=iiwa_pub, wsg_status_subscriber=wsg_sub,
        wsg_status_receiver=wsg_rx, wsg_width=width, wsg_force_limit=force,
        wsg_command_sender=wsg_tx, wsg_command_publisher=wsg_pub,
        vibration_sender=vib_tx, vibration_publisher=vib_pub,
        vibration_status_receiver=vib_rx, plate_pose_receiver=plate_rx,
        watchdog=watchdog, watched=watched,
        python_subscribers=python_subscribers, lcm_interface=interface)


def send_vibration_off(lcm, config: HardwareConfig, time_sec: float = 0.0):
    """Publishes an explicit off command now (for a runner's ``finally``:
    the relay honours an off at once, without waiting for its timeout)."""
    command = messages.VibrationCommand(False, -1, int(time_sec * 1000))
    lcm.Publish(config.vibration_command_channel, command.encode())

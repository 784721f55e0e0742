"""One station factory for every station a scenario names.

A station is a Diagram exporting the port names of
:mod:`vib2move_drake.ports` -- simulated or real -- to which the controller is
connected by those names only (:func:`connect_by_port_name`).
:func:`make_station` builds the one ``scenario.station`` names:

- ``!SimStation``: the simulated station (vib2move_drake.sim_station), with
  the limit-surface or the physics plate;
- ``!LoopbackStation``: the hardware station and, inside the same Diagram,
  the simulated drivers behind it on one in-process memq:// bus
  (vib2move_drake.hardware.loopback); it also exports the truth;
- ``!HardwareStation``: the hardware station on the lab's LCM bus.

What a station needs before its first step (the arm's first status, the
seeding where the arm is, the simulated drivers' first messages) is one
documented call, :meth:`Station.prepare`, which the run path
(vib2move_drake.run) makes; it does nothing for the simulated station.
"""

from __future__ import annotations

from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import Diagram, DiagramBuilder

from vib2move_drake import ports
from vib2move_drake.hardware.loopback import build_loopback_drivers
from vib2move_drake.hardware.station import (build_hardware_station,
                                             make_kinematics,
                                             prepare_hardware_station,
                                             rejected_counts,
                                             stop_hardware_station)
from vib2move_drake.scenario import LoopbackStation, SimStation, validate
from vib2move_drake.sim_station import build_sim_station


class Station(Diagram):
    """A station Diagram (see the module docstring).

    ``kind``: "sim", "loopback" or "hardware"; ``lcm``: the DrakeLcm of an
    LCM station (None for "sim"); ``has_truth``: it exports
    object_pose_true and finger_in_object_true (simulated plates).
    """

    def __init__(self, builder: DiagramBuilder, kind: str, *, lcm=None,
                 hardware_config=None):
        super().__init__()
        builder.BuildInto(self)
        self.set_name(f"{kind}_station")
        self.kind = kind
        self.lcm = lcm
        self.hardware_config = hardware_config

    @property
    def has_truth(self) -> bool:
        return self.HasOutputPort(ports.FINGER_IN_OBJECT_TRUE)

    def prepare(self, root_context):
        """Call once after making the Simulator and before its Initialize:
        an LCM station waits for the arm's first status (the loopback's
        simulated drivers send theirs first) and starts its IK and rate
        limiter where the arm is; the simulated station needs nothing.
        StatusTimeoutError naming the channel when no status comes."""
        if self.lcm is None:
            return
        drivers = (self.GetSubsystemByName("loopback_drivers")
                   if self.kind == "loopback" else None)
        inner = self.GetSubsystemByName("hardware_station")
        prepare_hardware_station(inner, root_context, self.lcm,
                                 self.hardware_config, drivers=drivers)

    def rejected(self, root_context) -> dict:
        """{channel: {kind: count}} of the messages an LCM station's
        receivers rejected so far (vib2move_drake.hardware.lcm_systems.
        REJECT_KINDS); {} for the simulated station."""
        if self.lcm is None:
            return {}
        return rejected_counts(self.GetSubsystemByName("hardware_station"),
                               root_context)

    def stop(self, root_context, *, wait: bool = True):
        """The LCM side of a stop: vibration off sent and, with ``wait``,
        the relay's off status awaited (the loopback's simulated relay
        answers at once; a real one within its heartbeat timeout).  Returns
        whether the relay confirmed off (None for the simulated station)."""
        if self.lcm is None:
            return None
        drivers = (self.GetSubsystemByName("loopback_drivers")
                   if self.kind == "loopback" else None)
        return stop_hardware_station(root_context, self.lcm,
                                     self.hardware_config, drivers=drivers,
                                     wait=wait)


def _export_all(builder, system, skip=()):
    for i in range(system.num_input_ports()):
        port = system.get_input_port(i)
        builder.ExportInput(port, port.get_name())
    for i in range(system.num_output_ports()):
        port = system.get_output_port(i)
        if port.get_name() not in skip:
            builder.ExportOutput(port, port.get_name())


def make_station(scenario, *, variation=None, lcm=None) -> Station:
    """The station ``scenario.station`` names, as a :class:`Station`.

    ``variation`` (a PlateVariation) overrides the seed's plate differences
    of a simulated limit-surface plate; ``lcm`` (a DrakeLcm) overrides the
    bus of ``station.interface.lcm_url`` for LCM stations.  Every station
    exports the inputs gripper_pose_command, vibration_command and the
    outputs gripper_pose_measured, object_pose_measured, object_pose_age,
    vibration_state, iiwa_position_measured (with an arm); simulated plates
    add object_pose_true and finger_in_object_true.
    """
    validate(scenario)
    config = scenario.station
    if isinstance(config, SimStation):
        return Station(build_sim_station(scenario, variation=variation),
                       "sim")
    interface = config.interface
    if lcm is None:
        try:
            lcm = DrakeLcm(interface.lcm_url)
        except RuntimeError as error:
            raise ValueError(
                f"station.interface.lcm_url = {interface.lcm_url!r}: LCM "
                f"cannot open it ({' '.join(str(error).split())})") from None
    kinematics = make_kinematics(scenario)
    loopback = isinstance(config, LoopbackStation)
    hardware = build_hardware_station(
        scenario, lcm, kinematics=kinematics,
        # the simulated tracker stamps frames with station time
        **({"plate_clock": None} if loopback else {}))
    if not loopback:
        builder = DiagramBuilder()
        builder.AddNamedSystem("hardware_station", hardware)
        _export_all(builder, hardware)
        return Station(builder, "hardware", lcm=lcm,
                       hardware_config=interface)
    builder = DiagramBuilder()
    builder.AddNamedSystem("hardware_station", hardware)
    drivers = builder.AddNamedSystem("loopback_drivers",
                                     build_loopback_drivers(
        scenario, lcm, variation=variation, kinematics=kinematics,
        devices=config.devices, faults=config.faults))
    _export_all(builder, hardware)
    for name in (ports.OBJECT_POSE_TRUE, ports.FINGER_IN_OBJECT_TRUE):
        builder.ExportOutput(drivers.GetOutputPort(name), name)
    return Station(builder, "loopback", lcm=lcm, hardware_config=interface)


def _port_names(system, kind):
    count = (system.num_input_ports() if kind == "input"
             else system.num_output_ports())
    get = system.get_input_port if kind == "input" else system.get_output_port
    return {get(i).get_name(): get(i) for i in range(count)}


def connect_by_port_name(builder, station, controller) -> list[str]:
    """Connects ``controller`` to ``station`` (both added to ``builder``) by
    port name: every controller input to the station output of that name,
    every station input to the controller output of that name.

    Returns the connected names.  ValueError naming the port when a
    controller input or a station input finds no partner (the station
    contract of vib2move_drake.ports is not met).
    """
    station_out = _port_names(station, "output")
    station_in = _port_names(station, "input")
    controller_out = _port_names(controller, "output")
    controller_in = _port_names(controller, "input")
    connected = []
    for name, port in controller_in.items():
        if name not in station_out:
            raise ValueError(
                f"controller input {name!r} has no station output of that "
                f"name; station {station.get_name()!r} outputs "
                f"{sorted(station_out)}")
        builder.Connect(station_out[name], port)
        connected.append(name)
    for name, port in station_in.items():
        if name not in controller_out:
            raise ValueError(
                f"station input {name!r} has no controller output of that "
                f"name; controller {controller.get_name()!r} outputs "
                f"{sorted(controller_out)}")
        builder.Connect(controller_out[name], port)
        connected.append(name)
    return connected

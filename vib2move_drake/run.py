"""One run path for every station: build the run diagram, run it, score it.

:func:`build_run_diagram` puts together, for any scenario: the station of
:func:`vib2move_drake.station.make_station`, the controller
(:func:`vib2move_drake.controller.build_controller`) connected to it by port
name with a :class:`VibrationGate` on its vibration command, the loggers,
the stage on LCM for LCM stations, and optionally the Meshcat view.
:func:`run_reconfiguration` runs it until the planner ends the simulation
itself (its update event returns ``EventStatus.ReachedTermination`` at DONE
or FAILED) and returns a :class:`RunResult`.  ``vib2move sim`` and
``vib2move run`` both call it.

Scored on the true pose when the station knows it (simulated plates), else
on the measured one: the finger's distance from the goal point in the plate
frame and the relative angle error.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.common.yaml import yaml_dump_typed
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import (ApplySimulatorConfig, Simulator,
                                      SimulatorStatus)
from pydrake.systems.framework import (BasicVector, DiagramBuilder,
                                       LeafSystem, NumericParameterIndex,
                                       TriggerType)
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from vib2move_drake import ports
from vib2move_drake.controller import build_controller, check_goal
from vib2move_drake.devices import messages
from vib2move_drake.hardware import log as runlog
from vib2move_drake.hardware.station import (DrakeSignalPublisher,
                                             startup_error)
from vib2move_drake.limit_surface import finger_in_object
from vib2move_drake.planner import STAGE, Stage
from vib2move_drake.plates import get_plate
from vib2move_drake.recording import Recording, add_view
from vib2move_drake.robot.kinematics import UnreachablePoseError
from vib2move_drake.robot.visualizer import export_html, start_recording
from vib2move_drake.se2 import wrap_angle
from vib2move_drake.sim_station import (LimitSurfacePlate, scenario_variation,
                                         true_pressure_centre)
from vib2move_drake.station import Station, connect_by_port_name, make_station

#: How AdvanceTo says the planner ended the run (its ReachedTermination).
TERMINATED = SimulatorStatus.ReturnReason.kReachedTerminationCondition
#: Sample period of a run's Recording, s.
RECORDING_PERIOD = 0.01
#: Simulated time past the planner's time budget before the run is cut, s
#: (the planner fails itself at its budget; this only bounds a stuck run).
HORIZON_MARGIN = 5.0


@dataclasses.dataclass
class RunResult:
    """The outcome of one run.

    station: "sim", "loopback" or "hardware".  success: the goal was met:
    every stage finished (``all_stages_finished``: the planner reached
    DONE, nothing stopped the run) and the final pose is within the
    planner's tolerances of the goal, the finger within ``planner.r_error``
    of the goal point and the angle within ``planner.angle_tolerance``.
    final_error_mm: the finger's distance from the goal point in the plate,
    mm; final_error_deg: |phi - phi_g|, degrees; both of ``scored_on``
    ("true pose" for simulated plates, "measured pose" on hardware).
    stages: the stages entered, each {"stage", "t_s", "pulses"} (time
    entered, pulses used before).  vibration_off: the vibration command that
    went to the station (after the VibrationGate) was
    off at the end.  interrupted: why a stop request (SIGINT, SIGTERM)
    ended the run, else None.  rejected: {channel: {kind: count}} of the
    messages an LCM station did not use (hardware.lcm_systems.REJECT_KINDS;
    {} when none); relay_off: whether the relay confirmed off at the end
    (LCM stations; None for the simulated one).  path: (n, 5) rows (t s, x
    m, y m, phi rad, stage) of the true q_r, when recorded; recording: the
    run's Recording, when recorded; log_path: the .npz or .lcmlog written,
    if any.  dry_run: for a dry run (``run_reconfiguration(dry_run=N)``)
    {"poses": pulse slots reached, "requested": N, "complete": whether N
    were reached (or the planner finished) with nothing stopping the run},
    else None; a dry run is never a success (the goal is not reached).
    """
    station: str
    success: bool
    reason: str
    final_error_mm: float
    final_error_deg: float
    scored_on: str
    pulses: int
    sim_time_s: float
    stages: list
    vibration_off: bool = True
    final_finger_in_object: list = dataclasses.field(default_factory=list)
    wall_time_s: float = 0.0
    log_path: str | None = None
    path: np.ndarray | None = None
    recording: Recording | None = None
    all_stages_finished: bool = False
    interrupted: str | None = None
    rejected: dict = dataclasses.field(default_factory=dict)
    relay_off: bool | None = None
    dry_run: dict | None = None

    def summary(self) -> dict:
        """The JSON fields of ``vib2move sim --json`` / ``run --json``
        (LCM stations add ``rejected`` and ``relay_off``; an interrupted
        run adds ``interrupted``)."""
        out = {"station": self.station, "success": self.success,
               "all_stages_finished": self.all_stages_finished,
               "final_error_mm": self.final_error_mm,
               "final_error_deg": self.final_error_deg,
               "scored_on": self.scored_on, "pulses": self.pulses,
               "sim_time_s": self.sim_time_s, "stages": self.stages,
               "reason": self.reason, "log": self.log_path}
        if self.station != "sim":
            out["rejected"] = self.rejected
            out["relay_off"] = self.relay_off
        if self.interrupted is not None:
            out["interrupted"] = self.interrupted
        if self.dry_run is not None:
            out["dry_run"] = self.dry_run
        return out


def goal_met(scenario, error_mm: float, error_deg: float) -> bool:
    """Whether final errors (mm, degrees) are within the tolerances of
    ``scenario.planner`` (its ``r_error``, m, and ``angle_tolerance``,
    rad: every planner has both)."""
    planner = scenario.planner
    return (error_mm <= planner.r_error * 1e3 + 1e-9
            and error_deg <= math.degrees(planner.angle_tolerance) + 1e-9)


class VibrationGate(LeafSystem):
    """Passes the vibration command on unless switched off.

    Input and output port ``vibration_command`` (1).  The numeric parameter
    (1: pass, 0: off) is what :meth:`switch_off` changes in a context, so
    that a run ended by an error leaves the pads off; a dry run switches
    it off before the first step.
    """

    def __init__(self):
        super().__init__()
        self._pass = self.DeclareNumericParameter(BasicVector([1.0]))
        self._command = self.DeclareVectorInputPort(
            ports.VIBRATION_COMMAND, 1)
        self.DeclareVectorOutputPort(
            ports.VIBRATION_COMMAND, 1, self._calc,
            prerequisites_of_calc={self._command.ticket(),
                                   self.numeric_parameter_ticket(
                                       NumericParameterIndex(self._pass))})

    def switch_off(self, context):
        """Vibration off from now on in ``context`` (this system's)."""
        context.get_mutable_numeric_parameter(self._pass).SetAtIndex(0, 0.0)

    def _calc(self, context, output):
        on = context.get_numeric_parameter(self._pass).GetAtIndex(0)
        output.SetAtIndex(0, self._command.Eval(context)[0] if on > 0.5
                          else 0.0)


def _gated(controller):
    """The controller Diagram with a VibrationGate on its vibration
    command, exporting the same port names.  Returns (diagram, gate)."""
    builder = DiagramBuilder()
    builder.AddSystem(controller)
    gate = builder.AddNamedSystem("vibration_gate", VibrationGate())
    for i in range(controller.num_input_ports()):
        port = controller.get_input_port(i)
        builder.ExportInput(port, port.get_name())
    for i in range(controller.num_output_ports()):
        port = controller.get_output_port(i)
        if port.get_name() == ports.VIBRATION_COMMAND:
            builder.Connect(port, gate.get_input_port())
            port = gate.get_output_port()
        builder.ExportOutput(port, port.get_name())
    diagram = builder.Build()
    diagram.set_name("gated_controller")
    return diagram, gate


#: The recorded signals in the order of the recording multiplexer:
#: (Recording field, width, station output port or None for the stage).
RECORDED = (("gripper_pose", 3, ports.GRIPPER_POSE_MEASURED),
            ("object_pose", 3, ports.OBJECT_POSE_TRUE),
            ("finger_in_object", 3, ports.FINGER_IN_OBJECT_TRUE),
            ("object_pose_measured", 3, ports.OBJECT_POSE_MEASURED),
            ("vibration", 1, ports.VIBRATION_STATE),
            ("stage", 1, None),
            ("iiwa_position", 7, ports.IIWA_POSITION_MEASURED))


@dataclasses.dataclass
class RunDiagram:
    """The parts of a run's Diagram (see :func:`build_run_diagram`)."""
    diagram: object
    station: Station
    controller: object
    gate: VibrationGate
    loggers: dict
    connected: tuple = ()
    scene: object = None
    overlay: object = None
    recorded: tuple = ()

    @property
    def stage_port(self):
        return self.controller.GetOutputPort(STAGE)


def planner_for(scenario, planner=None):
    """The planner config (default the scenario's) for a run of
    ``scenario``: as given, except that a simulated limit-surface plate
    without the plate's own anisotropy (an ideal plate, variation off, or
    ``use_plate_anisotropy`` off) is not the catalogued plate, so a planner
    that would start from the catalogued anisotropy (``plate_anisotropy``)
    does not."""
    planner = scenario.planner if planner is None else planner
    plate = scenario.simulated_plate
    if getattr(planner, "plate_anisotropy", False) and isinstance(
            plate, LimitSurfacePlate) and not (
            plate.variation.enabled and plate.variation.use_plate_anisotropy):
        planner = dataclasses.replace(planner, plate_anisotropy=False)
    return planner


def build_run_diagram(scenario, *, variation=None, lcm=None,
                      path_period: float | None = None,
                      recording_period: float | None = None,
                      meshcat=None, scene: bool = False) -> RunDiagram:
    """The station ``scenario.station`` names + the controller, connected
    by port name, for any station.

    ``variation`` and ``lcm`` go to make_station.  ``path_period`` (s) adds
    VectorLogSinks 'finger' (true q_r, simulated plates) and 'stage';
    ``recording_period`` (s, simulated plates) one 'recording' sink of
    every signal of a Recording (RECORDED).  LCM stations publish the stage
    on log.STAGE_CHANNEL.  With ``meshcat`` (or ``scene``) the robot scene
    is added, fed by the station (its arm's joints, or the IK of the
    gripper pose without an arm; the true plate pose when known, else the
    measured one) and the controller's stage, and drawn in ``meshcat``
    with the goal ghost and the true pressure centre.
    """
    plate = get_plate(scenario.task.object_id)
    if variation is None:
        variation = scenario_variation(scenario)
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, variation=variation,
                                             lcm=lcm))
    controller = build_controller(plate, scenario.task.goal,
                                  planner_for(scenario), scenario.controller)
    gated, gate = _gated(controller)
    builder.AddSystem(gated)
    connected = tuple(connect_by_port_name(builder, station, gated))
    stage = gated.GetOutputPort(STAGE)
    if station.lcm is not None:
        publisher = builder.AddNamedSystem("stage_publisher",
                                           DrakeSignalPublisher(
            station.lcm, runlog.STAGE_CHANNEL, runlog.STAGE_COORDS,
            scenario.planner.update_period))
        builder.Connect(stage, publisher.get_input_port())
    loggers = {}
    if path_period and station.has_truth:
        loggers["finger"] = LogVectorOutput(
            station.GetOutputPort(ports.FINGER_IN_OBJECT_TRUE), builder,
            path_period)
        loggers["stage"] = LogVectorOutput(stage, builder, path_period)
    has_arm = station.HasOutputPort(ports.IIWA_POSITION_MEASURED)
    recorded = tuple(row for row in RECORDED
                     if row[2] != ports.IIWA_POSITION_MEASURED or has_arm)
    if recording_period and station.has_truth:
        mux = builder.AddNamedSystem("recorded_signals", Multiplexer(
            [width for _, width, _ in recorded]))
        for i, (_, _, name) in enumerate(recorded):
            builder.Connect(stage if name is None else
                            station.GetOutputPort(name),
                            mux.get_input_port(i))
        # Periodic only: a forced publish (the last drawing) adds no row.
        loggers["recording"] = LogVectorOutput(
            mux.get_output_port(), builder,
            publish_triggers={TriggerType.kPeriodic},
            publish_period=recording_period)
    drawn = overlay = None
    if meshcat is not None or scene:
        object_pose = station.GetOutputPort(
            ports.OBJECT_POSE_TRUE if station.has_truth
            else ports.OBJECT_POSE_MEASURED)
        drawn, overlay = add_view(
            builder, meshcat, scenario.robot, plate,
            gripper_pose=station.GetOutputPort(ports.GRIPPER_POSE_MEASURED),
            object_pose=object_pose,
            vibration=station.GetOutputPort(ports.VIBRATION_STATE),
            stage=stage,
            iiwa_position=(station.GetOutputPort(
                ports.IIWA_POSITION_MEASURED) if has_arm else None),
            goal=scenario.task.goal,
            pressure_centre=true_pressure_centre(scenario, variation),
            initial_pose=scenario.task.gripper_start)
    diagram = builder.Build()
    diagram.set_name(f"{station.kind}_run")
    return RunDiagram(diagram, station, controller, gate, loggers,
                      connected, drawn, overlay, recorded)


def recording_of(built: RunDiagram, context, scenario, *,
                 reason: str = "") -> Recording:
    """The Recording logged so far in the root ``context`` of ``built``
    (made with a recording_period), with the present state appended as its
    last sample."""
    log = built.loggers["recording"].FindLog(context)
    data = log.data()
    mux = built.diagram.GetSubsystemByName("recorded_signals")
    now = mux.get_output_port().Eval(mux.GetMyContextFromRoot(context))
    t = np.append(log.sample_times(), context.get_time())
    data = np.column_stack([data, now]) if data.size else now.reshape(-1, 1)
    fields, row = {}, 0
    for name, width, _ in built.recorded:
        block = data[row:row + width].T
        fields[name] = block[:, 0] if width == 1 else block
        row += width
    fields.setdefault("iiwa_position", None)
    pressure_centre = [0.0, 0.0]
    if built.overlay is not None:
        pressure_centre = built.overlay._pressure_centre
    return Recording(
        t=t, goal=scenario.task.goal, object_id=scenario.task.object_id,
        scenario_yaml=yaml_dump_typed(scenario), seed=scenario.seed,
        source=built.station.kind, pressure_centre=pressure_centre,
        reason=reason, **fields)


def planner_outcome(controller, root_context):
    """(Stage, reason, pulses, stages) of the controller's planner: the
    stages entered as {"stage", "t_s", "pulses"}."""
    planner = controller.GetSubsystemByName("planner")
    memory = planner.memory(planner.GetMyContextFromRoot(root_context))
    stages = [{"stage": Stage(s).name.lower(), "t_s": round(t, 4),
               "pulses": p} for s, t, p in memory.history]
    return Stage(memory.stage), memory.reason, memory.pulses, stages


def goal_errors(q_r, goal):
    """(mm, degrees): the finger's distance from the goal point in the
    plate and |phi - phi_g| (q_r, goal: m, m, rad)."""
    return (float(math.hypot(q_r[0] - goal[0], q_r[1] - goal[1]) * 1e3),
            float(abs(math.degrees(wrap_angle(q_r[2] - goal[2])))))


def logged_path(loggers, root_context):
    """(n, 5) rows (t s, x m, y m, phi rad, stage) from the 'finger' and
    'stage' loggers of build_run_diagram's ``path_period``."""
    finger = loggers["finger"].FindLog(root_context)
    stage_log = loggers["stage"].FindLog(root_context)
    n = min(finger.num_samples(), stage_log.num_samples())
    return np.column_stack([finger.sample_times()[:n], finger.data().T[:n],
                            stage_log.data()[0][:n]])


def _publish_run_info(lcm, scenario):
    lcm.Publish(runlog.RUN_INFO_CHANNEL, runlog.encode_run_info(scenario))
    lcm.Publish(runlog.RUN_SCENARIO_CHANNEL, runlog.encode_text(
        yaml_dump_typed(scenario)))


def _final_q_r(station, context):
    """(q_r, scored_on) at the end: the truth when known, else the
    measured poses; NaN when the station cannot say (an error left it
    unable to compute them)."""
    station_context = station.GetMyContextFromRoot(context)
    try:
        if station.has_truth:
            return (station.GetOutputPort(ports.FINGER_IN_OBJECT_TRUE).Eval(
                station_context), "true pose")
        return finger_in_object(
            station.GetOutputPort(ports.GRIPPER_POSE_MEASURED).Eval(
                station_context),
            station.GetOutputPort(ports.OBJECT_POSE_MEASURED).Eval(
                station_context)), "measured pose"
    except Exception:      # (the original error is what the run reports)
        return np.full(3, np.nan), ("true pose" if station.has_truth
                                    else "measured pose")


class RunInputError(ValueError):
    """A run refused before anything ran (the goal, the scenario): bad
    input, as opposed to an error that stopped a running run."""


#: s of station time between checks of a run's ``stop_requested``.
STOP_CHECK_PERIOD = 0.1
#: Pulse slots (poses aimed and held for a pulse) a dry run goes through
#: unless told otherwise.
DRY_RUN_POSES = 5


def run_reconfiguration(scenario, *, variation=None, lcm=None,
                        log_path=None, record: bool = False,
                        record_path: bool = False, meshcat=None,
                        html_path=None, realtime_rate: float | None = None,
                        progress=None, stop_requested=None,
                        dry_run: int | None = None) -> RunResult:
    """Runs one reconfiguration of ``scenario`` on the station it names
    until the planner is done or failed (it fails itself after
    ``planner.time_budget`` s).

    The goal and the scenario are checked first (RunInputError, a
    ValueError naming the failed condition, before anything moves).
    ``log_path``: a ``.npz`` Recording for the simulated station, a ``.lcmlog`` of the whole bus for LCM stations
    (stamped with station time on the loopback, the wall clock on
    hardware).  ``record`` keeps the Recording in the result (simulated
    plates); ``record_path`` the true path.  ``meshcat`` draws the run live;
    ``html_path`` records the drawing as a standalone HTML file (a Meshcat
    is made if none is given).  Real-time rate: ``realtime_rate``, else 1
    with a live Meshcat, else ``scenario.simulator``'s; the hardware
    station always runs at 1.  ``progress(t, stage)`` is called about every
    0.5 s of station time.  ``stop_requested()`` (e.g. a signal handler's
    flag) is asked before the start and every STOP_CHECK_PERIOD s of
    station time; a reason it returns (e.g. "SIGTERM") ends the run as
    interrupted (``RunResult.interrupted``), stopped like any other.

    An unreachable gripper pose ends the run as failed, with the reason;
    any other error or KeyboardInterrupt propagates.  In every case the
    vibration is switched off (gate; on LCM an explicit off command, and
    the relay's off status awaited and recorded), the LCM log closed and
    the .npz / HTML recorded so far written (in ``finally``).
    """
    wall = time.perf_counter()
    kind = type(scenario.station).__name__
    try:
        plate = get_plate(scenario.task.object_id)
        goal = np.asarray(scenario.task.goal, dtype=float)
        check_goal(plate, scenario.task.start, goal,
                   planner_for(scenario).validate())
        live = meshcat is not None
        if html_path is not None and meshcat is None:
            meshcat = Meshcat()
        lcm_station = kind != "SimStation"
        record = record or (log_path is not None and not lcm_station)
        built = build_run_diagram(
            scenario, variation=variation, lcm=lcm,
            path_period=(scenario.planner.update_period if record_path
                         else None),
            recording_period=RECORDING_PERIOD if record else None,
            meshcat=meshcat)
    except RunInputError:
        raise
    except ValueError as error:    # before anything ran: the input's fault
        raise RunInputError(str(error)) from error
    diagram, station, controller = built.diagram, built.station, \
        built.controller
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    context = simulator.get_mutable_context()
    if dry_run is not None:
        if int(dry_run) < 1:
            raise RunInputError(f"dry run of {dry_run} poses; give 1 or "
                                f"more")
        # Off before anything is published: even the first heartbeat.
        built.gate.switch_off(built.gate.GetMyMutableContextFromRoot(
            context))
    if realtime_rate is None:
        realtime_rate = (1.0 if live else
                         scenario.simulator.target_realtime_rate)
    if station.kind == "hardware":
        realtime_rate = 1.0
    simulator.set_target_realtime_rate(realtime_rate)
    if html_path is not None:
        start_recording(meshcat)
    recorder = None
    stopped = None          # why an error or a stop request ended the run
    interrupted = None
    started = False
    recording = None
    relay_off = None
    asked = stop_requested or (lambda: None)
    try:
        if station.lcm is not None:
            if log_path is not None:
                recorder = runlog.LcmLogRecorder(
                    station.lcm, log_path,
                    clock=time.time if station.kind == "hardware"
                    else context.get_time)
            _publish_run_info(station.lcm, scenario)
        interrupted = asked()
        if interrupted is None:
            station.prepare(context)
            try:
                simulator.Initialize()
            except RuntimeError as error:
                raise startup_error(error, station.hardware_config) \
                    from error
            started = True
        horizon = scenario.planner.time_budget + HORIZON_MARGIN
        step = min(0.5 if progress else horizon,
                   STOP_CHECK_PERIOD if stop_requested or dry_run
                   else horizon)
        while interrupted is None and context.get_time() < horizon:
            status = simulator.AdvanceTo(min(horizon,
                                             context.get_time() + step))
            if progress:
                progress(context.get_time(), int(built.stage_port.Eval(
                    controller.GetMyContextFromRoot(context))[0]))
            if status.reason() == TERMINATED:
                break
            if dry_run and planner_outcome(controller, context)[2] >= \
                    dry_run:
                break
            interrupted = asked()
        if interrupted is not None:
            stopped = (f"interrupted at t = {context.get_time():.2f} s "
                       f"({interrupted})")
    except UnreachablePoseError as error:
        stopped = f"arm: {error}"
    except KeyboardInterrupt as stop:
        stopped = (f"interrupted at t = {context.get_time():.2f} s "
                   f"({str(stop) or 'Ctrl-C'})")
        raise
    except BaseException as error:
        stopped = (f"error at t = {context.get_time():.2f} s: "
                   f"{type(error).__name__}: {error}")
        raise
    finally:
        if stopped is not None:    # pads off
            built.gate.switch_off(built.gate.GetMyMutableContextFromRoot(
                context))
        stage, reason, pulses, stages = planner_outcome(controller, context)
        finished = stage == Stage.DONE and stopped is None
        if stopped is None and stage not in (Stage.DONE, Stage.FAILED):
            reason = f"stopped in stage {stage.name.lower()}"
        reason = stopped or reason or "goal reached"
        dry = None
        if dry_run is not None:
            reached = min(pulses, int(dry_run))
            complete = stopped is None and (
                reached >= dry_run or stage == Stage.DONE)
            dry = {"poses": reached, "requested": int(dry_run),
                   "complete": complete}
            said = f"dry run: {reached} poses reached, vibration never on"
            reason = said if complete else f"{said}; then {reason}"
            finished = False
        q_r, scored_on = _final_q_r(station, context)
        error_mm, error_deg = goal_errors(q_r, goal)
        success = finished and goal_met(scenario, error_mm, error_deg)
        if finished and not success and dry is None:
            reason = (f"{reason}; but the goal is not met: "
                      f"{error_mm:.1f} mm, {error_deg:.1f} deg from it "
                      f"({scored_on}; r_error "
                      f"{scenario.planner.r_error * 1e3:g} mm, "
                      f"angle_tolerance "
                      f"{math.degrees(scenario.planner.angle_tolerance):g}"
                      f" deg)")
        rejected = station.rejected(context) if station.lcm else {}
        if station.lcm is not None:
            relay_off = _stop_lcm_station(station, built, context, started,
                                          success, reason, rejected)
        if recorder is not None:
            recorder.close()
        if meshcat is not None:    # draw the last state
            diagram.ForcedPublish(context)
        if record and station.has_truth:
            recording = recording_of(built, context, scenario, reason=reason)
            if log_path is not None and not lcm_station:
                recording.save(log_path)
        if html_path is not None:
            export_html(meshcat, html_path)
    # What went to the station (after the gate), at the end.
    vibrating = built.gate.get_output_port().Eval(
        built.gate.GetMyContextFromRoot(context))[0] > 0.5
    return RunResult(
        station=station.kind, success=success, reason=reason,
        final_error_mm=error_mm, final_error_deg=error_deg,
        scored_on=scored_on, pulses=pulses,
        sim_time_s=float(context.get_time()), stages=stages,
        vibration_off=not vibrating,
        final_finger_in_object=[float(v) for v in q_r],
        wall_time_s=time.perf_counter() - wall,
        log_path=str(log_path) if log_path is not None else None,
        path=(logged_path(built.loggers, context)
              if "finger" in built.loggers else None),
        recording=recording, all_stages_finished=finished,
        interrupted=interrupted, rejected=rejected, relay_off=relay_off,
        dry_run=dry)


def _stop_lcm_station(station, built, context, started, success, reason,
                      rejected):
    """The LCM side of every stop: an explicit vibration off and the
    relay's off status awaited (Station.stop), the final stage (the planner
    stops the run before its periodic stage message of DONE / FAILED would
    go out), what was rejected and the run's end.  Returns whether the
    relay confirmed off."""
    lcm, now = station.lcm, context.get_time()
    relay_off = station.stop(context, wait=started)
    if started:
        stage = built.stage_port.Eval(
            built.controller.GetMyContextFromRoot(context))[0]
        lcm.Publish(runlog.STAGE_CHANNEL, messages.encode_drake_signal(
            [stage], runlog.STAGE_COORDS, int(round(now * 1000))))
    lcm.Publish(runlog.RUN_REJECTED_CHANNEL,
                runlog.encode_rejected(rejected, now))
    lcm.Publish(runlog.RUN_END_CHANNEL,
                runlog.encode_run_end(success, reason, now))
    lcm.HandleSubscriptions(0)
    return relay_off

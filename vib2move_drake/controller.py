"""The PI correction and the controller diagram (planner + PI).

What the PI acts on (one scalar error per observation, chosen by the stage;
see :func:`vib2move_drake.planner.correction_error`), and why:

* CENTRE and GOAL (stages 1, 2): e = the horizontal offset, m, of the true
  pressure centre from the model's, as the last pulse's rotation beyond the
  model's prediction (at the feedforward angle) shows it.  The model puts
  the centre of mass straight above its pressure centre so the plate slides
  without turning; an offset b makes it turn by b / (r c)^2 per metre (a
  2 mm offset turns it about 60 deg over a 40 mm slide).  The integral
  learns b (a physical constant of the grip, so it stays right as the
  finger moves); the planner's gain ``pi_gain`` = 1 / h, h the centre of
  mass's height above the finger, turns it into the tilt b / h that moves
  the centre of mass over the true pressure centre.  Defaults kp = 0.3,
  ki = 0.5 per observation, integral limit 5 mm, correction limit 0.3 rad.
* ORIENTATION (stage 3): e = phi_g - phi, rad, gain 1.  Stage 3's feedback
  is the planner's: every observation the model re-plans the pulse length
  that turns the plate by the remaining angle at the largest tilt.  The
  default ki = 0.5 adds the integral of the remaining angle to the tilt:
  a plate that turns slower than the model (r c, or the hanging angle,
  off) is tilted further, which also cuts the finger's drift.  kp = 0.

The integral is updated once per observation (when ``pi_sample`` changes),
kept from stage 1 into stage 2 (the same offset) and reset on any other
stage change, clamped to ``integral_limit`` (anti-windup),
and frozen while the output is saturated at the angle range in the
direction of the error.  The output is feedforward + gain (kp e + integral),
the correction clamped to +-``correction_limit`` rad and the angle to the
planner's range [angle_min, angle_max].  The integral used for observation k holds e_0 ..
e_{k-1}.
"""

# No `from __future__ import annotations`: yaml_load_typed reads PIParams'
# field types at run time.

import copy
import dataclasses
import math

import numpy as np
from pydrake.systems.framework import (BasicVector, DiagramBuilder,
                                       EventStatus, LeafSystem)

from vib2move_drake import planner as stage_planner
from vib2move_drake import ports, precise_planner
from vib2move_drake.planner import (ANGLE_COMMAND, PI_ERROR, PI_FEEDFORWARD,
                                    PI_GAIN, PI_SAMPLE, STAGE, PlannerParams,
                                    StagePlanner)
from vib2move_drake.plates import PlateSpec
from vib2move_drake.precise_planner import PrecisePlanner, PrecisePlannerParams
from vib2move_drake.validation import check_range


@dataclasses.dataclass
class PIParams:
    """The PI's gains per stage (centre, goal, orientation), SI.

    A plain mutable dataclass (a scenario's ``controller:`` section can be
    one, filled by ``yaml_load_typed``); :class:`PIController` calls
    :meth:`validate`.  The angle range and the update period are the
    planner's (:class:`~vib2move_drake.planner.PlannerParams`), passed to
    :class:`PIController` by :func:`build_controller`.

    Attributes:
        kp, ki: per unit of error (m in stages 1-2, rad in stage 3), ki per
            observation; each in [0, 10].
        correction_limit: bound on gain (kp e + integral), rad.
        integral_limit: bound on the integral, in the error's unit (m, m,
            rad).
    """
    kp: list[float] = dataclasses.field(
        default_factory=lambda: [0.3, 0.3, 0.0])
    ki: list[float] = dataclasses.field(
        default_factory=lambda: [0.5, 0.5, 0.5])
    correction_limit: list[float] = dataclasses.field(
        default_factory=lambda: [0.3, 0.3, math.radians(30.0)])
    integral_limit: list[float] = dataclasses.field(
        default_factory=lambda: [0.005, 0.005, math.radians(30.0)])

    def validate(self) -> "PIParams":
        """Returns self; ValueError naming the first field (and index) with
        a wrong count or a value out of [0, 10]."""
        for name in ("kp", "ki", "correction_limit", "integral_limit"):
            value = getattr(self, name)
            try:
                values = [float(v) for v in value]
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be 3 numbers (one per "
                                 f"stage), got {value!r}") from None
            if len(values) != 3:
                raise ValueError(f"{name} must have 3 values (one per "
                                 f"stage), got {value!r}")
            for i, v in enumerate(values):
                check_range(f"{name}[{i}]", v, 0.0, 10.0)
        return self

    def without_integral(self) -> "PIParams":
        """A copy with ki = 0 (proportional only)."""
        return dataclasses.replace(copy.deepcopy(self), ki=[0.0, 0.0, 0.0])


def check_angle_range(angle_min: float, angle_max: float):
    """Returns (angle_min, angle_max) as floats; ValueError unless
    -pi <= angle_min < angle_max <= pi (rad)."""
    low = check_range("angle_min", angle_min, -math.pi, math.pi, "rad")
    high = check_range("angle_max", angle_max, -math.pi, math.pi, "rad")
    if not low < high:
        raise ValueError(f"angle_min {low:g} rad must be below angle_max "
                         f"{high:g} rad")
    return low, high


def pi_output(error: float, feedforward: float, integral: float,
              stage: int, params: PIParams, angle_range,
              gain: float = 1.0) -> float:
    """The commanded gripper angle, rad: feedforward + gain (kp e +
    integral), the correction clamped to the correction limit and the angle
    to ``angle_range`` = (angle_min, angle_max), rad (stages other than 1-3:
    the clamped feedforward)."""
    low, high = angle_range
    if not 1 <= stage <= 3:
        return min(max(feedforward, low), high)
    i = stage - 1
    limit = params.correction_limit[i]
    correction = min(max(gain * (params.kp[i] * error + integral), -limit),
                     limit)
    return min(max(feedforward + correction, low), high)


def pi_integrate(error: float, feedforward: float, integral: float,
                 stage: int, params: PIParams, angle_range,
                 gain: float = 1.0) -> float:
    """The integral after one observation with ``error``, with anti-windup:
    clamped to the integral limit, and not grown while the output sits at
    the end of ``angle_range`` = (angle_min, angle_max), rad, in the
    direction the error pushes it."""
    if not 1 <= stage <= 3:
        return 0.0
    low, high = angle_range
    i = stage - 1
    limit = params.integral_limit[i]
    new = min(max(integral + params.ki[i] * error, -limit), limit)
    raw = feedforward + gain * (params.kp[i] * error + new)
    push = gain * error
    if (raw > high and push > 0) or (raw < low and push < 0):
        return integral
    return new


def carries_integral(last_stage: int, stage: int) -> bool:
    """True when the integral of ``last_stage`` carries into ``stage``: the
    same stage, or stage 1 into stage 2 (both learn the same pressure-centre
    offset, m); every other change resets it."""
    return last_stage == stage or (last_stage, stage) == (1, 2)


class PIController(LeafSystem):
    """PI correction of the planner's gripper angle.

    Input ports: pi_error (1, m or rad), pi_feedforward (1, rad), pi_sample
    (1, observation count), stage (1), pi_gain (1, rad per unit error; left
    unconnected it must be fixed, build_controller connects it).  Output
    port: angle_command (1, rad).
    Discrete state: (integral rad, last sample, last stage); a periodic
    discrete update every ``update_period`` s integrates once per new
    sample; a stage change resets it except stage 1 into 2
    (:func:`carries_integral`).  The output is clamped to [angle_min,
    angle_max], rad (the planner's range).  See the module docstring for
    the error and the gains.
    """

    def __init__(self, params: PIParams, *, angle_min: float,
                 angle_max: float, update_period: float):
        super().__init__()
        self._params = params.validate()
        self._angle_range = check_angle_range(angle_min, angle_max)
        update_period = check_range("update_period", update_period, 1e-4,
                                    1.0, "s")
        self._error = self.DeclareVectorInputPort(PI_ERROR, 1)
        self._ff = self.DeclareVectorInputPort(PI_FEEDFORWARD, 1)
        self._sample = self.DeclareVectorInputPort(PI_SAMPLE, 1)
        self._stage = self.DeclareVectorInputPort(STAGE, 1)
        self._gain = self.DeclareVectorInputPort(PI_GAIN, 1)
        self._state = self.DeclareDiscreteState(np.array([0.0, 0.0, 0.0]))
        self.DeclareVectorOutputPort(
            ANGLE_COMMAND, 1, self._calc_angle,
            prerequisites_of_calc={
                self._error.ticket(), self._ff.ticket(),
                self._stage.ticket(), self._gain.ticket(),
                self.discrete_state_ticket(self._state)})
        self.DeclarePeriodicDiscreteUpdateEvent(
            update_period, 0.0, self._update)

    @property
    def params(self) -> PIParams:
        return self._params

    @property
    def angle_range(self) -> tuple:
        """(angle_min, angle_max), rad."""
        return self._angle_range

    def integral(self, context) -> float:
        """The integral term, rad."""
        return float(context.get_discrete_state(self._state).GetAtIndex(0))

    def _integral_now(self, context, stage):
        integral, _, last_stage = context.get_discrete_state(
            self._state).value()
        return integral if carries_integral(int(last_stage), stage) else 0.0

    def _calc_angle(self, context, output: BasicVector):
        stage = int(self._stage.Eval(context)[0])
        output.SetAtIndex(0, pi_output(
            float(self._error.Eval(context)[0]),
            float(self._ff.Eval(context)[0]),
            self._integral_now(context, stage), stage, self._params,
            self._angle_range, float(self._gain.Eval(context)[0])))

    def _update(self, context, discrete_state):
        sample = self._sample.Eval(context)[0]
        _, last_sample, _ = context.get_discrete_state(self._state).value()
        if sample == last_sample:
            return EventStatus.DidNothing()
        stage = int(self._stage.Eval(context)[0])
        integral = pi_integrate(
            float(self._error.Eval(context)[0]),
            float(self._ff.Eval(context)[0]),
            self._integral_now(context, stage), stage, self._params,
            self._angle_range, float(self._gain.Eval(context)[0]))
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            [integral, sample, stage])
        return EventStatus.Succeeded()


def check_goal(plate: PlateSpec, start, goal, planner_params):
    """Refuses, before anything moves, a reconfiguration the planner that
    ``planner_params`` selects cannot do: the paper's
    (vib2move_drake.planner.check_goal) or the precise planner's
    (vib2move_drake.precise_planner.check_goal).  ValueError naming the
    condition."""
    if isinstance(planner_params, PrecisePlannerParams):
        return precise_planner.check_goal(plate, start, goal,
                                          planner_params)
    return stage_planner.check_goal(plate, start, goal, planner_params)


#: Controller inputs (station outputs) and outputs (station inputs).
CONTROLLER_INPUTS = (ports.GRIPPER_POSE_MEASURED, ports.OBJECT_POSE_MEASURED,
                     ports.OBJECT_POSE_AGE, ports.VIBRATION_STATE)
CONTROLLER_OUTPUTS = (ports.GRIPPER_POSE_COMMAND, ports.VIBRATION_COMMAND)


def build_controller(plate: PlateSpec, goal,
                     planner_params: PlannerParams | None = None,
                     pi_params: PIParams | None = None):
    """The controller Diagram for the planner config's type: the precise
    planner (:class:`~vib2move_drake.precise_planner.PrecisePlannerParams`,
    the default; ``pi_params`` unused) alone, or the paper's StagePlanner +
    PIController (a plain :class:`PlannerParams`).

    ``goal`` is the relative pose q_g (m, m, rad); ``None`` parameters are
    the defaults.  The PI gets the planner's angle range and update period.
    Inputs and outputs are exported under the station's port names
    (vib2move_drake.ports), plus the output ``stage``; connect it with
    :func:`vib2move_drake.station.connect_by_port_name`.  The planner ends
    a simulation when the run is over (see :class:`StagePlanner`).
    """
    planner_params = (PrecisePlannerParams() if planner_params is None
                      else planner_params)
    builder = DiagramBuilder()
    if isinstance(planner_params, PrecisePlannerParams):
        planner = builder.AddNamedSystem(
            "planner", PrecisePlanner(plate, goal, planner_params))
    else:
        pi_params = PIParams() if pi_params is None else pi_params
        planner = builder.AddNamedSystem(
            "planner", StagePlanner(plate, goal, planner_params))
        pi = builder.AddNamedSystem("pi", PIController(
            pi_params, angle_min=planner_params.angle_min,
            angle_max=planner_params.angle_max,
            update_period=planner_params.update_period))
        for name in (PI_ERROR, PI_FEEDFORWARD, PI_SAMPLE, STAGE, PI_GAIN):
            builder.Connect(planner.GetOutputPort(name),
                            pi.GetInputPort(name))
        builder.Connect(pi.GetOutputPort(ANGLE_COMMAND),
                        planner.GetInputPort(ANGLE_COMMAND))
    for name in CONTROLLER_INPUTS:
        builder.ExportInput(planner.GetInputPort(name), name)
    for name in CONTROLLER_OUTPUTS + (STAGE,):
        builder.ExportOutput(planner.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("controller")
    return diagram

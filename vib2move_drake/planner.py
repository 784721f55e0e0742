"""The paper's three-stage planner (Algorithm 1) as a Drake LeafSystem.

Stages: CENTRE (move the finger to the plate's centre of mass), GOAL (move
it to the goal point), ORIENTATION (turn the plate to the goal's relative
angle), then DONE; or FAILED with a reason.  Every step is the paper's three
primitives: turn the gripper with the plate stuck (vibration off), hold still
and vibrate one pulse, then settle and observe the plate on the camera.

Frames and symbols as in ``docs/model.md``: ``q_e`` gripper contact centre in P,
``q_o`` plate centre of mass in P, ``q_r = (x, y, phi)`` the finger in the
plate frame, the goal ``q_g`` a relative pose.  The gripper turns about the
contact centre, so turning changes theta_e and leaves q_r unchanged.

While vibrating, the plate slides down under gravity, so the finger moves
*up* (in P) across the plate.  Hence stage 1 turns so the centre of mass is
straight above the pressure centre C (the finger then moves straight to it),
stage 2 so the goal point is straight above C, and stage 3 tilts the gripper
away from the angle at which the plate hangs (centre of mass straight below
C) so gravity's lever arm swings the plate towards the goal angle.

The logic is in plain functions (testable without a Simulator); the
:class:`StagePlanner` system keeps its mode machine in abstract state,
changed by a periodic unrestricted update event.  When the run ends (DONE
or FAILED) that event requests termination, so ``Simulator.AdvanceTo``
returns early with the planner's message.
"""

# No `from __future__ import annotations`: yaml_load_typed reads
# PlannerParams' field types at run time.

import dataclasses
import enum
import functools
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from vib2move_drake import limit_surface, ports
from vib2move_drake.limit_surface import LimitSurfaceParams
from vib2move_drake.plates import PlateSpec
from vib2move_drake.se2 import point_in_frame, wrap_angle
from vib2move_drake.validation import check_range


class Stage(enum.IntEnum):
    """The planner's stage (its numeric value is the ``stage`` output)."""
    CENTRE = 1
    GOAL = 2
    ORIENTATION = 3
    DONE = 4
    FAILED = 5


class Phase(str, enum.Enum):
    """Where the planner is within one step of a stage (a string, so it
    compares equal to its value, e.g. ``Phase.PULSE == "pulse"``).

    The primitives of a step run in this order: OBSERVE, AIM, TURN, PULSE,
    SETTLE, then OBSERVE again; STOPPED once the run has ended.
    """
    #: Wait for a plate pose taken after the plate settled, then decide: the
    #: stage transitions, the failure checks, the feedforward angle and the
    #: PI's error for this observation.
    OBSERVE = "observe"
    #: Read the PI's corrected angle (one update after OBSERVE, so the PI
    #: has seen the new error) and size the next pulse.
    AIM = "aim"
    #: Turn the gripper to that angle, vibration off (the plate is stuck);
    #: wait there while the plate pose is stale.
    TURN = "turn"
    #: Vibrate for the pulse's length (cut short when the pose goes stale).
    PULSE = "pulse"
    #: Vibration off; wait ``settle_time`` after the pads stop.
    SETTLE = "settle"
    #: The run has ended (stage DONE or FAILED): vibration off, the gripper
    #: held, nothing more happens.
    STOPPED = "stopped"

    def __str__(self):
        return self.value


#: Names of the controller-side ports the planner adds (not station ports).
STAGE = "stage"
PI_ERROR = "pi_error"
PI_FEEDFORWARD = "pi_feedforward"
PI_SAMPLE = "pi_sample"
PI_GAIN = "pi_gain"
ANGLE_COMMAND = "angle_command"


@dataclasses.dataclass
class BasePlannerParams:
    """The planner's settings (SI: m, rad, s): every field of the paper's
    :class:`PlannerParams`; the precise planner's
    :class:`~vib2move_drake.precise_planner.PrecisePlannerParams` extends
    them.  (Two sibling classes, not one subclassing the other, so a
    scenario's ``planner: !PlannerParams`` tag can choose between them.)

    A plain mutable dataclass (a scenario's ``planner:`` section is one,
    filled by ``yaml_load_typed``); :class:`StagePlanner` calls
    :meth:`validate`, call it yourself after changing a value elsewhere.

    Attributes:
        model: the limit-surface model the planner believes in; its
            ``pressure_centre`` is the planner's estimate of C in E (the
            paper: the pad's geometric centre, [0, 0]).
        r_error: stages 1 and 2 end when the finger is this close to the
            centre of mass / goal point, m (paper: 5 mm).
        angle_tolerance: stage 3 ends when |phi_g - phi| is below this, rad.
        pulse_duration: one vibration pulse, s.
        settle_time: wait after a pulse before observing, s.
        angle_min, angle_max: the gripper's angle range, rad (paper:
            [-1.2, 1.5]); the PI clamps its output to the same range.
        angle_margin: the goal check wants the plan's angles this far
            inside the range, rad, leaving room for the closed loop.
        max_tilt: stage 3's largest tilt away from the hanging angle, rad.
        turn_rate: the gripper's turning rate, rad/s (the wait for a turn is
            bounded by |angle| / turn_rate plus ``turn_timeout``).
        turn_tolerance: a turn is done within this, rad.
        turn_timeout: extra time a turn may take before the run fails, s.
        staleness_limit: never vibrate on a plate pose older than this, s.
        stale_timeout: fail when the pose has been stale this long, s.
        max_stage_pulses: fail when a stage has used this many pulses.
        time_budget: fail after this much time, s.
        slide_speed_estimate: the planner's estimate of the sliding speed
            while vibrating, m/s (scales the stage 1-2 correction error).
        lost_margin: fail when the measured pad overhangs the plate's edge
            by more than this, m.
        goal_lookahead: stage 2 aims this far ahead along the ray from the
            centre of mass to the goal, m (:func:`goal_target`).
        update_period: the planner's update period, s (also the PI's).
        approach_tolerance: stage 2 ends this close to its aim point, m, or
            after one landing pulse (shortened to the remaining distance)
            started within ``r_error`` of it.
        min_pulse: the shortest pulse the planner commands, s.
        max_turn_pulse: stage 3's longest pulse, s (its pulse is as long as
            the model needs to turn the plate by the remaining angle).
        plan_step: the time step of the planner's model rollouts, s.
        max_touchups: after stage 3, while the finger is more than
            ``r_error`` from the goal point, stages 2 and 3 run again at most
            this many times.
        compensate_drift: stage 2 aims at the point from which the model's
            stage 3 ends at the goal point (:func:`stage2_target`).
        pass_margin: stage 2 also ends when the finger, having come within
            ``pass_radius_factor * r_error`` of its aim point, is this much
            farther from it than at its closest (it has passed it), m.
        pass_radius_factor: see ``pass_margin``: the closest approach must
            have been within this many ``r_error`` of the aim point.
        reaim_angle: stage 2 recomputes its aim point (:func:`stage2_target`)
            when the relative angle phi has changed by more than this since
            the aim point was computed, rad.
        min_tilt_room: stage 3 fails when the angle range leaves less than
            this to tilt the gripper from the hanging angle towards phi_g,
            rad.
        tilt_range_margin: stage 3 tilts at most to this short of the angle
            range's ends, rad (:func:`orientation_angle`).
        min_gain_height: the stage 1-2 correction gain
            (:func:`correction_gain`) is 0 while the centre of mass is less
            than this above or below the finger, m (no lever to act on).
        gain_height_floor: that gain's height h is counted as at least this,
            m (bounds the gain 1 / h).
        turn_probe_steps: the number of model steps of
            :func:`predicted_turn`'s one-pulse rollout.
        clamped_progress_fraction: when stage 1's angle lies beyond the
            range, it goes on at the range's end only if the model's pulse
            there brings the finger closer to the centre of mass by at least
            this fraction of a nominal slide (``slide_speed_estimate *
            pulse_duration``); else the run fails.
        drift_angle_fraction: the model's stage 3 in :func:`stage2_target`
            (:func:`predict_orientation_stage`) stops when |phi_g - phi| is
            below this fraction of ``angle_tolerance``.
        drift_max_pulses: ... or after this many pulses.
        drift_iterations: fixed-point iterations of :func:`stage2_target`.
        drift_max_compensation: the longest shift of stage 2's aim point
            from the goal point that :func:`stage2_target` makes, m.
    """
    model: LimitSurfaceParams = dataclasses.field(
        default_factory=LimitSurfaceParams)
    r_error: float = 0.005
    angle_tolerance: float = math.radians(2.0)
    pulse_duration: float = 0.1
    settle_time: float = 0.1
    angle_min: float = -1.2
    angle_max: float = 1.5
    angle_margin: float = math.radians(10.0)
    max_tilt: float = math.radians(30.0)
    turn_rate: float = 1.0
    turn_tolerance: float = 1e-3
    turn_timeout: float = 1.0
    staleness_limit: float = 0.25
    stale_timeout: float = 2.0
    max_stage_pulses: int = 80
    time_budget: float = 120.0
    slide_speed_estimate: float = 0.02
    lost_margin: float = 0.0075
    goal_lookahead: float = 0.01
    update_period: float = 0.01
    approach_tolerance: float = 0.002
    min_pulse: float = 0.02
    max_turn_pulse: float = 0.3
    plan_step: float = 0.01
    max_touchups: int = 0
    compensate_drift: bool = False
    pass_margin: float = 0.0015
    pass_radius_factor: float = 2.0
    reaim_angle: float = math.radians(2.0)
    min_tilt_room: float = math.radians(1.0)
    tilt_range_margin: float = 0.01
    min_gain_height: float = 0.005
    gain_height_floor: float = 0.01
    turn_probe_steps: int = 8
    clamped_progress_fraction: float = 0.25
    drift_angle_fraction: float = 0.25
    drift_max_pulses: int = 30
    drift_iterations: int = 3
    drift_max_compensation: float = 0.015

    def validate(self) -> "BasePlannerParams":
        """Returns self; ValueError naming the first field out of its range
        (the model's fields included)."""
        if not isinstance(self.model, LimitSurfaceParams):
            raise ValueError(f"model must be a LimitSurfaceParams, got "
                             f"{self.model!r}")
        self.model.validate()
        check_range("r_error", self.r_error, 1e-4, 0.05, "m")
        check_range("angle_tolerance", self.angle_tolerance, 1e-4, 0.5,
                    "rad")
        check_range("pulse_duration", self.pulse_duration, 1e-3, 5.0, "s")
        check_range("settle_time", self.settle_time, 0.0, 5.0, "s")
        check_range("angle_min", self.angle_min, -math.pi, 0.0, "rad")
        check_range("angle_max", self.angle_max, 0.0, math.pi, "rad")
        check_range("max_tilt", self.max_tilt, 1e-3, 1.2, "rad")
        check_range("angle_margin", self.angle_margin, 0.0,
                    0.25 * (self.angle_max - self.angle_min), "rad")
        check_range("turn_rate", self.turn_rate, 1e-3, 20.0, "rad/s")
        check_range("turn_tolerance", self.turn_tolerance, 1e-6, 0.1, "rad")
        check_range("turn_timeout", self.turn_timeout, 0.0, 100.0, "s")
        check_range("staleness_limit", self.staleness_limit, 1e-3, 10.0,
                    "s")
        check_range("stale_timeout", self.stale_timeout, 0.0, 1e3, "s")
        _check_int("max_stage_pulses", self.max_stage_pulses, 1, 10000)
        check_range("time_budget", self.time_budget, 0.1, 1e5, "s")
        check_range("slide_speed_estimate", self.slide_speed_estimate, 1e-5,
                    1.0, "m/s")
        check_range("lost_margin", self.lost_margin, 0.0, 0.1, "m")
        check_range("goal_lookahead", self.goal_lookahead, 0.0, 0.2, "m")
        check_range("update_period", self.update_period, 1e-4, 1.0, "s")
        check_range("approach_tolerance", self.approach_tolerance, 1e-4,
                    self.r_error, "m")
        check_range("min_pulse", self.min_pulse, 1e-3, self.pulse_duration,
                    "s")
        check_range("max_turn_pulse", self.max_turn_pulse, self.min_pulse,
                    5.0, "s")
        check_range("plan_step", self.plan_step, 1e-4, self.min_pulse, "s")
        _check_int("max_touchups", self.max_touchups, 0, 100)
        check_range("pass_margin", self.pass_margin, 0.0, 0.05, "m")
        check_range("pass_radius_factor", self.pass_radius_factor, 1.0, 10.0)
        check_range("reaim_angle", self.reaim_angle, 0.0, 0.5, "rad")
        check_range("min_tilt_room", self.min_tilt_room, 0.0, self.max_tilt,
                    "rad")
        check_range("tilt_range_margin", self.tilt_range_margin, 0.0,
                    0.25 * (self.angle_max - self.angle_min), "rad")
        check_range("min_gain_height", self.min_gain_height, 0.0, 0.05, "m")
        check_range("gain_height_floor", self.gain_height_floor,
                    max(self.min_gain_height, 1e-4), 0.1, "m")
        _check_int("turn_probe_steps", self.turn_probe_steps, 1, 1000)
        check_range("clamped_progress_fraction",
                    self.clamped_progress_fraction, 0.0, 1.0)
        check_range("drift_angle_fraction", self.drift_angle_fraction, 0.01,
                    1.0)
        _check_int("drift_max_pulses", self.drift_max_pulses, 1, 1000)
        _check_int("drift_iterations", self.drift_iterations, 1, 50)
        check_range("drift_max_compensation", self.drift_max_compensation,
                    0.0, 0.1, "m")
        return self


@dataclasses.dataclass
class PlannerParams(BasePlannerParams):
    """The paper's planner (:class:`StagePlanner` with the PI): the fields
    and defaults of :class:`BasePlannerParams`."""


def _check_int(name: str, value, low: int, high: int) -> int:
    """check_range for a count: also refuses a non-integer value."""
    check_range(name, value, low, high)
    if isinstance(value, bool) or int(value) != value:
        raise ValueError(f"{name} must be a whole number in [{low}, {high}], "
                         f"got {value!r}")
    return int(value)


def aim_above(q_r, target, pressure_centre=(0.0, 0.0)) -> float:
    """The gripper angle, rad, that puts the plate-frame point ``target``
    (x, y), m, straight above the pressure centre C (m, in E).

    Vibrating there moves the finger straight towards ``target``.
    """
    px, py = point_in_frame(q_r, target)          # q_r = X_OE
    return float(wrap_angle(0.5 * math.pi - math.atan2(
        py - pressure_centre[1], px - pressure_centre[0])))


def hang_angle(q_r, pressure_centre=(0.0, 0.0)) -> float:
    """The gripper angle, rad, at which the plate hangs still: its centre of
    mass straight below the pressure centre C (m, in E)."""
    px, py = point_in_frame(q_r, (0.0, 0.0))
    return float(wrap_angle(-0.5 * math.pi - math.atan2(
        py - pressure_centre[1], px - pressure_centre[0])))


def stage_error(stage: Stage, q_r, goal) -> float:
    """How far stage ``stage`` is from its end: the finger's distance, m, to
    the centre of mass (CENTRE) or the goal point (GOAL); |phi_g - phi|, rad
    (ORIENTATION); 0 otherwise."""
    q_r = np.asarray(q_r, dtype=float)
    if stage == Stage.CENTRE:
        return float(math.hypot(q_r[0], q_r[1]))
    if stage == Stage.GOAL:
        return float(math.hypot(q_r[0] - goal[0], q_r[1] - goal[1]))
    if stage == Stage.ORIENTATION:
        return float(abs(wrap_angle(goal[2] - q_r[2])))
    return 0.0


def stage_reached(stage: Stage, q_r, goal, params: PlannerParams) -> bool:
    """True when ``stage``'s end condition holds at ``q_r``."""
    tolerance = (params.angle_tolerance if stage == Stage.ORIENTATION
                 else params.r_error)
    return stage_error(stage, q_r, goal) < tolerance


def correction_error(stage: Stage, q_before, q_after, q_e, goal,
                     params: PlannerParams, predicted=None) -> float:
    """The error the PI correction acts on for ``stage``: rad (ORIENTATION)
    or m (CENTRE, GOAL); multiply by :func:`correction_gain` for a tilt.

    ``q_before`` and ``q_after`` are the measured q_r before and after the
    last pulse (``q_before`` None: no pulse yet in this stage), ``q_e`` the
    measured gripper pose (m, m, rad), ``predicted`` the q_r the planner's
    model predicted for that pulse at the *feedforward* angle (None: no
    rotation predicted).

    ORIENTATION: phi_g - phi, rad (the default gains leave stage 3 to the
    model, whose pulse is re-planned on every observation).

    CENTRE / GOAL: the horizontal offset b, m, of the true pressure centre
    from the model's that the last pulse's rotation shows: if the plate
    turned by dphi more than the model said for a slide of s, the centre of
    mass sat b = (r c)^2 dphi / s beside where the model put it (limit
    surface, small offsets).  Measured against the feedforward's
    prediction, it is what the correction has not yet cancelled, so the
    integral converges to the true offset.
    """
    if stage == Stage.ORIENTATION:
        return float(wrap_angle(goal[2] - q_after[2]))
    if stage not in (Stage.CENTRE, Stage.GOAL) or q_before is None:
        return 0.0
    reference = q_before if predicted is None else predicted
    dphi = float(wrap_angle(q_after[2] - reference[2]))
    slide = params.slide_speed_estimate * params.pulse_duration
    return params.model.torsion_radius ** 2 * dphi / slide


def correction_gain(stage: Stage, q_r, q_e, params: PlannerParams
                    ) -> float:
    """The PI's gain from its error to a gripper tilt: 1 for ORIENTATION;
    for CENTRE / GOAL 1 / h rad per m, h the centre of mass's height above
    the finger in P (turning the gripper by b / h moves the centre of mass
    sideways by b), 0 while |h| < ``min_gain_height``, h counted as at least
    ``gain_height_floor`` (``params``)."""
    if stage == Stage.ORIENTATION:
        return 1.0
    if stage not in (Stage.CENTRE, Stage.GOAL):
        return 0.0
    q_o = limit_surface.object_pose(q_e, q_r)
    height = float(q_o[1] - q_e[1])
    if abs(height) < params.min_gain_height:
        return 0.0
    return 1.0 / math.copysign(max(abs(height), params.gain_height_floor),
                               height)


def predicted_turn(q_r, theta_e, params: PlannerParams) -> float:
    """The relative-angle change, rad, that the planner's model predicts for
    one pulse (a slide of ``slide_speed_estimate * pulse_duration`` m in
    ``turn_probe_steps`` steps) at gripper angle ``theta_e``."""
    steps = params.turn_probe_steps
    slide = params.slide_speed_estimate * params.pulse_duration
    end = limit_surface.predict_path_floats(q_r, theta_e, params.model,
                                            slide / steps, steps)[-1]
    return float(wrap_angle(end[2] - float(q_r[2])))


def _tilt_room(hang: float, sign: float, params: PlannerParams) -> float:
    """How far, rad, the gripper can tilt from the hanging angle ``hang``
    towards ``sign`` inside the angle range, ``tilt_range_margin`` short of
    its ends (may be negative)."""
    margin = params.tilt_range_margin
    if sign > 0:
        return params.angle_max - margin - hang
    return hang - (params.angle_min + margin)


def orientation_angle(q_r, goal_phi: float, params: PlannerParams) -> float:
    """Stage 3's gripper angle, rad: the hanging angle tilted towards phi_g
    by ``max_tilt`` (less where the angle range ends first).

    Why the largest tilt: while the plate swings it turns about its
    instantaneous centre, (r c)^2 / d from C with d = L sin(tilt) the lever
    arm's horizontal part (L the finger's distance from the centre of mass),
    so the finger moves by (r c)^2 / d per radian turned; near the hanging
    angle (small tilt) the plate mostly slides and the finger runs off the
    goal point.  The amount turned is set by the pulse length instead
    (:func:`orientation_pulse`).
    """
    hang = hang_angle(q_r, params.model.pressure_centre)
    error = float(wrap_angle(goal_phi - q_r[2]))
    if abs(error) < 1e-9:
        return hang
    sign = 1.0 if error > 0 else -1.0
    tilt = min(params.max_tilt, max(_tilt_room(hang, sign, params), 0.0))
    return hang + sign * tilt


def _rollout_floats(q_r, theta_e: float, params: PlannerParams,
                    duration: float):
    """:func:`rollout` as a list of (x, y, phi) float tuples."""
    return limit_surface.predict_path_floats(
        q_r, theta_e, params.model,
        params.slide_speed_estimate * params.plan_step,
        max(int(round(duration / params.plan_step)), 0))


def rollout(q_r, theta_e: float, params: PlannerParams, duration: float
            ) -> np.ndarray:
    """The planner's model of one pulse of ``duration`` s at gripper angle
    ``theta_e``: q_r after each ``plan_step`` (steps of
    ``slide_speed_estimate * plan_step`` m), shape (k + 1, 3), row 0 the
    start q_r."""
    return np.array(_rollout_floats(q_r, theta_e, params, duration))


def orientation_pulse(q_r, theta_e: float, goal_phi: float,
                      params: PlannerParams) -> float:
    """Stage 3's pulse length, s: the time in which the model turns the
    plate by phi_g - phi at gripper angle ``theta_e``, in [min_pulse,
    max_turn_pulse] (min_pulse if the model turns it the wrong way)."""
    phi = float(q_r[2])
    error = wrap_angle(goal_phi - phi)
    sign = math.copysign(1.0, error)
    turned = [wrap_angle(q[2] - phi) * sign for q in _rollout_floats(
        q_r, theta_e, params, params.max_turn_pulse)]
    need = abs(error)
    for k in range(1, len(turned)):
        if turned[k] >= need:
            before = turned[k - 1]
            frac = (need - before) / max(turned[k] - before, 1e-12)
            duration = (k - 1 + frac) * params.plan_step
            return min(max(duration, params.min_pulse),
                       params.max_turn_pulse)
    if turned[-1] <= 0.0:
        return params.min_pulse
    return params.max_turn_pulse


def predict_orientation_stage(q_r, goal_phi: float, params: PlannerParams):
    """The model's stage 3 from q_r: pulses of :func:`orientation_angle` and
    :func:`orientation_pulse` until |phi_g - phi| is below
    ``drift_angle_fraction`` of the angle tolerance, at most
    ``drift_max_pulses``.  Returns the final q_r (m, m, rad), shape (3,)."""
    q = tuple(float(v) for v in q_r)
    for _ in range(params.drift_max_pulses):
        if abs(wrap_angle(goal_phi - q[2])) < params.drift_angle_fraction * \
                params.angle_tolerance:
            break
        theta = orientation_angle(q, goal_phi, params)
        q = _rollout_floats(q, theta, params,
                            orientation_pulse(q, theta, goal_phi, params))[-1]
    return np.array(q)


def stage2_target(phi: float, goal, plate: PlateSpec | None,
                  params: PlannerParams):
    """Stage 2's aim point (x, y), m, in the plate: the point from which the
    model's stage 3 (:func:`predict_orientation_stage`), starting at the
    relative angle ``phi``, ends at the goal point.

    Stage 3 turns the plate about a point near the pad, so the finger
    drifts by about (r c)^2 / d per radian; aiming stage 2 short of the goal
    by that drift lets stage 3 carry the finger onto it.  A fixed-point
    iteration (``drift_iterations``); the aim stays with the pad on
    ``plate`` (the correction, at most ``drift_max_compensation``, is
    shortened when it would not).  The goal point itself when
    ``compensate_drift`` is off or no turn is needed.
    """
    gx, gy, gphi = (float(v) for v in goal)
    if not params.compensate_drift or abs(float(wrap_angle(gphi - phi))) < \
            params.angle_tolerance:
        return gx, gy
    tx, ty = gx, gy
    for _ in range(params.drift_iterations):
        end = predict_orientation_stage((tx, ty, phi), gphi, params)
        tx, ty = tx + gx - float(end[0]), ty + gy - float(end[1])
    # Keep the aim where stage 3 can turn the plate (a lever arm, so the
    # hanging angle is well defined) and the pad on the plate; shorten the
    # correction (at most ``drift_max_compensation``) when it would not.
    lever = min_lever_arm(params)
    scale = min(1.0, params.drift_max_compensation / max(math.hypot(tx - gx, ty - gy),
                                            1e-12))
    while scale > 0.0:
        px, py = gx + scale * (tx - gx), gy + scale * (ty - gy)
        if math.hypot(px, py) >= lever and (plate is None or plate.pad_margin(
                (px, py, 0.0), params.model.pad_radius) >= 0.0):
            break
        scale -= 0.125
    scale = max(scale, 0.0)
    tx, ty = gx + scale * (tx - gx), gy + scale * (ty - gy)
    return tx, ty


def feedforward_angle(stage: Stage, q_r, goal, params: PlannerParams,
                      target=None) -> float:
    """The planner's gripper angle for ``stage`` at ``q_r``, before the PI
    correction, rad (see the module docstring and
    :func:`orientation_angle`).  ``target``: stage 2's aim point (x, y), m
    (default the goal point; see :func:`stage2_target`)."""
    centre = params.model.pressure_centre
    if stage == Stage.CENTRE:
        return aim_above(q_r, (0.0, 0.0), centre)
    if stage == Stage.GOAL:
        aim = goal if target is None else (target[0], target[1])
        return aim_above(q_r, goal_target(q_r, aim, params), centre)
    return orientation_angle(q_r, goal[2], params)


def goal_target(q_r, goal, params: PlannerParams):
    """Stage 2's aim point (x, y), m, in the plate: on the ray from the
    centre of mass to the goal point, ``goal_lookahead`` beyond the finger's
    projection on it (the goal itself at the end).

    Why not the goal itself: while vibrating the plate turns by d / (r c)^2
    per metre of slide, d the centre of mass's horizontal offset from the
    finger; aiming at the goal keeps d at the centre of mass's distance from
    the finger-goal line (up to r_error after stage 1) all the way, and the
    plate turns by up to radians.  Joining the ray near the centre of mass,
    where turning the finger's bearing costs little rotation, and then
    sliding along it (d = 0) keeps the plate's angle.
    """
    gx, gy = float(goal[0]), float(goal[1])
    length = math.hypot(gx, gy)
    if length < 1e-9:
        return gx, gy
    ux, uy = gx / length, gy / length
    along = max(float(q_r[0]) * ux + float(q_r[1]) * uy, 0.0)
    reach = min(along + params.goal_lookahead, length)
    return reach * ux, reach * uy


# --- Goal checks -------------------------------------------------------------

def min_lever_arm(params: PlannerParams) -> float:
    """The smallest distance, m, of the finger from the centre of mass at
    which a ``max_tilt`` tilt pivots the plate under the pad (its
    instantaneous centre of rotation within the pad radius of C).

    Cached on the values it depends on (the model's and ``max_tilt``), so a
    changed ``params`` gets its own answer.
    """
    m = params.model
    cx, cy = m.pressure_centre
    return _min_lever_arm((float(m.pad_radius), float(m.c), float(m.a1),
                           float(m.a2), float(cx), float(cy),
                           bool(m.modified), float(m.norm_length),
                           float(params.max_tilt)))


@functools.lru_cache(maxsize=64)
def _min_lever_arm(key: tuple) -> float:
    """min_lever_arm for ``key`` = (pad_radius, c, a1, a2, pressure centre
    x, y, modified, norm_length, max_tilt)."""
    pad_radius, c, a1, a2, cx, cy, modified, norm_length, max_tilt = key
    model = LimitSurfaceParams(pad_radius=pad_radius, c=c, a1=a1, a2=a2,
                               pressure_centre=[cx, cy], modified=modified,
                               norm_length=norm_length)
    lo, hi = 1e-4, 0.5
    for _ in range(50):                  # bisection on is_near_rotation
        mid = 0.5 * (lo + hi)
        q = np.array([0.0, mid, 0.0])
        theta = hang_angle(q, model.pressure_centre) + max_tilt
        if limit_surface.is_near_rotation(q, theta, model):
            hi = mid
        else:
            lo = mid
    return hi


def check_poses_on_plate(plate: PlateSpec, start, goal, pad: float):
    """``start`` and ``goal`` (relative poses q_r, m, m, rad) as arrays;
    ValueError naming the pose when one is not a finite (x, y, phi) or puts
    the pad (radius ``pad``, m) over the plate's edge (mm in the message).
    The first check of every planner's goal check."""
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    for name, q in (("start", start), ("goal", goal)):
        if q.shape != (3,) or not np.all(np.isfinite(q)):
            raise ValueError(f"{name} must be a finite (x, y, phi) pose, "
                             f"got {q!r}")
    for name, q in (("start", start), ("goal", goal)):
        margin = float(plate.pad_margin(q, pad))
        if margin < 0.0:
            raise ValueError(
                f"{name} {q[0]*1e3:.1f},{q[1]*1e3:.1f} mm puts the "
                f"{pad*2e3:g} mm pad {-margin*1e3:.1f} mm over the edge of "
                f"plate {plate.id} ({plate.width_mm:g} x "
                f"{plate.height_mm:g} mm); the pad must lie fully on the "
                f"plate")
    return start, goal


def check_angles_in_range(needed, params):
    """ValueError naming the first (what, angle) of ``needed`` whose
    gripper angle (rad) lies outside [angle_min, angle_max] less
    ``angle_margin`` at each end (degrees in the message)."""
    low = params.angle_min + params.angle_margin
    high = params.angle_max - params.angle_margin
    for what, angle in needed:
        if not low <= angle <= high:
            raise ValueError(
                f"{what} needs gripper angle {math.degrees(angle):.1f} deg, "
                f"outside the angle range [{math.degrees(params.angle_min):.1f}"
                f", {math.degrees(params.angle_max):.1f}] deg less its "
                f"{math.degrees(params.angle_margin):.0f} deg margin, i.e. "
                f"[{math.degrees(low):.1f}, {math.degrees(high):.1f}] deg")


def check_goal(plate: PlateSpec, start, goal, params: PlannerParams):
    """Refuses a reconfiguration that cannot be done, before anything moves.

    ``start`` and ``goal`` are relative poses q_r (m, m, rad).  Raises
    ValueError naming the failed condition with its numbers (mm, degrees):
    the pad (radius ``params.model.pad_radius``) fully on the plate at start
    and goal; the gripper angles the plan needs (stage 1 at the start,
    stage 2 from the centre, stage 3 at the goal) inside [angle_min,
    angle_max], at least ``angle_margin`` from its ends; and, when stage 3 must turn the plate, a lever arm of at
    least :func:`min_lever_arm` between goal point and centre of mass.
    (vib2move_drake.controller.check_goal picks the check of the planner a
    config selects.)
    """
    start, goal = check_poses_on_plate(plate, start, goal,
                                       params.model.pad_radius)
    centre = params.model.pressure_centre
    turn = abs(float(wrap_angle(goal[2] - start[2])))
    lever = math.hypot(goal[0] - centre[0], goal[1] - centre[1])
    needed_lever = min_lever_arm(params)
    if turn >= params.angle_tolerance and lever < needed_lever:
        raise ValueError(
            f"lever arm: goal point {goal[0]*1e3:.1f},{goal[1]*1e3:.1f} mm is "
            f"{lever*1e3:.1f} mm from the plate's centre, less than the "
            f"{needed_lever*1e3:.1f} mm stage 3 needs to rotate the plate by "
            f"{math.degrees(turn):.1f} deg (at the "
            f"{math.degrees(params.max_tilt):.0f} deg maximum tilt the plate "
            f"would not pivot under the pad); choose a goal point farther "
            f"from the centre or the start's angle")
    needed = []
    if not stage_reached(Stage.CENTRE, start, goal, params):
        needed.append(("stage 1 (centre) at the start",
                       aim_above(start, (0.0, 0.0), centre)))
    centred = np.array([0.0, 0.0, start[2]])
    if not stage_reached(Stage.GOAL, centred, goal, params):
        needed.append(("stage 2 (goal point)",
                       aim_above(centred, goal[:2], centre)))
    if lever >= needed_lever:
        needed.append(("stage 3 (orientation) at the goal",
                       hang_angle(goal, centre)))
    check_angles_in_range(needed, params)


# --- The mode machine --------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class PlannerMemory:
    """The planner's abstract state (immutable; each update makes a new one).

    ``phase`` is a :class:`Phase`.  Times in s, angles in rad.
    """
    stage: int = int(Stage.CENTRE)
    phase: Phase = Phase.OBSERVE
    phase_start: float = 0.0
    hold_xy: tuple = ()
    target_angle: float = math.nan
    turn_from: float = math.nan
    pulses: int = 0
    stage_pulses: int = 0
    sample: int = 0
    error: float = 0.0
    feedforward: float = 0.0
    gain: float = 0.0
    last_q_r: tuple = ()
    stale_since: float = math.nan
    history: tuple = ()              # ((stage, t_enter, pulses_at_enter), ...)
    reason: str = ""
    pulse_length: float = math.nan   # s, of the pulse being aimed / made
    predicted: tuple = ()            # the model's q_r after that pulse
    target: tuple = ()               # stage 2's aim point (x, y), m
    target_phi: float = math.nan     # phi at which ``target`` was computed
    landing: bool = False            # stage 2's last (shortened) pulse made
    touchups: int = 0                # stage 2-3 repeats after stage 3
    closest: float = math.inf        # stage 2's closest measured approach, m

    def __deepcopy__(self, memo):
        # Immutable (frozen, tuples of numbers): Drake's state copies may
        # share it.  Saves a third of an episode's time.
        return self


def start_memory(memory: PlannerMemory, t: float, q_e) -> PlannerMemory:
    """The memory at the start: hold the gripper where it is (q_e measured)."""
    return dataclasses.replace(
        memory, hold_xy=(float(q_e[0]), float(q_e[1])),
        target_angle=float(q_e[2]), history=((memory.stage, t, 0),))


def _fail(memory: PlannerMemory, t: float, reason: str) -> PlannerMemory:
    return dataclasses.replace(
        memory, stage=int(Stage.FAILED), phase=Phase.STOPPED, reason=reason,
        history=memory.history + ((int(Stage.FAILED), t, memory.pulses),))


def planner_step(memory: PlannerMemory, t: float, q_e, q_o, age: float,
                 angle_command: float, plate: PlateSpec, goal,
                 params: PlannerParams, vibrating: bool = False
                 ) -> PlannerMemory:
    """One planner update at time ``t`` (s): the next memory.

    Inputs are the measured gripper pose q_e and plate pose q_o (m, m, rad),
    the plate pose's age (s; inf: none yet), the PI's ``angle_command``
    (rad) for the current observation, and whether the pads report that
    they vibrate (the settle time counts from when they stop).
    """
    stage = Stage(memory.stage)
    if stage in (Stage.DONE, Stage.FAILED):
        return memory
    if not memory.hold_xy:
        memory = start_memory(memory, t, q_e)
    if t > params.time_budget:
        return _fail(memory, t, (
            f"time budget of {params.time_budget:g} s used up in stage "
            f"{stage.name.lower()} after {memory.pulses} pulses"))
    fresh = age <= params.staleness_limit
    if not fresh:
        since = memory.stale_since if memory.stale_since == memory.stale_since else t
        if t - since > params.stale_timeout:
            return _fail(memory, t, (
                f"plate pose stale: {age:.2f} s old (limit "
                f"{params.staleness_limit:g} s) for more than "
                f"{params.stale_timeout:g} s"))
        memory = dataclasses.replace(memory, stale_since=since)
    elif memory.stale_since == memory.stale_since:
        memory = dataclasses.replace(memory, stale_since=math.nan)

    phase = memory.phase
    if phase == Phase.OBSERVE:
        # Wait for an image taken after the plate settled.
        if not fresh or t - age < memory.phase_start - 1e-9:
            return memory
        return _observe(memory, t, q_e, q_o, plate, goal, params)
    if phase == Phase.AIM:
        angle = min(max(angle_command, params.angle_min), params.angle_max)
        return dataclasses.replace(
            memory, phase=Phase.TURN, phase_start=t, target_angle=angle,
            turn_from=float(q_e[2]),
            pulse_length=_pulse_length(memory, angle, goal, params))
    if phase == Phase.TURN:
        error = abs(float(q_e[2]) - memory.target_angle)
        if error <= params.turn_tolerance:
            if not fresh:
                return memory             # hold still: never vibrate blind
            return dataclasses.replace(memory, phase=Phase.PULSE,
                                       phase_start=t)
        allowed = (abs(memory.target_angle - memory.turn_from)
                   / params.turn_rate + params.turn_timeout)
        if t - memory.phase_start > allowed:
            return _fail(memory, t, (
                f"gripper did not reach {math.degrees(memory.target_angle):.1f}"
                f" deg within {allowed:.1f} s (at "
                f"{math.degrees(float(q_e[2])):.1f} deg)"))
        return memory
    if phase == Phase.PULSE:
        length = (memory.pulse_length if memory.pulse_length ==
                  memory.pulse_length else params.pulse_duration)
        if t - memory.phase_start >= length - 1e-9 or not fresh:
            return dataclasses.replace(
                memory, phase=Phase.SETTLE, phase_start=t,
                pulses=memory.pulses + 1,
                stage_pulses=memory.stage_pulses + 1)
        return memory
    if phase == Phase.SETTLE:
        if vibrating:
            return dataclasses.replace(memory, phase_start=t)
        if t - memory.phase_start >= params.settle_time - 1e-9:
            return dataclasses.replace(memory, phase=Phase.OBSERVE,
                                       phase_start=t)
        return memory
    raise RuntimeError(f"unknown planner phase {phase!r}")


def _pulse_length(memory: PlannerMemory, angle: float, goal,
                  params: PlannerParams) -> float:
    """The next pulse's length, s, at the commanded gripper ``angle``: stage
    3's from the model (:func:`orientation_pulse`); stage 2's landing pulse
    the remaining distance to its aim point at the estimated slide speed;
    else ``pulse_duration``."""
    stage = Stage(memory.stage)
    q_r = np.asarray(memory.last_q_r, dtype=float)
    if stage == Stage.ORIENTATION:
        return orientation_pulse(q_r, angle, goal[2], params)
    if stage == Stage.GOAL and memory.landing:
        distance = math.hypot(q_r[0] - memory.target[0],
                              q_r[1] - memory.target[1])
        return min(max(distance / params.slide_speed_estimate,
                       params.min_pulse), params.pulse_duration)
    return params.pulse_duration


def _enter(memory, stage, t, **changes):
    """``memory`` moved to ``stage`` (recorded in the history)."""
    changes.setdefault("last_q_r", ())
    changes.setdefault("predicted", ())
    return dataclasses.replace(
        memory, stage=int(stage), stage_pulses=0,
        history=memory.history + ((int(stage), t, memory.pulses),),
        **changes)


def _next_stage(memory, t, q_r, plate, goal, params):
    """The memory after the stage machine's transitions at the measured
    ``q_r``: stage 1 ends within ``r_error`` of the centre of mass; stage 2
    within ``approach_tolerance`` of its aim point (:func:`stage2_target`,
    recomputed when phi moved by ``reaim_angle``), after its landing pulse
    (started within ``r_error``) within ``r_error``, or once past its
    closest approach (``pass_margin``, ``pass_radius_factor``);
    stage 3 within the angle tolerance, then DONE (if the finger is more
    than ``r_error`` from the goal point, stages 2-3 run again at most
    ``max_touchups`` times first; DONE's reason then gives the distance).
    """
    for _ in range(8):
        stage = Stage(memory.stage)
        if stage == Stage.CENTRE:
            if not stage_reached(Stage.CENTRE, q_r, goal, params):
                return memory
            memory = _enter(memory, Stage.GOAL, t, target=(), landing=False,
                            closest=math.inf)
        elif stage == Stage.GOAL:
            if not memory.target or abs(wrap_angle(
                    q_r[2] - memory.target_phi)) > params.reaim_angle:
                memory = dataclasses.replace(
                    memory, target=stage2_target(q_r[2], goal, plate, params),
                    target_phi=float(q_r[2]))
            distance = math.hypot(q_r[0] - memory.target[0],
                                  q_r[1] - memory.target[1])
            closest = min(memory.closest, distance)
            memory = dataclasses.replace(memory, closest=closest)
            # Past its closest approach (the plate turned the finger's path
            # away): going on would slide it off; stage 3 turns it here.
            passed = (closest < params.pass_radius_factor * params.r_error
                      and distance > closest + params.pass_margin)
            if distance >= params.approach_tolerance and not passed and not (
                    memory.landing and distance < params.r_error):
                if distance < params.r_error and not memory.landing:
                    memory = dataclasses.replace(memory, landing=True)
                elif distance >= params.r_error:
                    memory = dataclasses.replace(memory, landing=False)
                return memory
            memory = _enter(memory, Stage.ORIENTATION, t)
        elif stage == Stage.ORIENTATION:
            if not stage_reached(Stage.ORIENTATION, q_r, goal, params):
                return memory
            if stage_reached(Stage.GOAL, q_r, goal, params):
                return _enter(memory, Stage.DONE, t, phase=Phase.STOPPED,
                              last_q_r=tuple(float(v) for v in q_r))
            if memory.touchups >= params.max_touchups:
                # Algorithm 1 ends with stage 3; say how far off it is.
                return _enter(memory, Stage.DONE, t, phase=Phase.STOPPED,
                              last_q_r=tuple(float(v) for v in q_r),
                              reason=(
                    f"goal angle reached; the finger is "
                    f"{_describe_error(Stage.GOAL, q_r, goal)} from the goal "
                    f"point (r_error {params.r_error*1e3:g} mm) after "
                    f"{memory.touchups} touch-ups"))
            memory = _enter(memory, Stage.GOAL, t, target=(), landing=False,
                            closest=math.inf, touchups=memory.touchups + 1)
        else:
            return memory
    return memory


def _observe(memory, t, q_e, q_o, plate, goal, params):
    q_r = limit_surface.finger_in_object(q_e, q_o)
    margin = float(plate.pad_margin(q_r, params.model.pad_radius))
    if margin < -params.lost_margin:
        return _fail(memory, t, (
            f"plate lost: the pad overhangs the plate's edge by "
            f"{-margin*1e3:.1f} mm (finger at {q_r[0]*1e3:.1f},"
            f"{q_r[1]*1e3:.1f} mm in the plate)"))
    memory = _next_stage(memory, t, q_r, plate, goal, params)
    new_stage = Stage(memory.stage)
    if new_stage in (Stage.DONE, Stage.FAILED):
        return memory
    if memory.stage_pulses >= params.max_stage_pulses:
        return _fail(memory, t, (
            f"no progress: stage {new_stage.name.lower()} still "
            f"{_describe_error(new_stage, q_r, goal)} from its end after "
            f"{memory.stage_pulses} pulses"))
    error = correction_error(new_stage, memory.last_q_r or None, q_r, q_e,
                             goal, params, memory.predicted or None
                             if memory.last_q_r else None)
    # The representative of the angle nearest the gripper's (no 2 pi jumps).
    theta = float(q_e[2])
    feedforward = theta + float(wrap_angle(
        feedforward_angle(new_stage, q_r, goal, params, memory.target
                          or None) - theta))
    clamped = min(max(feedforward, params.angle_min), params.angle_max)
    if new_stage == Stage.CENTRE and clamped != feedforward:
        # Beyond the range the plate is turned as far as it goes; go on if
        # the model says a pulse there still brings the finger closer.
        after = _rollout_floats(q_r, clamped, params,
                                params.pulse_duration)[-1]
        gain = math.hypot(q_r[0], q_r[1]) - math.hypot(after[0], after[1])
        if gain < (params.clamped_progress_fraction
                   * params.slide_speed_estimate * params.pulse_duration):
            return _fail(memory, t, (
                f"stage centre now needs gripper angle "
                f"{math.degrees(feedforward):.1f} deg, outside the angle "
                f"range [{math.degrees(params.angle_min):.1f}, "
                f"{math.degrees(params.angle_max):.1f}] deg (finger at "
                f"{q_r[0]*1e3:.1f},{q_r[1]*1e3:.1f} mm, "
                f"{math.degrees(q_r[2]):.1f} deg in the plate)"))
    if new_stage == Stage.ORIENTATION:
        hang = theta + float(wrap_angle(
            hang_angle(q_r, params.model.pressure_centre) - theta))
        sign = 1.0 if wrap_angle(goal[2] - q_r[2]) > 0 else -1.0
        if _tilt_room(hang, sign, params) < params.min_tilt_room:
            return _fail(memory, t, (
                f"stage orientation now needs to tilt the gripper "
                f"{'up' if sign > 0 else 'down'} from the hanging angle "
                f"{math.degrees(hang):.1f} deg, at the end of the angle "
                f"range [{math.degrees(params.angle_min):.1f}, "
                f"{math.degrees(params.angle_max):.1f}] deg (finger at "
                f"{q_r[0]*1e3:.1f},{q_r[1]*1e3:.1f} mm, "
                f"{math.degrees(q_r[2]):.1f} deg in the plate)"))
    # The model's pulse at the (clamped) feedforward: what the PI's next
    # error is measured against (stages 1 and 2).
    predicted = ()
    if new_stage in (Stage.CENTRE, Stage.GOAL):
        probe = dataclasses.replace(memory, last_q_r=tuple(q_r))
        predicted = _rollout_floats(q_r, clamped, params, _pulse_length(
            probe, clamped, goal, params))[-1]
    return dataclasses.replace(
        memory, phase=Phase.AIM, phase_start=t, sample=memory.sample + 1,
        error=error, feedforward=feedforward,
        gain=correction_gain(new_stage, q_r, q_e, params),
        predicted=predicted,
        last_q_r=tuple(float(v) for v in q_r))


def outcome_message(memory: PlannerMemory) -> str:
    """How the run ended, for the Simulator's termination status: "planner
    done: goal reached" (or "planner done: <reason>" when DONE came with a
    reason), "planner failed: <reason>"; "" while the run goes on."""
    if memory.stage == Stage.DONE:
        return f"planner done: {memory.reason or 'goal reached'}"
    if memory.stage == Stage.FAILED:
        return f"planner failed: {memory.reason}"
    return ""


def _describe_error(stage, q_r, goal):
    value = stage_error(stage, q_r, goal)
    if stage == Stage.ORIENTATION:
        return f"{math.degrees(value):.1f} deg"
    return f"{value*1e3:.1f} mm"


class PlannerSystem(LeafSystem):
    """What every planner system shares: the station-side input ports
    (gripper_pose_measured, object_pose_measured, object_pose_age,
    vibration_state), one abstract memory (``initial_memory``: a frozen
    dataclass with ``stage``, ``phase``, ``hold_xy``, ``target_angle``), the
    outputs the controller exports (gripper_pose_command, vibration_command,
    stage), and the initialization and periodic unrestricted updates, which
    end the simulation (``EventStatus.ReachedTermination``) once the memory
    is DONE or FAILED.  A planner gives ``_start(memory, t, q_e)`` and
    ``_step(context, memory)``; it may add ports after ``__init__``.
    """

    def __init__(self, plate: PlateSpec, goal, params, initial_memory):
        super().__init__()
        self._plate = plate
        self._goal = tuple(float(v) for v in goal)
        self._params = params.validate()
        self._q_e = self.DeclareVectorInputPort(ports.GRIPPER_POSE_MEASURED, 3)
        self._q_o = self.DeclareVectorInputPort(ports.OBJECT_POSE_MEASURED, 3)
        self._age = self.DeclareVectorInputPort(ports.OBJECT_POSE_AGE, 1)
        self._vibrating = self.DeclareVectorInputPort(
            ports.VIBRATION_STATE, 1)
        self._memory = self.DeclareAbstractState(
            AbstractValue.Make(initial_memory))
        state = {self.abstract_state_ticket(self._memory)}
        self.DeclareVectorOutputPort(
            ports.GRIPPER_POSE_COMMAND, 3, self._calc_pose,
            prerequisites_of_calc=state)
        self.DeclareVectorOutputPort(
            ports.VIBRATION_COMMAND, 1, self._calc_vibration,
            prerequisites_of_calc=state)
        self.DeclareVectorOutputPort(STAGE, 1, self._calc_stage,
                                     prerequisites_of_calc=state)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            self._params.update_period, 0.0, self._update)

    @property
    def params(self):
        return self._params

    @property
    def goal(self) -> tuple:
        """The goal relative pose q_g (m, m, rad)."""
        return self._goal

    def memory(self, context):
        """The planner's memory in this system's ``context``."""
        return context.get_abstract_state(self._memory).get_value()

    def _initialize(self, context, state):
        state.get_mutable_abstract_state(self._memory).set_value(
            self._start(self.memory(context), context.get_time(),
                        self._q_e.Eval(context)))
        return EventStatus.Succeeded()

    def _update(self, context, state):
        memory = self.memory(context)
        new = self._step(context, memory)
        if new is not memory:
            state.get_mutable_abstract_state(self._memory).set_value(new)
        if new.stage >= Stage.DONE:
            return EventStatus.ReachedTermination(self, outcome_message(new))
        return EventStatus.Succeeded()

    def _calc_pose(self, context, output: BasicVector):
        memory = self.memory(context)
        if not memory.hold_xy:          # before initialization
            output.SetFromVector([0.0, 0.0, 0.0])
            return
        output.SetFromVector([memory.hold_xy[0], memory.hold_xy[1],
                              memory.target_angle])

    def _calc_vibration(self, context, output: BasicVector):
        memory = self.memory(context)
        output.SetAtIndex(0, 1.0 if memory.phase == Phase.PULSE
                          and memory.stage < Stage.DONE else 0.0)

    def _calc_stage(self, context, output: BasicVector):
        output.SetAtIndex(0, float(self.memory(context).stage))



class StagePlanner(PlannerSystem):
    """The three-stage planner: stage machine and the primitives' timing.

    Input ports (station outputs, by the names of vib2move_drake.ports):
        gripper_pose_measured (3): q_e, m, m, rad.
        object_pose_measured (3): q_o from the camera, m, m, rad.
        object_pose_age (1): s since that image (inf: none).
        vibration_state (1): what the pads do (on above 0.5).
        angle_command (1): the PI's gripper angle for the current
            observation, rad.
    Output ports:
        gripper_pose_command (3): (x_e, y_e held, theta), m, m, rad.
        vibration_command (1): 1 during a pulse, else 0 (always 0 when DONE
            or FAILED).
        stage (1): the Stage value.
        pi_error (1), pi_feedforward (1), pi_sample (1), pi_gain (1): the
            PI's error (rad in stage 3, m in stages 1-2; see
            :func:`correction_error`), the planner's angle before correction
            (rad), the observation count (the PI integrates once per
            observation) and the gain from error to tilt
            (:func:`correction_gain`, 1 or rad/m).
    State: one abstract value, a :class:`PlannerMemory`, updated by a
    periodic unrestricted update every ``params.update_period`` s.  Once
    the memory is DONE or FAILED that update returns
    ``EventStatus.ReachedTermination`` with :func:`outcome_message`, so
    ``Simulator.AdvanceTo`` returns there (``status.reason()`` is
    ``kReachedTerminationCondition``, ``status.FormatMessage()`` holds the
    message); advancing again returns at the next update.
    """

    def __init__(self, plate: PlateSpec, goal, params: PlannerParams
                 | None = None):
        super().__init__(plate, goal, (PlannerParams() if params is None
                                       else params), PlannerMemory())
        self._angle = self.DeclareVectorInputPort(ANGLE_COMMAND, 1)
        state = {self.abstract_state_ticket(self._memory)}
        self.DeclareVectorOutputPort(PI_ERROR, 1, self._calc_error,
                                     prerequisites_of_calc=state)
        self.DeclareVectorOutputPort(PI_FEEDFORWARD, 1, self._calc_ff,
                                     prerequisites_of_calc=state)
        self.DeclareVectorOutputPort(PI_SAMPLE, 1, self._calc_sample,
                                     prerequisites_of_calc=state)
        self.DeclareVectorOutputPort(PI_GAIN, 1, self._calc_gain,
                                     prerequisites_of_calc=state)

    def _start(self, memory, t, q_e):
        return start_memory(memory, t, q_e)

    def _step(self, context, memory):
        return planner_step(
            memory, context.get_time(), self._q_e.Eval(context),
            self._q_o.Eval(context), float(self._age.Eval(context)[0]),
            float(self._angle.Eval(context)[0]), self._plate, self._goal,
            self._params, self._vibrating.Eval(context)[0] > 0.5)

    def _calc_error(self, context, output: BasicVector):
        output.SetAtIndex(0, self.memory(context).error)

    def _calc_ff(self, context, output: BasicVector):
        output.SetAtIndex(0, self.memory(context).feedforward)

    def _calc_sample(self, context, output: BasicVector):
        output.SetAtIndex(0, float(self.memory(context).sample))

    def _calc_gain(self, context, output: BasicVector):
        output.SetAtIndex(0, self.memory(context).gain)

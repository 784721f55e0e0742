"""A planner well past the paper's: the same two primitives (turn the
gripper with the plate stuck; vibrate with the gripper still), the same
angle range, but it identifies the plate as it goes and plans every pulse
with the identified model.  ``docs/model.md`` ("The precise planner")
describes it; the paper's planner (:mod:`vib2move_drake.planner`) stays as
it was.

Stages (the ``stage`` output uses :class:`~vib2move_drake.planner.Stage`):

1. CENTRE: slide the finger to the centre of mass, the gripper angle
   zig-zagging +-``zigzag_tilt`` (over the first ``zigzag_pulses``) about
   the angle that puts the centre of mass above the (estimated) pressure
   centre: the pulses' turns identify
   the pressure-centre offset and r c (:mod:`vib2move_drake.estimation`);
   on the way it turns the plate towards phi_g, aiming beside the centre
   of mass (:func:`centre_aim_point`: the swept-area rule).
2. GOAL: slide out along the ray to the point S from which the model's
   turn ends ``approach_distance`` short of the goal point on the line
   through the centre of mass (:func:`turn_start`, a damped fixed point of
   :func:`simulate_turn`), and land on S by a model search over angle x
   pulse length (:func:`landing_pulse`).
3. ORIENTATION: turn at up to ``turn_tilt`` from the hanging angle
   (the tilt chosen each pulse so the model's turn ends nearest its aim),
   then finish (:func:`finish_pulse`): one-pulse model-predictive control
   whose terminal cost is the model's outward approach to the goal at zero
   torque, so it chooses between approach pulses and small turns.
4. DONE once the averaged measurement is within ``aim_position`` /
   ``aim_angle`` of the goal (or nothing predicted helps and it is within
   ``r_error`` / ``angle_tolerance``); FAILED with a reason otherwise.

After every pulse the plate's parameters are refitted to every pulse so
far.  Observations average ``frames`` camera images (the plate is stuck).
"""

# No `from __future__ import annotations`: yaml_load_typed reads the
# params' field types at run time.

import dataclasses
import math

import numpy as np

from vib2move_drake import estimation, limit_surface
from vib2move_drake.planner import (BasePlannerParams, PlannerParams,
                                    PlannerSystem, Stage, _check_int,
                                    aim_above, check_angles_in_range,
                                    check_poses_on_plate, goal_target,
                                    hang_angle)
from vib2move_drake.plates import PlateSpec
from vib2move_drake.se2 import wrap_angle
from vib2move_drake.validation import check_range


@dataclasses.dataclass
class PrecisePlannerParams(BasePlannerParams):
    """The precise planner's settings (SI), on top of the shared
    :class:`~vib2move_drake.planner.BasePlannerParams` (``model``, ranges,
    timing, ``r_error`` / ``angle_tolerance``: the tolerance a success must
    meet).

    Attributes:
        aim_position, aim_angle: DONE when the averaged measurement is this
            close to the goal, m, rad.
        frames: camera images averaged per observation ...
        finish_frames: ... and in stage 3's finish (:func:`frames_needed`).
        zigzag_tilt: stage 1's alternating tilt about its aim, rad ...
        zigzag_pulses: ... over its first this many pulses (then none).
        centre_radius: stage 1 ends this close to the centre of mass, m.
        min_centre_pulses: ... after at least this many pulses, or at
            once within ``near_centre``, m (or once the finger has passed
            the centre of mass: :func:`passed_centre`).
        turn_tilt: stage 3's largest tilt from the hanging angle, rad.
        approach_distance: the turn aims to end this short of the goal
            point on the line through the centre of mass, m.
        landing_tolerance: stage 2 ends this close to its aim, m.
        goal_lookahead: stage 2 aims this far beyond the pressure
            centre's projection on S's ray, m (:func:`ray_point`): shorter
            than the paper planner's, since joining the ray from h beside
            it at radius r0 turns the plate by about
            h (r0 + 2 L) / (r c)^2.
        finish_angle: stage 3 hands over to the finishing control when the
            remaining angle is below this, rad.
        min_lever: the goal must be this far from the centre of mass when
            it needs a turn, m.
        travel_margin: stages 1 and 2 keep the angle they need this far
            inside the range, rad: at the range's end the plate turns the
            way that asks for a still larger angle (it runs away), so
            stage 2 moves its aim S towards the goal's ray until its angle
            has this room (:func:`feasible_target`).
        pad_margin: no pulse is chosen whose model end puts the pad less
            than this inside the plate's edge, m (negative: overhang).
        probe_radius, probe_tilt, probe_pulse, probes: once stage 2 has
            the finger this far (m) from the centre of mass, it makes
            ``probes`` pulses of ``probe_pulse`` s tilted alternately
            +-``probe_tilt`` (rad) from the hanging angle: their turns
            identify the pressure centre's offset along the finger's line
            to the centre of mass and r c at large tilts, which stage 1's
            zig-zag (the offset across that line) cannot.  Off (0) by
            default: stage 3's own turns show the same after its first
            pulse, and the probes' gripper swings (about 4 rad) cost 3 s
            a run for no gain on the bench.
        fixed_point_iterations, fixed_point_damping: :func:`turn_start`.
        plan_dt: the time step of the planner's rollouts, s.
        estimate: refit the plate's parameters after every pulse.
        fit_anisotropy: estimate a2 too.
        prior_offset, prior_scale: prior std of the pressure-centre offset,
            m, and of the ln-scales.
        offset_bound: the fit keeps the pressure-centre offset within
            +-this per axis, m; rc_scale_min, rc_scale_max: and the r c
            scale in this range (the physically plausible box).
        forgetting: the fit weighs pulse i of n by forgetting^(n-1-i).
        fit_poses: the fit estimates the true poses of the last
            ``fit_window`` pulses beside the parameters
            (:func:`~vib2move_drake.estimation.fit_with_poses`), the
            model's error over one pulse taken as ``model_position_sigma``
            (m) and ``model_angle_sigma`` (rad); else it rolls every pulse
            out from its measured start (:func:`~vib2move_drake.estimation.fit`),
            which the camera's white noise biases.
        decide_on_fit: with ``fit_poses``, the decisions use the fit's
            estimate of the present pose (:func:`decision_pose`).
        fit_camera_bias: with ``fit_poses``, the fit estimates the
            camera's correlated error at each of those observations too
            (:class:`~vib2move_drake.estimation.CameraBias`), believed to
            have RMS ``camera_bias_position`` (m) and
            ``camera_bias_angle`` (rad) on the plate's pose in P and
            correlation lengths ``camera_bias_length`` (m) and
            ``camera_bias_angle_length`` (rad): the camera's calibration
            residual.
        travel_pulse: stages 1 and 2 use pulses up to this long while far
            from their aim, s.
        travel_rotation_weight: stage 2's one-pulse model-predictive
            control charges this many m per m of the pressure centre's
            swing (predicted rotation times its distance from the centre
            of mass) ...
        travel_edge_weight: ... and this many m per rad an angle comes
            inside ``travel_margin`` of a range end.
        travel_mpc: stage 2 travels by :func:`travel_pulse` (else at the
            aim's angle, pulses of ``pulse_duration``).
        trim_gain, max_trim: stage 2's feedback on the gripper angle:
            after each pulse the trim moves ``trim_gain`` of the way to the
            angle offset that explains the turn the model did not predict
            (by the model's sensitivity; at most ``max_trim`` rad), so a
            model error cannot make the plate turn pulse after pulse.
        guard_turn: stage 1 stops the run (FAILED) once the plate has
            turned this much since it began (at the range's end its
            balance above C is lost and the plate spins); stage 2 hands
            over to stage 3 once the plate has
            turned this much since stage 2 began (rad), once its pad
            starts to overhang the plate, or after 2 ``stage_guard``
            pulses, or once the finger is ``guard_distance`` (m) farther
            from its aim than it has been, or once it is as far out as its
            aim (:func:`past_aim`): travelling on would run it away.
        turn_search, turn_search_gain: stage 3's two-pulse turn search
            (:func:`_turn_pulse`) and the model miss (m) it must save.
        finish_small_tilt: the finish's turn candidates are at
            ``turn_tilt`` and, if positive, at this smaller tilt too, rad.
        finish_greedy: the finish takes the pulse whose own model end is
            nearest the goal when one brings it ``FINISH_GAIN`` nearer, and
            weighs whole finishes (:func:`finish_rollout`) only when none
            does.
        finish_time_weight: the finish charges this much goal cost per
            second the gripper needs to turn to a candidate's angle.
        plate_anisotropy: the model starts from the plate's catalogued
            friction anisotropy (:func:`with_plate_anisotropy`); stage 2
            then follows its zero-torque curves (:func:`ray_point`).
        plan_tolerance: goals whose turn the nominal model's plan ends
            farther than this from its aim are refused, m (0: none).
        steer_offset, steer_share, steer_radius: stage 1 turns the plate
            towards phi_g on its way in, aiming up to ``steer_offset`` (m;
            0: off) beside the centre of mass (:func:`centre_aim_point`)
            to be done within ``steer_share`` of the way, not within
            ``steer_radius`` (m) of the centre of mass.
        travel_turn_iterations: stage 2 plans S for the angle at which the
            model's own travel (:func:`travel_rollout`) arrives there, this
            many fixed-point steps (0: for the present angle).
        stage_guard: a stage that has made this many pulses switches
            strategy (stage 1, this many more than :func:`centre_pulses`,
            hands over to stage 2, stage 2 goes direct,
            stage 3 settles for the success tolerance or fails).
    """
    r_error: float = 0.003
    angle_tolerance: float = math.radians(1.0)
    settle_time: float = 0.05
    time_budget: float = 90.0
    max_stage_pulses: int = 120
    aim_position: float = 0.0008
    aim_angle: float = math.radians(0.3)
    frames: int = 2
    finish_frames: int = 10
    zigzag_tilt: float = math.radians(10.0)
    zigzag_pulses: int = 10
    centre_radius: float = 0.004
    near_centre: float = 0.0025
    min_centre_pulses: int = 4
    turn_tilt: float = math.radians(75.0)
    approach_distance: float = 0.003
    landing_tolerance: float = 0.0008
    finish_angle: float = math.radians(3.0)
    min_lever: float = 0.015
    travel_margin: float = math.radians(6.0)
    goal_lookahead: float = 0.003
    pad_margin: float = -0.002
    probe_radius: float = 0.012
    probe_tilt: float = math.radians(60.0)
    probe_pulse: float = 0.06
    probes: int = 0
    fixed_point_iterations: int = 6
    fixed_point_damping: float = 0.8
    plan_dt: float = 0.005
    estimate: bool = True
    fit_anisotropy: bool = True
    prior_offset: float = 0.0025
    prior_scale: float = 0.15
    offset_bound: float = 0.0025
    rc_scale_min: float = 0.7
    rc_scale_max: float = 1.3
    forgetting: float = 0.93
    travel_pulse: float = 0.1
    travel_rotation_weight: float = 0.5
    travel_edge_weight: float = 0.02
    stage_guard: int = 40
    travel_mpc: bool = False
    trim_gain: float = 0.5
    max_trim: float = 0.1
    guard_turn: float = math.radians(100.0)
    guard_distance: float = 0.006
    turn_search: bool = True
    finish_small_tilt: float = 0.4
    finish_time_weight: float = 4.0
    finish_greedy: bool = True
    turn_search_gain: float = 0.0002
    plate_anisotropy: bool = True
    plan_tolerance: float = 0.002
    steer_offset: float = 0.005
    steer_share: float = 0.6
    steer_radius: float = 0.008
    travel_turn_iterations: int = 2
    fit_poses: bool = True
    model_position_sigma: float = 0.0003
    model_angle_sigma: float = math.radians(0.3)
    fit_window: int = 30
    decide_on_fit: bool = True
    fit_camera_bias: bool = True
    camera_bias_position: float = 0.0005
    camera_bias_angle: float = math.radians(0.25)
    camera_bias_length: float = 0.02
    camera_bias_angle_length: float = 0.3

    def validate(self) -> "PrecisePlannerParams":
        super().validate()
        check_range("aim_position", self.aim_position, 1e-5, self.r_error,
                    "m")
        check_range("aim_angle", self.aim_angle, 1e-5, self.angle_tolerance,
                    "rad")
        _check_int("frames", self.frames, 1, 30)
        _check_int("finish_frames", self.finish_frames, 1, 60)
        check_range("plan_tolerance", self.plan_tolerance, 0.0, 0.05, "m")
        check_range("zigzag_tilt", self.zigzag_tilt, 0.0, 0.5, "rad")
        _check_int("zigzag_pulses", self.zigzag_pulses, 0,
                   self.max_stage_pulses)
        check_range("centre_radius", self.centre_radius, 1e-4, 0.05, "m")
        _check_int("min_centre_pulses", self.min_centre_pulses, 0, 100)
        check_range("near_centre", self.near_centre, 0.0,
                    self.centre_radius, "m")
        check_range("turn_tilt", self.turn_tilt, 0.05, 1.5, "rad")
        check_range("approach_distance", self.approach_distance, 0.0, 0.03,
                    "m")
        check_range("landing_tolerance", self.landing_tolerance, 1e-5,
                    0.01, "m")
        check_range("finish_angle", self.finish_angle, 1e-4, 0.5, "rad")
        check_range("min_lever", self.min_lever, 0.0, 0.1, "m")
        check_range("travel_margin", self.travel_margin, 0.0, 0.5, "rad")
        check_range("pad_margin", self.pad_margin, -0.0075, 0.01, "m")
        check_range("probe_radius", self.probe_radius, 0.0, 0.1, "m")
        check_range("probe_tilt", self.probe_tilt, 0.0, 1.5, "rad")
        check_range("probe_pulse", self.probe_pulse, self.update_period,
                    1.0, "s")
        _check_int("probes", self.probes, 0, 20)
        _check_int("fixed_point_iterations", self.fixed_point_iterations,
                   1, 50)
        check_range("fixed_point_damping", self.fixed_point_damping, 0.05,
                    1.0)
        check_range("plan_dt", self.plan_dt, 1e-4, self.pulse_duration,
                    "s")
        check_range("prior_offset", self.prior_offset, 1e-5, 0.015, "m")
        check_range("prior_scale", self.prior_scale, 1e-3, 2.0)
        check_range("offset_bound", self.offset_bound, 0.0, 0.9 *
                    self.model.pad_radius, "m")
        check_range("rc_scale_min", self.rc_scale_min, 0.1, 1.0)
        check_range("rc_scale_max", self.rc_scale_max, 1.0, 10.0)
        check_range("forgetting", self.forgetting, 0.5, 1.0)
        check_range("travel_pulse", self.travel_pulse,
                    self.update_period, 1.0, "s")
        check_range("travel_rotation_weight", self.travel_rotation_weight,
                    0.0, 100.0)
        check_range("travel_edge_weight", self.travel_edge_weight, 0.0,
                    10.0, "m/rad")
        check_range("steer_offset", self.steer_offset, 0.0, 0.02, "m")
        check_range("steer_share", self.steer_share, 0.05, 1.0)
        check_range("steer_radius", self.steer_radius, 0.0, 0.1, "m")
        _check_int("stage_guard", self.stage_guard, 1,
                   self.max_stage_pulses)
        _check_int("travel_turn_iterations", self.travel_turn_iterations,
                   0, 10)
        check_range("model_position_sigma", self.model_position_sigma,
                    1e-6, 0.01, "m")
        check_range("model_angle_sigma", self.model_angle_sigma, 1e-6, 0.2,
                    "rad")
        _check_int("fit_window", self.fit_window, 1, self.max_stage_pulses)
        check_range("camera_bias_position", self.camera_bias_position,
                    1e-6, 0.01, "m")
        check_range("camera_bias_angle", self.camera_bias_angle, 1e-6, 0.1,
                    "rad")
        check_range("camera_bias_length", self.camera_bias_length, 1e-3,
                    1.0, "m")
        check_range("camera_bias_angle_length",
                    self.camera_bias_angle_length, 1e-2, 10.0, "rad")
        return self


# --- The model as the planner believes it ------------------------------------

@dataclasses.dataclass(frozen=True)
class Belief:
    """The identified model: limit-surface parameters and sliding speed."""
    model: limit_surface.LimitSurfaceParams
    speed: float


def belief(params: PrecisePlannerParams, x=None) -> Belief:
    """The model of estimate ``x`` (:mod:`vib2move_drake.estimation`;
    None: the nominal one)."""
    x = np.zeros(estimation.SIZE) if x is None else x
    return Belief(estimation.estimated_model(params.model, x),
                  estimation.estimated_speed(params.slide_speed_estimate,
                                             x))


def fit_weights(params: PrecisePlannerParams) -> estimation.FitWeights:
    p, s = params.prior_offset, params.prior_scale
    weights = estimation.FitWeights(prior=[p, p, s, s, s],
                                    forgetting=params.forgetting)
    o = params.offset_bound
    weights.lower[:3] = [-o, -o, math.log(params.rc_scale_min)]
    weights.upper[:3] = [o, o, math.log(params.rc_scale_max)]
    return weights


def quantise(duration: float, params: PlannerParams) -> float:
    """A pulse length the planner's update grid makes exactly: a whole
    number (at least 1) of ``update_period``, s."""
    return max(1, int(round(duration / params.update_period))) * \
        params.update_period


def clamp_angle(theta: float, params: PlannerParams) -> float:
    return min(max(theta, params.angle_min), params.angle_max)


def roll(q, theta: float, duration: float, b: Belief,
         params: PrecisePlannerParams):
    """The model's q_r after one pulse (angle clamped to the range)."""
    return estimation.pulse_end(q, clamp_angle(theta, params), duration,
                                b.model, b.speed, params.plan_dt)


def _near(theta: float, reference: float) -> float:
    """The representative of angle ``theta`` nearest ``reference``."""
    return reference + float(wrap_angle(theta - reference))


def turn_angle(q, goal_phi: float, b: Belief, params: PrecisePlannerParams,
               tilt: float | None = None) -> float:
    """Stage 3's gripper angle: the hanging angle tilted towards phi_g by
    ``tilt`` (default ``turn_tilt``), less where the range ends."""
    hang = _near(hang_angle(q, b.model.pressure_centre), 0.0)
    sign = 1.0 if wrap_angle(goal_phi - q[2]) > 0 else -1.0
    room = (params.angle_max - params.tilt_range_margin - hang if sign > 0
            else hang - params.angle_min - params.tilt_range_margin)
    tilt = params.turn_tilt if tilt is None else tilt
    return hang + sign * max(min(tilt, room), 0.0)


def turn_duration(q, theta: float, goal_phi: float, b: Belief,
                  params: PrecisePlannerParams, limit: float) -> float:
    """The model's time, s (at most ``limit``), for the plate to turn from
    q to phi_g at gripper angle ``theta``."""
    dt = params.plan_dt
    need = float(wrap_angle(goal_phi - q[2]))
    sign = math.copysign(1.0, need)
    path = limit_surface.predict_path_floats(
        q, clamp_angle(theta, params), b.model, b.speed * dt,
        int(limit / dt + 1e-9))
    before = 0.0
    for k in range(1, len(path)):
        turned = float(wrap_angle(path[k][2] - q[2])) * sign
        if turned >= abs(need):
            frac = (abs(need) - before) / max(turned - before, 1e-12)
            return (k - 1 + frac) * dt
        before = turned
    return limit


def simulate_turn(q, goal_phi: float, b: Belief,
                  params: PrecisePlannerParams, tilt: float | None = None,
                  max_pulses: int = 40):
    """The model's stage-3 turn from q: pulses of ``max_turn_pulse`` at
    :func:`turn_angle` (re-aimed after each), the last one ending at phi_g.
    Returns the end q_r."""
    q = tuple(float(v) for v in q)
    for _ in range(max_pulses):
        if abs(wrap_angle(goal_phi - q[2])) < 1e-4:
            break
        theta = turn_angle(q, goal_phi, b, params, tilt)
        duration = turn_duration(q, theta, goal_phi, b, params,
                                 params.max_turn_pulse)
        q = roll(q, theta, duration, b, params)
    return q


def pressure_point(q, b: Belief):
    """The pressure centre C of the finger pose q = (x, y, phi) as a point
    of the plate (x, y), m: q's position plus R(phi) times C in E."""
    cx, cy = b.model.pressure_centre
    c, s = math.cos(q[2]), math.sin(q[2])
    return (float(q[0]) + c * cx - s * cy, float(q[1]) + s * cx + c * cy)


def approach_aim(goal, params: PrecisePlannerParams, b: Belief | None = None):
    """Where the turn should end (the finger's x, y, m): with its pressure
    centre ``approach_distance`` short of the goal's on the ray from the
    centre of mass, so the finish slides it out along that ray at zero
    torque (the centre of mass straight below C)."""
    gx, gy = (float(goal[0]), float(goal[1])) if b is None else \
        pressure_point(goal, b)
    length = math.hypot(gx, gy)
    if length < 1e-9:
        return gx, gy
    back = min(params.approach_distance, 0.5 * length)
    ax, ay = gx - back * gx / length, gy - back * gy / length
    if b is None:
        return ax, ay
    ox, oy = pressure_point((0.0, 0.0, goal[2]), b)
    return ax - ox, ay - oy


def turn_start(phi: float, goal, b: Belief, params: PrecisePlannerParams,
               plate: PlateSpec | None = None):
    """Stage 2's aim S (x, y), m: the point from which the model's turn
    (:func:`simulate_turn`), starting at relative angle ``phi``, ends at
    :func:`approach_aim`.  A damped fixed-point iteration; S is kept with
    the pad on ``plate``."""
    ax, ay = approach_aim(goal, params, b)
    if abs(wrap_angle(goal[2] - phi)) < params.finish_angle:
        return ax, ay
    sx, sy = ax, ay
    damping = params.fixed_point_damping
    for _ in range(params.fixed_point_iterations):
        end = simulate_turn((sx, sy, phi), goal[2], b, params)
        sx += damping * (ax - end[0])
        sy += damping * (ay - end[1])
        if plate is not None:
            half_x = plate.width / 2 - params.model.pad_radius
            half_y = plate.height / 2 - params.model.pad_radius
            sx, sy = min(max(sx, -half_x), half_x), min(max(sy, -half_y),
                                                        half_y)
    return sx, sy


def travel_rollout(q, target, b: Belief, params: PrecisePlannerParams,
                   max_pulses: int = 40):
    """The model's stage-2 travel from q to the finger position
    ``target`` (x, y), m: pulses of ``pulse_duration`` with
    :func:`ray_point` above the pressure centre, until within the landing's
    reach, or once the pressure centre is as far out from the centre of
    mass as the target's or a pulse no longer brings it nearer (the slide
    only goes out: a target behind is not reached); returns the pose
    landed there: (target, the angle reached)."""
    q = tuple(float(v) for v in q)
    reach = 1.2 * b.speed * params.pulse_duration
    dist = math.hypot(q[0] - target[0], q[1] - target[1])
    for _ in range(max_pulses):
        if dist <= reach or past_aim(q, target, b):
            break
        theta = aim_above(q, ray_point(q, target, b, params),
                          b.model.pressure_centre)
        after = roll(q, theta, params.pulse_duration, b, params)
        nearer = math.hypot(after[0] - target[0], after[1] - target[1])
        if nearer >= dist:
            break
        q, dist = after, nearer
    return float(target[0]), float(target[1]), q[2]


def past_aim(q, target, b: Belief) -> bool:
    """Whether the finger pose q has its pressure centre at least as far
    from the centre of mass as ``target``'s (x, y, m; at q's angle): the
    slide only goes out, so stage 2 can no longer reach it, and sliding
    on carries the finger past the goal (:func:`travel_rollout` stops the
    model's travel there too)."""
    return math.hypot(*pressure_point(q, b)) >= math.hypot(
        *pressure_point((target[0], target[1], q[2]), b))


def travel_turn_start(q, goal, b: Belief, params: PrecisePlannerParams,
                      plate: PlateSpec | None = None):
    """Stage 2's aim S for the finger pose q: :func:`turn_start` for the
    angle the plate will have there, the model's travel turning it on the
    way (``travel_turn_iterations`` fixed-point steps from q's angle)."""
    target = turn_start(q[2], goal, b, params, plate)
    for _ in range(params.travel_turn_iterations):
        phi = travel_rollout(q, target, b, params)[2]
        target = turn_start(phi, goal, b, params, plate)
    return target


def ray_point(q, target, b: Belief, params: PrecisePlannerParams):
    """Stage 2's lookahead point (x, y), m, for the finger pose q heading
    for the finger position ``target``: on the ray from the centre of mass
    through the pressure centre's point at ``target`` (:func:`pressure_point`
    at q's angle), ``goal_lookahead`` beyond the pressure centre's
    projection on it (:func:`~vib2move_drake.planner.goal_target`).  Put
    above the pressure centre, it brings the pressure centre onto that ray
    and slides it out along it with the centre of mass straight below: no
    torque.  (Following the finger's ray instead leaves the pressure centre
    beside it by its offset e from the finger, and the plate turns by
    about 2 e / (r c)^2 per m of slide: 0.5 rad per 20 mm at e = 1 mm.)
    Joining the ray from h beside it at radius r0, C closes on it by
    e^(-s/L) over the slide s, L the lookahead, and sweeps
    h (r0 + 2 L) / 2 about the centre of mass: the plate turns by
    h (r0 + 2 L) / (r c)^2, 16 deg for h = 1 mm, r0 = 3 mm, L = 10 mm,
    6 deg at L = 3 mm.
    On an anisotropic plate the zero-torque slide is not straight: the
    "ray" is then the curve it follows through S's pressure point
    (rays of :func:`flow`'s coordinates)."""
    c = pressure_point(q, b)
    t = pressure_point((target[0], target[1], q[2]), b)
    # (The catalogued anisotropy, not the fit's: on an isotropic plate the
    # fit's a2 wanders by 10-20 % and bending the path by it costs more
    # than it gains.)
    ia1, ia2 = params.model.a1 ** -2, params.model.a2 ** -2
    if abs(ia1 - ia2) < 1e-9:
        return goal_target(c, t, params)
    # Anisotropic: at zero torque C slides at D r/|r|, D = diag(ia1, ia2)
    # in the plate's axes, along the curves |x|^(1/ia1) ~ |y|^(1/ia2);
    # these are rays of (flow(x, ia1), flow(y, ia2)), so follow S's there
    # and push (through D^-1) towards the point it maps back to.
    px, py = goal_target((flow(c[0], ia1), flow(c[1], ia2)),
                         (flow(t[0], ia1), flow(t[1], ia2)), params)
    return push_point(c, (flow(px, 1.0 / ia1), flow(py, 1.0 / ia2)),
                      params)


def push_angle(q, target, b: Belief, params: PrecisePlannerParams
               ) -> float:
    """The gripper angle, rad, that slides the finger pose q's pressure
    centre straight towards ``target`` (x, y), m: :func:`push_point`'s
    point above it."""
    return aim_above(q, push_point(pressure_point(q, b), target, params),
                     b.model.pressure_centre)


def push_point(c, target, params: PrecisePlannerParams):
    """The point (x, y), m, to put above the pressure centre at ``c`` for
    it to slide straight towards ``target`` at first, on a plate with the
    catalogued friction anisotropy: at zero torque C slides at D r/|r|
    (D = diag(a1^-2, a2^-2) in the plate's axes, r from the centre of mass
    up to C), so push along D^-1 (target - c).  ``target`` itself on an
    isotropic plate."""
    ia1, ia2 = params.model.a1 ** -2, params.model.a2 ** -2
    return (c[0] + (target[0] - c[0]) / ia1,
            c[1] + (target[1] - c[1]) / ia2)


#: The length (m) that :func:`flow` keeps fixed.
FLOW_LENGTH = 0.02


def flow(v: float, exponent: float) -> float:
    """sign(v) |v|^(1/exponent), scaled so FLOW_LENGTH maps to itself."""
    return math.copysign(FLOW_LENGTH * (abs(v) / FLOW_LENGTH) ** (
        1.0 / exponent), v)


def travel_angle(q, target, b: Belief, params: PrecisePlannerParams
                 ) -> float:
    """Stage 2's gripper angle towards ``target`` (x, y): its
    :func:`ray_point` above the pressure centre, rad."""
    point = ray_point(q, target, b, params)
    return _near(aim_above(q, point, b.model.pressure_centre), 0.0)


def in_range(theta: float, params: PrecisePlannerParams,
             margin: float = 0.0) -> bool:
    return params.angle_min + margin <= theta <= params.angle_max - margin


def feasible_target(q, target, fallback, b: Belief,
                    params: PrecisePlannerParams):
    """``target`` moved towards ``fallback`` (the goal's approach aim, on
    the goal's ray, which the goal check keeps in range) just as far as
    the angle towards it (:func:`travel_angle`) needs to keep
    ``travel_margin`` from the range's ends.  At the range's end the
    plate turns so that the angle needed grows: it would run away."""
    margin = params.travel_margin
    if in_range(travel_angle(q, target, b, params), params, margin):
        return target
    if not in_range(travel_angle(q, fallback, b, params), params, margin):
        return fallback
    lo, hi = 0.0, 1.0
    dx, dy = target[0] - fallback[0], target[1] - fallback[1]
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        point = (fallback[0] + mid * dx, fallback[1] + mid * dy)
        if in_range(travel_angle(q, point, b, params), params, margin):
            lo = mid
        else:
            hi = mid
    return fallback[0] + lo * dx, fallback[1] + lo * dy


def pad_ok(q, plate: PlateSpec | None, params: PrecisePlannerParams
           ) -> bool:
    """Whether the model pose q keeps the pad at least ``pad_margin``
    inside ``plate`` (always, without a plate)."""
    return plate is None or float(plate.pad_margin(
        q, params.model.pad_radius)) >= params.pad_margin


def approach_rollout(q, goal, b: Belief, params: PrecisePlannerParams,
                     max_pulses: int = 12):
    """The model's finish from q: pulses that put the goal's pressure point
    (:func:`pressure_point`) above the pressure centre (C slides straight
    at it), each at most as
    long as the remaining distance takes, until no pulse gets closer.
    Returns the end q_r."""
    q = tuple(float(v) for v in q)
    gx, gy = float(goal[0]), float(goal[1])
    target = pressure_point(goal, b)
    dist = math.hypot(q[0] - gx, q[1] - gy)
    for _ in range(max_pulses):
        if dist < 1e-4:
            break
        theta = _near(aim_above(q, target, b.model.pressure_centre), 0.0)
        duration = min(dist / b.speed, params.pulse_duration)
        nxt = roll(q, theta, duration, b, params)
        new = math.hypot(nxt[0] - gx, nxt[1] - gy)
        if new >= dist - 1e-6:
            break
        q, dist = nxt, new
    return q


def finish_rollout(q, goal, b: Belief, params: PrecisePlannerParams):
    """The model's finish from q: :func:`approach_rollout` to the goal
    point, then a turn there to phi_g (:func:`simulate_turn`).  Turning
    at the goal costs little position ((r c)^2 / L per radian), while a
    position error across the ray costs much angle on the way in (the
    swept area), so the finish fixes the position first."""
    q = approach_rollout(q, goal, b, params)
    if abs(wrap_angle(goal[2] - q[2])) > 0.2 * params.aim_angle:
        q = simulate_turn(q, goal[2], b, params, max_pulses=4)
    return q


def goal_cost(q, goal, params: PrecisePlannerParams) -> float:
    """(position error / aim_position)^2 + (angle error / aim_angle)^2."""
    dp = math.hypot(q[0] - goal[0], q[1] - goal[1]) / params.aim_position
    da = float(wrap_angle(q[2] - goal[2])) / params.aim_angle
    return dp * dp + da * da


def within(q, goal, position: float, angle: float) -> bool:
    return (math.hypot(q[0] - goal[0], q[1] - goal[1]) < position
            and abs(float(wrap_angle(q[2] - goal[2]))) < angle)


#: A finishing pulse is worth its time when the model says it cuts the
#: goal cost to this share (else the finish stops within the tolerance).
FINISH_GAIN = 0.8


def finish_pulse(q, goal, b: Belief, params: PrecisePlannerParams,
                 plate: PlateSpec | None = None,
                 theta_e: float | None = None):
    """The finishing control: the pulse (theta rad, duration s) whose model
    outcome ends nearest the goal (:func:`goal_cost`; with ``finish_greedy``
    when one ends ``FINISH_GAIN`` nearer, else followed by the model's
    :func:`finish_rollout`), among approach pulses (the goal point
    above the pressure centre, up to +-12 deg off), zero-torque outward
    pulses (the hanging angle) and turns towards phi_g at
    :func:`turn_angle`, not past it; None when none beats stopping here.
    Returns (theta, duration, predicted cost, cost of stopping)."""
    here = goal_cost(q, goal, params)
    centre = b.model.pressure_centre
    aim = _near(aim_above(q, pressure_point(goal, b), centre), 0.0)
    dist = math.hypot(q[0] - goal[0], q[1] - goal[1])
    up = params.update_period
    longest = max(1, int(round(min(dist / b.speed, params.pulse_duration)
                               / up)))
    candidates = []
    # (And the hanging angle: C slides straight out at zero torque, which
    # shortens a miss short of the goal whatever its sideways part.)
    hang = _near(hang_angle(q, centre), 0.0)
    for theta in [aim + math.radians(offset) for offset in (
            -12, -6, -3, -1, 0, 1, 3, 6, 12)] + [hang]:
        for k in range(1, longest + 1):
            candidates.append((theta, k * up))
    # Turns towards phi_g only, and not past it.  A turn away, a slide and
    # a turn back correct a sideways miss by swept area: the model plans
    # that exactly, but on the plate each leg errs by about the correction,
    # and a turn past finish_angle hands the plate back to stage 3's turn,
    # which aims short: the two turned it +-5-10 deg pulse after pulse.
    sign = 1.0 if wrap_angle(goal[2] - q[2]) > 0 else -1.0
    for tilt in (params.turn_tilt, params.finish_small_tilt):
        if tilt > 0:
            theta = turn_angle(q, q[2] + sign * 0.1, b, params, tilt)
            reach = turn_duration(q, theta, goal[2], b, params, 15 * up)
            for k in range(1, 1 + max(1, int(round(reach / up)))):
                candidates.append((theta, k * up))
    ends = []
    for theta, duration in candidates:
        after = roll(q, theta, duration, b, params)
        if pad_ok(after, plate, params):
            swing = 0.0 if theta_e is None else abs(
                clamp_angle(theta, params) - theta_e) / params.turn_rate
            ends.append((after, duration, theta,
                         params.finish_time_weight * swing))
    if not ends:
        return None, None, here, here
    # A pulse that by itself brings the pose nearer (greedy) is the
    # robust choice; only when none does, the model's whole finish
    # (a plan of several pulses, as good as the model) decides.
    greedy = params.finish_greedy and min(
        goal_cost(end[0], goal, params) for end in ends) < FINISH_GAIN * here
    scored = []
    for after, duration, theta, charge in ends:
        cost = goal_cost(after if greedy else
                         finish_rollout(after, goal, b, params), goal, params)
        scored.append((cost, duration, theta, cost + charge))
    best_cost = min(item[0] for item in scored)
    if best_cost >= here:
        return None, None, here, here
    # Of the nearly best (charged for the gripper's turn to the angle),
    # the longest pulse (fewer pulses, less time).
    best_charged = min(item[3] for item in scored)
    near = [item for item in scored if item[3] <= best_charged + 0.5]
    cost, duration, theta, _ = max(near, key=lambda item: (item[1],
                                                           -item[3]))
    return clamp_angle(theta, params), duration, cost, here


def landing_pulse(q, target, b: Belief, params: PrecisePlannerParams,
                  plate: PlateSpec | None = None):
    """Stage 2's last pulse: (theta, duration, predicted distance, m) of the
    angle (the target above the pressure centre +-6 deg) and length that
    the model says end nearest ``target`` (x, y)."""
    aim = _near(aim_above(q, target, b.model.pressure_centre), 0.0)
    best = (aim, params.update_period, math.inf)
    for offset in np.linspace(-6.0, 6.0, 9):
        theta = clamp_angle(aim + math.radians(offset), params)
        for k in range(1, 13):
            duration = k * params.update_period
            end = roll(q, theta, duration, b, params)
            dist = math.hypot(end[0] - target[0], end[1] - target[1])
            if dist < best[2] and pad_ok(end, plate, params):
                best = (theta, duration, dist)
    return best


def edge_penalty(theta: float, params: PrecisePlannerParams) -> float:
    """How far (rad) angle ``theta`` comes inside ``travel_margin`` of an
    end of the range."""
    room = min(theta - params.angle_min, params.angle_max - theta)
    return max(0.0, params.travel_margin - room)


def travel_pulse(q, target, b: Belief, params: PrecisePlannerParams,
                 plate: PlateSpec | None = None, trim: float = 0.0):
    """Stage 2's one-pulse model-predictive control while far from its
    aim: of the angles about the one that puts ``target``'s lookahead point
    above the pressure centre (+-12 deg) and pulse lengths up to
    ``travel_pulse``, the (theta, duration) whose model end is nearest
    ``target`` (x, y), charged ``travel_rotation_weight`` per m the
    pressure centre swings with the predicted rotation and
    ``travel_edge_weight`` per rad inside ``travel_margin`` of a range end
    (where the plate runs away); pulses whose end takes the pad off the
    plate are left out.  ``trim`` (rad, stage 2's feedback) is added to
    every angle: the model's rollout runs at the angle less the trim (what
    the model believes the commanded angle does).  Returns (theta,
    duration, cost)."""
    point = ray_point(q, target, b, params)
    aim = _near(aim_above(q, point, b.model.pressure_centre), 0.0)
    dist = math.hypot(q[0] - target[0], q[1] - target[1])
    longest = min(params.travel_pulse, max(dist / b.speed,
                                           params.update_period))
    durations = sorted({quantise(f * longest, params)
                        for f in (0.25, 0.5, 0.75, 1.0)})
    best = None
    for offset in (-12.0, -6.0, -3.0, 0.0, 3.0, 6.0, 12.0):
        theta = clamp_angle(aim + math.radians(offset), params)
        for duration in durations:
            end = roll(q, theta, duration, b, params)
            theta_cmd = clamp_angle(theta + trim, params)
            if not pad_ok(end, plate, params):
                continue
            swing = abs(float(wrap_angle(end[2] - q[2]))) * max(
                math.hypot(end[0], end[1]), 0.005)
            cost = (math.hypot(end[0] - target[0], end[1] - target[1])
                    + params.travel_rotation_weight * swing
                    + params.travel_edge_weight
                    * edge_penalty(theta_cmd, params))
            if best is None or cost < best[2] - 1e-6:
                best = (theta_cmd, duration, cost)
    if best is None:
        return clamp_angle(aim + trim, params), params.pulse_duration, \
            math.inf
    return best


def with_plate_anisotropy(params: PrecisePlannerParams, plate: PlateSpec
                          ) -> PrecisePlannerParams:
    """``params`` whose model starts from ``plate``'s catalogued friction
    anisotropy (a1, a2; models/plates.yaml) when ``plate_anisotropy`` is
    set: the fit then refines a2 about it instead of about 1."""
    if not params.plate_anisotropy:
        return params
    a1, a2 = (float(v) for v in plate.anisotropy)
    return dataclasses.replace(params, model=dataclasses.replace(
        params.model, a1=a1, a2=a2))


# --- Goal check ---------------------------------------------------------------

def check_goal(plate: PlateSpec, start, goal, params: PrecisePlannerParams):
    """Refuses what the precise planner cannot do, before anything moves
    (ValueError naming the condition, mm and degrees): the pad off the
    plate at start or goal; stage 1's angle at the start, stage 2's from
    the centre (and, for a start within ``centre_radius``, which has no
    stage 1, from the start towards :func:`travel_turn_start`'s S), or the
    goal's hanging angle (its outward finish) outside the range less
    ``angle_margin``; on an anisotropic plate, stage 1's or stage 2's
    angle by :func:`push_point` outside the range itself; a goal that
    needs a turn less than ``min_lever`` from the centre of mass; a turn
    the nominal model's plan (:func:`turn_start`, :func:`simulate_turn`;
    from a start within ``centre_radius``, at the angle its travel
    arrives with) ends more than ``plan_tolerance`` from its aim."""
    params = with_plate_anisotropy(params, plate)
    start, goal = check_poses_on_plate(plate, start, goal,
                                       params.model.pad_radius)
    centre = params.model.pressure_centre
    lever = math.hypot(goal[0], goal[1])
    turn = abs(float(wrap_angle(goal[2] - start[2])))
    if turn >= params.angle_tolerance and lever < params.min_lever:
        raise ValueError(
            f"lever arm: goal point {goal[0]*1e3:.1f},{goal[1]*1e3:.1f} mm is "
            f"{lever*1e3:.1f} mm from the plate's centre, less than the "
            f"{params.min_lever*1e3:.1f} mm (min_lever) the precise planner "
            f"needs to turn the plate by {math.degrees(turn):.1f} deg")
    b = belief(params)
    near_start = math.hypot(start[0], start[1]) < params.centre_radius
    ways = []                      # (what, from pose, to point (x, y))
    if not near_start:
        ways.append(("stage 1 (centre) at the start", start, (0.0, 0.0)))
    if lever >= params.centre_radius:
        ways.append(("stage 2 (goal point)", np.array([0.0, 0.0, start[2]]),
                     goal[:2]))
    needed = [(what, aim_above(q, target, centre))
              for what, q, target in ways]
    s_start = None
    if lever >= params.centre_radius:
        if near_start:
            # No stage 1 from a start by the centre of mass: stage 2 heads
            # for its aim S from the start, and its way out turns the
            # plate, by swept area, before the turn begins.
            s_start = travel_turn_start(start, goal, b, params, plate)
            needed.append(("stage 2 (goal point) from the start",
                           travel_angle(start, s_start, b, params)))
        needed.append(("the finish at the goal", hang_angle(goal, centre)))
    check_angles_in_range(needed, params)
    # On an anisotropic plate the finger slides straight at a point at
    # another angle (push_point's).  Its zero-torque way curves instead,
    # onto the plate's x axis near the centre of mass, and the angle it
    # needs there swings past the push angle: one outside the range itself
    # ends at the clamp, where the plate turns and the angle needed grows.
    for what, q, target in ways:
        angle = push_angle(q, target, b, params)
        if not in_range(angle, params):
            raise ValueError(
                f"{what} needs gripper angle {math.degrees(angle):.1f} deg "
                f"on this plate's friction anisotropy "
                f"({params.model.a1:g}, {params.model.a2:g}), outside the "
                f"angle range [{math.degrees(params.angle_min):.1f}, "
                f"{math.degrees(params.angle_max):.1f}] deg")
    if turn >= params.finish_angle and params.plan_tolerance > 0:
        # The plan with the nominal model: stage 2's aim S and the turn
        # from it.  Where the range leaves the turn little tilt, it slides
        # far outwards, and from no S does it end near the goal.
        aim = approach_aim(goal, params, b)
        s, phi = turn_start(start[2], goal, b, params, plate), start[2]
        if s_start is not None:
            s, phi = s_start, travel_rollout(start, s_start, b, params)[2]
        end = simulate_turn((s[0], s[1], phi), goal[2], b, params)
        miss = math.hypot(end[0] - aim[0], end[1] - aim[1])
        if miss > params.plan_tolerance:
            raise ValueError(
                f"turn: the model's turn of {math.degrees(turn):.1f} deg "
                f"to goal point {goal[0]*1e3:.1f},{goal[1]*1e3:.1f} mm ends "
                f"{miss*1e3:.1f} mm from where it must (plan_tolerance "
                f"{params.plan_tolerance*1e3:.1f} mm): the gripper's range "
                f"leaves it too little tilt")


# --- The mode machine ---------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class PreciseMemory:
    """The precise planner's abstract state (immutable).  ``stage``,
    ``reason``, ``pulses`` and ``history`` mean what they mean in
    :class:`~vib2move_drake.planner.PlannerMemory`.  ``phase`` is one of
    "observe", "turn", "pulse", "settle", "stopped"."""
    stage: int = int(Stage.CENTRE)
    phase: str = "observe"
    phase_start: float = 0.0
    hold_xy: tuple = ()
    target_angle: float = math.nan
    turn_from: float = math.nan
    pulse_length: float = 0.0
    pulses: int = 0
    stage_pulses: int = 0
    history: tuple = ()
    reason: str = ""
    stale_since: float = math.nan
    frames: tuple = ()               # q_r of this observation's images
    last_capture: float = -math.inf  # capture time of the newest one, s
    last_q_r: tuple = ()             # the last observation (averaged)
    last_q_e: tuple = ()             # the gripper's pose q_e during it
    pending: tuple = ()              # (start q_r, theta) of the last pulse
    pulse_start: float = 0.0
    records: tuple = ()              # estimation.PulseRecord, every pulse
    fitted: tuple = ()               # (measured, fitted pose) pairs
    estimate: tuple = (0.0,) * estimation.SIZE
    zig: int = 1
    probed: int = 0                  # stage 2's probe pulses made
    target: tuple = ()               # stage 2's aim S (x, y), m
    direct: bool = False             # stage 2 aims along the goal's ray
    trim: float = 0.0                # stage 2's angle trim, rad
    entry_phi: float = math.nan      # q_r's angle when stage 2 began
    best_dist: float = math.inf      # stage 2's least distance to its aim

    def __deepcopy__(self, memo):
        return self


def _fail(memory, t, reason):
    return dataclasses.replace(
        memory, stage=int(Stage.FAILED), phase="stopped", reason=reason,
        history=memory.history + ((int(Stage.FAILED), t, memory.pulses),))


def _enter(memory, stage, t, **changes):
    return dataclasses.replace(
        memory, stage=int(stage), stage_pulses=0,
        history=memory.history + ((int(stage), t, memory.pulses),),
        **changes)


def average_pose(frames):
    """The mean of q_r frames (angles averaged about the first)."""
    first = frames[0][2]
    x = sum(f[0] for f in frames) / len(frames)
    y = sum(f[1] for f in frames) / len(frames)
    phi = first + sum(float(wrap_angle(f[2] - first)) for f in frames) / \
        len(frames)
    return (x, y, float(wrap_angle(phi)))


def decide(memory: PreciseMemory, t: float, q, theta_e: float,
           plate: PlateSpec, goal, params: PrecisePlannerParams):
    """The decision at an observation q (averaged q_r): the memory with the
    stage transitions made and, unless the run ended, the next pulse's
    ``target_angle`` and ``pulse_length`` set (phase "turn")."""
    b = belief(params, memory.estimate)
    centre = b.model.pressure_centre
    for _ in range(4):
        stage = Stage(memory.stage)
        if stage == Stage.CENTRE:
            if memory.records:
                turned = float(wrap_angle(q[2] - memory.records[0].start[2]))
                if abs(turned) > params.guard_turn:
                    return _fail(memory, t, (
                        f"stage 1 turned the plate {math.degrees(turned):.0f}"
                        f" deg (guard_turn): at the range's end it no longer "
                        f"balances the centre of mass above the finger, "
                        f"{_describe(q, goal)} from the goal"))
            # Near the centre the angle to it is ill-conditioned: a
            # zig-zag pulse there may throw the finger anywhere.
            dist = math.hypot(q[0], q[1])
            aim = _near(aim_above(q, centre_aim_point(q, goal, b, params),
                                  centre), 0.0)
            if (dist < params.centre_radius and (
                    memory.stage_pulses >= params.min_centre_pulses
                    or dist < params.near_centre)) or \
                    passed_centre(memory, dist, aim, params) or \
                    memory.stage_pulses >= params.stage_guard + \
                    centre_pulses(memory, b, params):
                # (The guard: a stage 1 that does not converge hands over;
                # stage 2 plans from wherever the finger is.)
                memory = _enter(memory, Stage.GOAL, t, target=())
                continue
            # The zig-zag stays symmetric (an unbalanced one turns the
            # plate one way every pulse): smaller near the range's ends.
            margin = params.tilt_range_margin
            tilt = 0.0 if memory.stage_pulses >= params.zigzag_pulses \
                else max(0.0, min(params.zigzag_tilt,
                                  aim - params.angle_min - margin,
                                  params.angle_max - margin - aim))
            theta = aim + memory.zig * tilt
            duration = min(params.travel_pulse, max(
                params.pulse_duration,
                (dist - params.centre_radius) / b.speed))
            return _pulse(memory, t, _near(theta, theta_e), duration,
                          params, zig=-memory.zig)
        if stage == Stage.GOAL:
            if math.isnan(memory.entry_phi):
                memory = dataclasses.replace(memory, entry_phi=float(q[2]))
            if memory.stage_pulses >= 2 * params.stage_guard or abs(
                    float(wrap_angle(q[2] - memory.entry_phi))) > \
                    params.guard_turn or (plate is not None and float(
                        plate.pad_margin(q, params.model.pad_radius)) < 0):
                memory = _enter(memory, Stage.ORIENTATION, t)
                continue
            target = travel_turn_start(q, goal, b, params, plate)
            dist = math.hypot(q[0] - target[0], q[1] - target[1])
            if not memory.direct and (memory.stage_pulses >=
                                      params.stage_guard or (
                    dist > 2.0 * b.speed * params.pulse_duration
                    and not in_range(travel_angle(q, target, b, params),
                                     params, params.travel_margin))):
                memory = dataclasses.replace(memory, direct=True)
            if memory.direct:
                # S needs an angle at the range's end, where the plate
                # runs away: aim between S and the goal's ray (the goal
                # check keeps its angle in range), as near S as leaves the
                # angle ``travel_margin``, re-planned at each pulse: as the
                # plate turns towards phi_g, S comes back in reach.
                target = feasible_target(q, target, approach_aim(
                    goal, params, b), b, params)
                dist = math.hypot(q[0] - target[0], q[1] - target[1])
            if dist > memory.best_dist + params.guard_distance or \
                    past_aim(q, target, b):
                memory = _enter(memory, Stage.ORIENTATION, t)
                continue
            memory = dataclasses.replace(memory, target=target,
                                         best_dist=min(memory.best_dist,
                                                       dist))
            if memory.probed < params.probes and math.hypot(
                    q[0], q[1]) >= params.probe_radius:
                sign = 1.0 if memory.probed % 2 == 0 else -1.0
                hang = _near(hang_angle(q, centre), theta_e)
                return _pulse(memory, t, hang + sign * params.probe_tilt,
                              params.probe_pulse, params,
                              probed=memory.probed + 1)
            if dist < params.landing_tolerance:
                memory = _enter(memory, Stage.ORIENTATION, t)
                continue
            reach = b.speed * params.pulse_duration
            if dist > 1.2 * reach and not params.travel_mpc:
                point = ray_point(q, target, b, params)
                theta = _near(aim_above(q, point, centre), theta_e)
                return _pulse(memory, t, theta + memory.trim,
                              params.pulse_duration, params)
            if dist > 1.2 * reach:
                theta, duration, _ = travel_pulse(q, target, b, params,
                                                  plate, memory.trim)
                return _pulse(memory, t, _near(theta, theta_e), duration,
                              params)
            theta, duration, predicted = landing_pulse(q, target, b, params,
                                                         plate)
            if dist - predicted < 0.3 * params.landing_tolerance:
                memory = _enter(memory, Stage.ORIENTATION, t)
                continue
            return _pulse(memory, t, theta, duration, params)
        if stage == Stage.ORIENTATION:
            remaining = abs(float(wrap_angle(goal[2] - q[2])))
            if memory.stage_pulses >= params.stage_guard:
                if within(q, goal, params.r_error, params.angle_tolerance):
                    return _done(memory, t, q)
                return _fail(memory, t, (
                    f"no progress: stage orientation after "
                    f"{memory.stage_pulses} pulses (stage_guard), "
                    f"{_describe(q, goal)} from the goal"))
            if remaining >= params.finish_angle:
                return _turn_pulse(memory, t, q, goal, b, params, theta_e,
                                   plate)
            if within(q, goal, params.aim_position, params.aim_angle):
                return _done(memory, t, q)
            theta, duration, cost, here = finish_pulse(
                q, goal, b, params, plate,
                theta_e if params.finish_time_weight > 0 else None)
            if theta is None or cost > FINISH_GAIN * here:
                if within(q, goal, params.r_error, params.angle_tolerance):
                    return _done(memory, t, q)
                if theta is None:
                    return _fail(memory, t, (
                        f"stuck {_describe(q, goal)} from the goal: no "
                        f"pulse the model knows brings it closer"))
            return _pulse(memory, t, _near(theta, theta_e), duration, params)
        return memory
    return memory


def passed_centre(memory: PreciseMemory, dist: float, aim: float,
                  params: PrecisePlannerParams) -> bool:
    """Whether the finger, ``dist`` m from the centre of mass (within
    2 ``centre_radius``), has passed it in stage 1: the last pulse ended
    no nearer than it began (decision poses) and stage 1's angle ``aim``
    (rad) has left the range.  Stage 1 cannot bring it back (that needs
    the gripper about 180 deg from the angle that brought it there): at the
    range's end its pulses run the finger out the far side."""
    if memory.stage_pulses == 0 or not memory.records or \
            dist >= 2.0 * params.centre_radius or in_range(aim, params):
        return False
    start = tuple(memory.records[-1].start)
    before = decision_pose(memory, start, params)
    return dist >= math.hypot(before[0], before[1])


def steer_goal(q, goal_phi: float, b: Belief,
               params: PrecisePlannerParams) -> float:
    """The relative angle, rad, stage 1 steers the plate towards: phi_g,
    or as near it (on the way from q's angle) as keeps the angle that
    slides the finger straight at the centre of mass (:func:`push_angle`:
    on an anisotropic plate up to 13 deg beyond the angle that aims at
    it) ``travel_margin`` plus ``zigzag_tilt`` inside the range."""
    margin = params.travel_margin + params.zigzag_tilt

    def ok(phi):
        aim = _near(push_angle((q[0], q[1], phi), (0.0, 0.0), b, params),
                    0.0)
        return in_range(aim, params, margin)

    need = float(wrap_angle(goal_phi - q[2]))
    if ok(q[2] + need):
        return float(q[2]) + need
    if not ok(q[2]):
        return float(q[2])
    lo, hi = 0.0, 1.0
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(q[2] + mid * need) else (lo, mid)
    return float(q[2]) + lo * need


def centre_aim_point(q, goal, b: Belief, params: PrecisePlannerParams):
    """Stage 1's aim (x, y), m: the centre of mass, or, while the plate
    must turn towards :func:`steer_goal`, a point beside it at a distance
    h across the finger's line to it, so the slide passes the centre of
    mass at about h and the plate turns by h / (r c)^2 per metre of slide
    (the swept-area rule, ``limit_surface.swept_area_turn``).  h is what
    turns the rest of the way within ``steer_share`` of the distance left,
    at most ``steer_offset`` and a third of that distance; 0 within
    ``steer_radius`` of the centre of mass."""
    c = pressure_point(q, b)
    dist = math.hypot(c[0], c[1])
    if params.steer_offset <= 0.0 or dist < max(params.steer_radius,
                                                 1e-6):
        return 0.0, 0.0
    left = float(wrap_angle(steer_goal(q, goal[2], b, params) - q[2]))
    travel = params.steer_share * max(dist - params.centre_radius, 1e-6)
    h = left * b.model.torsion_radius ** 2 / travel
    h = min(max(h, -params.steer_offset), params.steer_offset)
    h = min(max(h, -dist / 3.0), dist / 3.0)
    # d phi = -2 dA / (r c)^2 with dA = (C x dC) / 2: aiming at -h n
    # (n = z x C / |C|) sweeps dA = -h ds / 2 per ds of slide, so
    # d phi = h ds / (r c)^2.
    nx, ny = -c[1] / dist, c[0] / dist
    return -h * nx, -h * ny


def centre_pulses(memory: PreciseMemory, b: Belief,
                  params: PrecisePlannerParams) -> int:
    """The pulses stage 1 needs at the least: its start's distance from
    the centre of mass over a ``travel_pulse`` slide (stage 1's guard is
    ``stage_guard`` more: a start far out is not "no progress")."""
    if not memory.records:
        return 0
    start = memory.records[0].start
    return int(math.hypot(start[0], start[1])
               / (b.speed * params.travel_pulse))


def _describe(q, goal):
    return (f"{math.hypot(q[0] - goal[0], q[1] - goal[1]) * 1e3:.2f} mm, "
            f"{math.degrees(abs(float(wrap_angle(q[2] - goal[2])))):.2f} deg")


def _done(memory, t, q):
    return _enter(memory, Stage.DONE, t, phase="stopped",
                  last_q_r=tuple(q))


TURN_TILTS = tuple(math.radians(v) for v in (75, 67, 60, 52, 45, 37, 30))


def _best_turn_end(q, goal, aim, b, params, plate):
    """(miss, tilt): the tilt whose model turn from q (:func:`simulate_turn`)
    ends nearest ``aim`` (m, plus 1 when the pad ends off the plate)."""
    best = None
    for tilt in TURN_TILTS:
        if tilt > params.turn_tilt + 1e-9:
            continue
        end = simulate_turn(q, goal[2], b, params, tilt)
        miss = math.hypot(end[0] - aim[0], end[1] - aim[1])
        if not pad_ok(end, plate, params):
            miss += 1.0
        if best is None or miss < best[0] - 2e-4:
            best = (miss, tilt)
    return best


#: After a stage-3 pulse that turned the plate past phi_g, the next turn
#: pulse is at most this share of it.
OVERSHOOT_SHRINK = 0.5


def overshoot_limit(memory, goal, params: PrecisePlannerParams) -> float:
    """The longest next stage-3 turn pulse, s: ``OVERSHOOT_SHRINK`` of
    the last one if that turned the plate past phi_g by more than
    ``finish_angle``, else ``max_turn_pulse``.  Where the model turns the
    plate too slowly, turn and counter-turn otherwise overshoot further
    each time (the finger sliding out with each) until the pad reaches the
    edge; the shrinking pulses converge whatever the model's error."""
    entry = next((p for s, _, p in reversed(memory.history)
                  if s == int(Stage.ORIENTATION)), None)
    if entry is None or len(memory.records) <= entry:
        return params.max_turn_pulse
    last = memory.records[-1]
    before = float(wrap_angle(goal[2] - last.start[2]))
    after = float(wrap_angle(goal[2] - last.end[2]))
    if before * after < 0.0 and abs(after) > params.finish_angle:
        return OVERSHOOT_SHRINK * last.duration
    return params.max_turn_pulse


def _turn_pulse(memory, t, q, goal, b, params, theta_e, plate=None):
    """Stage 3's pulse: the tilt (of ``turn_tilt`` and smaller ones) whose
    model turn ends nearest :func:`approach_aim`, as long as the model
    needs to reach phi_g at it (at most ``max_turn_pulse``).  With
    ``turn_search``, also two-pulse plans: a part of that pulse, or a
    zero-torque outward pulse, then the best whole turn; one is taken when
    its model miss is ``turn_search_gain`` (m) smaller: the turn's end
    point then covers an area, not a curve, so it can end on C's ray."""
    aim = approach_aim(goal, params, b)
    miss, tilt = _best_turn_end(q, goal, aim, b, params, plate)
    theta = turn_angle(q, goal[2], b, params, tilt)
    duration = turn_duration(q, theta, goal[2], b, params,
                             params.max_turn_pulse)
    if params.turn_search:
        best = (miss - params.turn_search_gain, theta, duration)
        firsts = []
        for tilt1 in TURN_TILTS:
            if tilt1 > params.turn_tilt + 1e-9:
                continue
            theta1 = turn_angle(q, goal[2], b, params, tilt1)
            full = turn_duration(q, theta1, goal[2], b, params,
                                 params.max_turn_pulse)
            for frac in (0.35, 0.7):
                firsts.append((theta1, frac * full))
        hang = _near(hang_angle(q, b.model.pressure_centre), 0.0)
        for k in (3, 6, 10):
            firsts.append((hang, k * params.update_period))
        for theta1, d1 in firsts:
            d1 = quantise(d1, params)
            after = roll(q, theta1, d1, b, params)
            if not pad_ok(after, plate, params):
                continue
            if abs(wrap_angle(goal[2] - after[2])) < 1e-3:
                m2 = math.hypot(after[0] - aim[0], after[1] - aim[1])
            else:
                m2 = _best_turn_end(after, goal, aim, b, params, plate)[0]
            if m2 < best[0]:
                best = (m2, clamp_angle(theta1, params), d1)
        _, theta, duration = best
    duration = min(duration, overshoot_limit(memory, goal, params))
    if not pad_ok(roll(q, theta, duration, b, params), plate, params):
        # At the range's end the turn has no tilt left and only slides
        # out: stop with the plate held rather than lose it.
        return _fail(memory, t, (
            f"no turn keeps the pad on the plate: at "
            f"{math.degrees(clamp_angle(theta, params)):.1f} deg the "
            f"model's pulse ends with the pad over the edge, "
            f"{_describe(q, goal)} from the goal"))
    return _pulse(memory, t, _near(theta, theta_e), duration, params)


def _pulse(memory, t, theta, duration, params, **changes):
    return dataclasses.replace(
        memory, phase="turn", phase_start=t,
        target_angle=clamp_angle(theta, params),
        pulse_length=quantise(duration, params), **changes)


def _trimmed(trim: float, record, b: Belief, params: PrecisePlannerParams
             ) -> float:
    """Stage 2's trim after ``record``: moved ``trim_gain`` of the way to
    the gripper-angle offset that, by the model's sensitivity, explains the
    turn the model did not predict."""
    start, theta = record.start, record.theta
    predicted = roll(start, theta, record.duration, b, params)
    delta = 0.02
    other = roll(start, theta + delta, record.duration, b, params)
    slope = float(wrap_angle(other[2] - predicted[2])) / delta
    if abs(slope) < 1e-3:
        return trim
    miss = float(wrap_angle(record.end[2] - predicted[2]))
    # The plant at angle theta turned as the model at theta - e would:
    # e ~ -miss / slope, whatever the trim was; the trim tracks e.
    offset = -miss / slope
    trim += params.trim_gain * (offset - trim)
    return min(max(trim, -params.max_trim), params.max_trim)


def start_memory(memory, t, q_e):
    return dataclasses.replace(
        memory, hold_xy=(float(q_e[0]), float(q_e[1])),
        target_angle=float(q_e[2]), phase_start=t,
        history=((memory.stage, t, 0),))


def _observed(memory, t, q_e, plate, goal, params):
    """The averaged observation is in: record the last pulse, refit, and
    decide."""
    q = average_pose(memory.frames)
    margin = float(plate.pad_margin(q, params.model.pad_radius))
    if margin < -params.lost_margin:
        return _fail(memory, t, (
            f"plate lost: the pad overhangs the plate's edge by "
            f"{-margin*1e3:.1f} mm"))
    if memory.pending:
        start, theta, duration = memory.pending
        records = memory.records + (estimation.PulseRecord(
            start, theta, duration, q, tuple(memory.last_q_e),
            tuple(float(v) for v in q_e)),)
        estimate = memory.estimate
        if params.estimate:
            free = [True] * 4 + [bool(params.fit_anisotropy)]
            if params.fit_poses:
                estimate, measured, poses = estimation.fit_with_poses(
                    list(records), params.model, params.slide_speed_estimate,
                    estimate, fit_weights(params), free=free,
                    model_sigma=(params.model_position_sigma,
                                 params.model_angle_sigma),
                    window=params.fit_window, guess=dict(memory.fitted),
                    camera=camera_belief(params))
                memory = dataclasses.replace(memory, fitted=tuple(
                    (tuple(z), tuple(float(v) for v in p))
                    for z, p in zip(measured, poses)))
            else:
                estimate = estimation.fit(
                    list(records), params.model, params.slide_speed_estimate,
                    estimate, fit_weights(params), free=free)
            estimate = tuple(float(v) for v in estimate)
        memory = dataclasses.replace(memory, records=records,
                                     estimate=estimate, pending=())
        if memory.stage == Stage.GOAL and params.trim_gain > 0:
            memory = dataclasses.replace(memory, trim=_trimmed(
                memory.trim, records[-1], belief(params, estimate), params))
    if memory.stage_pulses >= params.max_stage_pulses:
        return _fail(memory, t, (
            f"no progress: stage {Stage(memory.stage).name.lower()} after "
            f"{memory.stage_pulses} pulses, {_describe(q, goal)} from the "
            f"goal"))
    memory = dataclasses.replace(memory, last_q_r=q, frames=(),
                                 last_q_e=tuple(float(v) for v in q_e))
    return decide(memory, t, decision_pose(memory, q, params),
                  float(q_e[2]), plate, goal, params)


def camera_belief(params: PrecisePlannerParams
                  ) -> estimation.CameraBias | None:
    """The camera error the fit models (``fit_camera_bias``), or None."""
    if not params.fit_camera_bias:
        return None
    return estimation.CameraBias(
        params.camera_bias_position, params.camera_bias_angle,
        params.camera_bias_length, params.camera_bias_angle_length)


def decision_pose(memory: PreciseMemory, q, params: PrecisePlannerParams):
    """The pose the decisions use for the averaged observation ``q``
    (q_r: m, m, rad): with ``fit_poses`` and ``decide_on_fit``, the fit's
    estimate of it (the measurement combined with the pulses before it
    through the model), else ``q``.  (``last_q_r`` stays the measurement:
    it is the next pulse's recorded start.)"""
    if params.fit_poses and params.decide_on_fit and memory.fitted:
        return dict(memory.fitted).get(tuple(q), tuple(q))
    return tuple(q)


def frames_needed(memory: PreciseMemory, goal,
                  params: PrecisePlannerParams) -> int:
    """Camera images to average for this observation: ``finish_frames``
    once stage 3 has turned to within ``finish_angle`` of phi_g (the
    finish's millimetre decisions; the plate is stuck, so N images cut the
    white noise by sqrt(N)), else ``frames``."""
    q = memory.last_q_r
    if memory.stage == Stage.ORIENTATION and q and abs(float(wrap_angle(
            goal[2] - q[2]))) < params.finish_angle:
        return max(params.frames, params.finish_frames)
    return params.frames


def precise_step(memory: PreciseMemory, t: float, q_e, q_o, age: float,
                 plate: PlateSpec, goal, params: PrecisePlannerParams,
                 vibrating: bool = False) -> PreciseMemory:
    """One planner update at time ``t`` (s): the next memory (inputs as
    :func:`vib2move_drake.planner.planner_step`'s, without the PI)."""
    if memory.stage >= Stage.DONE:
        return memory
    if not memory.hold_xy:
        memory = start_memory(memory, t, q_e)
    if t > params.time_budget:
        q = memory.last_q_r
        if q and within(q, goal, params.r_error, params.angle_tolerance):
            return _done(memory, t, q)
        return _fail(memory, t, (
            f"time budget of {params.time_budget:g} s used up in stage "
            f"{Stage(memory.stage).name.lower()} after {memory.pulses} "
            f"pulses" + (f", {_describe(q, goal)} from the goal" if q
                         else "")))
    fresh = age <= params.staleness_limit
    if not fresh:
        since = memory.stale_since if memory.stale_since == \
            memory.stale_since else t
        if t - since > params.stale_timeout:
            return _fail(memory, t, (
                f"plate pose stale: {age:.2f} s old (limit "
                f"{params.staleness_limit:g} s) for more than "
                f"{params.stale_timeout:g} s"))
        memory = dataclasses.replace(memory, stale_since=since)
    elif memory.stale_since == memory.stale_since:
        memory = dataclasses.replace(memory, stale_since=math.nan)
    phase = memory.phase
    if phase == "observe":
        capture = t - age
        if not fresh or capture < memory.phase_start - 1e-9 or \
                capture <= memory.last_capture + 1e-9:
            return memory
        q_r = tuple(float(v) for v in limit_surface.finger_in_object(
            q_e, q_o))
        memory = dataclasses.replace(memory, frames=memory.frames + (q_r,),
                                     last_capture=capture)
        if len(memory.frames) < frames_needed(memory, goal, params):
            return memory
        return _observed(memory, t, q_e, plate, goal, params)
    if phase == "turn":
        if abs(float(q_e[2]) - memory.target_angle) <= params.turn_tolerance:
            if not fresh:
                return memory
            return dataclasses.replace(
                memory, phase="pulse", phase_start=t, pulse_start=t,
                pending=(memory.last_q_r, float(q_e[2])))
        if math.isnan(memory.turn_from):
            memory = dataclasses.replace(memory, turn_from=float(q_e[2]))
        allowed = (abs(memory.target_angle - float(q_e[2])) + 0.0) \
            / params.turn_rate + params.turn_timeout + 10.0
        if t - memory.phase_start > allowed:
            return _fail(memory, t, (
                f"gripper did not reach "
                f"{math.degrees(memory.target_angle):.1f} deg (at "
                f"{math.degrees(float(q_e[2])):.1f} deg)"))
        return memory
    if phase == "pulse":
        if t - memory.phase_start >= memory.pulse_length - 1e-9 or \
                not fresh:
            start, theta = memory.pending
            return dataclasses.replace(
                memory, phase="settle", phase_start=t,
                pending=(start, theta, t - memory.pulse_start),
                pulses=memory.pulses + 1,
                stage_pulses=memory.stage_pulses + 1, turn_from=math.nan)
        return memory
    if phase == "settle":
        if vibrating:
            return dataclasses.replace(memory, phase_start=t)
        if t - memory.phase_start >= params.settle_time - 1e-9:
            return dataclasses.replace(memory, phase="observe",
                                       phase_start=t, frames=())
        return memory
    raise RuntimeError(f"unknown planner phase {phase!r}")


def outcome_message(memory) -> str:
    if memory.stage == Stage.DONE:
        return f"planner done: {memory.reason or 'goal reached'}"
    if memory.stage == Stage.FAILED:
        return f"planner failed: {memory.reason}"
    return ""


class PrecisePlanner(PlannerSystem):
    """The precise planner as a Drake system.

    Input ports (station outputs): gripper_pose_measured (3),
    object_pose_measured (3), object_pose_age (1), vibration_state (1).
    Output ports: gripper_pose_command (3), vibration_command (1), stage
    (1) -- those of :class:`~vib2move_drake.planner.StagePlanner` that the
    controller exports.  State: one abstract :class:`PreciseMemory`, a
    periodic unrestricted update every ``update_period`` s
    (:func:`precise_step`); DONE or FAILED end the simulation as the
    paper's planner does.
    """

    def __init__(self, plate: PlateSpec, goal,
                 params: PrecisePlannerParams | None = None):
        params = PrecisePlannerParams() if params is None else params
        super().__init__(plate, goal, with_plate_anisotropy(params, plate),
                         PreciseMemory())

    def _start(self, memory, t, q_e):
        return start_memory(memory, t, q_e)

    def _step(self, context, memory):
        return precise_step(
            memory, context.get_time(), self._q_e.Eval(context),
            self._q_o.Eval(context), float(self._age.Eval(context)[0]),
            self._plate, self._goal, self._params,
            self._vibrating.Eval(context)[0] > 0.5)

"""Pulse experiments on the physics plant, and the check of the
limit-surface model against them (all SI: m, rad, s).

A pulse: the gripper holds still, the plate rests in the grasp, the pads
vibrate for a while, the plate comes to rest again; its displacement
relative to the gripper is a planar twist (:func:`planar_twist`) to compare
with the model's (:func:`model_twist_angle`, :func:`predict_pulses`).
:func:`physics_model_bench` and :func:`physics_table_i` are the paper's
Table I with the physics plant as the hardware.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.systems.analysis import Simulator
from scipy.optimize import minimize_scalar
from tqdm import tqdm

from vib2move_drake import limit_surface, se2
from vib2move_drake.limit_surface import LimitSurfaceParams
from vib2move_drake.physics.params import PhysicsPlantParams
from vib2move_drake.engine import Engine
from vib2move_drake.physics.plate import PhysicsPlate
from vib2move_drake.plates import PlateSpec, get_plate
from vib2move_drake.validation import check_range


# ----------------------------------------------------------------------------
# Twists.

def planar_twist(q_r_before, q_r_after, centre=(0.0, 0.0)):
    """The plate's displacement relative to the gripper as a twist.

    From the finger-in-plate poses before and after (m, m, rad), the rigid
    motion T = X_EO' X_EO^-1 of the plate in the gripper frame E, as the
    twist (vx, vy, omega) whose SE(2) exponential is T, taken at the point
    ``centre`` of E (m): the same form as limit_surface.step_twist
    (m, m, rad).
    """
    # X_EO = q_r^-1, so X_EO' X_EO^-1 = q_r_after^-1 q_r_before.
    T_E = se2.compose(se2.inverse(q_r_after), q_r_before)
    # Shift to the frame C at ``centre`` (E's axes).
    X_CE = np.array([-centre[0], -centre[1], 0.0])
    T = se2.compose(X_CE, se2.compose(T_E, se2.inverse(X_CE)))
    om = se2.wrap_angle(T[2])
    t = T[:2]
    if abs(om) < 1e-12:
        return np.array([t[0], t[1], om])
    half = 0.5 * om
    a = half / math.tan(half)
    V_inv = np.array([[a, half], [-half, a]])
    v = V_inv @ t
    return np.array([v[0], v[1], om])


def twist_angle(xi_a, xi_b, norm_length: float = 1e-3) -> float:
    """Angle between two twists (vx, vy, omega), rad, with the rotation
    weighed by ``norm_length`` (m) as in limit_surface's normalisation."""
    a = np.array([xi_a[0], xi_a[1], xi_a[2] * norm_length])
    b = np.array([xi_b[0], xi_b[1], xi_b[2] * norm_length])
    cos = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.acos(max(-1.0, min(1.0, cos)))


# ----------------------------------------------------------------------------
# Pulses and the model check.

@dataclasses.dataclass
class PulseResult:
    """One vibration pulse on the physics plant (m, m, rad; s).

    ``q_r_before`` after the pre-hold, ``q_r_after`` after the post-hold;
    ``theta_e`` the gripper angle; ``sim_time``, ``wall_time`` and
    ``cpu_time`` the simulated, wall-clock and CPU seconds of the whole
    pulse.
    """
    q_r_start: np.ndarray
    theta_e: float
    duration: float
    q_r_before: np.ndarray
    q_r_after: np.ndarray
    sim_time: float
    wall_time: float
    cpu_time: float = math.nan


def run_pulses(plate: PhysicsPlate, starts, duration: float, *,
               hold: float = 0.02):
    """Runs one pulse from each start on ``plate`` (a PhysicsPlate).

    Args:
        starts: iterable of (q_r, theta_e): the finger in the plate (m, m,
            rad) and the gripper angle in P (rad); the gripper sits at
            (0, 0, theta_e) and holds still.
        duration: vibration time of each pulse, s.
        hold: s without vibration before (the pads take up the load) and
            after (the plate comes to rest).
    Returns:
        list of PulseResult.
    """
    check_range("duration", duration, 0.0, 10.0, "s")
    check_range("hold", hold, 0.0, 10.0, "s")
    out = []
    finger = plate.GetOutputPort("finger_in_object")
    for q_r, theta_e in starts:
        context = plate.CreateDefaultContext()
        plate.GetInputPort("gripper_pose").FixValue(
            context, [0.0, 0.0, float(theta_e)])
        vibration = plate.GetInputPort("vibration").FixValue(context, [0.0])
        plate.set_state(context, (0.0, 0.0, theta_e), q_r)
        simulator = Simulator(plate, context)
        start = time.perf_counter()
        cpu = time.process_time()
        simulator.AdvanceTo(hold)
        before = finger.Eval(context).copy()
        vibration.GetMutableData().set_value(np.array([1.0]))
        simulator.AdvanceTo(hold + duration)
        vibration.GetMutableData().set_value(np.array([0.0]))
        simulator.AdvanceTo(2 * hold + duration)
        after = finger.Eval(context).copy()
        out.append(PulseResult(np.asarray(q_r, float), float(theta_e),
                               duration, before, after,
                               2 * hold + duration,
                               time.perf_counter() - start,
                               time.process_time() - cpu))
    return out


def model_twist_angle(pulse: PulseResult, params: LimitSurfaceParams):
    """Angle (rad) between the pulse's measured twist at C and the model's
    twist direction A w at its start, rotation weighed by norm_length."""
    measured = planar_twist(pulse.q_r_before, pulse.q_r_after,
                            params.pressure_centre)
    model = limit_surface.twist_direction(pulse.q_r_before, pulse.theta_e,
                                          params)
    return twist_angle(measured, model, params.norm_length)


def random_starts(plate_spec: PlateSpec, params: PhysicsPlantParams,
                  count: int, rng: np.random.Generator, *,
                  max_offset: float = 0.035, max_angle: float = 0.5,
                  hold_margin: float = 0.5):
    """``count`` random pulse starts (q_r, theta_e) the grasp can hold.

    The finger lies within ``max_offset`` (m) of the plate's centre and its
    pad fully on the plate, phi and theta_e within +-``max_angle`` (rad),
    and the static load sits inside the pads' friction limit surface
    (uniform patch, c = 2/3) with (F/F_max)^2 + (tau/tau_max)^2 <=
    ``hold_margin`` so the plate holds still between pulses.
    """
    weight = plate_spec.mass * 9.81
    f_max = 2.0 * params.friction * params.grasp_force
    tau_max = f_max * params.pad_radius * 2.0 / 3.0
    ls = LimitSurfaceParams(pad_radius=params.pad_radius)
    hx = min(max_offset, plate_spec.width / 2 - params.pad_radius)
    hy = min(max_offset, plate_spec.height / 2 - params.pad_radius)
    starts = []
    while len(starts) < count:
        q_r = np.array([rng.uniform(-hx, hx), rng.uniform(-hy, hy),
                        rng.uniform(-max_angle, max_angle)])
        theta_e = rng.uniform(-max_angle, max_angle)
        if plate_spec.pad_margin(q_r, params.pad_radius) < 0.0:
            continue
        d = -limit_surface.load_wrench(q_r, theta_e, ls)[2]
        if (weight / f_max) ** 2 + (weight * d / tau_max) ** 2 > hold_margin:
            continue
        starts.append((q_r, theta_e))
    return starts


def predict_pulses(pulses, params: LimitSurfaceParams, slide_speed: float,
                   model_period: float = 0.002):
    """The model's q_r after each pulse, from its ``q_r_before``: (n, 3).

    ``slide_speed`` m/s and ``model_period`` s as in LimitSurfaceSlider: a
    pulse of duration T is round(T / model_period) steps of slide_speed *
    model_period.
    """
    out = []
    for pulse in pulses:
        steps = max(1, round(pulse.duration / model_period))
        path = limit_surface.predict_path(
            pulse.q_r_before, pulse.theta_e, params,
            slide_speed * model_period, steps)
        out.append(path[-1])
    return np.array(out)


def pulse_errors(pulses, predicted):
    """RMSE of predicted vs measured q_r after the pulses: (position m,
    orientation rad)."""
    measured = np.array([p.q_r_after for p in pulses])
    diff = predicted - measured
    pos = math.sqrt(float(np.mean(np.sum(diff[:, :2] ** 2, axis=1))))
    ang = se2.wrap_angle(diff[:, 2])
    return pos, math.sqrt(float(np.mean(ang ** 2)))


def fit_slide_speed(pulses, params: LimitSurfaceParams,
                    model_period: float = 0.002):
    """The slide speed (m/s) minimising the position RMSE on ``pulses``."""
    result = minimize_scalar(
        lambda v: pulse_errors(pulses, predict_pulses(
            pulses, params, v, model_period))[0],
        bounds=(1e-4, 0.2), method="bounded",
        options=dict(xatol=1e-5))
    return float(result.x)


def physics_model_bench(plate_id: int = 1, *, pulses: int = 24,
                        fit_pulses: int = 8, duration: float = 0.1,
                        seed: int = 0,
                        params: PhysicsPlantParams | None = None,
                        c_values=(0.5, 0.6, 2.0 / 3.0, 0.703, 0.8, 0.9, 1.0),
                        model_period: float = 0.002):
    """Table-I-style check of the limit-surface model against the plant.

    Runs ``fit_pulses + pulses`` single pulses of ``duration`` s from random
    held poses (:func:`random_starts`); for each c in ``c_values`` fits the
    slide speed on the first ``fit_pulses`` and scores the other ``pulses``.
    Returns a dict (SI): ``rows`` (c, slide_speed m/s, rmse_position m,
    rmse_orientation rad), ``best_c``, ``baseline`` (RMSE of predicting no
    motion), ``patch`` (pad pressure statistics), ``sim_per_wall`` and
    ``time_step``.
    """
    params = (PhysicsPlantParams() if params is None else params).validate()
    for name, value, low in (("pulses", pulses, 1),
                             ("fit_pulses", fit_pulses, 1)):
        check_range(name, value, low, 10000, "")
    plate_spec = get_plate(plate_id)
    rng = np.random.default_rng(seed)
    starts = random_starts(plate_spec, params, fit_pulses + pulses, rng)
    plant = PhysicsPlate(plate_spec, params)
    results = run_pulses(plant, starts, duration)
    fit, test = results[:fit_pulses], results[fit_pulses:]
    rows = []
    for c in c_values:
        ls = LimitSurfaceParams(pad_radius=params.pad_radius, c=c)
        speed = fit_slide_speed(fit, ls, model_period)
        pos, ang = pulse_errors(test, predict_pulses(test, ls, speed,
                                                     model_period))
        rows.append(dict(c=c, slide_speed=speed, rmse_position=pos,
                         rmse_orientation=ang))
    best = min(rows, key=lambda r: r["rmse_position"])
    baseline = pulse_errors(test, np.array([p.q_r_before for p in test]))
    context = plant.CreateDefaultContext()
    plant.GetInputPort("gripper_pose").FixValue(context, [0.0, 0.0, 0.0])
    plant.GetInputPort("vibration").FixValue(context, [0.0])
    Simulator(plant, context).AdvanceTo(0.005)
    patch = plant.pad_patches(context)[0]
    return dict(rows=rows, best_c=best["c"], baseline=baseline,
                patch=dict(c_limit_surface=patch["mean_radius"]
                           / params.pad_radius,
                           c_gyration=patch["gyration_radius"]
                           / params.pad_radius,
                           area=patch["area"]),
                sim_per_wall=sum(p.sim_time for p in results)
                / sum(p.wall_time for p in results),
                time_step=params.time_step, duration=duration,
                pulses=pulses, fit_pulses=fit_pulses, plate_id=plate_id)


# ----------------------------------------------------------------------------
# Table I on the physics plant: many single pulses, on worker processes.

#: Each worker process's PhysicsPlate per (plate id, params' values): built
#: once.
_WORKER_PLATES = {}


def sample_pulse_starts(plate_ids, params: PhysicsPlantParams, count: int,
                        seed: int):
    """``count`` pulse starts (plate_id, q_r, theta_e) on plates drawn
    uniformly from ``plate_ids``; each from :func:`random_starts` (m, m,
    rad).  Reproducible from ``seed``."""
    rng = np.random.default_rng([seed, 6])
    ids = list(plate_ids)
    out = []
    for _ in range(count):
        plate_id = ids[int(rng.integers(len(ids)))]
        (q_r, theta_e), = random_starts(get_plate(plate_id), params, 1, rng)
        out.append((plate_id, q_r, theta_e))
    return out


def _pulse_job(plate_id, params, starts, duration):
    """Worker: runs the pulses of one job on the process's cached
    PhysicsPlate; list of PulseResult."""
    # PhysicsPlantParams is mutable (unhashable): key on its values.
    key = (plate_id, dataclasses.astuple(params))
    if key not in _WORKER_PLATES:
        _WORKER_PLATES[key] = PhysicsPlate(plate_id, params)
    return run_pulses(_WORKER_PLATES[key], starts, duration)


def run_pulse_starts(starts, params: PhysicsPlantParams, duration: float, *,
                     engine=None, progress: bool = True, chunk: int = 2):
    """Runs one pulse of ``duration`` s from each (plate_id, q_r, theta_e)
    of ``starts`` on ``engine`` (a :class:`vib2move_drake.engine.Engine`;
    default this process), ``chunk`` pulses per task, with a tqdm progress
    bar; PulseResults in the order of ``starts``.  Each worker builds one
    PhysicsPlate per plate and parameters and reuses it."""

    jobs, slots = [], []
    for plate_id in sorted({s[0] for s in starts}):
        mine = [i for i, s in enumerate(starts) if s[0] == plate_id]
        for k in range(0, len(mine), chunk):
            part = mine[k:k + chunk]
            jobs.append((plate_id, params,
                         [(starts[i][1], starts[i][2]) for i in part],
                         duration))
            slots.append(part)
    bar = None
    if progress:
        bar = tqdm(total=len(starts), unit="pulse", desc="physics pulses")
    out = [None] * len(starts)

    def collect(j, results):
        for i, result in zip(slots[j], results):
            out[i] = result
        if bar:
            bar.update(len(slots[j]))

    engine = engine or Engine(workers=0)
    try:
        with engine:
            engine.map(_pulse_job, jobs, on_result=collect)
    finally:
        if bar:
            bar.close()
    return out


def physics_table_i(model: LimitSurfaceParams, *, plate_ids=range(1, 7),
                    pulses: int = 120, fit_pulses: int = 40,
                    duration: float = 0.1, seed: int = 0,
                    params: PhysicsPlantParams | None = None,
                    engine=None, progress: bool = True,
                    model_period: float = 0.002) -> dict:
    """The paper's Table I with the physics plant as the hardware.

    ``fit_pulses + pulses`` single pulses of ``duration`` s from random held
    poses on random plates of ``plate_ids`` (:func:`sample_pulse_starts`);
    the slide speed of ``model`` (the planner's limit surface) is fitted
    on the first ``fit_pulses`` (:func:`fit_slide_speed`), then the model
    predicts the other ``pulses`` from their measured start.  Returns (SI):
    ``slide_speed`` m/s, ``rmse_position`` m, ``rmse_orientation`` rad,
    ``baseline`` (RMSE of predicting no motion), ``per_plate`` rows (plate,
    pulses, rmse_position, rmse_orientation with the common speed,
    slide_speed fitted on that plate's ``fit_pulses`` fit pulses or nan),
    ``sim_per_wall`` and ``sim_per_cpu`` (simulated s per wall s / CPU s
    of one worker).  The pulses run on ``engine`` (a
    :class:`vib2move_drake.engine.Engine`; default this process).
    """
    params = (PhysicsPlantParams() if params is None else params).validate()
    check_range("pulses", pulses, 1, 100000, "")
    check_range("fit_pulses", fit_pulses, 1, 100000, "")
    check_range("duration", duration, 1e-3, 10.0, "s")
    plate_ids = list(plate_ids)
    for plate_id in plate_ids:
        get_plate(plate_id)
    starts = sample_pulse_starts(plate_ids, params, fit_pulses + pulses,
                                 seed)
    results = run_pulse_starts(starts, params, duration, engine=engine,
                               progress=progress)
    fit, test = results[:fit_pulses], results[fit_pulses:]
    speed = fit_slide_speed(fit, model, model_period)
    predicted = predict_pulses(test, model, speed, model_period)
    pos, ang = pulse_errors(test, predicted)
    baseline = pulse_errors(test, np.array([p.q_r_before for p in test]))
    per_plate = []
    for plate_id in plate_ids:
        mine = [k for k in range(pulses)
                if starts[fit_pulses + k][0] == plate_id]
        fit_mine = [p for p, s in zip(fit, starts) if s[0] == plate_id]
        if not mine:
            continue
        p_pos, p_ang = pulse_errors([test[k] for k in mine], predicted[mine])
        per_plate.append(dict(
            plate=plate_id, pulses=len(mine), fit_pulses=len(fit_mine),
            rmse_position=p_pos,
            rmse_orientation=p_ang,
            slide_speed=(fit_slide_speed(fit_mine, model, model_period)
                         if fit_mine else math.nan)))
    return dict(slide_speed=speed, rmse_position=pos, rmse_orientation=ang,
                baseline=baseline, per_plate=per_plate, pulses=pulses,
                fit_pulses=fit_pulses, duration=duration, c=model.c,
                time_step=params.time_step,
                sim_per_wall=sum(p.sim_time for p in results)
                / sum(p.wall_time for p in results),
                sim_per_cpu=sum(p.sim_time for p in results)
                / sum(p.cpu_time for p in results))


# ----------------------------------------------------------------------------
# The planner's model identified on the plant.

#: The torque factors :func:`identify_model` tries.
IDENTIFY_C_VALUES = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0)


def identify_model(model: LimitSurfaceParams, *, plate_ids=range(1, 7),
                   pulses_per_plate: int = 8, duration: float = 0.1,
                   seed: int = 0, params: PhysicsPlantParams | None = None,
                   engine=None, progress: bool = True,
                   c_values=IDENTIFY_C_VALUES,
                   model_period: float = 0.002) -> dict:
    """The limit-surface model fitted to the physics plant, per plate.

    ``pulses_per_plate`` single pulses of ``duration`` s from random held
    poses (:func:`random_starts`) on each plate of ``plate_ids``.  For each
    c of ``c_values`` the slide speed is fitted per plate (the plant's
    slide speed grows with the plate's weight against the grip); the c
    kept is the one with the smallest sum over the plates of the position
    and orientation RMSE, each divided by the no-motion baseline's.
    Returns (SI): ``c``, ``plates`` {plate_id: {slide_speed m/s,
    rmse_position m, rmse_orientation rad, baseline (m, rad)}} at that c,
    ``rows`` (c, score, rmse_position, rmse_orientation over all pulses),
    ``baseline`` (the RMSE of predicting no motion over all pulses, m,
    rad), ``sim_per_cpu``.
    """
    params = (PhysicsPlantParams() if params is None else params).validate()
    check_range("pulses_per_plate", pulses_per_plate, 1, 10000, "")
    plate_ids = list(plate_ids)
    starts = []
    for plate_id in plate_ids:
        rng = np.random.default_rng([seed, 7, plate_id])
        starts += [(plate_id, q, th) for q, th in random_starts(
            get_plate(plate_id), params, pulses_per_plate, rng)]
    results = run_pulse_starts(starts, params, duration, engine=engine,
                               progress=progress)
    by_plate = {p: [r for r, s in zip(results, starts) if s[0] == p]
                for p in plate_ids}
    baselines = {p: pulse_errors(mine, np.array([r.q_r_before
                                                 for r in mine]))
                 for p, mine in by_plate.items()}
    rows, fits = [], {}
    for c in c_values:
        ls = dataclasses.replace(model, c=c)
        plates, score, predicted, measured = {}, 0.0, [], []
        for p, mine in by_plate.items():
            speed = fit_slide_speed(mine, ls, model_period)
            guess = predict_pulses(mine, ls, speed, model_period)
            pos, ang = pulse_errors(mine, guess)
            score += pos / baselines[p][0] + ang / baselines[p][1]
            plates[p] = dict(slide_speed=speed, rmse_position=pos,
                             rmse_orientation=ang, baseline=baselines[p])
            predicted.append(guess)
            measured += mine
        pos, ang = pulse_errors(measured, np.concatenate(predicted))
        rows.append(dict(c=c, score=score, rmse_position=pos,
                         rmse_orientation=ang))
        fits[c] = plates
    best = min(rows, key=lambda r: r["score"])
    baseline = pulse_errors(results, np.array([r.q_r_before
                                               for r in results]))
    return dict(c=best["c"], plates=fits[best["c"]], rows=rows,
                baseline=baseline,
                pulses_per_plate=pulses_per_plate, duration=duration,
                sim_per_cpu=sum(p.sim_time for p in results)
                / sum(p.cpu_time for p in results))

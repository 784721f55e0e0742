"""The simulated station: gripper actuator, arm, plate and camera.

Its parts, each a Drake system with its configuration dataclass:

- :class:`GripperActuator` (:class:`ActuatorConfig`): the gripper's planar
  pose following its command with rate limits (also the hardware station's
  planar rate limiter);
- the plate: :class:`~vib2move_drake.slider.LimitSurfaceSlider`
  (:class:`LimitSurfacePlate`, perturbed by a seeded PlateVariation) or the
  contact-mechanics :class:`~vib2move_drake.physics.PhysicsPlate`
  (:class:`~vib2move_drake.physics.PhysicsPlantParams`);
- :class:`PoseSensor` (:class:`PoseSensorConfig`): a camera with seeded
  noise, a frame rate and a latency.

:func:`build_sim_station` wires them into a Diagram exporting the port names
of :mod:`vib2move_drake.ports`.  Units SI (m, rad, s).
"""

# No `from __future__ import annotations`: yaml_load_typed reads the
# config dataclasses' field types at run time.

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import (BasicVector, DiagramBuilder,
                                       EventStatus, LeafSystem)
from pydrake.systems.primitives import PassThrough

from vib2move_drake import ports
from vib2move_drake.physics import PhysicsPlantParams, PhysicsPlate
from vib2move_drake.plates import get_plate
from vib2move_drake.robot.systems import add_arm
from vib2move_drake.slider import LimitSurfaceSlider, PlateVariation
from vib2move_drake.validation import check_range


@dataclasses.dataclass
class ActuatorConfig:
    """The gripper's planar rate limits: turning rate, rad/s; translation
    speed, m/s; update period, s."""
    max_turn_rate: float = 1.0
    max_speed: float = 0.05
    update_period: float = 0.01

    def validate(self):
        check_range("max_turn_rate", self.max_turn_rate, 1e-3, 50.0, "rad/s")
        check_range("max_speed", self.max_speed, 1e-4, 10.0, "m/s")
        check_range("update_period", self.update_period, 1e-4, 1.0, "s")
        return self


@dataclasses.dataclass
class PoseSensorConfig:
    """The plate-pose camera: white Gaussian noise (std) on position, m,
    and angle, rad; frame rate, Hz; latency from capture to output, s; and
    a correlated, pose-dependent error (``bias_*``).

    A real tag tracker's error is partly a smooth function of where the
    tag is (calibration, lens distortion, tag corners): two images of the
    same pose share it, so averaging images does not remove it.  The
    simulated camera adds to every image a bias b(q_o) that is a fixed,
    seeded smooth random field of the true pose q_o = (x, y, theta): a sum
    of ``bias_features`` random cosines (random Fourier features of a
    Gaussian process with squared-exponential correlation), with RMS
    ``bias_position`` m on x and y and ``bias_angle`` rad on theta, and
    correlation lengths ``bias_length`` m in position and
    ``bias_angle_length`` rad in angle.  ``bias_position = bias_angle = 0``
    turns it off.
    """
    position_noise: float = 0.001
    angle_noise: float = math.radians(0.5)
    rate: float = 30.0
    latency: float = 0.05
    bias_position: float = 0.0005
    bias_angle: float = math.radians(0.25)
    bias_length: float = 0.02
    bias_angle_length: float = 0.3
    bias_features: int = 32

    def validate(self):
        check_range("position_noise", self.position_noise, 0.0, 0.1, "m")
        check_range("angle_noise", self.angle_noise, 0.0, 1.0, "rad")
        check_range("rate", self.rate, 0.1, 1000.0, "Hz")
        check_range("latency", self.latency, 0.0, 5.0, "s")
        check_range("bias_position", self.bias_position, 0.0, 0.1, "m")
        check_range("bias_angle", self.bias_angle, 0.0, 1.0, "rad")
        check_range("bias_length", self.bias_length, 1e-4, 10.0, "m")
        check_range("bias_angle_length", self.bias_angle_length, 1e-3,
                    100.0, "rad")
        check_range("bias_features", self.bias_features, 1, 4096)
        if int(self.bias_features) != self.bias_features:
            raise ValueError(f"bias_features must be a whole number, got "
                             f"{self.bias_features!r}")
        return self


class PoseBias:
    """The camera's correlated error b(q_o) (:class:`PoseSensorConfig`):
    a seeded smooth random field of the pose, (3,) m, m, rad.

    b_i(q) = sigma_i sqrt(2 / K) sum_k cos(w_ik . s(q) + c_ik), with s(q) =
    (x / bias_length, y / bias_length, theta / bias_angle_length), w_ik
    standard normal and c_ik uniform in [0, 2 pi): over seeds, a Gaussian
    process with variance sigma_i^2 and correlation exp(-|s - s'|^2 / 2).
    """

    def __init__(self, config: PoseSensorConfig, seed: int):
        count = int(config.bias_features)
        rng = np.random.default_rng([int(seed), 7])
        self._w = rng.standard_normal((3, count, 3))
        self._c = rng.uniform(0.0, 2.0 * math.pi, (3, count))
        self._scale = np.array([1.0 / config.bias_length,
                                1.0 / config.bias_length,
                                1.0 / config.bias_angle_length])
        self._sigma = np.array([config.bias_position, config.bias_position,
                                config.bias_angle]) * math.sqrt(2.0 / count)
        self._off = not np.any(self._sigma)

    def __call__(self, q_o) -> np.ndarray:
        """The bias at pose(s) q_o, shape (3,) or (n, 3)."""
        q = np.asarray(q_o, dtype=float)
        if self._off:
            return np.zeros(q.shape)
        s = q[..., None, :] * self._scale            # (..., 1, 3)
        out = [np.cos((s * self._w[i]).sum(-1) + self._c[i]).sum(-1)
               for i in range(3)]
        return np.stack(out, axis=-1) * self._sigma


@dataclasses.dataclass
class VariationConfig:
    """How the simulated limit-surface plate differs from the planner's
    model, sampled per run from the seed (:func:`sample_variation`).
    ``enabled`` false (``--ideal``) makes the plate the planner's model.

    Attributes:
        pressure_centre_max_offset: the true pressure centre's offset from the
            pad centre, uniform in [-max, max] on each axis of E, m.
        rc_scale_range: r c is scaled by a factor uniform in this range.
        step_noise: relative half-width of the uniform noise on each step.
        use_plate_anisotropy: use the plate's ``anisotropy`` from plates.yaml.
    """
    enabled: bool = True
    pressure_centre_max_offset: float = 0.002
    rc_scale_range: list[float] = dataclasses.field(
        default_factory=lambda: [0.8, 1.2])
    step_noise: float = 0.3
    use_plate_anisotropy: bool = True

    def validate(self):
        check_range("variation.pressure_centre_max_offset",
                    self.pressure_centre_max_offset, 0.0, 0.015, "m")
        if len(self.rc_scale_range) != 2 or not (
                0.2 <= self.rc_scale_range[0] <= self.rc_scale_range[1]
                <= 5.0):
            raise ValueError(f"variation.rc_scale_range = "
                             f"{list(self.rc_scale_range)}; expected "
                             f"[low, high] with 0.2 <= low <= high <= 5")
        check_range("variation.step_noise", self.step_noise, 0.0, 0.9)
        return self


@dataclasses.dataclass
class LimitSurfacePlate:
    """The simulated plate by the limit-surface model (LimitSurfaceSlider):
    its sliding speed while vibrating, m/s; its step, s; and how it differs
    from the planner's model."""
    slide_speed: float = 0.02
    update_period: float = 0.002
    variation: VariationConfig = dataclasses.field(
        default_factory=VariationConfig)

    def validate(self):
        check_range("slide_speed", self.slide_speed, 1e-5, 1.0, "m/s")
        check_range("update_period", self.update_period, 1e-5, 1.0, "s")
        self.variation.validate()
        return self


def rate_limited_step(q_e, command, max_turn_rate: float, max_speed: float,
                      dt: float) -> list[float]:
    """q_e moved towards ``command`` for ``dt`` s at most at ``max_speed``
    (m/s, along the straight line) and ``max_turn_rate`` (rad/s)."""
    x, y, theta = (float(v) for v in q_e)
    cx, cy, ctheta = (float(v) for v in command)
    dx, dy = cx - x, cy - y
    dist = math.hypot(dx, dy)
    reach = max_speed * dt
    if dist <= reach:
        x, y = cx, cy
    else:
        x, y = x + dx * reach / dist, y + dy * reach / dist
    limit = max_turn_rate * dt
    return [x, y, theta + min(max(ctheta - theta, -limit), limit)]


class GripperActuator(LeafSystem):
    """The gripper's planar pose, following its command with rate limits.

    Input port ``gripper_pose_command`` (3): q_e desired (m, m, rad).
    Output port ``gripper_pose_measured`` (3): q_e (the state).
    Every ``config.update_period`` s the pose moves towards the command by
    at most the rate limits of ``config`` (ActuatorConfig) times the period.
    """

    def __init__(self, config: ActuatorConfig, initial_pose=(0.0, 0.0, 0.0)):
        super().__init__()
        self._config = config.validate()
        self._command = self.DeclareVectorInputPort(
            ports.GRIPPER_POSE_COMMAND, 3)
        self._q_e = self.DeclareDiscreteState(
            np.asarray(initial_pose, dtype=float))
        self.DeclareStateOutputPort(ports.GRIPPER_POSE_MEASURED, self._q_e)
        self.DeclarePeriodicDiscreteUpdateEvent(config.update_period, 0.0,
                                                self._update)

    def _update(self, context, discrete_state):
        q_e = context.get_discrete_state(self._q_e).value()
        command = self._command.Eval(context)
        if np.array_equal(q_e, command):
            return EventStatus.DidNothing()
        c = self._config
        discrete_state.get_mutable_vector(self._q_e).SetFromVector(
            rate_limited_step(q_e, command, c.max_turn_rate, c.max_speed,
                              c.update_period))
        return EventStatus.Succeeded()


class PoseSensor(LeafSystem):
    """A camera measuring the plate's planar pose.

    Input port ``object_pose_true`` (3): q_o (m, m, rad).
    Output ports: ``object_pose_measured`` (3), the newest image whose
    latency has passed, with Gaussian noise (std ``position_noise`` m on x
    and y, ``angle_noise`` rad on theta); ``object_pose_age`` (1), s since
    that image was taken (inf before the first one is out).
    Images are taken every 1 / ``rate`` s from t = 0 and come out
    ``latency`` s later.  The noise is a table drawn from ``seed``, indexed
    by the image count (discrete state), so a seed fixes a run.  Every
    image also carries the correlated error :class:`PoseBias` of the true
    pose (the same for the same pose; seeded by ``seed`` too).
    """

    def __init__(self, config: PoseSensorConfig, seed: int = 0,
                 table_size: int = 8192):
        super().__init__()
        config.validate()
        self._period = 1.0 / config.rate
        self._latency = config.latency
        self._slots = int(math.floor(config.latency * config.rate + 1e-9)) + 2
        rng = np.random.default_rng(seed)
        sigma = np.array([config.position_noise, config.position_noise,
                          config.angle_noise])
        self._noise = (rng.standard_normal((table_size, 3)) * sigma).tolist()
        self._bias = PoseBias(config, seed)
        self._true = self.DeclareVectorInputPort(ports.OBJECT_POSE_TRUE, 3)
        # State: [image count, then per slot (x, y, theta, t_capture)].
        initial = np.zeros(1 + 4 * self._slots)
        initial[4::4] = -np.inf
        self._buffer = self.DeclareDiscreteState(initial)
        prerequisites = {self.time_ticket(),
                         self.discrete_state_ticket(self._buffer)}
        self.DeclareVectorOutputPort(
            ports.OBJECT_POSE_MEASURED, 3, self._calc_pose,
            prerequisites_of_calc=prerequisites)
        self.DeclareVectorOutputPort(
            ports.OBJECT_POSE_AGE, 1, self._calc_age,
            prerequisites_of_calc=prerequisites)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0,
                                                self._capture)

    @property
    def slots(self) -> int:
        """How many images the buffer holds (latency over frame period,
        plus two)."""
        return self._slots

    def image(self, true_pose, count: int) -> list[float]:
        """Image number ``count`` of the plate at ``true_pose`` (q_o; m, m,
        rad): the pose plus its white noise and the correlated bias."""
        noise = self._noise[count % len(self._noise)]
        bias = self._bias(true_pose)
        return [float(true_pose[i]) + noise[i] + float(bias[i])
                for i in range(3)]

    def _capture(self, context, discrete_state):
        buffer = context.get_discrete_state(self._buffer)
        count = int(buffer.GetAtIndex(0))
        slot = 1 + 4 * (count % self._slots)
        out = discrete_state.get_mutable_vector(self._buffer)
        pose = self.image(self._true.Eval(context), count)
        out.SetAtIndex(0, count + 1)
        for i in range(3):
            out.SetAtIndex(slot + i, pose[i])
        out.SetAtIndex(slot + 3, context.get_time())
        return EventStatus.Succeeded()

    def _newest(self, context):
        """(slot start index, capture time) of the newest image out by now,
        or None (plain Python: the buffer has a few slots)."""
        state = context.get_discrete_state(self._buffer).value().tolist()
        cutoff = context.get_time() - self._latency + 1e-9
        best, best_t = None, -math.inf
        for start in range(1, len(state), 4):
            t = state[start + 3]
            if best_t < t <= cutoff:
                best, best_t = start, t
        if best is None:
            return None
        return state[best:best + 3], best_t

    def _calc_pose(self, context, output: BasicVector):
        newest = self._newest(context)
        output.SetFromVector(newest[0] if newest else [0.0, 0.0, 0.0])

    def _calc_age(self, context, output: BasicVector):
        newest = self._newest(context)
        output.SetAtIndex(0, context.get_time() - newest[1] if newest
                          else math.inf)


def seeds(seed: int) -> dict[str, int]:
    """Independent child seeds of a scenario's ``seed`` for the plate's
    differences ("variation"), its step noise ("steps") and the camera
    ("sensor")."""
    children = np.random.SeedSequence(int(seed)).spawn(3)
    names = ("variation", "steps", "sensor")
    return {name: int(child.generate_state(1)[0])
            for name, child in zip(names, children)}


def sample_variation(config: VariationConfig, seed: int,
                     anisotropy=(1.0, 1.0)) -> PlateVariation:
    """The simulated plate's differences for ``seed`` (a Scenario's seed).

    ``anisotropy`` is the plate's (a1, a2) from plates.yaml.  Off (the
    planner's model, exactly) when ``config.enabled`` is false.
    """
    child = seeds(seed)
    if not config.enabled:
        return PlateVariation(seed=child["steps"])
    config.validate()
    low, high = config.rc_scale_range
    rng = np.random.default_rng(child["variation"])
    offset = rng.uniform(-1.0, 1.0, 2) * config.pressure_centre_max_offset
    return PlateVariation(
        pressure_centre_offset=[float(v) for v in offset],
        rc_scale=float(rng.uniform(low, high)),
        anisotropy=[float(v) for v in (anisotropy if
                                       config.use_plate_anisotropy
                                       else (1.0, 1.0))],
        step_noise=config.step_noise,
        seed=child["steps"])


def scenario_variation(scenario) -> PlateVariation | None:
    """The seeded PlateVariation of ``scenario``'s limit-surface plate, or
    None when its station simulates no such plate."""
    plate = scenario.simulated_plate
    if not isinstance(plate, LimitSurfacePlate):
        return None
    return sample_variation(plate.variation, scenario.seed, get_plate(
        scenario.task.object_id).anisotropy)


def build_plate(scenario, variation=None):
    """The simulated plate of ``scenario``'s station (SI).

    LimitSurfacePlate: a LimitSurfaceSlider believing in the planner's
    model, perturbed by ``variation`` (default the seed's).
    PhysicsPlantParams: a PhysicsPlate whose carrier and plate start at rest
    at ``task.gripper_start`` and ``task.start`` -- the gripper actuator's
    initial pose, so the carrier's PD does not jerk the plate at t = 0.
    Both have inputs gripper_pose, vibration and outputs finger_in_object,
    object_pose.
    """
    config = scenario.simulated_plate
    if isinstance(config, PhysicsPlantParams):
        return PhysicsPlate(
            get_plate(scenario.task.object_id), config,
            initial_gripper_pose=scenario.task.gripper_start,
            initial_finger_in_object=scenario.task.start)
    config.validate()
    if variation is None:
        variation = scenario_variation(scenario)
    return LimitSurfaceSlider(
        scenario.planner.model, slide_speed=config.slide_speed,
        update_period=config.update_period,
        initial_finger_in_object=scenario.task.start,
        variation=variation)


def true_pressure_centre(scenario, variation=None):
    """The simulated plate's true pressure centre (m, in E): the planner's
    estimate moved by the plate variation (limit surface), else the
    planner's estimate."""
    centre = list(scenario.planner.model.pressure_centre)
    if isinstance(scenario.simulated_plate, LimitSurfacePlate):
        variation = variation or scenario_variation(scenario)
        return [c + o for c, o in zip(centre,
                                      variation.pressure_centre_offset)]
    return centre


def build_sim_station(scenario, *, variation=None):
    """The simulated station Diagram for ``scenario`` (a Scenario whose
    station is a SimStation).

    Inputs: gripper_pose_command (3), vibration_command (1).  Outputs:
    gripper_pose_measured, object_pose_measured, object_pose_age,
    vibration_state, and (simulation only) object_pose_true,
    finger_in_object_true; with ``scenario.robot.enabled`` the iiwa sits
    between the actuator and the plate (gripper_pose_measured is the FK of
    its joints) and iiwa_position_measured (7) is exported.  ``variation``
    (a PlateVariation) overrides the one sampled from the scenario's seed.
    The plate starts at ``task.start`` (finger in plate), the gripper at
    ``task.gripper_start``.
    """
    station = scenario.station
    builder = DiagramBuilder()
    actuator = builder.AddNamedSystem("gripper", GripperActuator(
        scenario.actuator, initial_pose=scenario.task.gripper_start))
    plate = builder.AddNamedSystem("plate", build_plate(scenario, variation))
    sensor = builder.AddNamedSystem("camera", PoseSensor(
        station.camera, seed=seeds(scenario.seed)["sensor"]))
    vibration = builder.AddNamedSystem("pads", PassThrough(1))
    gripper_pose = actuator.get_output_port()
    if scenario.robot.enabled:   # the arm between the actuator and plate
        ik, fk = add_arm(builder, scenario.robot.validate(), gripper_pose,
                         initial_pose=scenario.task.gripper_start)
        gripper_pose = fk.get_output_port()
        builder.ExportOutput(ik.GetOutputPort("iiwa_position_command"),
                             ports.IIWA_POSITION_MEASURED)
    builder.Connect(gripper_pose, plate.GetInputPort("gripper_pose"))
    builder.Connect(plate.GetOutputPort("object_pose"),
                    sensor.get_input_port())
    builder.ExportInput(actuator.get_input_port(), ports.GRIPPER_POSE_COMMAND)
    builder.ExportInput(vibration.get_input_port(), ports.VIBRATION_COMMAND)
    builder.Connect(vibration.get_output_port(),
                    plate.GetInputPort("vibration"))
    builder.ExportOutput(gripper_pose, ports.GRIPPER_POSE_MEASURED)
    builder.ExportOutput(sensor.GetOutputPort(ports.OBJECT_POSE_MEASURED),
                         ports.OBJECT_POSE_MEASURED)
    builder.ExportOutput(sensor.GetOutputPort(ports.OBJECT_POSE_AGE),
                         ports.OBJECT_POSE_AGE)
    builder.ExportOutput(vibration.get_output_port(), ports.VIBRATION_STATE)
    builder.ExportOutput(plate.GetOutputPort("object_pose"),
                         ports.OBJECT_POSE_TRUE)
    builder.ExportOutput(plate.GetOutputPort("finger_in_object"),
                         ports.FINGER_IN_OBJECT_TRUE)
    return builder

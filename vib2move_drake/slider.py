"""The simulated plate: the limit-surface model as a Drake LeafSystem."""


import dataclasses

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from vib2move_drake import limit_surface
from vib2move_drake.limit_surface import LimitSurfaceParams
from vib2move_drake.validation import check_range

#: The vibration command is "on" above this value (inputs are 0 or 1).
VIBRATION_ON_THRESHOLD = 0.5


@dataclasses.dataclass
class PlateVariation:
    """How a simulated plate differs from the model a planner uses.

    All off by default (the plate is the planner's model).

    Attributes:
        pressure_centre_offset: true pressure centre's (x, y) offset from the
            nominal one, in the gripper contact frame E, m.
        rc_scale: factor on the torsional radius r c (via c).
        anisotropy: the limit surface's force semi-axes (a1, a2) along the
            plate's x and y (1, 1 is isotropic).
        step_noise: relative half-width of uniform noise on each step's
            length (0.3 means each step is the nominal one times U[0.7, 1.3]).
        seed: seed of the step noise; the same seed gives the same plate.
    """
    pressure_centre_offset: list[float] = dataclasses.field(
        default_factory=lambda: [0.0, 0.0])
    rc_scale: float = 1.0
    anisotropy: list[float] = dataclasses.field(
        default_factory=lambda: [1.0, 1.0])
    step_noise: float = 0.0
    seed: int = 0

    def __post_init__(self):
        check_range("rc_scale", self.rc_scale, 0.2, 5.0, "")
        check_range("step_noise", self.step_noise, 0.0, 0.9, "")
        for name, value in (("pressure_centre_offset",
                             self.pressure_centre_offset),
                            ("anisotropy", self.anisotropy)):
            if len(value) != 2:
                raise ValueError(f"{name} must be a pair, got {value!r}")

    def apply(self, nominal: LimitSurfaceParams) -> LimitSurfaceParams:
        """The true plate's parameters, from the planner's ``nominal`` ones."""
        cx, cy = nominal.pressure_centre
        ox, oy = self.pressure_centre_offset
        return dataclasses.replace(
            nominal,
            c=nominal.c * self.rc_scale,
            a1=nominal.a1 * self.anisotropy[0],
            a2=nominal.a2 * self.anisotropy[1],
            pressure_centre=(cx + ox, cy + oy))

    def step_factors(self, count: int = 4096) -> np.ndarray:
        """A table of ``count`` step-length factors, reproducible per seed."""
        rng = np.random.default_rng(self.seed)
        return 1.0 + self.step_noise * rng.uniform(-1.0, 1.0, size=count)


class LimitSurfaceSlider(LeafSystem):
    """A plate held between vibrating fingertips, by the limit-surface model.

    Input ports:
        gripper_pose: q_e = (x, y, theta) of the finger contact centre in P
            (m, m, rad).
        vibration: 1 to vibrate, 0 to hold (on above 0.5).
    Output ports:
        finger_in_object: q_r = (x, y, phi), the finger in the plate frame
            (m, m, rad); this is the state.
        object_pose: q_o = (x, y, theta) of the plate's centre of mass in P.

    Without vibration the plate rides with the gripper (q_r is constant).
    With vibration, every ``update_period`` (s) the model advances one step
    of length ``slide_speed * update_period`` (slide_speed in m/s), times the
    plate's step-noise factor.  State (discrete): q_r, and the count of steps
    taken (it indexes the noise table, so a seed fixes the run).

    ``params`` are the true plate's (see :meth:`PlateVariation.apply`).
    """

    def __init__(self, params: LimitSurfaceParams | None = None, *,
                 slide_speed: float = 0.02, update_period: float = 0.002,
                 initial_finger_in_object=(0.0, 0.04, 0.0),
                 variation: PlateVariation | None = None):
        super().__init__()
        check_range("slide_speed", slide_speed, 1e-5, 1.0, "m/s")
        check_range("update_period", update_period, 1e-5, 1.0, "s")
        variation = variation or PlateVariation()
        self._params = variation.apply(
            params or LimitSurfaceParams()).validate()
        self._step = slide_speed * update_period
        self._factors = variation.step_factors().tolist()
        self._gripper_pose = self.DeclareVectorInputPort("gripper_pose", 3)
        self._vibration = self.DeclareVectorInputPort("vibration", 1)
        self._q_r = self.DeclareDiscreteState(
            np.asarray(initial_finger_in_object, dtype=float))
        self._count = self.DeclareDiscreteState(1)
        self.DeclareStateOutputPort("finger_in_object", self._q_r)
        self.DeclareVectorOutputPort(
            "object_pose", 3, self._calc_object_pose,
            prerequisites_of_calc={
                self._gripper_pose.ticket(),
                self.discrete_state_ticket(self._q_r)})
        self.DeclarePeriodicDiscreteUpdateEvent(
            update_period, 0.0, self._update)

    @property
    def params(self) -> LimitSurfaceParams:
        """The true plate's limit-surface parameters."""
        return self._params

    @property
    def nominal_step(self) -> float:
        """The step length per update before noise, m."""
        return self._step

    def set_finger_in_object(self, context, q_r):
        """Sets the state q_r (m, m, rad) in ``context``."""
        context.SetDiscreteState(self._q_r, np.asarray(q_r, dtype=float))

    def _calc_object_pose(self, context, output: BasicVector):
        q_e = self._gripper_pose.Eval(context)
        q_r = context.get_discrete_state(self._q_r).value()
        output.SetFromVector(limit_surface.object_pose(q_e, q_r))

    def _update(self, context, discrete_state):
        if self._vibration.Eval(context)[0] <= VIBRATION_ON_THRESHOLD:
            return
        theta_e = self._gripper_pose.Eval(context)[2]
        count = int(context.get_discrete_state(self._count).GetAtIndex(0))
        delta = self._step * self._factors[count % len(self._factors)]
        q_r = limit_surface.step(
            context.get_discrete_state(self._q_r).value(), theta_e,
            self._params, delta)
        discrete_state.get_mutable_vector(self._q_r).SetFromVector(q_r)
        discrete_state.get_mutable_vector(self._count).SetAtIndex(
            0, count + 1)

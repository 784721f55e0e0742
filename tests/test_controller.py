"""The PI correction: the law, anti-windup, reset, and the LeafSystem's
once-per-observation integration."""

import math

import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import Simulator

from vib2move_drake.controller import (PIController, PIParams,
                                       build_controller, pi_integrate,
                                       pi_output)
from vib2move_drake.planner import (PI_ERROR, PI_FEEDFORWARD, PI_GAIN,
                                    PI_SAMPLE, STAGE, PlannerParams)
from vib2move_drake.plates import get_plate

PARAMS = PIParams(kp=[0.3, 0.3, 0.0], ki=[0.5, 0.5, 0.5],
                  correction_limit=[0.3, 0.3, math.radians(30)],
                  integral_limit=[0.3, 0.3, math.radians(30)])
#: The gripper's angle range (the planner's), rad.
ANGLES = (-1.2, 1.5)


def test_output_is_feedforward_plus_correction_clamped_to_the_angle_range():
    assert pi_output(0.1, 0.2, 0.05, 1, PARAMS, ANGLES) == pytest.approx(
        0.2 + 0.3 * 0.1 + 0.05)
    # The correction is bounded by its limit ...
    assert pi_output(5.0, 0.2, 0.0, 1, PARAMS, ANGLES) == pytest.approx(0.5)
    # ... and the angle by the gripper's range [-1.2, 1.5] rad.
    assert pi_output(0.5, 1.4, 0.2, 1, PARAMS, ANGLES) == pytest.approx(1.5)
    assert pi_output(-0.5, -1.1, -0.2, 2, PARAMS, ANGLES) == pytest.approx(-1.2)
    # Outside stages 1-3 (done, failed) no correction is applied.
    assert pi_output(0.5, 0.3, 0.2, 4, PARAMS, ANGLES) == pytest.approx(0.3)


def test_integral_anti_windup():
    assert pi_integrate(0.1, 0.0, 0.0, 3, PARAMS, ANGLES) == pytest.approx(0.05)
    # Clamped to the correction limit.
    assert pi_integrate(1.0, 0.0, 0.5, 3, PARAMS, ANGLES) == pytest.approx(
        math.radians(30))
    # Frozen while the output sits at the range's end in the error's
    # direction; free to come back.
    assert pi_integrate(0.2, 1.45, 0.1, 1, PARAMS, ANGLES) == pytest.approx(0.1)
    assert pi_integrate(-0.2, 1.45, 0.1, 1, PARAMS, ANGLES) == pytest.approx(0.0)


def _pi_simulator(params=PARAMS):
    pi = PIController(params, angle_min=ANGLES[0], angle_max=ANGLES[1],
                      update_period=0.01)
    simulator = Simulator(pi)
    context = simulator.get_mutable_context()
    values = {PI_ERROR: 0.1, PI_FEEDFORWARD: 0.4, PI_SAMPLE: 1.0, STAGE: 3.0,
              PI_GAIN: 1.0}
    for name, value in values.items():
        pi.GetInputPort(name).FixValue(context, [value])
    return pi, simulator, context


def test_integrates_once_per_observation_not_per_tick():
    pi, simulator, context = _pi_simulator()
    simulator.AdvanceTo(0.2)                    # 20 updates, one sample
    assert pi.integral(context) == pytest.approx(0.05)
    pi.GetInputPort(PI_SAMPLE).FixValue(context, [2.0])
    simulator.AdvanceTo(0.4)
    assert pi.integral(context) == pytest.approx(0.10)
    angle = pi.GetOutputPort("angle_command").Eval(context)[0]
    assert angle == pytest.approx(0.4 + 0.0 * 0.1 + 0.10)


def test_integral_resets_when_the_stage_changes():
    pi, simulator, context = _pi_simulator()
    simulator.AdvanceTo(0.1)
    assert pi.integral(context) == pytest.approx(0.05)
    pi.GetInputPort(STAGE).FixValue(context, [1.0])
    # The output drops the old stage's integral at once ...
    assert pi.GetOutputPort("angle_command").Eval(context)[0] == \
        pytest.approx(0.4 + 0.3 * 0.1)
    pi.GetInputPort(PI_SAMPLE).FixValue(context, [2.0])
    simulator.AdvanceTo(0.2)
    # ... and the new one starts from zero.
    assert pi.integral(context) == pytest.approx(0.05)


def test_without_integral_keeps_the_proportional_gains():
    p = PARAMS.without_integral()
    assert p.ki == [0.0, 0.0, 0.0] and p.kp == PARAMS.kp
    assert PARAMS.ki == [0.5, 0.5, 0.5]           # a copy: PARAMS unchanged
    with pytest.raises(ValueError, match=r"kp must have 3 values"):
        PIParams(kp=[1.0, 2.0]).validate()
    with pytest.raises(ValueError, match=r"ki\[1\] = -1 is out of range"):
        PIParams(ki=[0.0, -1.0, 0.0]).validate()


def test_params_default_explicitly_and_load_from_yaml():
    default = PIParams()
    assert default.integral_limit == [0.005, 0.005, math.radians(30.0)]
    assert default.validate() is default
    params = yaml_load_typed(schema=PIParams, data="""
kp: [0.1, 0.2, 0.0]
integral_limit: [0.004, 0.004, 0.3]
""", defaults=PIParams())
    assert params.validate().kp == [0.1, 0.2, 0.0]
    assert params.ki == default.ki
    assert params.integral_limit == [0.004, 0.004, 0.3]
    with pytest.raises(ValueError, match=r"integral_limit\[2\] = 11 is out "
                                         r"of range; accepted range is "
                                         r"\[0, 10\]"):
        PIParams(integral_limit=[0.0, 0.0, 11.0]).validate()
    # The PI checks its parameters and its angle range.
    with pytest.raises(ValueError, match=r"correction_limit must have 3"):
        PIController(PIParams(correction_limit=[0.1]), angle_min=-1.0,
                     angle_max=1.0, update_period=0.01)
    with pytest.raises(ValueError, match=r"angle_min 1 rad must be below "
                                         r"angle_max 0.5 rad"):
        PIController(PIParams(), angle_min=1.0, angle_max=0.5,
                     update_period=0.01)
    with pytest.raises(ValueError, match=r"update_period = 0 s is out of "
                                         r"range"):
        PIController(PIParams(), angle_min=-1.0, angle_max=1.0,
                     update_period=0.0)


def test_the_angle_range_clamps_output_and_anti_windup():
    narrow = (-0.5, 0.5)
    assert pi_output(0.5, 1.4, 0.2, 1, PARAMS, narrow) == 0.5
    assert pi_output(0.5, -1.4, 0.2, 4, PARAMS, narrow) == -0.5
    # At 0.45 rad the narrow range's end is near: the integral freezes.
    assert pi_integrate(0.2, 0.45, 0.1, 1, PARAMS, narrow) == 0.1
    assert pi_integrate(0.2, 0.45, 0.1, 1, PARAMS, ANGLES) == \
        pytest.approx(0.2)


def test_build_controller_gives_the_pi_the_planners_range_and_period():
    planner_params = PlannerParams(angle_min=-0.8, angle_max=1.1,
                                   update_period=0.02)
    controller = build_controller(get_plate(1), (0.01, 0.03, 0.3),
                                  planner_params, PARAMS)
    pi = controller.GetSubsystemByName("pi")
    assert pi.angle_range == (-0.8, 1.1)
    assert pi.params is PARAMS
    period = pi.GetUniquePeriodicDiscreteUpdateAttribute()
    assert period.period_sec() == 0.02
    assert build_controller(get_plate(1), (0.01, 0.03, 0.3),
                            PlannerParams()).\
        GetSubsystemByName("pi").params == PIParams()
    # The default planner is the precise one: no PI in its diagram.
    default = build_controller(get_plate(1), (0.01, 0.03, 0.3))
    assert not default.HasSubsystemNamed("pi")

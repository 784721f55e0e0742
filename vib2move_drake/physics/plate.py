"""The physics plant as Drake systems: :class:`PhysicsPlate`, a Diagram with
the ports of :class:`vib2move_drake.slider.LimitSurfaceSlider`, around the
MultibodyPlant of :mod:`vib2move_drake.physics.model`.

``_Drive`` turns the slider's inputs into the plant's (PD set points and
feed-forward forces, from :func:`erm_actuation`); ``_Readout`` turns the
plant's state into the slider's outputs.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import (BasicVector, Diagram, DiagramBuilder,
                                       LeafSystem)

from vib2move_drake import limit_surface
from vib2move_drake.physics import model
from vib2move_drake.physics.params import PhysicsPlantParams
from vib2move_drake.plates import PlateSpec, get_plate
from vib2move_drake.slider import VIBRATION_ON_THRESHOLD
from vib2move_drake.validation import check_range


def erm_actuation(t: float, on: bool, params: PhysicsPlantParams):
    """The coin motors' forces on the two pads at time ``t`` (s), N.

    Returns ((fx1, fy1), (fx2, fy2)) in the pad plane (E axes): a force of
    amplitude ``erm_force`` rotating at ``erm_frequency``, counter-clockwise
    about E_z on the first pad and clockwise on the second (identical motors
    on mirror-image fingers); zeros when off.
    """
    if not on:
        return (0.0, 0.0), (0.0, 0.0)
    phase = 2.0 * math.pi * params.erm_frequency * t
    f = params.erm_force
    first = (f * math.cos(phase), f * math.sin(phase))
    phase2 = (phase + params.erm_phase_offset
              + 2.0 * math.pi * params.erm_detuning * t)
    # Mirrored: the second finger is the first's mirror image across the
    # plate, so its motor spins the other way as seen along E_z.
    sense = -1.0 if params.erm_mirrored else 1.0
    second = (f * math.cos(phase2), sense * f * math.sin(phase2))
    return first, second


class _Drive(LeafSystem):
    """Turns ``gripper_pose`` and ``vibration`` into the plant's inputs.

    Outputs ``desired_state`` (the gripper instance's PD set points: the
    carrier joints track q_e, the pad shear joints 0) and ``actuation``
    (feed-forward: the grasp force on the pads' normal joints, the coin
    motors' rotating forces on their shear joints).
    """

    def __init__(self, layout, params: PhysicsPlantParams):
        super().__init__()
        self._layout = layout
        self._params = params
        self._gripper_pose = self.DeclareVectorInputPort("gripper_pose", 3)
        self._vibration = self.DeclareVectorInputPort("vibration", 1)
        n = layout["num_gripper_actuators"]
        self.DeclareVectorOutputPort(
            "desired_state", 2 * n, self._calc_desired,
            prerequisites_of_calc={self._gripper_pose.ticket()})
        self.DeclareVectorOutputPort(
            "actuation", layout["num_actuators"], self._calc_actuation,
            prerequisites_of_calc={self._vibration.ticket(),
                                   self.time_ticket()})

    def _calc_desired(self, context, output: BasicVector):
        q_e = self._gripper_pose.Eval(context)
        n = self._layout["num_gripper_actuators"]
        xd = np.zeros(2 * n)
        for k, slot in enumerate(self._layout["carrier_slots"]):
            xd[slot] = q_e[k]
        output.SetFromVector(xd)

    def _calc_actuation(self, context, output: BasicVector):
        on = self._vibration.Eval(context)[0] > VIBRATION_ON_THRESHOLD
        u = np.zeros(self._layout["num_actuators"])
        forces = erm_actuation(context.get_time(), on, self._params)
        for pad, side in enumerate((1.0, -1.0)):
            slots = self._layout["pad_slots"][pad]
            u[slots["normal"]] = -side * self._params.grasp_force
            u[slots["x"]] = forces[pad][0]
            u[slots["y"]] = forces[pad][1]
        output.SetFromVector(u)


class _Readout(LeafSystem):
    """From the plant's state: q_r (finger in plate) and q_o (plate in P).

    q_e is the carrier's actual pose (its joint positions), q_o the plate's
    planar joint positions; q_r = limit_surface.finger_in_object(q_e, q_o).
    """

    def __init__(self, layout):
        super().__init__()
        self._layout = layout
        self._state = self.DeclareVectorInputPort(
            "plant_state", layout["num_states"])
        tickets = {self._state.ticket()}
        self.DeclareVectorOutputPort("finger_in_object", 3, self._calc_q_r,
                                     prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("object_pose", 3, self._calc_q_o,
                                     prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("gripper_pose_actual", 3,
                                     self._calc_q_e,
                                     prerequisites_of_calc=tickets)

    def _poses(self, context):
        x = self._state.Eval(context)
        q_e = x[self._layout["carrier_q"]]
        q_o = x[self._layout["plate_q"]]
        return q_e, q_o

    def _calc_q_r(self, context, output: BasicVector):
        q_e, q_o = self._poses(context)
        output.SetFromVector(limit_surface.finger_in_object(q_e, q_o))

    def _calc_q_o(self, context, output: BasicVector):
        output.SetFromVector(self._poses(context)[1])

    def _calc_q_e(self, context, output: BasicVector):
        output.SetFromVector(self._poses(context)[0])


class PhysicsPlate(Diagram):
    """The plate between vibrating pads, as a Diagram (the model: see
    :mod:`vib2move_drake.physics`).

    Input ports: ``gripper_pose`` (q_e in P; m, m, rad), ``vibration``
    (1 on / 0 off, on above 0.5).  Output ports: ``finger_in_object`` (q_r:
    the carrier's actual pose in the plate frame; m, m, rad),
    ``object_pose`` (q_o in P), ``gripper_pose_actual`` (the carrier's q_e),
    ``contact_results`` and ``query_object`` (for a MeshcatVisualizer).

    Args:
        plate: the plate (PlateSpec) or a plate id; default plate 1.
        params: PhysicsPlantParams (validated here).
        initial_gripper_pose: q_e of the default context (m, m, rad).
        initial_finger_in_object: q_r of the default context (m, m, rad).
        settle_time: s of grasping with the plate locked, at construction,
            to find the pads' resting depth (so a run starts in equilibrium).
    """

    def __init__(self, plate: PlateSpec | int | None = None,
                 params: PhysicsPlantParams | None = None, *,
                 initial_gripper_pose=(0.0, 0.0, 0.0),
                 initial_finger_in_object=(0.0, 0.04, 0.0),
                 settle_time: float = 0.02):
        super().__init__()
        params = (PhysicsPlantParams() if params is None
                  else params).validate()
        if not isinstance(plate, PlateSpec):
            plate = get_plate(1 if plate is None else plate)
        check_range("settle_time", settle_time, 0.0, 1.0, "s")
        self._params = params
        self._plate_spec = plate
        q_e0 = np.asarray(initial_gripper_pose, float)
        q_r0 = np.asarray(initial_finger_in_object, float)
        for name, q in (("initial_gripper_pose", q_e0),
                        ("initial_finger_in_object", q_r0)):
            if q.shape != (3,) or not np.all(np.isfinite(q)):
                raise ValueError(f"{name} must be 3 finite numbers "
                                 f"(m, m, rad), got {q!r}")

        builder = DiagramBuilder()
        plant, scene_graph = model.add_plant(builder, params)
        self._plant = plant
        handles = model.build_model(plant, plate, params)
        plant.Finalize()
        layout = dict(handles)
        layout.update(model.actuator_layout(plant, handles))
        self._layout = layout

        drive = builder.AddSystem(_Drive(layout, params))
        readout = builder.AddSystem(_Readout(layout))
        builder.Connect(drive.GetOutputPort("desired_state"),
                        plant.get_desired_state_input_port(
                            layout["gripper_instance"]))
        builder.Connect(drive.GetOutputPort("actuation"),
                        plant.get_actuation_input_port())
        builder.Connect(plant.get_state_output_port(),
                        readout.get_input_port())
        builder.ExportInput(drive.GetInputPort("gripper_pose"),
                            "gripper_pose")
        builder.ExportInput(drive.GetInputPort("vibration"), "vibration")
        for name in ("finger_in_object", "object_pose",
                     "gripper_pose_actual"):
            builder.ExportOutput(readout.GetOutputPort(name), name)
        builder.ExportOutput(plant.get_contact_results_output_port(),
                             "contact_results")
        builder.ExportOutput(scene_graph.get_query_output_port(),
                             "query_object")
        builder.BuildInto(self)

        self._set_default_state(q_e0, q_r0)
        if settle_time > 0.0:
            self._settle(q_e0, q_r0, settle_time)

    @property
    def plant(self):
        """The MultibodyPlant."""
        return self._plant

    @property
    def params(self) -> PhysicsPlantParams:
        return self._params

    @property
    def plate(self) -> PlateSpec:
        return self._plate_spec

    def plant_context(self, context):
        """The plant's (mutable) context within this diagram's ``context``."""
        return self.GetMutableSubsystemContext(self._plant, context)

    def _set_default_state(self, q_e0, q_r0):
        lay = self._layout
        for joint, value in zip(lay["carrier_joints"], q_e0):
            joint.set_default_positions([value])
        q_o = limit_surface.object_pose(q_e0, q_r0)
        lay["plate_joint"].set_default_positions(q_o)

    def _settle(self, q_e0, q_r0, settle_time):
        """Grasps the locked plate for ``settle_time`` s and keeps the pads'
        resting depth and shear as the default positions."""
        context = self.CreateDefaultContext()
        plant_context = self.plant_context(context)
        self._layout["plate_joint"].Lock(plant_context)
        self.get_input_port(0).FixValue(context, q_e0)
        self.get_input_port(1).FixValue(context, [0.0])
        simulator = Simulator(self, context)
        simulator.AdvanceTo(settle_time)
        for pad in self._layout["pad_joints"]:
            for joint in pad.values():
                joint.set_default_positions([joint.GetOnePosition(
                    plant_context)])

    def set_state(self, context, q_e, q_r):
        """Puts the carrier at ``q_e`` and the plate at ``q_r`` from it, both
        at rest, in this diagram's ``context`` (m, m, rad)."""
        plant_context = self.plant_context(context)
        q_e = np.asarray(q_e, float)
        q = self._plant.GetPositions(plant_context)
        v = self._plant.GetVelocities(plant_context)
        q[self._layout["carrier_q"]] = q_e
        v[[j.velocity_start() for j in self._layout["carrier_joints"]]] = 0.0
        self._plant.SetPositions(plant_context, q)
        self._plant.SetVelocities(plant_context, v)
        self.set_finger_in_object(context, q_r)

    def set_finger_in_object(self, context, q_r):
        """Moves the plate, at rest, so that the finger is at ``q_r`` in it
        (m, m, rad), from the carrier's pose in ``context``."""
        plant_context = self.plant_context(context)
        x = self._plant.GetPositions(plant_context)
        q_e = x[self._layout["carrier_q"]]
        q_o = limit_surface.object_pose(q_e, np.asarray(q_r, float))
        joint = self._layout["plate_joint"]
        x[self._layout["plate_q"]] = q_o
        v = self._plant.GetVelocities(plant_context)
        v[joint.velocity_start() + np.arange(3)] = 0.0
        self._plant.SetPositions(plant_context, x)
        self._plant.SetVelocities(plant_context, v)

    def pad_patches(self, context):
        """Pressure statistics of each pad's contact patch about the pad
        centre, in E axes (m, N), the +E_z pad first: see
        :func:`vib2move_drake.physics.model.contact_patches`."""
        return model.contact_patches(self._plant, self.plant_context(context),
                                     self._layout["carrier_body"])

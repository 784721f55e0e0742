"""The physics plant's multibody model: plate, carrier and pads in a
MultibodyPlant (all SI; frames and conventions in docs/model.md).

:func:`build_model` adds the bodies, joints, actuators and hydroelastic
geometry to a plant; :func:`actuator_layout` finds, after Finalize, where
each joint and actuator sits in the plant's vectors;
:func:`contact_patches` reads the pads' pressure patches back out.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.geometry import (AddCompliantHydroelasticProperties,
                              AddContactMaterial,
                              AddRigidHydroelasticProperties, Box, Cylinder,
                              Ellipsoid, ProximityProperties)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (AddMultibodyPlant, CoulombFriction,
                                     MultibodyPlantConfig)
from pydrake.multibody.tree import (FixedOffsetFrame, PdControllerGains,
                                    PlanarJoint, PrismaticJoint,
                                    RevoluteJoint, RotationalInertia,
                                    SpatialInertia, UnitInertia)

from vib2move_drake.physics.params import PhysicsPlantParams
from vib2move_drake.plates import PlateSpec

#: Mass of the bodies between a pad's joints, kg (negligible).
_TINY_MASS = 1e-4
#: Box size of the carrier's x and y stages and the pad joint bodies, m.
_STAGE_SIZE = (0.02, 0.02, 0.02)
#: Box size of the carrier itself, m.
_CARRIER_SIZE = (0.05, 0.05, 0.05)


def X_WP(depth: float = 0.0) -> RigidTransform:
    """The working plane P in W: P_x = W_x, P_y = W_z, at W_y = ``depth`` m."""
    return RigidTransform(RotationMatrix.MakeXRotation(math.pi / 2.0),
                          [0.0, depth, 0.0])


def add_plant(builder, params: PhysicsPlantParams):
    """A discrete hydroelastic MultibodyPlant (and its SceneGraph) in
    ``builder``, with ``params``' time step, contact approximation and
    stiction tolerance."""
    config = MultibodyPlantConfig(
        time_step=params.time_step,
        discrete_contact_approximation=params.contact_approximation,
        stiction_tolerance=params.stiction_tolerance,
        contact_model="hydroelastic")
    return AddMultibodyPlant(config, builder)


def box_inertia(mass: float, size) -> SpatialInertia:
    """Spatial inertia of a solid box of ``mass`` kg and ``size`` m about its
    centre."""
    moments = UnitInertia.SolidBox(*size).get_moments()
    return SpatialInertia.MakeFromCentralInertia(
        mass, np.zeros(3), RotationalInertia(
            moments[0] * mass, moments[1] * mass, moments[2] * mass))


def plate_properties(params: PhysicsPlantParams) -> ProximityProperties:
    """The plate's contact properties: rigid hydroelastic, Coulomb
    ``friction``."""
    props = ProximityProperties()
    AddRigidHydroelasticProperties(params.pad_resolution, props)
    AddContactMaterial(
        friction=CoulombFriction(params.friction, params.friction),
        properties=props)
    return props


def pad_properties(params: PhysicsPlantParams) -> ProximityProperties:
    """A pad's contact properties: compliant hydroelastic of
    ``pad_modulus``, Coulomb ``friction``, SAP ``relaxation_time``."""
    props = ProximityProperties()
    AddCompliantHydroelasticProperties(params.pad_resolution,
                                       params.pad_modulus, props)
    AddContactMaterial(
        friction=CoulombFriction(params.friction, params.friction),
        properties=props)
    props.AddProperty("material", "relaxation_time", params.relaxation_time)
    return props


def pad_shape(params: PhysicsPlantParams):
    """A pad's geometry: a Cylinder, or a flattened Ellipsoid ("dome")."""
    if params.pad_shape == "cylinder":
        return Cylinder(params.pad_radius, params.pad_thickness)
    return Ellipsoid(params.pad_radius, params.pad_radius,
                     params.pad_thickness / 2)


def add_plate(plant, instance, frame_P, plate: PlateSpec,
              params: PhysicsPlantParams):
    """The plate as a box free in P (a PlanarJoint from P to its centre of
    mass); (body, joint)."""
    size = (plate.width, plate.height, params.plate_thickness)
    body = plant.AddRigidBody("plate", instance,
                              box_inertia(plate.mass, size))
    plant.RegisterCollisionGeometry(body, RigidTransform(), Box(*size),
                                    "plate", plate_properties(params))
    plant.RegisterVisualGeometry(body, RigidTransform(), Box(*size),
                                 "plate", [0.8, 0.8, 0.9, 0.6])
    joint = plant.AddJoint(PlanarJoint("plate_planar", frame_P,
                                       body.body_frame()))
    return body, joint


def add_carrier(plant, instance, frame_P, params: PhysicsPlantParams):
    """The gripper's carrier E on x, y (prismatic) and theta (revolute)
    joints in P, each with a critically damped implicit PD actuator of
    natural frequency ``carrier_bandwidth``; (carrier body, [joints])."""
    m = params.carrier_mass
    stage_x = plant.AddRigidBody("carrier_x", instance,
                                 box_inertia(m, _STAGE_SIZE))
    stage_y = plant.AddRigidBody("carrier_y", instance,
                                 box_inertia(m, _STAGE_SIZE))
    carrier = plant.AddRigidBody("carrier", instance,
                                 box_inertia(m, _CARRIER_SIZE))
    joints = [
        plant.AddJoint(PrismaticJoint("carrier_x", frame_P,
                                      stage_x.body_frame(), [1, 0, 0])),
        plant.AddJoint(PrismaticJoint("carrier_y", stage_x.body_frame(),
                                      stage_y.body_frame(), [0, 1, 0])),
        plant.AddJoint(RevoluteJoint("carrier_theta", stage_y.body_frame(),
                                     carrier.body_frame(), [0, 0, 1])),
    ]
    # What each joint moves: three stages, two, the carrier and its pads.
    inertia_theta = m * (_CARRIER_SIZE[0] ** 2) / 6.0 + 2 * params.pad_mass * (
        params.pad_radius ** 2) / 4.0
    w = params.carrier_bandwidth
    for joint, mass in zip(joints, (3 * m, 2 * m, inertia_theta)):
        actuator = plant.AddJointActuator(joint.name(), joint)
        actuator.set_controller_gains(
            PdControllerGains(p=mass * w * w, d=2.0 * mass * w))
    return carrier, joints


def add_pads(plant, instance, carrier, params: PhysicsPlantParams):
    """The two pads, at +E_z and -E_z of the plate: each on a damped normal
    prismatic joint (actuated: the grasp force) then two shear prismatic
    joints with implicit PD "springs"; [dict(normal=, x=, y=) joints]."""
    props = pad_properties(params)
    shape = pad_shape(params)
    offset = params.plate_thickness / 2.0 + params.pad_thickness / 2.0
    shear = PdControllerGains(p=params.shear_stiffness,
                              d=params.shear_damping)
    pad_joints = []
    for k, side in enumerate((1.0, -1.0)):
        frame_J = plant.AddFrame(FixedOffsetFrame(
            f"pad{k}_mount", carrier.body_frame(),
            RigidTransform([0.0, 0.0, side * offset])))
        n_body = plant.AddRigidBody(f"pad{k}_n", instance,
                                    box_inertia(_TINY_MASS, _STAGE_SIZE))
        x_body = plant.AddRigidBody(f"pad{k}_x", instance,
                                    box_inertia(_TINY_MASS, _STAGE_SIZE))
        pad = plant.AddRigidBody(f"pad{k}", instance, box_inertia(
            params.pad_mass, (2 * params.pad_radius, 2 * params.pad_radius,
                              params.pad_thickness)))
        jn = plant.AddJoint(PrismaticJoint(
            f"pad{k}_normal", frame_J, n_body.body_frame(), [0, 0, 1],
            damping=params.normal_damping))
        jx = plant.AddJoint(PrismaticJoint(
            f"pad{k}_shear_x", n_body.body_frame(), x_body.body_frame(),
            [1, 0, 0]))
        jy = plant.AddJoint(PrismaticJoint(
            f"pad{k}_shear_y", x_body.body_frame(), pad.body_frame(),
            [0, 1, 0]))
        plant.AddJointActuator(jn.name(), jn)
        for j in (jx, jy):
            plant.AddJointActuator(j.name(), j).set_controller_gains(shear)
        plant.RegisterCollisionGeometry(pad, RigidTransform(), shape,
                                        f"pad{k}", props)
        plant.RegisterVisualGeometry(pad, RigidTransform(), shape,
                                     f"pad{k}", [0.2, 0.2, 0.2, 1.0])
        pad_joints.append(dict(normal=jn, x=jx, y=jy))
    return pad_joints


def build_model(plant, plate: PlateSpec, params: PhysicsPlantParams) -> dict:
    """Adds the plate (model instance "plate") and the gripper (carrier and
    pads, instance "gripper", no gravity) to the unfinalised ``plant``.

    Returns the handles: ``plate_instance``, ``gripper_instance``,
    ``plate_joint``, ``carrier_joints``, ``pad_joints``, ``plate_body``,
    ``carrier_body``.
    """
    plate_instance = plant.AddModelInstance("plate")
    gripper = plant.AddModelInstance("gripper")
    frame_P = plant.AddFrame(FixedOffsetFrame(
        "P", plant.world_frame(), X_WP()))
    plate_body, plate_joint = add_plate(plant, plate_instance, frame_P,
                                        plate, params)
    carrier, carrier_joints = add_carrier(plant, gripper, frame_P, params)
    pad_joints = add_pads(plant, gripper, carrier, params)
    plant.set_gravity_enabled(gripper, False)
    return dict(plate_instance=plate_instance, gripper_instance=gripper,
                plate_joint=plate_joint, carrier_joints=carrier_joints,
                pad_joints=pad_joints, plate_body=plate_body,
                carrier_body=carrier)


def actuator_layout(plant, model: dict) -> dict:
    """Where each actuator and joint of :func:`build_model`'s ``model`` sits
    in the finalised ``plant``'s vectors: ``num_gripper_actuators``,
    ``num_actuators``, ``num_states``, ``carrier_slots`` and ``pad_slots``
    (actuation indices), ``carrier_q`` and ``plate_q`` (position indices).
    """
    gripper = model["gripper_instance"]
    indices = list(plant.GetJointActuatorIndices(gripper))
    slot_of_joint = {}
    for slot, index in enumerate(indices):
        slot_of_joint[plant.get_joint_actuator(index).joint().index()] = slot
    # Full actuation vector: ordered by JointActuatorIndex; all
    # actuators belong to the gripper, so its slots are the same.
    assert plant.num_actuators() == len(indices)
    pad_slots = [{key: slot_of_joint[j.index()] for key, j in pad.items()}
                 for pad in model["pad_joints"]]
    return dict(
        num_gripper_actuators=len(indices),
        num_actuators=plant.num_actuators(),
        num_states=plant.num_multibody_states(),
        carrier_slots=[slot_of_joint[j.index()]
                       for j in model["carrier_joints"]],
        pad_slots=pad_slots,
        carrier_q=np.array([j.position_start()
                            for j in model["carrier_joints"]]),
        plate_q=model["plate_joint"].position_start() + np.arange(3))


def patch_moments(points, areas, pressures, centre):
    """Pressure statistics of a contact patch, in the patch plane.

    Args:
        points: (n, 2) face centroids, m, in a frame of the pad plane.
        areas: (n,) face areas, m^2.
        pressures: (n,) pressure at each centroid, Pa.
        centre: (2,) the point about which torques are taken, m.
    Returns:
        dict with ``force`` (N), ``pressure_centre`` ((2,), m), ``mean_radius``
        (int p rho / int p, m: the limit surface's r c for the maximum
        torsional friction) and ``gyration_radius`` (sqrt(int p rho^2 /
        int p), m: r c of the vibration-averaged friction), ``area`` (m^2).
    """
    p = np.asarray(pressures, float) * np.asarray(areas, float)
    force = float(p.sum())
    pts = np.asarray(points, float)
    rho = np.linalg.norm(pts - np.asarray(centre, float), axis=1)
    return dict(force=force,
                pressure_centre=(p[:, None] * pts).sum(axis=0) / force,
                mean_radius=float((p * rho).sum() / force),
                gyration_radius=float(math.sqrt((p * rho ** 2).sum() / force)),
                area=float(np.sum(areas)))


def contact_patches(plant, plant_context, carrier_body):
    """Pressure statistics of each hydroelastic contact patch (see
    :func:`patch_moments`), about the origin of ``carrier_body``'s frame E,
    in E axes (m, N), sorted from the pad at +E_z.

    Each polygon is split into a fan of triangles and each of those
    into 16 (so big polygons of a coarse pad mesh are integrated
    right).  ``solver_force`` is the contact solver's normal force, N;
    ``side`` is +1 for the pad at +E_z.
    """
    results = plant.get_contact_results_output_port().Eval(plant_context)
    X_WE = plant.EvalBodyPoseInWorld(plant_context, carrier_body)
    X_EW = X_WE.inverse()
    normal_W = X_WE.rotation().col(2)
    out = []
    for i in range(results.num_hydroelastic_contacts()):
        info = results.hydroelastic_contact_info(i)
        surface = info.contact_surface()
        if surface.is_triangle():
            field, mesh = surface.tri_e_MN(), surface.tri_mesh_W()
        else:
            field, mesh = surface.poly_e_MN(), surface.poly_mesh_W()
        pts, areas, pressures = [], [], []
        for f in range(surface.num_faces()):
            element = mesh.element(f)
            corners = [mesh.vertex(element.vertex(k))
                       for k in range(element.num_vertices())]
            centroid = surface.centroid(f)
            for a, b in zip(corners, corners[1:] + corners[:1]):
                for p, area in _subtriangles(centroid, a, b):
                    pts.append(X_EW @ p)
                    areas.append(area)
                    pressures.append(field.EvaluateCartesian(f, p))
        pts = np.array(pts)
        moments = patch_moments(pts[:, :2], areas, pressures, (0.0, 0.0))
        moments["side"] = float(np.sign(pts[:, 2].mean()))
        moments["solver_force"] = abs(float(
            info.F_Ac_W().translational() @ normal_W))
        out.append(moments)
    return sorted(out, key=lambda m: -m["side"])


def _subtriangles(a, b, c, levels: int = 4):
    """(centroid, area) of the levels^2 sub-triangles of triangle abc."""
    a, b, c = (np.asarray(v, float) for v in (a, b, c))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a)) / levels ** 2
    u, v = (b - a) / levels, (c - a) / levels
    out = []
    for i in range(levels):
        for j in range(levels - i):
            out.append((a + (i + 1 / 3) * u + (j + 1 / 3) * v, area))
            if i + j < levels - 1:
                out.append((a + (i + 2 / 3) * u + (j + 2 / 3) * v, area))
    return out

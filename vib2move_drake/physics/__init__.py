"""The physics plant: the plate between vibrating pads, in a MultibodyPlant.

:class:`PhysicsPlate` drops in for
:class:`vib2move_drake.slider.LimitSurfaceSlider`: same input ports
``gripper_pose`` (q_e in P; m, m, rad) and ``vibration`` (1 on, 0 off),
same output ports ``finger_in_object`` (q_r, m, m, rad) and
``object_pose`` (q_o in P).  Nothing in it knows the limit-surface model:
the plate slides because of contact mechanics, so the model can be checked
against it.

The model (all SI; P is the vertical working plane, X_WP = RotX(pi/2); the
frames and conventions are in docs/model.md):

* The plate is a rigid (hydroelastic) box free in P: a PlanarJoint from P to
  the plate's frame O (origin at the centre of mass), so its joint positions
  are q_o.  Gravity is -P_y.
* The gripper's carrier, frame E (the finger contact centre, E_z = P_z), is
  on three joints x, y (prismatic) and theta (revolute about P_z) whose
  positions are q_e.  Each has an implicit PD actuator (SAP) tracking the
  ``gripper_pose`` input: this is how a position-controlled arm behaves, and
  the SAP solver integrates the PD implicitly, so stiff gains are stable.
* Contact: hydroelastic, discrete "lagged" approximation (solved by SAP).
  The "sap" and "similar" approximations couple slip to a normal gap: while
  the vibrating pads slip, they lift off the plate (normal force falls from
  5 N to ~2.5 N and ~0.2 N); "lagged" keeps it at the grasp force.
* On each side of the plate a pad (a compliant hydroelastic cylinder or
  dome of radius ``pad_radius``) rides on a prismatic joint along E_z pushed
  by a constant force ``grasp_force`` (the WSG-50 in force control), then on
  two prismatic joints in the pad's plane held by implicit PD "springs":
  the pad's shear compliance.  The hydroelastic patch resists torsion.
* Vibration: each pad carries a 10 mm coin ERM motor lying flat, so its
  eccentric mass spins about the pad normal and the motor pushes the pad
  with a force of amplitude ``erm_force`` rotating in the pad's plane at
  ``erm_frequency``.  It enters as feed-forward actuation on the pad's shear
  joints (the reaction lands on the stiff carrier).  The pads slip in small
  circles on the plate; averaged over a cycle, Coulomb friction then acts on
  the plate like viscous friction, so gravity makes it drift (the "lowered
  effective grip").  Without vibration the friction cone holds the plate.

Modules: :mod:`~vib2move_drake.physics.params` (:class:`PhysicsPlantParams`,
the scenario's ``plate.physics``), :mod:`~vib2move_drake.physics.model` (the
MultibodyPlant), :mod:`~vib2move_drake.physics.plate` (the Drake systems),
:mod:`~vib2move_drake.physics.experiments` (pulses and the model check).
Logic lives in plain functions (:func:`planar_twist`, :func:`patch_moments`,
:func:`erm_actuation`, ...); the systems call them.
"""

from vib2move_drake.physics.experiments import (IDENTIFY_C_VALUES,
                                                PulseResult, fit_slide_speed,
                                                identify_model,
                                                model_twist_angle,
                                                physics_model_bench,
                                                physics_table_i,
                                                planar_twist, predict_pulses,
                                                pulse_errors, random_starts,
                                                run_pulse_starts, run_pulses,
                                                sample_pulse_starts,
                                                twist_angle)
from vib2move_drake.physics.model import (X_WP, actuator_layout, build_model,
                                          contact_patches, patch_moments)
from vib2move_drake.physics.params import (CONTACT_APPROXIMATIONS,
                                           PAD_SHAPES, PhysicsPlantParams)
from vib2move_drake.physics.plate import PhysicsPlate, erm_actuation

__all__ = [
    "CONTACT_APPROXIMATIONS", "PAD_SHAPES", "PhysicsPlantParams",
    "X_WP", "actuator_layout", "build_model", "contact_patches",
    "patch_moments",
    "PhysicsPlate", "erm_actuation",
    "IDENTIFY_C_VALUES", "PulseResult", "fit_slide_speed", "identify_model",
    "model_twist_angle",
    "physics_model_bench", "physics_table_i", "planar_twist",
    "predict_pulses", "pulse_errors", "random_starts", "run_pulse_starts",
    "run_pulses", "sample_pulse_starts", "twist_angle",
]

"""The physics plant's settings: one dataclass, loaded from scenario YAML.

:class:`PhysicsPlantParams` is what a scenario's ``plate.physics`` holds
(read by ``pydrake.common.yaml.yaml_load_typed``) and what
:class:`~vib2move_drake.physics.plate.PhysicsPlate` takes.
"""

# No `from __future__ import annotations`: yaml_load_typed reads the field
# types at run time.

import dataclasses
import math

from vib2move_drake.validation import check_range

#: The pad shapes: a flat cylinder (nearly uniform pressure) or a dome (a
#: flattened ellipsoid, pressure falling to zero at the rim).
PAD_SHAPES = ("cylinder", "dome")
#: Discrete contact solvers accepted for ``contact_approximation``.
CONTACT_APPROXIMATIONS = ("sap", "similar", "lagged")


@dataclasses.dataclass
class PhysicsPlantParams:
    """Parameters of the physics plant (SI).

    Mutable so that yaml_load_typed can fill it; :meth:`validate` checks
    it (PhysicsPlate calls it).

    Attributes:
        time_step: the MultibodyPlant's discrete step, s.
        contact_approximation: discrete solver, one of CONTACT_APPROXIMATIONS
            ("sap" is needed for the implicit PD actuators' stability).
        grasp_force: normal force each pad presses with, N (paper: ~5).
        friction: Coulomb coefficient pad-plate (static = dynamic).
        pad_radius: radius of each pad, m (paper: 0.015).
        pad_thickness: thickness of each pad along its normal, m.
        pad_shape: "cylinder" (flat face) or "dome" (flattened ellipsoid).
        pad_modulus: hydroelastic modulus of the pad, Pa.
        pad_resolution: tetrahedral mesh size of the pad (and resolution
            hint of the plate's rigid mesh), m.  It sets the cost: the
            hydroelastic contact surfaces take about half of each step.
            7.5 mm (half the pad radius) is the default picked by
            examples/physics_convergence.py: 1.8x the speed of 3 mm
            (0.16 instead of 0.09 simulated s per CPU s), its slide per
            pulse within 0.001 mm / 0.3 deg of 3 mm's at the same time step
            (the 0.2 ms time step itself is 0.15 mm / 0.5 deg from 0.1 ms).
        pad_mass: mass of each pad's moving part (with its motor), kg.
        shear_stiffness: the pad's tangential stiffness to the finger, N/m.
        shear_damping: its tangential damping, N s/m.
        normal_damping: damping of the pad's normal joint, N s/m.
        erm_force: amplitude of each coin motor's rotating force, N.
        erm_frequency: the motor's rotation rate, Hz (10 mm coin at 4 V:
            ~12000 rpm = 200 Hz).
        erm_phase_offset: phase of the second pad's motor after the
            first's at t = 0, rad (pi, same sense: the two forces on the
            plate cancel at every instant).
        erm_mirrored: True: the second motor spins the other way about
            E_z (identical motors on mirror-image fingers); False: the same
            way (one motor mounted the other way round).
        erm_detuning: the second motor's speed minus the first's, Hz
            (unsynchronised motors: their relative phase drifts).
        plate_thickness: thickness of the plate, m.
        carrier_mass: mass of each carrier stage, kg.
        carrier_bandwidth: natural frequency of the carrier's PD tracking of
            q_e, rad/s (critically damped).
        relaxation_time: SAP's contact dissipation time scale, s.
        stiction_tolerance: the friction regularisation's slip speed, m/s
            (the lagged/similar solvers let a held contact creep at about
            this speed times the load's fraction of the friction limit).
    """

    time_step: float = 2e-4
    contact_approximation: str = "lagged"
    grasp_force: float = 5.0
    friction: float = 0.5
    pad_radius: float = 0.015
    pad_thickness: float = 0.004
    pad_shape: str = "cylinder"
    pad_modulus: float = 5e5
    pad_resolution: float = 0.0075
    pad_mass: float = 0.003
    shear_stiffness: float = 1e5
    shear_damping: float = 2.0
    normal_damping: float = 5.0
    erm_force: float = 4.0
    erm_frequency: float = 200.0
    erm_phase_offset: float = math.pi
    erm_mirrored: bool = True
    erm_detuning: float = 20.0
    plate_thickness: float = 0.003
    carrier_mass: float = 1.0
    carrier_bandwidth: float = 300.0
    relaxation_time: float = 1e-3
    stiction_tolerance: float = 1e-6

    def validate(self) -> "PhysicsPlantParams":
        """Returns self; ValueError naming the first field out of its
        accepted range (or set)."""
        check_range("time_step", self.time_step, 1e-5, 1e-2, "s")
        if self.contact_approximation not in CONTACT_APPROXIMATIONS:
            raise ValueError(
                f"contact_approximation = {self.contact_approximation!r}; "
                f"accepted values are {CONTACT_APPROXIMATIONS}")
        check_range("grasp_force", self.grasp_force, 0.1, 100.0, "N")
        check_range("friction", self.friction, 0.01, 3.0, "")
        check_range("pad_radius", self.pad_radius, 0.002, 0.05, "m")
        check_range("pad_thickness", self.pad_thickness, 5e-4, 0.02, "m")
        if self.pad_shape not in PAD_SHAPES:
            raise ValueError(f"pad_shape = {self.pad_shape!r}; accepted "
                             f"values are {PAD_SHAPES}")
        check_range("pad_modulus", self.pad_modulus, 1e3, 1e10, "Pa")
        check_range("pad_resolution", self.pad_resolution,
                    self.pad_radius / 30.0, self.pad_radius * 2.0, "m")
        check_range("pad_mass", self.pad_mass, 1e-4, 1.0, "kg")
        check_range("shear_stiffness", self.shear_stiffness, 10.0, 1e8,
                    "N/m")
        check_range("shear_damping", self.shear_damping, 0.0, 1e4, "N s/m")
        check_range("normal_damping", self.normal_damping, 0.0, 1e4, "N s/m")
        check_range("erm_force", self.erm_force, 0.0, 50.0, "N")
        check_range("erm_frequency", self.erm_frequency, 1.0, 2000.0, "Hz")
        check_range("erm_phase_offset", self.erm_phase_offset,
                    -2 * math.pi, 2 * math.pi, "rad")
        check_range("erm_detuning", self.erm_detuning,
                    -0.5 * self.erm_frequency, 0.5 * self.erm_frequency, "Hz")
        check_range("plate_thickness", self.plate_thickness, 5e-4, 0.05, "m")
        check_range("carrier_mass", self.carrier_mass, 0.01, 100.0, "kg")
        check_range("carrier_bandwidth", self.carrier_bandwidth, 1.0, 1e4,
                    "rad/s")
        check_range("relaxation_time", self.relaxation_time, 0.0, 1.0, "s")
        check_range("stiction_tolerance", self.stiction_tolerance, 1e-8,
                    1e-2, "m/s")
        steps_per_cycle = 1.0 / (self.erm_frequency * self.time_step)
        if steps_per_cycle < 8.0:
            raise ValueError(
                f"time_step = {self.time_step:g} s resolves the "
                f"{self.erm_frequency:g} Hz vibration with only "
                f"{steps_per_cycle:.1f} steps per cycle; accepted range is "
                f"time_step <= {1.0 / (8.0 * self.erm_frequency):g} s "
                f"(8 steps per cycle)")
        return self

"""Every physical and numerical parameter of the MuJoCo plant, in one place.

The geometry (lengths, leg angles, rod spacing) is not here: it is
:data:`cosim.kinematics.DEFAULT_GEOMETRY`, the project's one geometry
definition. Everything else the plant needs (masses, inertias, drive gains,
torque limit, constraint softness, integrator) is a field of
:class:`PlantParams`, SI units, with the reasons for each default in
docs/plant.md. The paper gives no masses, inertias or drive data: the
defaults are plausible values for a carbon-fibre Quattro, not measurements.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Mapping

from cosim.errors import InputError

#: integrators the plant accepts; RK4 is left out on purpose: the plant splits
#: every step into mj_step1/mj_step2 to read sensors at the current time, and
#: MuJoCo's split step does not run RK4.
INTEGRATORS = ("euler", "implicit", "implicitfast")

#: the only fields that may be zero (everything else must be positive)
_MAY_BE_ZERO = ("servo_setpoint_weight", "rod_damping_Nms", "rod_armature_kgm2", "motor_armature_kgm2")


@dataclass(frozen=True)
class PlantParams:
    """Parameters of the MuJoCo Quattro (SI units; the suffix names the unit).

    Bodies
        arm_mass_kg, arm_radius_m: proximal arm, a thin-walled tube from A_i
        to B_i (its ball studs and the elbow bar included in the mass).
        rod_mass_kg, rod_radius_m: one parallelogram rod, thin-walled tube.
        platform_mass_kg, platform_radius_m, platform_thickness_m: the
        rigid platform, a solid disc.
        motor_armature_kgm2: rotor and gearbox inertia reflected to the arm
        axis (MuJoCo joint armature of each motor hinge).
        rod_armature_kgm2, rod_damping_Nms: armature and viscous damping of
        every rod ball joint. A rod spins freely about its own axis (SS rod);
        its axial inertia alone (6e-6 kg m^2) would make that dof three
        orders of magnitude lighter than the rod's swing.

    Drive (one per motor, a PI velocity loop, see cosim.plant.drive)
        servo_kv_Nms: proportional gain on the velocity error (N m s/rad).
        servo_ki_Nm: integral gain, i.e. stiffness on the integrated
        velocity error (N m/rad).
        servo_setpoint_weight: b in kv (b qdot_cmd - qdot), 0..1; below 1 it
        removes the PI's overshoot to a velocity step.
        torque_limit_Nm: symmetric limit of the total drive torque.
        drive_resync_s: period of the exact re-projection of the four drive
        references onto one platform position (cosim.plant.drive).

    Loop closure
        eq_solref, eq_solimp: MuJoCo solref (timeconst s, dampratio) and
        solimp (dmin, dmax, width m, midpoint, power) of the eight `connect`
        constraints that close the rods on the platform.

    Numerics
        timestep_s: physics step (a whole number of nanoseconds).
        integrator: "implicitfast" (default), "implicit" or "euler".
        solver_iterations, solver_tolerance: Newton solver settings.
        gravity_mps2: magnitude of gravity, along -z.
    """

    timestep_s: float = 0.0005
    integrator: str = "implicitfast"
    solver_iterations: int = 50
    solver_tolerance: float = 1e-10
    gravity_mps2: float = 9.81

    arm_mass_kg: float = 0.8
    arm_radius_m: float = 0.02
    rod_mass_kg: float = 0.1
    rod_radius_m: float = 0.008
    platform_mass_kg: float = 0.6
    platform_radius_m: float = 0.125
    platform_thickness_m: float = 0.02
    motor_armature_kgm2: float = 0.05
    rod_armature_kgm2: float = 1e-4
    rod_damping_Nms: float = 1e-3

    servo_kv_Nms: float = 80.0
    servo_ki_Nm: float = 4000.0
    servo_setpoint_weight: float = 0.8
    torque_limit_Nm: float = 150.0
    drive_resync_s: float = 0.01

    eq_solref: tuple[float, float] = (0.001, 1.0)
    eq_solimp: tuple[float, float, float, float, float] = (0.9999, 0.9999, 0.001, 0.5, 2.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "integrator":
                if value not in INTEGRATORS:
                    raise InputError(f"plant parameter integrator must be one of {list(INTEGRATORS)}, "
                                     f"got {value!r}")
                continue
            if f.name in ("eq_solref", "eq_solimp"):
                n = 2 if f.name == "eq_solref" else 5
                try:
                    value = tuple(float(v) for v in value)
                except (TypeError, ValueError):
                    raise InputError(f"plant parameter {f.name} must be {n} numbers, got {value!r}") from None
                if len(value) != n or not all(math.isfinite(v) for v in value):
                    raise InputError(f"plant parameter {f.name} must be {n} finite numbers, got {value!r}")
                object.__setattr__(self, f.name, value)
                continue
            if f.name == "solver_iterations":
                if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                    raise InputError(f"plant parameter solver_iterations must be a positive integer, "
                                     f"got {value!r}")
                continue
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise InputError(f"plant parameter {f.name} must be a number, got {value!r}") from None
            zero_ok = f.name in _MAY_BE_ZERO
            if isinstance(value, bool) or not math.isfinite(number) or number < 0 or (number == 0 and not zero_ok):
                kind = "a non-negative" if zero_ok else "a positive"
                raise InputError(f"plant parameter {f.name} must be {kind} number, got {value!r}")
            object.__setattr__(self, f.name, number)
        step_ns = self.timestep_s * 1e9
        if abs(step_ns - round(step_ns)) > 1e-6 * step_ns:
            raise InputError(f"plant parameter timestep_s must be a whole number of nanoseconds, "
                             f"got {self.timestep_s!r} s")

    @property
    def step_ns(self) -> int:
        """The physics step in integer nanoseconds (the participant's step)."""
        return int(round(self.timestep_s * 1e9))

    @classmethod
    def names(cls) -> list[str]:
        """The valid parameter names, in definition order."""
        return [f.name for f in fields(cls)]

    @classmethod
    def from_mapping(cls, values: Mapping | None) -> "PlantParams":
        """Defaults overridden by ``values``; an unknown name is an InputError listing the valid ones."""
        values = dict(values or {})
        unknown = sorted(set(values) - set(cls.names()))
        if unknown:
            raise InputError(f"unknown plant parameter(s) {unknown}; valid: {cls.names()}")
        return cls(**values)

    @classmethod
    def coerce(cls, params) -> "PlantParams":
        """A PlantParams from None (defaults), a mapping, or a PlantParams."""
        if params is None:
            return cls()
        if isinstance(params, cls):
            return params
        if isinstance(params, Mapping):
            return cls.from_mapping(params)
        raise InputError(f"plant parameters must be a PlantParams or a mapping, got {type(params).__name__}")

    def replace(self, **changes) -> "PlantParams":
        """A copy with some fields changed (unknown names are an InputError)."""
        unknown = sorted(set(changes) - set(self.names()))
        if unknown:
            raise InputError(f"unknown plant parameter(s) {unknown}; valid: {self.names()}")
        return replace(self, **changes)

    def as_dict(self) -> dict:
        """Plain Python values, for logs and JSON."""
        out = asdict(self)
        out["eq_solref"] = list(self.eq_solref)
        out["eq_solimp"] = list(self.eq_solimp)
        return out

"""The one geometry definition of the Adept Quattro, and leg-set handling.

Frames (binding, see the conventions): base frame O at the centre of the motor
axes, z up, the platform below the base. Leg i (1..4) sits at angle theta_i;
its frame has x_i radial, y_i = z x x_i (the motor axis), z_i = z.

The defaults are the paper's values (section IV-A). The paper gives neither
the spacing of the two rods of a parallelogram nor any mass; ``rod_spacing``
is a plausible 0.1 m and only the MuJoCo plant uses it (the kinematics of the
midpoints B_i, C_i does not depend on it).

Leg numbers are 1-based wherever a person or a caller sees them; arrays
inside the package index legs 0..3 along their second-to-last axis.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field, fields

import numpy as np

from cosim.errors import InputError

N_LEGS = 4


@dataclass(frozen=True)
class Geometry:
    """Dimensions of the Quattro, in metres and radians.

    Attributes
    ----------
    l1 : float
        Proximal arm length |A_i B_i| (m).
    l2 : float
        Parallelogram rod length |B_i C_i| (m).
    r_A : float
        Radius of the motor points A_i = r_A (cos theta_i, sin theta_i, 0) (m).
    r_C : float
        Radius of the platform points, P->C_i = r_C (cos theta_i, sin theta_i, 0) (m).
    theta : tuple of 4 floats
        Leg angles theta_i about z (rad).
    rod_spacing : float
        Distance between the two rods of a parallelogram, along y_i (m).
    """

    l1: float = 0.380
    l2: float = 0.825
    r_A: float = 0.296
    r_C: float = 0.102
    theta: tuple[float, float, float, float] = (
        -3 * np.pi / 4, -np.pi / 4, np.pi / 4, 3 * np.pi / 4)
    rod_spacing: float = 0.100
    # derived arrays, filled in __post_init__ (not part of equality or repr)
    e: np.ndarray = field(init=False, repr=False, compare=False)
    y: np.ndarray = field(init=False, repr=False, compare=False)
    A: np.ndarray = field(init=False, repr=False, compare=False)
    PC: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("l1", "l2", "r_A", "r_C", "rod_spacing"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"geometry: {name} must be a positive length in m, got {value!r}")
        if len(self.theta) != N_LEGS:
            raise InputError(f"geometry: theta needs {N_LEGS} leg angles, got {len(self.theta)}")
        th = np.asarray(self.theta, dtype=float)
        e = np.stack([np.cos(th), np.sin(th), np.zeros(N_LEGS)], axis=-1)
        y = np.stack([-np.sin(th), np.cos(th), np.zeros(N_LEGS)], axis=-1)
        for name, value in (("e", e), ("y", y), ("A", self.r_A * e), ("PC", self.r_C * e)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    def replace(self, **changes: float) -> "Geometry":
        """A copy with some dimensions changed; unknown names are an InputError."""
        valid = [f.name for f in fields(self) if f.init]
        unknown = sorted(set(changes) - set(valid))
        if unknown:
            raise InputError(f"geometry: unknown parameter(s) {unknown}; valid: {valid}")
        values = {name: getattr(self, name) for name in valid}
        values.update(changes)
        return Geometry(**values)

    def as_dict(self) -> dict:
        """The defining dimensions as plain Python values (for logs and JSON)."""
        return {f.name: (list(getattr(self, f.name)) if f.name == "theta" else getattr(self, f.name))
                for f in fields(self) if f.init}


DEFAULT_GEOMETRY = Geometry()

#: every set of 2, 3 or 4 legs, 1-based, in a fixed order (6 pairs, 4 triples, 1 quadruple)
ALL_LEG_SETS: tuple[tuple[int, ...], ...] = tuple(
    combo for k in (2, 3, 4) for combo in itertools.combinations(range(1, N_LEGS + 1), k))


def parse_legs(value) -> tuple[int, ...]:
    """Validate a set of observed legs, 1-based.

    Parameters
    ----------
    value : str or iterable of int
        ``"1,3"``, ``[1, 3]`` or ``(1, 2, 3, 4)``.

    Returns
    -------
    tuple of int
        Sorted leg numbers, 2 to 4 of them, each in 1..4, no repeats.
    """
    if isinstance(value, str):
        parts = [p.strip() for p in value.replace(" ", ",").split(",") if p.strip()]
        try:
            legs = [int(p) for p in parts]
        except ValueError:
            raise InputError(f"legs: {value!r} is not a comma-separated list of leg numbers 1..4") from None
    else:
        try:
            legs = [int(v) for v in value]
        except (TypeError, ValueError):
            raise InputError(f"legs: {value!r} is not a list of leg numbers 1..4") from None
        if any(float(v) != int(v) for v in value):
            raise InputError(f"legs: {value!r} must be whole numbers 1..4")
    bad = [leg for leg in legs if not 1 <= leg <= N_LEGS]
    if bad:
        raise InputError(f"legs: unknown leg {bad[0]}; legs are numbered 1..{N_LEGS}")
    if len(set(legs)) != len(legs):
        raise InputError(f"legs: {legs} repeats a leg; give 2 to 4 different legs from 1..{N_LEGS}")
    if not 2 <= len(legs) <= N_LEGS:
        raise InputError(f"legs: {legs} has {len(legs)} leg(s); observe 2 to 4 different legs from 1..{N_LEGS}")
    return tuple(sorted(legs))


def leg_index(legs) -> np.ndarray:
    """0-based array indices of a validated 1-based leg set."""
    return np.asarray(parse_legs(legs), dtype=int) - 1


def format_legs(legs) -> str:
    """``(1, 3)`` -> ``"{1,3}"``, the way the paper writes a leg set."""
    return "{" + ",".join(str(leg) for leg in legs) + "}"

"""Quantities along a run, computed from recorded states (pure numpy).

Every function takes arrays with time along the first axis and returns
arrays or plain numbers in SI units.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from cosim.kinematics import (DEFAULT_GEOMETRY, interaction_matrices, leg_index, mode_indicator, parse_legs,
                              stack, type1_measure, type2_measure)


def time_to_converge(t: np.ndarray, error: np.ndarray, tolerance: float) -> float | None:
    """First sample time after which ``error`` stays below ``tolerance``.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times (s).
    error : ndarray, shape (n,)
        Error at each sample (m); NaN counts as not converged.
    tolerance : float
        Threshold (m).

    Returns
    -------
    float or None
        t[k] for the smallest k with error[k:] < tolerance; None when the last
        sample is not below it (or there are no samples).
    """
    below = np.asarray(error) < tolerance         # NaN compares False
    if len(below) == 0 or not below[-1]:
        return None
    above = np.flatnonzero(~below)
    return float(t[above[-1] + 1]) if len(above) else float(t[0])


def leg_errors(u: np.ndarray, u_d: np.ndarray) -> np.ndarray:
    """|e_i| = |u_i x u_di| (eq. 15) for all four legs, shape (n, 4).

    Parameters
    ----------
    u, u_d : ndarray, shape (n, 4, 3)
        Measured and desired leg directions.
    """
    return np.linalg.norm(np.cross(u, u_d), axis=-1)


def stacked_sigma_min(q: np.ndarray, u: np.ndarray, legs, geometry=DEFAULT_GEOMETRY) -> np.ndarray:
    """Smallest singular value of the stacked M^T (1/m) at recorded states, shape (n,).

    Parameters
    ----------
    q : ndarray, shape (n, 4)
        Actuator angles (rad).
    u : ndarray, shape (n, 4, 3)
        Leg directions.
    legs : observed legs (1-based)
    """
    MT = stack(interaction_matrices(q=q, u=u, geometry=geometry), legs)      # (n, 3k, 3)
    # eigenvalues of the 3x3 Gram matrix: far cheaper than a batched SVD of tall matrices
    gram = np.einsum("nki,nkj->nij", MT, MT)
    return np.sqrt(np.maximum(np.linalg.eigvalsh(gram)[:, 0], 0.0))


@dataclass(frozen=True)
class Extremum:
    """Smallest value of a measure along a run: value, time (s), sample index, and leg if per leg."""

    value: float
    t_s: float
    index: int
    leg: int | None = None

    def as_dict(self) -> dict:
        out = {"min": self.value, "t_s": self.t_s}
        if self.leg is not None:
            out["leg"] = self.leg
        return out


def _minimum(t, values, legs=None) -> Extremum:
    """Smallest finite value of values (n,) or (n, k) (k legs listed in ``legs``)."""
    v = np.where(np.isfinite(values), values, np.inf)
    flat = int(np.argmin(v))
    if v.ndim == 1:
        return Extremum(float(v[flat]), float(t[flat]), flat)
    row, col = np.unravel_index(flat, v.shape)
    return Extremum(float(v[row, col]), float(t[row]), int(row), int(legs[col]))


@dataclass(frozen=True)
class SingularityTrack:
    """Closest approach of a run to the hidden robot's singularities.

    Attributes
    ----------
    type1 : Extremum
        Smallest |u_i . v_perp_i| over the observed legs (0 at a Type 1
        singularity: arm and rod aligned), with the leg.
    type2 : Extremum
        Smallest largest-sine between the plane normals v_perp_i of the
        observed legs (0 at a Type 2 singularity: all planes parallel).
    sigma_min : Extremum
        Smallest singular value of the stacked M^T (1/m).
    sign_changes : list of dict
        Where the mode indicator sin(q_i + q_j) of an observed pair changes
        sign: ``{"pair": (i, j), "t_s": t}``.
    """

    type1: Extremum
    type2: Extremum
    sigma_min: Extremum
    sign_changes: list

    def as_dict(self) -> dict:
        return {"type1": self.type1.as_dict(), "type2": self.type2.as_dict(),
                "sigma_min": self.sigma_min.as_dict(),
                "mode_indicator_sign_changes": [{"pair": list(c["pair"]), "t_s": c["t_s"]}
                                                for c in self.sign_changes]}


def sign_changes(t: np.ndarray, indicator: np.ndarray, legs) -> list[dict]:
    """Times where each pair's mode indicator changes sign (zeros ignored).

    Parameters
    ----------
    t : ndarray, shape (n,)
    indicator : ndarray, shape (n, n_pairs)
        :func:`cosim.kinematics.mode_indicator` along the run.
    legs : observed legs; pairs in ``itertools.combinations`` order

    Returns
    -------
    list of {"pair": (i, j), "t_s": float, "index": int}, in time order; the
    time is the first sample with the new sign.
    """
    out = []
    for col, pair in enumerate(itertools.combinations(legs, 2)):
        s = np.sign(indicator[:, col])
        nz = np.flatnonzero(s != 0)
        flips = nz[1:][s[nz[1:]] != s[nz[:-1]]]
        out.extend({"pair": tuple(pair), "t_s": float(t[k]), "index": int(k)} for k in flips)
    return sorted(out, key=lambda c: c["t_s"])


def singularity_track(t, q, u, legs, geometry=DEFAULT_GEOMETRY) -> SingularityTrack:
    """Closest approach to Type 1 and Type 2 singularities along recorded states.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times (s).
    q : ndarray, shape (n, 4)
        Actuator angles (rad).
    u : ndarray, shape (n, 4, 3)
        Leg directions (the plant's, eq. 10).
    legs : observed legs (1-based)
    """
    legs = parse_legs(legs)
    t1 = type1_measure(u, q, geometry)[:, leg_index(legs)]
    return SingularityTrack(type1=_minimum(t, t1, legs),
                            type2=_minimum(t, type2_measure(q, legs, geometry)),
                            sigma_min=_minimum(t, stacked_sigma_min(q, u, legs, geometry)),
                            sign_changes=sign_changes(t, mode_indicator(q, legs), legs))

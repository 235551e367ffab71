"""Singularity measures of the hidden robot for a set of observed legs.

* Type 1 (section III-C: A_iB_i and B_iC_i aligned in the leg's plane): the
  hidden leg's arm angle is undetermined when u_i . v_perp_i = 0, which is
  where b_i of eq. (6) and the denominator of M_i^T vanish; it is also the
  Quattro's own workspace boundary. Measure: |u_i . v_perp_i|, from 1 (rod
  along the arm's tangent) to 0 (singular).
* Type 2 (planes P_i parallel, normals v_perp_i): the stacked M^T loses rank
  when all observed v_perp_i are parallel, since v_perp_i spans the null space
  of M_i^T. Measure: the largest |v_perp_i x v_perp_j| over observed pairs,
  the sine of the widest angle between plane normals, 0 when all are parallel
  (for four legs: all planes horizontal, the remaining singularity the paper
  names).
* sigma_min: the smallest singular value of the stacked M^T (1/m), the
  quantitative distance to either kind, and the gain of the worst direction
  of the accuracy of eq. (21).
"""
from __future__ import annotations

import itertools

import numpy as np

from cosim.kinematics.geometry import DEFAULT_GEOMETRY, Geometry, leg_index
from cosim.kinematics.jacobians import interaction_matrices, stack
from cosim.kinematics.quattro import arm_vectors, inverse_kinematics, leg_directions


def type1_measure(u, q, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """|u_i . v_perp_i| per leg, shape (..., 4); 0 at a Type 1 singularity."""
    _, v_perp = arm_vectors(q, geometry)
    return np.abs(np.einsum("...ij,...ij->...i", np.asarray(u, dtype=float), v_perp))


def type2_measure(q, legs, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Largest sine between plane normals v_perp_i of the observed legs, shape (...)."""
    _, v_perp = arm_vectors(q, geometry)
    pairs = itertools.combinations(leg_index(legs), 2)
    sines = [np.linalg.norm(np.cross(v_perp[..., i, :], v_perp[..., j, :]), axis=-1) for i, j in pairs]
    return np.max(np.stack(sines, axis=-1), axis=-1)


def sigma_min(P, legs, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Smallest singular value of the stacked M^T at positions P (..., 3): (...) in 1/m."""
    MT = stack(interaction_matrices(P, geometry=geometry), legs)
    return np.linalg.svd(MT, compute_uv=False)[..., -1]


def measures(P, legs, geometry: Geometry = DEFAULT_GEOMETRY) -> dict:
    """All three measures at positions P (..., 3) for one leg set.

    Returns a dict of arrays: ``type1`` (..., k) for the observed legs,
    ``type2`` (...), ``sigma_min`` (...).
    """
    q = inverse_kinematics(P, geometry)
    u = leg_directions(P, q, geometry)
    idx = leg_index(legs)
    return {
        "type1": type1_measure(u, q, geometry)[..., idx],
        "type2": type2_measure(q, legs, geometry),
        "sigma_min": sigma_min(P, legs, geometry),
    }

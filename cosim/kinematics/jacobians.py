"""First-order kinematics: A, B, J_inv (eqs. 6-9), M_i^T (eq. 12), N_i^T.

Derivation (every result here is checked against central finite differences
in tests/kinematics/test_jacobians.py):

* Loop closure of leg i: |C_i - B_i|^2 = l2^2 with C_i = P + PC_i and
  B_i = A_i + l1 v_i(q_i), dv_i/dq_i = v_perp_i. Its time derivative is
  2 (C_i - B_i) . (tau_p - l1 v_perp_i qdot_i) = 0, i.e.
  a_i tau_p + b_i qdot_i = 0 with a_i = l2 u_i^T and b_i = -l1 l2 u_i^T v_perp_i.
  The paper's eq. (8) prints b_i without the minus sign (the conventions'
  sign warning); with that sign J_inv would not be the derivative of the IK.
* J_inv = -B^-1 A, row i: u_i^T / (l1 u_i . v_perp_i).
* u_i = (C_i - B_i) / l2 gives l2 udot_i = tau_p - l1 v_perp_i qdot_i (eq. 11);
  substituting qdot_i = J_inv,i tau_p:
  M_i^T = (I - v_perp_i u_i^T / (u_i . v_perp_i)) / l2.
  This is an oblique projector (scaled by 1/l2) onto the plane normal to u_i
  along v_perp_i: rank 2, null vector v_perp_i (moving P along the arm's own
  tangent leaves u_i unchanged), and u_i^T M_i^T = 0 (u_i stays unit).
* e_i = u_i x u_di, so at fixed u_di, edot_i = udot_i x u_di = -[u_di]x udot_i:
  N_i^T = -[u_di]x M_i^T.
"""
from __future__ import annotations

import numpy as np

from cosim.kinematics.geometry import DEFAULT_GEOMETRY, Geometry, leg_index
from cosim.kinematics.quattro import arm_vectors, inverse_kinematics, leg_directions


def skew(w) -> np.ndarray:
    """Cross-product matrix [w]x, shape (..., 3, 3): skew(w) @ x == cross(w, x)."""
    w = np.asarray(w, dtype=float)
    z = np.zeros(w.shape[:-1])
    return np.stack([
        np.stack([z, -w[..., 2], w[..., 1]], axis=-1),
        np.stack([w[..., 2], z, -w[..., 0]], axis=-1),
        np.stack([-w[..., 1], w[..., 0], z], axis=-1),
    ], axis=-2)


def tangent_basis(u) -> np.ndarray:
    """Two unit vectors (..., 3, 2) spanning the plane normal to each unit u (..., 3)."""
    u = np.asarray(u, dtype=float)
    a = np.zeros_like(u)
    use_y = np.abs(u[..., 0]) > 0.9
    a[..., 0] = np.where(use_y, 0.0, 1.0)
    a[..., 1] = np.where(use_y, 1.0, 0.0)
    t1 = a - np.sum(a * u, axis=-1, keepdims=True) * u
    t1 = t1 / np.linalg.norm(t1, axis=-1, keepdims=True)
    return np.stack([t1, np.cross(u, t1)], axis=-1)


def _state(P, q, u, geometry):
    if q is None:
        q = inverse_kinematics(P, geometry)
    if u is None:
        u = leg_directions(P, q, geometry)
    _, v_perp = arm_vectors(q, geometry)
    return np.asarray(u, dtype=float), v_perp


def first_order(P=None, q=None, u=None, geometry: Geometry = DEFAULT_GEOMETRY):
    """Matrices of eq. (6): A tau_p + B qdot = 0, and J_inv = -B^-1 A (eq. 9).

    Give ``P`` (then q and u follow from the IK), or ``q`` and ``u``.

    Returns
    -------
    A : ndarray, shape (..., 4, 3)   rows a_i = l2 u_i^T (m)
    b : ndarray, shape (..., 4)      diagonal of B, b_i = -l1 l2 u_i . v_perp_i (m^2)
    J_inv : ndarray, shape (..., 4, 3)   qdot = J_inv tau_p (rad/m)
    """
    u, v_perp = _state(P, q, u, geometry)
    A = geometry.l2 * u
    b = -geometry.l1 * geometry.l2 * np.einsum("...ij,...ij->...i", u, v_perp)
    J_inv = -A / b[..., None]
    return A, b, J_inv


def interaction_matrices(P=None, q=None, u=None, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Per-leg interaction matrices M_i^T with udot_i = M_i^T tau_p (eq. 12).

    Returns
    -------
    MT : ndarray, shape (..., 4, 3, 3)  (1/m)
    """
    u, v_perp = _state(P, q, u, geometry)
    dot = np.einsum("...ij,...ij->...i", u, v_perp)
    outer = v_perp[..., :, None] * u[..., None, :] / dot[..., None, None]
    return (np.eye(3) - outer) / geometry.l2


def error_matrices(u_d, MT) -> np.ndarray:
    """N_i^T = -[u_di]x M_i^T, shape (..., 4, 3, 3): edot_i = N_i^T tau_p."""
    return -skew(u_d) @ MT


def stack(per_leg, legs) -> np.ndarray:
    """Stack per-leg 3-row blocks (..., 4, 3, n) of the observed legs into (..., 3k, n)."""
    idx = leg_index(legs)
    blocks = per_leg[..., idx, :, :]
    return blocks.reshape(blocks.shape[:-3] + (3 * len(idx), blocks.shape[-1]))


def stacked_interaction_matrix(P, legs, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """M^T of the observed legs at positions P, shape (..., 3k, 3)."""
    return stack(interaction_matrices(P, geometry=geometry), legs)

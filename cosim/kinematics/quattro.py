"""Geometric model of the Quattro with rigid platform: IK, FK, leg points.

Shapes: a platform position ``P`` is ``(..., 3)`` (m, base frame), actuator
angles ``q`` are ``(..., 4)`` (rad), per-leg vectors are ``(..., 4, 3)``.
Every function broadcasts over the leading ``...`` axes.

Inverse kinematics (eq. 3-5)
    In leg frame i, with (x, y, z) = C_i - A_i, the loop closure
    |C_i - B_i| = l2 reads  alpha cos q + beta sin q + gamma = 0  with
    alpha = -2 l1 x, beta = -2 l1 z, gamma = x^2 + y^2 + z^2 + l1^2 - l2^2.
    With R^2 = alpha^2 + beta^2 and D = R^2 - gamma^2 >= 0 (reachable), the two
    unit solutions (cos q, sin q) are (-gamma (alpha, beta) +- sqrt(D) (-beta, alpha)) / R^2
    (substitute to check: the first term gives -gamma, the second cancels).
    This is eq. (4) without its tan(q/2) substitution, which divides by zero
    when gamma = alpha. The elbow-out branch is the root with the larger
    cos q, the one whose sqrt(D) term adds |beta|.

Forward kinematics of the Quattro (four spheres)
    C_i = P + PC_i lies on the sphere of radius l2 about B_i, so P lies on the
    sphere of radius l2 about D_i = B_i - PC_i. With c the mean of the D_i and
    d_i = D_i - c (so sum d_i = 0), subtracting the mean of the four sphere
    equations from each gives the linear system  d_i . x = (|d_i|^2 - m) / 2
    for x = P - c, m = mean |d_i|^2, and averaging them gives |x|^2 = l2^2 - m.
    The d_i are often nearly coplanar (all four equal when P is on the z axis),
    so the linear system is solved only in the span of its two best-conditioned
    singular directions and the third component comes from |x|^2 = l2^2 - m,
    taking the root that puts P lower (the platform hangs below the base).
"""
from __future__ import annotations

import numpy as np

from cosim.errors import InputError, UnreachablePoseError
from cosim.kinematics.geometry import DEFAULT_GEOMETRY, Geometry
from cosim.ranges import plain

_Z = np.array([0.0, 0.0, 1.0])


def _as_positions(P) -> np.ndarray:
    P = np.asarray(P, dtype=float)
    if P.shape[-1:] != (3,):
        raise InputError(f"platform position must have 3 coordinates (x, y, z) in m, got shape {P.shape}")
    return P


def _as_angles(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (4,):
        raise InputError(f"actuator angles must have 4 values (q_1..q_4) in rad, got shape {q.shape}")
    return q


def _ik_terms(P: np.ndarray, g: Geometry):
    """alpha, beta, gamma of eq. (5) for every leg, each (..., 4).

    Positions far outside the workspace (1e308 m) overflow to inf or NaN here
    without a warning; every caller treats a non-finite term as out of reach.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        x = P @ g.e.T + (g.r_C - g.r_A)      # radial coordinate of C_i - A_i
        y = P @ g.y.T                        # along the motor axis
        z = P[..., 2:3] * np.ones(4)
        alpha = -2.0 * g.l1 * x
        beta = -2.0 * g.l1 * z
        gamma = x * x + y * y + z * z + g.l1 ** 2 - g.l2 ** 2
    return alpha, beta, gamma


def _coords(p) -> str:
    """A position for a message: millimetre decimals in metres, plain numbers when huge."""
    return "(" + ", ".join(f"{c:.4f}" if abs(c) < 1e4 else plain(c) for c in p) + ")"


def reach_margin(P, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """How far inside each leg's reach a position is: 1 - |gamma| / R, shape (..., 4).

    Positive inside, zero on the boundary (a Type 1 configuration of the
    Quattro, arm and rod aligned in the leg's plane), negative out of reach
    (NaN for positions so far away that the arithmetic overflows). This is
    the legs' reach only; :func:`reachable` also asks for z < 0.
    """
    alpha, beta, gamma = _ik_terms(_as_positions(P), geometry)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return 1.0 - np.abs(gamma) / np.hypot(alpha, beta)


def reachable(P, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Boolean mask (...,): P is below the base plane (z < 0) and every leg reaches it.

    The leg equations are symmetric about the base plane, but the platform
    hangs below the base: a mirror image above it is no pose of the robot.
    """
    P = _as_positions(P)
    return np.all(reach_margin(P, geometry) >= 0.0, axis=-1) & (P[..., 2] < 0.0)


def lowest_reach_z(geometry: Geometry = DEFAULT_GEOMETRY) -> float:
    """The lowest platform height the Quattro reaches (m): on the z axis, every arm aligned with its rod.

    There |C_i - A_i| = l1 + l2 with the radial offset r_C - r_A, for every leg alike.
    """
    return -float(np.sqrt((geometry.l1 + geometry.l2) ** 2 - (geometry.r_A - geometry.r_C) ** 2))


def check_position(P, what: str = "platform position", geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """A platform position given by a user, validated: shape (3,), m, base frame.

    Three finite coordinates, below the base plane (z < 0), in reach of every
    leg; anything else is an InputError (UnreachablePoseError when out of
    reach) naming the position and what would be valid.
    """
    try:
        p = np.asarray(P, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be three numbers (x, y, z) in m, got {P!r}") from None
    if p.shape != (3,):
        raise InputError(f"{what} must be three numbers (x, y, z) in m, got {len(p.ravel())}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{what} must be three finite numbers (x, y, z) in m, got {_coords(p)} m")
    try:
        inverse_kinematics(p, geometry)      # below the base, in reach: else UnreachablePoseError
    except UnreachablePoseError as exc:
        if what == "platform position":
            raise
        raise UnreachablePoseError(f"{what}: {exc}") from None
    return p


def inverse_kinematics(P, geometry: Geometry = DEFAULT_GEOMETRY, *, strict: bool = True) -> np.ndarray:
    """Actuator angles of the elbow-out branch for platform positions P.

    Parameters
    ----------
    P : array_like, shape (..., 3)
        Platform positions (m, base frame).
    geometry : Geometry
    strict : bool
        If True, an unreachable position (out of a leg's reach, or not below
        the base plane, z >= 0) raises UnreachablePoseError naming the first
        such position and leg; if False, its angles are NaN.

    Returns
    -------
    q : ndarray, shape (..., 4)
        Actuator angles (rad) in (-pi, pi].
    """
    P = _as_positions(P)
    alpha, beta, gamma = _ik_terms(P, geometry)
    with np.errstate(over="ignore", invalid="ignore"):
        R2 = alpha * alpha + beta * beta
        D = R2 - gamma * gamma
    above = ~(P[..., 2] < 0.0)                           # also NaN
    bad = ~(D >= 0.0) | above[..., None]
    if strict and np.any(bad):
        where = np.argwhere(bad)[0]
        pose, leg = tuple(where[:-1]), int(where[-1])
        p = P[pose] if P.ndim > 1 else P
        if not np.all(np.isfinite(p)):
            raise UnreachablePoseError(f"platform position {_coords(p)} m is not three finite numbers")
        if above[pose]:
            raise UnreachablePoseError(
                f"platform position {_coords(p)} m is not below the base: the platform works below the "
                f"base plane, z from {lowest_reach_z(geometry):.3f} m up to (not including) 0 m")
        raise UnreachablePoseError(
            f"platform position {_coords(p)} m is out of reach of leg {leg + 1}: "
            f"no arm angle puts its rod (l2 = {geometry.l2} m) between arm and platform")
    with np.errstate(invalid="ignore", over="ignore"):
        root = np.sqrt(D)
        sign = np.where(beta >= 0.0, 1.0, -1.0)
        cos_q = -gamma * alpha + sign * beta * root        # the root with the larger cos q
        sin_q = -gamma * beta - sign * alpha * root
        q = np.arctan2(sin_q, cos_q)                       # R^2 > 0 scales both alike
    return np.where(bad, np.nan, q)


def arm_vectors(q, geometry: Geometry = DEFAULT_GEOMETRY):
    """Unit arm direction v_i and its derivative direction v_perp_i, base frame.

    Returns
    -------
    v, v_perp : ndarray, shape (..., 4, 3)
        v_i = R_z(theta_i) (cos q_i, 0, sin q_i) (eq. 2) and
        v_perp_i = dv_i/dq_i = R_z(theta_i) (-sin q_i, 0, cos q_i) (eq. 8).
    """
    q = _as_angles(q)
    c, s = np.cos(q)[..., None], np.sin(q)[..., None]
    v = c * geometry.e + s * _Z
    v_perp = -s * geometry.e + c * _Z
    return v, v_perp


def leg_points(P, q, geometry: Geometry = DEFAULT_GEOMETRY):
    """Points A_i (motor), B_i (arm end, rod midpoint), C_i (platform), base frame.

    Returns
    -------
    A, B, C : ndarray, shape (..., 4, 3), metres
    """
    P = _as_positions(P)
    v, _ = arm_vectors(q, geometry)
    A = np.broadcast_to(geometry.A, v.shape)
    B = geometry.A + geometry.l1 * v
    C = P[..., None, :] + geometry.PC
    return A, B, C


def leg_directions(P, q=None, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Leg directions u_i = (C_i - B_i) / l2 (eq. 10), shape (..., 4, 3).

    With ``q=None`` the angles come from the inverse kinematics of P (strict).
    """
    if q is None:
        q = inverse_kinematics(P, geometry)
    _, B, C = leg_points(P, q, geometry)
    return (C - B) / geometry.l2


def forward_kinematics(q, geometry: Geometry = DEFAULT_GEOMETRY, *, return_residual: bool = False):
    """Platform position from the four actuator angles (the lower solution).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Actuator angles (rad).
    return_residual : bool
        Also return the RMS of |P - D_i| - l2 over the four legs (m), which is
        zero for consistent angles and measures how far measured angles are
        from any assembly of the rigid-platform Quattro.

    Returns
    -------
    P : ndarray, shape (..., 3)
        Platform position (m). Raises UnreachablePoseError when the spheres
        have no common point (angles no assembly of the Quattro can have).
    """
    q = _as_angles(q)
    v, _ = arm_vectors(q, geometry)
    D = geometry.A + geometry.l1 * v - geometry.PC          # (..., 4, 3)
    c = D.mean(axis=-2)
    d = D - c[..., None, :]
    n2 = np.einsum("...ij,...ij->...i", d, d)
    m = n2.mean(axis=-1)
    b = 0.5 * (n2 - m[..., None])
    U, s, Vt = np.linalg.svd(d, full_matrices=False)        # d = U diag(s) Vt
    coef = np.einsum("...ik,...i->...k", U[..., :, :2], b) / s[..., :2]
    x_par = np.einsum("...k,...kj->...j", coef, Vt[..., :2, :])
    n = Vt[..., 2, :]
    h2 = geometry.l2 ** 2 - m - np.einsum("...j,...j->...", x_par, x_par)
    if np.any(h2 < 0):
        raise UnreachablePoseError(
            "actuator angles admit no platform position: the four rod spheres do not meet "
            f"(smallest clearance {np.min(h2):.3e} m^2)")
    t = np.sqrt(h2) * np.where(n[..., 2] > 0, -1.0, 1.0)   # the root with the lower z
    P = c + x_par + t[..., None] * n
    if return_residual:
        dist = np.linalg.norm(P[..., None, :] - D, axis=-1) - geometry.l2
        return P, np.sqrt(np.mean(dist ** 2, axis=-1))
    return P

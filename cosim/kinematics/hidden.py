"""The hidden robot: forward kinematics from observed leg directions (eq. 20).

With the direction u_i of leg i fixed, the parallelogram can still swing the
arm about the motor axis: B_i = A_i + l1 v(q_i) and P = B_i + l2 u_i - PC_i, so
P lies on the circle L_i of radius l1 about S_i = A_i + l2 u_i - PC_i, in the
vertical plane through S_i with normal y_i (the motor axis). Observing legs
{i, j, ...} fixes P only up to the common points of their circles: that is the
forward kinematics of the hidden 2-Pi(2-UU) robot (section III-B).

Two legs, closed form:
* adjacent legs (normals y_i, y_j not parallel): the planes meet in a line;
  circle i cuts it in up to two points, and those on circle j are solutions.
  A second solution exists only where S_i and S_j have the same height
  (the other point is the mirror image of the true one about that height).
* opposite legs (normals parallel): the circles are coplanar when the
  directions are consistent, and two equal circles meet in 0, 1 or 2 points,
  or in infinitely many when S_i = S_j.
Three or four legs: the pair solutions that lie on every observed circle.

Each solution X has, for every observed leg, the angle q_i of the hidden
leg's arm: X - S_i = l1 (cos q_i x_i + sin q_i z).

Assembly modes of a pair: the two solutions of a pair differ in the sign of
chi_ij = (v_perp_i x v_perp_j) . w_ij, w_ij = (y_i - y_j) / |y_i - y_j|.
Expanding v_perp = -sin q x + cos q z and y . w: chi_ij = |y_i - y_j| / 2 *
sin(q_i + q_j), for any placement of the legs. chi vanishes wherever the
planes P_i, P_j are parallel (the Type 2 singularity, v_perp_i || v_perp_j),
and the two solutions of a pair always have opposite signs: for opposite
legs they are mirror images about the line S_i S_j; for adjacent legs they
exist only when q_i = q_j and are then (q, q) and (-q, -q). For opposite legs
the zero set of chi is exactly the Type 2 locus; for adjacent legs it is a
surface through the Type 2 locus (the curve q_i = q_j = 0). The sign of
sin(q_i + q_j) is therefore used as the mode label of a pair, and a change of
that sign along a path as the mode change a leg selection must avoid.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from cosim.errors import InputError
from cosim.kinematics.geometry import DEFAULT_GEOMETRY, Geometry, leg_index, parse_legs

#: distance (m) within which a candidate counts as lying on a circle, and two
#: solutions count as one (a double solution at a Type 2 configuration)
DEFAULT_TOL_M = 1e-7


@dataclass(frozen=True)
class HiddenSolutions:
    """Solutions of the hidden robot's forward kinematics.

    Attributes
    ----------
    legs : tuple of int
        Observed legs (1-based).
    points : ndarray, shape (n, 3)
        Platform positions (m), sorted by z (lowest first), then x, y.
        Empty when the circles have no common point or meet in a continuum.
    infinite : bool
        True when the observed circles coincide (a continuum of solutions).
    angles : ndarray, shape (n, k)
        Hidden arm angle q_i (rad) of each observed leg at each solution.
    """

    legs: tuple[int, ...]
    points: np.ndarray
    infinite: bool
    angles: np.ndarray

    def nearest(self, P) -> tuple[int, float]:
        """Index of the solution closest to P, and its distance (m); (-1, inf) if none."""
        if len(self.points) == 0:
            return -1, float("inf")
        dist = np.linalg.norm(self.points - np.asarray(P, dtype=float), axis=-1)
        i = int(np.argmin(dist))
        return i, float(dist[i])


def circle_centres(u, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Centres S_i = A_i + l2 u_i - PC_i of the circles L_i, shape (..., 4, 3)."""
    return geometry.A + geometry.l2 * np.asarray(u, dtype=float) - geometry.PC


def hidden_angles(X, u, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Hidden arm angles q_i at platform positions X (..., 3) for directions u (4, 3): (..., 4)."""
    d = np.asarray(X, dtype=float)[..., None, :] - circle_centres(u, geometry)
    return np.arctan2(d[..., 2], np.einsum("...ij,ij->...i", d, geometry.e))


def distance_to_circle(X, centre, normal, radius) -> np.ndarray:
    """Euclidean distance from points X (..., 3) to a circle in 3D (m)."""
    d = np.asarray(X, dtype=float) - centre
    h = d @ normal
    rho = np.linalg.norm(d - h[..., None] * normal, axis=-1)
    return np.hypot(h, rho - radius)


def _two_circles(S1, n1, S2, n2, r, tol):
    """Common points of two circles of equal radius r. Returns (points list, infinite)."""
    cross = np.cross(n1, n2)
    sin_planes = np.linalg.norm(cross)
    if sin_planes > 1e-12:
        # the line where the planes meet, and its point nearest S1
        d = cross / sin_planes
        c12 = n1 @ n2
        h2 = n2 @ (S2 - S1)       # offset of plane 2 from S1 along n2
        # S1 + a n1 + b n2 with a + b c12 = 0 and a c12 + b = h2
        b = h2 / (1.0 - c12 * c12)
        a = -b * c12
        p0 = S1 + a * n1 + b * n2
        disc = r * r - np.sum((p0 - S1) ** 2)
        if disc < -2 * r * tol:
            return [], False
        t = np.sqrt(max(disc, 0.0))
        candidates = [p0 + t * d, p0 - t * d]
        found = [X for X in candidates if distance_to_circle(X, S2, n2, r) <= tol]
        return found, False
    # parallel planes: the circles meet only if the planes coincide
    if abs(n1 @ (S2 - S1)) > tol:
        return [], False
    delta = S2 - S1
    delta -= (delta @ n1) * n1
    dist = np.linalg.norm(delta)
    if dist <= tol:
        return [], True
    if dist > 2 * r + tol:
        return [], False
    mid = S1 + 0.5 * delta
    h = np.sqrt(max(r * r - 0.25 * dist * dist, 0.0))
    w = np.cross(n1, delta / dist)
    return [mid + h * w, mid - h * w], False


def _dedupe(points, tol):
    kept = []
    for X in points:
        if all(np.linalg.norm(X - Y) > tol for Y in kept):
            kept.append(X)
    return kept


def hidden_forward_kinematics(u, legs, geometry: Geometry = DEFAULT_GEOMETRY,
                              tol: float = DEFAULT_TOL_M) -> HiddenSolutions:
    """Every platform position compatible with the observed leg directions.

    Parameters
    ----------
    u : array_like, shape (4, 3)
        Leg directions of all four legs (unit vectors); only the rows of the
        observed legs are used.
    legs : str or iterable of int
        Observed legs, 2 to 4 of 1..4.
    tol : float
        Distance (m) within which a point counts as on a circle and two
        solutions as one. Directions that are not exactly consistent (noisy
        measurements) may have no solution within it.

    Returns
    -------
    HiddenSolutions
    """
    legs = parse_legs(legs)
    u = np.asarray(u, dtype=float)
    if u.shape != (4, 3) or not np.all(np.isfinite(u)):
        raise InputError(f"leg directions must be a finite (4, 3) array, got shape {u.shape}")
    S = circle_centres(u, geometry)
    n = geometry.y
    r = geometry.l1
    idx = leg_index(legs)
    candidates = []
    all_infinite = True
    for i, j in itertools.combinations(idx, 2):
        found, infinite = _two_circles(S[i], n[i], S[j], n[j], r, tol)
        if infinite:
            continue
        all_infinite = False
        candidates.extend(found)
    if all_infinite:
        return HiddenSolutions(legs, np.empty((0, 3)), True, np.empty((0, len(idx))))
    on_all = [X for X in candidates
              if all(distance_to_circle(X, S[k], n[k], r) <= tol for k in idx)]
    points = np.array(_dedupe(on_all, tol)).reshape(-1, 3)
    if len(points):
        order = np.lexsort((points[:, 1], points[:, 0], points[:, 2]))
        points = points[order]
    angles = hidden_angles(points, u, geometry)[:, idx] if len(points) else np.empty((0, len(idx)))
    return HiddenSolutions(legs, points, False, angles)


def mode_indicator(q, legs) -> np.ndarray:
    """Assembly-mode label sin(q_i + q_j) of every observed pair, shape (..., n_pairs).

    ``q`` are the (hidden) arm angles of all four legs, (..., 4). The pairs are
    in ``itertools.combinations`` order of the observed legs. See the module
    docstring for why the sign of this quantity separates the two solutions.
    """
    q = np.asarray(q, dtype=float)
    pairs = list(itertools.combinations(leg_index(legs), 2))
    return np.stack([np.sin(q[..., i] + q[..., j]) for i, j in pairs], axis=-1)

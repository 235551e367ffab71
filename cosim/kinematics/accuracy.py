"""Accuracy of eq. (21): the worst platform error for bounded direction errors.

To first order, a measured direction u_i inside a cone of half-angle phi about
its nominal value differs from it by du_i with u_i . du_i = 0 (to second order)
and |du_i| <= sin(phi), and the platform error is dp = M^T+ du (eq. 21) with
du the observed du_i stacked. Write M^T+ = [G_1 ... G_k] in 3x3 blocks. The
components of du_i along u_i do not matter: G_i u_i = 0, because u_i^T M_i^T = 0
puts u_i in the null space of every row block of M^T+ = (M M^T)^-1 M.

The worst error is a maximum of a convex function over a product of disks,
so it is reached on their boundaries, and by duality

    max |dp| = sin(phi) * max_{|d| = 1} f(d),   f(d) = sum_i |G_i^T d|

(for a fixed direction d the best du_i is sin(phi) G_i^T d / |G_i^T d|).
f is convex and even, and it can have several local maxima on the sphere
(seen for three legs), so a local ascent from one start is not enough.
worst_direction_gain evaluates f on a fixed grid of 256 directions over the
hemisphere (one matrix product for all poses), then climbs from the best grid
direction, and from the best one at least 45 degrees away, with a safeguarded Newton iteration on the sphere. Each term
|G_i^T d| is an ellipsoidal norm, a broad hill, so the hills of f are wide
beside the 0.15 rad grid spacing. The result is attained by an admissible
perturbation, so it is never above the true maximum;
tests/kinematics/test_accuracy.py bounds it from above on random and
near-singular poses for all 11 leg sets with a dense sphere grid and the
Lipschitz constant of f.

A cone of half-angle phi is exactly the set of unit vectors whose component
normal to u_i0 is at most sin(phi) with a positive component along u_i0, so
the only approximation is the linearisation of eq. (21) itself.

Ellipsoidal errors (a camera, cosim.kinematics.camera_accuracy): when du_i
ranges over the ellipsoid {S_i^(1/2) w : |w| <= 1} of a symmetric positive
semi-definite shape S_i (a camera's first-order covariance scaled to a
confidence level), the same duality gives max |dp| = max_{|d| = 1} sum_i
|S_i^(1/2) G_i^T d| = max sum_i sqrt(d^T G_i S_i G_i^T d): the same function
with Q_i = G_i S_i G_i^T in place of G_i G_i^T, so the same search serves
(``worst_direction_gain(MT, shape=S)``); the cone is S_i = sin^2(phi) I.
"""
from __future__ import annotations

import numpy as np

from cosim.kinematics.geometry import DEFAULT_GEOMETRY, Geometry, parse_legs
from cosim.kinematics.jacobians import interaction_matrices, stack, tangent_basis
from cosim.kinematics.quattro import inverse_kinematics, leg_directions
from cosim.ranges import CONE_HALF_ANGLE

_MAX_ITER = 50
_REL_TOL = 1e-10
_GRID_POINTS = 256


def _hemisphere_grid(n: int) -> np.ndarray:
    """n nearly uniform unit vectors with z >= 0 (a Fibonacci lattice), (n, 3)."""
    i = np.arange(n) + 0.5
    z = 1.0 - i / n                       # uniform in z over (0, 1]: equal areas
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


_GRID = _hemisphere_grid(_GRID_POINTS)
# d^T Q d = Q6 . m(d) with Q6 = (Qxx, Qyy, Qzz, Qxy, Qxz, Qyz), m = (x^2, y^2, z^2, 2xy, 2xz, 2yz)
_GRID_MONOMIALS = np.stack([_GRID[:, 0] ** 2, _GRID[:, 1] ** 2, _GRID[:, 2] ** 2,
                            2 * _GRID[:, 0] * _GRID[:, 1], 2 * _GRID[:, 0] * _GRID[:, 2],
                            2 * _GRID[:, 1] * _GRID[:, 2]], axis=-1)
# grid directions within 45 degrees of each grid direction (f is even: |cos|)
_NEAR = np.abs(_GRID @ _GRID.T) >= np.cos(np.pi / 4)


def _value_grad_hess(Q6, d):
    """f, Euclidean gradient and Hessian of f(d) = sum_i sqrt(d^T Q_i d).

    Written on components, because numpy's batched products of 3x3 matrices
    cost far more than the arithmetic for many small matrices.

    Q6 : (n, k, 6) upper triangles (xx, yy, zz, xy, xz, yz); d : (n, 3).
    Returns f (n,), grad (n, 3), hess (n, 6) in the same component order.
    """
    x, y, z = d[:, 0:1], d[:, 1:2], d[:, 2:3]
    qxx, qyy, qzz, qxy, qxz, qyz = (Q6[..., c] for c in range(6))
    gx = qxx * x + qxy * y + qxz * z                               # Q_i d, each (n, k)
    gy = qxy * x + qyy * y + qyz * z
    gz = qxz * x + qyz * y + qzz * z
    rho = np.sqrt(np.maximum(gx * x + gy * y + gz * z, 1e-300))
    inv = 1.0 / rho
    inv3 = inv ** 3
    f = rho.sum(axis=-1)
    grad = np.stack([(gx * inv).sum(-1), (gy * inv).sum(-1), (gz * inv).sum(-1)], axis=-1)
    hess = np.stack([(qxx * inv - gx * gx * inv3).sum(-1), (qyy * inv - gy * gy * inv3).sum(-1),
                     (qzz * inv - gz * gz * inv3).sum(-1), (qxy * inv - gx * gy * inv3).sum(-1),
                     (qxz * inv - gx * gz * inv3).sum(-1), (qyz * inv - gy * gz * inv3).sum(-1)], axis=-1)
    return f, grad, hess


def _quad(h6, a, b):
    """a^T H b for symmetric H given as 6 components; a, b (n, 3) -> (n,)."""
    return (h6[:, 0] * a[:, 0] * b[:, 0] + h6[:, 1] * a[:, 1] * b[:, 1] + h6[:, 2] * a[:, 2] * b[:, 2]
            + h6[:, 3] * (a[:, 0] * b[:, 1] + a[:, 1] * b[:, 0])
            + h6[:, 4] * (a[:, 0] * b[:, 2] + a[:, 2] * b[:, 0])
            + h6[:, 5] * (a[:, 1] * b[:, 2] + a[:, 2] * b[:, 1]))


def _newton_polish(Q6, d):
    """Climb f from d (n, 3) to the top of its hill; returns (f, d)."""
    active = np.arange(len(d))
    for _ in range(_MAX_ITER):
        Qa, da = Q6[active], d[active]
        fa, grad, hess = _value_grad_hess(Qa, da)
        T = tangent_basis(da)
        t1, t2 = T[..., 0], T[..., 1]
        g1, g2 = np.sum(t1 * grad, -1), np.sum(t2 * grad, -1)
        moving = np.hypot(g1, g2) > _REL_TOL * fa
        # Riemannian Hessian on the sphere: T^T H T - (d . grad) I
        radial = np.sum(da * grad, -1)
        h11 = _quad(hess, t1, t1) - radial
        h22 = _quad(hess, t2, t2) - radial
        h12 = _quad(hess, t1, t2)
        det = h11 * h22 - h12 * h12
        concave = (h11 < 0) & (det > 0)
        sd = np.where(concave, det, 1.0)
        xi1 = -(h22 * g1 - h12 * g2) / sd
        xi2 = -(h11 * g2 - h12 * g1) / sd
        newton = da + xi1[:, None] * t1 + xi2[:, None] * t2
        newton /= np.linalg.norm(newton, axis=-1, keepdims=True)
        ascent = grad / np.linalg.norm(grad, axis=-1, keepdims=True)     # monotone for convex f
        take = concave & (_value_grad_hess(Qa, newton)[0] >= fa)
        step = np.where(take[:, None], newton, ascent)
        d[active] = np.where(moving[:, None], step, da)
        active = active[moving]
        if len(active) == 0:
            break
    return _value_grad_hess(Q6, d)[0], d


def worst_direction_gain(MT: np.ndarray, shape: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """max over unit d of sum_i |G_i^T d| (or sum_i |S_i^(1/2) G_i^T d|) for stacked interaction matrices.

    f is evaluated on a fixed hemisphere grid (f is even) to find the hill of
    the global maximum, then climbed from its two best hills by a safeguarded Newton iteration on the
    sphere: a Newton step where the tangent Hessian is negative definite and
    the step raises f, else the monotone step d <- grad f / |grad f|, until
    the tangent gradient is below 1e-10 f.

    Parameters
    ----------
    MT : ndarray, shape (..., 3k, 3)
        Stacked M^T of k observed legs (1/m).
    shape : ndarray, shape (..., k, 3, 3), optional
        Symmetric positive semi-definite shapes S_i of the observed legs'
        direction-error ellipsoids (same order as the blocks of MT); default
        the unit ball of each (the cone's sin(phi) applied by the caller).

    Returns
    -------
    gain : ndarray, shape (...)
        The maximum (m per unit direction error; m with ``shape``).
    d : ndarray, shape (..., 3)
        The worst platform error direction (unit, sign arbitrary).
    """
    k = MT.shape[-2] // 3
    batch = MT.shape[:-2]
    G = np.linalg.pinv(MT.reshape((-1,) + MT.shape[-2:]))              # M^T+, (n, 3, 3k)
    Gb = G.reshape(len(G), 3, k, 3).transpose(0, 2, 1, 3)            # G_i, (n, k, 3, 3)
    Hb = Gb if shape is None else Gb @ np.asarray(shape, dtype=float).reshape(Gb.shape)   # G_i S_i
    Q6 = np.stack([np.sum(Hb[..., a, :] * Gb[..., b, :], axis=-1)      # G_i S_i G_i^T, upper triangle
                   for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))], axis=-1)
    gain, d = _worst_gain(Q6)
    return gain.reshape(batch), d.reshape(batch + (3,))


def _worst_gain(Q6):
    """max over unit d of sum_i sqrt(d^T Q_i d), Q6 (n, k, 6): gain (n,), d (n, 3)."""
    k = Q6.shape[1]
    quad = (Q6.reshape(-1, 6) @ _GRID_MONOMIALS.T).reshape(len(Q6), k, -1)  # one BLAS call
    on_grid = np.sqrt(np.maximum(quad, 0.0, out=quad), out=quad).sum(axis=1)  # (n, grid)
    # climb the best grid hill and the best one at least 45 degrees from it: two
    # hills of nearly equal height are common, and the grid may rank them wrongly
    first = np.argmax(on_grid, axis=-1)
    on_grid[_NEAR[first]] = -np.inf
    second = np.argmax(on_grid, axis=-1)
    n = len(Q6)
    gains, dirs = _newton_polish(np.concatenate([Q6, Q6]), np.concatenate([_GRID[first], _GRID[second]]))
    pick = np.where(gains[:n] >= gains[n:], 0, 1)
    return gains.reshape(2, n)[pick, np.arange(n)], dirs.reshape(2, n, 3)[pick, np.arange(n)]


def max_position_error(P, legs, phi_rad: float, geometry: Geometry = DEFAULT_GEOMETRY,
                       *, strict: bool = True) -> np.ndarray:
    """Maximal platform position error of eq. (21) at positions P.

    Parameters
    ----------
    P : array_like, shape (..., 3)
        Platform positions (m).
    legs : str or iterable of int
        Observed legs.
    phi_rad : float
        Half-angle of the cone each observed direction may lie in (rad), in
        [1e-6, 10] degrees (cosim.ranges.CONE_HALF_ANGLE: eq. 21 is a first-order
        bound for small errors); outside it an InputError.
    strict : bool
        If False, unreachable positions give NaN instead of raising.

    Returns
    -------
    ndarray, shape (...)
        Maximal |dp| (m).
    """
    legs = parse_legs(legs)
    phi_rad = CONE_HALF_ANGLE.check(phi_rad)
    P = np.asarray(P, dtype=float)
    q = inverse_kinematics(P, geometry, strict=strict)
    ok = np.all(np.isfinite(q), axis=-1)
    out = np.full(P.shape[:-1], np.nan)
    if not np.any(ok):
        return out
    Pk, qk = P[ok], q[ok]
    MT = stack(interaction_matrices(Pk, q=qk, u=leg_directions(Pk, qk, geometry), geometry=geometry), legs)
    gain, _ = worst_direction_gain(MT)
    out[ok] = np.sin(phi_rad) * gain
    return out

"""Python twin of the controller FMU's control law (section II-C, eq. 18).

One sample of the leg-observation visual servo, pure numpy. The C source in
controllers/quattro_vs/ implements the same steps; the tests compare the two
to 1e-12 relative.

Steps, for the observed legs O (2 to 4 of them):

1. Leg directions for all four legs: the measured u_i for i in O; for the
   others, u_j = (C_j - B_j) / l2 from the Quattro's forward kinematics of the
   measured q (J_inv needs every leg).
2. e_i = u_i x u_di (eq. 15) for i in O, zero otherwise; E stacks e_i, i in O.
3. N_i^T = -[u_di]x M_i^T with M_i^T = (I - v_perp_i u_i^T / (u_i . v_perp_i)) / l2
   at the measured u_i and q_i (derived in cosim.kinematics.jacobians).
4. tau_p = -lambda N^T+ E (eq. 17) with a damped least-squares inverse:
   N^T = U S V^T, N^T+ ~ V diag(s / (s^2 + mu^2)) U^T with
   mu^2 = sigma_t^2 (1 - (s_min / sigma_t)^2) when s_min < sigma_t, else 0.
   The damping is zero away from singularities, so the law is exactly the
   paper's there, and it grows smoothly to mu = sigma_t as s_min -> 0.
   Every singular value s >= s_min then has s^2 + mu^2 >= sigma_t^2, so the
   gain s / (s^2 + mu^2) of every direction is at most 1 / sigma_t:
   |tau_p| <= lambda |E| / sigma_t always, instead of lambda |E| / s_min.
5. qdot_cmd = J_inv tau_p, J_inv row i = u_i^T / (l1 u_i . v_perp_i) (eq. 9).

Invalid input (non-finite values, a direction that is not unit to within
UNIT_TOL, fewer than two observed legs, a configuration at a Type 1
singularity or with no forward kinematics) raises InputError; the FMU answers
the same cases with status 2 and fmi2Error/fmi3Error.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.errors import InputError
from cosim.kinematics.geometry import DEFAULT_GEOMETRY, Geometry
from cosim.kinematics.jacobians import skew
from cosim.kinematics.quattro import arm_vectors, forward_kinematics, leg_points

#: how far from 1 the norm of an observed direction may be
UNIT_TOL = 1e-6
#: default damping threshold on the smallest singular value of N^T (1/m)
SIGMA_THRESHOLD = 1e-3
#: |u_i . v_perp_i| below this is a Type 1 singularity: J_inv does not exist
TYPE1_TOL = 1e-9

STATUS_OK, STATUS_DAMPED, STATUS_INVALID = 0, 1, 2


@dataclass(frozen=True)
class ControlOutput:
    """One sample of the control law; shapes and units as the FMU's outputs."""

    qdot_cmd: np.ndarray   # (4,) rad/s
    e: np.ndarray          # (4, 3) leg errors, zero for unobserved legs
    e_norm: np.ndarray     # (4,)
    tau_p: np.ndarray      # (3,) m/s
    sigma_min: float       # 1/m
    status: int            # STATUS_OK or STATUS_DAMPED


def control_law(u, u_d, q, observe, lam: float = 5.0, geometry: Geometry = DEFAULT_GEOMETRY,
                sigma_threshold: float = SIGMA_THRESHOLD) -> ControlOutput:
    """Evaluate the control law once.

    Parameters
    ----------
    u, u_d : array_like, shape (4, 3)
        Measured and desired leg directions (rows of unobserved legs ignored).
    q : array_like, shape (4,)
        Measured actuator angles (rad).
    observe : array_like of bool, shape (4,)
        Which legs are observed.
    lam : float
        Gain lambda (1/s).
    sigma_threshold : float
        Damping threshold sigma_t on the smallest singular value of N^T (1/m).
    """
    u = np.asarray(u, dtype=float)
    u_d = np.asarray(u_d, dtype=float)
    q = np.asarray(q, dtype=float)
    obs = np.asarray(observe, dtype=bool)
    if u.shape != (4, 3) or u_d.shape != (4, 3) or q.shape != (4,) or obs.shape != (4,):
        raise InputError("control law: u and u_d must be (4, 3), q and observe (4,)")
    if not (np.isfinite(lam) and lam > 0):
        raise InputError(f"control law: lambda must be positive, got {lam!r}")
    if not (np.isfinite(sigma_threshold) and sigma_threshold > 0):
        raise InputError(f"control law: sigma_threshold must be positive, got {sigma_threshold!r}")
    idx = np.flatnonzero(obs)
    if len(idx) < 2:
        raise InputError(f"control law: {len(idx)} observed leg(s); observe at least 2")
    if not (np.all(np.isfinite(u[idx])) and np.all(np.isfinite(u_d[idx])) and np.all(np.isfinite(q))):
        raise InputError("control law: non-finite input")
    for name, w in (("u", u), ("u_d", u_d)):
        norms = np.linalg.norm(w[idx], axis=-1)
        if np.any(np.abs(norms - 1.0) > UNIT_TOL):
            leg = idx[np.argmax(np.abs(norms - 1.0))] + 1
            raise InputError(f"control law: {name} of leg {leg} is not a unit vector")

    u_all = u.copy()
    if len(idx) < 4:
        P = forward_kinematics(q, geometry)
        _, B, C = leg_points(P, q, geometry)
        fk_u = (C - B) / geometry.l2
        hidden = ~obs
        u_all[hidden] = fk_u[hidden]
    _, v_perp = arm_vectors(q, geometry)
    dot = np.einsum("ij,ij->i", u_all, v_perp)
    if np.any(np.abs(dot) < TYPE1_TOL):
        raise InputError("control law: a leg is at a Type 1 singularity (u . v_perp = 0)")

    e = np.zeros((4, 3))
    e[idx] = np.cross(u[idx], u_d[idx])
    MT = (np.eye(3) - v_perp[idx, :, None] * u_all[idx, None, :] / dot[idx, None, None]) / geometry.l2
    NT = (-skew(u_d[idx]) @ MT).reshape(3 * len(idx), 3)
    E = e[idx].reshape(-1)

    U, s, Vt = np.linalg.svd(NT, full_matrices=False)
    s_min = float(s[-1])
    if s_min < sigma_threshold:
        mu2 = sigma_threshold ** 2 * (1.0 - (s_min / sigma_threshold) ** 2)
        status = STATUS_DAMPED
    else:
        mu2 = 0.0
        status = STATUS_OK
    x = Vt.T @ ((s / (s * s + mu2)) * (U.T @ E))
    tau_p = -lam * x
    J_inv = u_all / (geometry.l1 * dot[:, None])
    qdot = J_inv @ tau_p
    return ControlOutput(qdot_cmd=qdot, e=e, e_norm=np.linalg.norm(e, axis=-1), tau_p=tau_p,
                         sigma_min=s_min, status=status)

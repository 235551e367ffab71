"""The motor drives: a PI velocity loop per motor, and their consistent reference.

Servo of motor i (runs inside mj_step as two native actuators, see
cosim.plant.model; gains in PlantParams)::

    tau_i = kv (b qdot_cmd_i - qdot_i) + ki (r_i - q_i) + tau_ff_i,   dr_i/dt = qdot_cmd_i,   |tau_i| <= tau_max

r_i is the drive's reference angle (the integrated command, mjData.act), so
ki (r_i - q_i) is the integral of the velocity error: a zero command holds
the arm under gravity with no drift, and at constant speed the velocity
error vanishes whatever the load. b (setpoint weight, 0.8) keeps the PI's
velocity step from overshooting. tau_ff_i is the static gravity torque at the
start (:func:`static_torques`), so that the plant starts in equilibrium with
the integral term at zero; the integral term takes up the change of load as
the platform moves.

Actuation redundancy: four drives move three translational dof. Four
references integrated independently leave the set of angles any platform
position produces (their consistency is one scalar condition), and stiff
integral action then squeezes the legs against each other (internal forces)
until the torque limits saturate. :class:`ReferenceGenerator` keeps the four
references one platform position.

The servo's speed of response, for the analyses, is
:data:`SERVO_TIME_CONSTANT_S`; :func:`step_response` measures it.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from cosim.errors import PlantError
from cosim.kinematics import DEFAULT_GEOMETRY, Geometry, first_order

#: Servo time constant (s): 63 % rise time of the joint rates after a step of a consistent
#: velocity command (qdot_cmd = J_inv tau_p, |tau_p| = 0.1 m/s along x) at P = (0, 0, -0.85) m,
#: default PlantParams (0.5 ms step). The response is close to a first-order lag (overshoot
#: 0.3 %); across the workspace it measures 2.9 to 4.7 ms (docs/plant.md). Re-measured by
#: tests/plant/test_servo.py with step_response().
SERVO_TIME_CONSTANT_S = 0.0044


class ReferenceGenerator:
    """The drives' reference, kept consistent with one platform position P_ref.

    MuJoCo integrates the four references (mjData.act) from the controls; this
    class chooses those controls and re-projects the references.

    Per command the drives get the *consistent* part of the command,
    ``ctrl = Pi qdot_cmd`` with ``Pi = J_inv J_inv^+`` (4 x 4, rank 3): the
    joint rates of the platform velocity J_inv^+ qdot_cmd that best explains
    the command (least squares through eq. 9). A consistent command
    (qdot = J_inv tau_p, what the control law sends) passes unchanged; the
    inconsistent part of any other (one dof) is dropped. That is one 8 x 4
    matrix-vector product, the cheapest thing to run at the command rate.

    Every ``drive_resync_s`` the participant calls :meth:`resync`: P_ref moves on by J_inv^+ times the
    reference change MuJoCo integrated since the last resync (exact, since
    J_inv^+ Pi = J_inv^+); the references are reset to IK(P_ref) exactly; and
    J_inv, J_inv^+, Pi are recomputed at P_ref. Between resyncs the references
    follow a Pi at most ``drive_resync_s`` old and drift from IK(P_ref) by about
    |dJ_inv/dP| |v|^2 T^2 / 2 (3e-6 rad at 0.1 m/s and 10 ms), which the
    next resync removes before it can load the legs against each other
    (docs/plant.md: measured internal torques against speed and period).

    Parameters
    ----------
    P0 : (3,) m, the start position (the references start at IK(P0)).
    q0 : (4,) rad, IK(P0); references are handed out as r_i - q0_i.
    geometry : Geometry
    """

    def __init__(self, P0, q0, geometry: Geometry = DEFAULT_GEOMETRY):
        g = geometry
        self._legs = tuple((float(g.e[i, 0]), float(g.e[i, 1])) for i in range(4))
        self._dr = float(g.r_C - g.r_A)
        self._l1, self._l2 = float(g.l1), float(g.l2)
        self._k = float(g.l1 ** 2 - g.l2 ** 2)
        self._q0 = tuple(float(v) for v in q0)
        self.P = tuple(float(v) for v in P0)      # P_ref at the last resync (m)
        self._act = (0.0,) * 4                    # the references set then (r - q0, rad)
        self._Jp = ((0.0,) * 4,) * 3              # J_inv^+ then, (3, 4) m/rad, row-major

    def constants(self) -> dict:
        """What resync computes with, besides its state: ``legs`` ((cos, sin) of each leg's azimuth),
        ``q0`` (rad), ``dr`` = r_C - r_A, ``l1``, ``l2`` (m) and ``k`` = l1^2 - l2^2 (m^2)."""
        return {"legs": self._legs, "q0": self._q0, "dr": self._dr, "l1": self._l1, "l2": self._l2, "k": self._k}

    def state(self) -> tuple:
        """(P_ref (3,), the references set at the last resync (4,), J_inv^+ then (3 rows of 4))."""
        return self.P, self._act, self._Jp

    def restore(self, P, act, Jp) -> None:
        """Set the state :meth:`state` returns (a compiled twin of resync ran meanwhile)."""
        self.P = tuple(float(v) for v in P)
        self._act = tuple(float(v) for v in act)
        self._Jp = tuple(tuple(float(v) for v in row) for row in Jp)

    def resync(self, act_now) -> tuple[list, list]:
        """Re-project the references; ``act_now``: the 4 references MuJoCo integrated (r - q0, rad).

        Returns
        -------
        act : list of 4 floats, the references IK(P_ref) - q0 (rad) to write back
        Pi : 4 lists of 4 floats, J_inv J_inv^+ at P_ref, the projector of the commands
        """
        d0, d1, d2, d3 = (a - b for a, b in zip(act_now, self._act))
        (x0, y0, z), (px, py, pz) = self.P, self._Jp
        x0 += px[0] * d0 + px[1] * d1 + px[2] * d2 + px[3] * d3
        y0 += py[0] * d0 + py[1] * d1 + py[2] * d2 + py[3] * d3
        z += pz[0] * d0 + pz[1] * d1 + pz[2] * d2 + pz[3] * d3
        self.P = (x0, y0, z)
        l1, l2, dr, k = self._l1, self._l2, self._dr, self._k
        act = []
        J = []
        zz = z * z
        beta = -2.0 * l1 * z
        for (ce, se), q0 in zip(self._legs, self._q0):
            # inverse kinematics (as cosim.kinematics.quattro, elbow-out root), leg frame i
            x = x0 * ce + y0 * se + dr
            y = y0 * ce - x0 * se
            alpha = -2.0 * l1 * x
            gamma = x * x + y * y + zz + k
            r2 = alpha * alpha + beta * beta
            disc = r2 - gamma * gamma
            if not disc >= 0.0:
                raise PlantError(f"the drive reference left the workspace at P_ref = ({x0:.4f}, {y0:.4f}, "
                                 f"{z:.4f}) m: the velocity command drove it out of reach")
            root = math.sqrt(disc)
            if beta < 0.0:
                root = -root
            cq = (beta * root - gamma * alpha) / r2
            sq = (-gamma * beta - alpha * root) / r2
            act.append(math.atan2(sq, cq) - q0)
            # J_inv row i = u_i^T / (l1 u_i . v_perp_i), u_i = (C_i - B_i) / l2 (eq. 10)
            ux = (x - l1 * cq) / l2
            uz = (z - l1 * sq) / l2
            dinv = 1.0 / (l1 * (uz * cq - ux * sq))
            jx, jy = ux * dinv, y / l2 * dinv
            J.append((jx * ce - jy * se, jx * se + jy * ce, uz * dinv))
        # J^+ = (J^T J)^-1 J^T with the symmetric 3 x 3 inverse by cofactors, and Pi = J J^+;
        # plain floats, since numpy's per-call overhead (pinv: ~100 us) would dominate here
        a = b = c = d = e = f = 0.0
        for jx, jy, jz in J:
            a += jx * jx
            b += jx * jy
            c += jx * jz
            d += jy * jy
            e += jy * jz
            f += jz * jz
        c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
        c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
        det = a * c00 + b * c01 + c * c02
        Jp = ([(c00 * jx + c01 * jy + c02 * jz) / det for jx, jy, jz in J],
              [(c01 * jx + c11 * jy + c12 * jz) / det for jx, jy, jz in J],
              [(c02 * jx + c12 * jy + c22 * jz) / det for jx, jy, jz in J])
        (p0, p1, p2, p3), (q0, q1, q2, q3), (r0, r1, r2, r3) = Jp
        Pi = [[jx * p0 + jy * q0 + jz * r0, jx * p1 + jy * q1 + jz * r1,
               jx * p2 + jy * q2 + jz * r2, jx * p3 + jy * q3 + jz * r3] for jx, jy, jz in J]
        self._act = tuple(act)
        self._Jp = Jp
        return act, Pi


def potential_energy(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Gravitational potential energy (J) of the configuration in data.qpos."""
    mujoco.mj_kinematics(model, data)
    return float(-np.dot(model.body_mass, data.xipos @ model.opt.gravity))


def static_torques(model: mujoco.MjModel, pose_qpos, P, geometry: Geometry = DEFAULT_GEOMETRY,
                   step_m: float = 1e-5) -> np.ndarray:
    """Motor torques (4,) N m that hold the Quattro still at P, with no internal force.

    Virtual work: a platform displacement dP moves the motors by J_inv dP, so
    static torques satisfy J_inv^T tau = grad V(P), V the potential energy of
    the whole mechanism (arms, rods, platform) as a function of P. Of the
    one-parameter family of solutions (4 motors, 3 dof) this is the
    minimum-norm one, the one without a component along null(J_inv^T), i.e.
    without legs pushing against each other. grad V comes from central
    differences of V over ``pose_qpos(P) -> qpos`` (error ~ step^2, 1e-10 N).
    """
    data = mujoco.MjData(model)
    P = np.asarray(P, dtype=float)
    grad = np.empty(3)
    for k in range(3):
        dP = np.zeros(3)
        dP[k] = step_m
        data.qpos[:] = pose_qpos(P + dP)
        v_plus = potential_energy(model, data)
        data.qpos[:] = pose_qpos(P - dP)
        grad[k] = (v_plus - potential_energy(model, data)) / (2 * step_m)
    J_inv = first_order(P, geometry=geometry)[2]
    return np.linalg.lstsq(J_inv.T, grad, rcond=None)[0]


def step_response(params=None, start=(0.0, 0.0, -0.85), direction=(1.0, 0.0, 0.0), speed_mps: float = 0.1,
                  duration_s: float = 0.15, geometry: Geometry = DEFAULT_GEOMETRY) -> dict:
    """Measure the drives' response to a step of a consistent velocity command.

    From rest at ``start``, qdot_cmd steps at t = 0 to J_inv(start) tau_p with
    tau_p = speed_mps * direction / |direction| and is held. The response is
    the projection of the four measured joint rates on the command,
    s(t) = qdot(t) . qdot_cmd / |qdot_cmd|^2 (1 in steady state).

    Returns
    -------
    dict with
        t63_s: time at which s first reaches 1 - 1/e (the servo time constant), s
        overshoot: max s - 1
        settling_s: last time |s - 1| > 2 %, s
        t (n,), s (n,): the sampled response, every physics step
    """
    from cosim.plant.participant import QuattroPlant     # the participant builds on this module

    plant = QuattroPlant(start, params=params, geometry=geometry)
    plant.initialize(0)
    d = np.asarray(direction, dtype=float)
    qdot_cmd = first_order(np.asarray(start, dtype=float), geometry=geometry)[2] @ (speed_mps * d / np.linalg.norm(d))
    out = np.empty(len(plant.outputs))
    n = int(round(duration_s / plant.params.timestep_s))
    s = np.empty(n + 1)
    plant.get_outputs(out)
    s[0] = out[4:8] @ qdot_cmd
    plant.set_inputs(qdot_cmd)
    t_ns = 0
    for k in range(1, n + 1):
        plant.do_step(t_ns, plant.step_ns)
        t_ns += plant.step_ns
        plant.get_outputs(out)
        s[k] = out[4:8] @ qdot_cmd
    s /= qdot_cmd @ qdot_cmd
    t = np.arange(n + 1) * plant.params.timestep_s
    level = 1.0 - math.exp(-1.0)
    k = int(np.argmax(s >= level))
    if s[k] < level:
        raise PlantError(f"the drive response did not reach {level:.3f} within {duration_s} s")
    t63 = t[k - 1] + (level - s[k - 1]) / (s[k] - s[k - 1]) * (t[k] - t[k - 1])
    outside = np.nonzero(np.abs(s - 1.0) > 0.02)[0]
    return {"t63_s": float(t63), "overshoot": float(s.max() - 1.0),
            "settling_s": float(t[outside[-1]]) if len(outside) else 0.0, "t": t, "s": s}

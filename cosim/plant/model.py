"""The MuJoCo model of the Adept Quattro, built in code with mujoco.MjSpec.

Topology (names in brackets are the MJCF names)::

    world ── motor housings [motor1..4] and base plate [base] (geoms only)
      ├─ arm i [arm1..4]     hinge [q1..4] at A_i about -y_i, angle == q_i of eq. (2)
      │    ├─ rod i1 [rod11] ball joint [rod11_ball] at B_i1 = B_i - (w/2) y_i
      │    └─ rod i2 [rod12] ball joint [rod12_ball] at B_i2 = B_i + (w/2) y_i
      └─ platform [platform] free joint, origin at P (barycentre of the C_i)

Each rod's far end (site [rodij_end]) is closed on the platform (site
[platform_Cij] at C_ij = C_i -/+ (w/2) y_i) by a ``connect`` equality
constraint: eight point constraints, 24 rows, of which one is redundant (the
rigid-platform Quattro is over-constrained as a mechanism). The spin of each
rod about its own axis is an unconstrained dof; the ball joints' armature and
damping keep it well conditioned (docs/plant.md).

The model's reference configuration (qpos0) is the assembled Quattro at the
start position: the arm bodies are defined at q_i(start) and each hinge has
``ref = q_i(start)``, so the hinge value is q_i itself, sign included; the rod
bodies are defined along u_i(start). The exported MJCF therefore opens
assembled in MuJoCo's viewer, and the keyframe "start" holds the same state.

Frames: arm body i has x along the arm (v_i), y = y_i, z = v_perp_i. A
rotation by +a about +y_i would turn x_i *down* (R_y(a) x = (cos a, 0, -sin a)),
while q_i > 0 is the arm above the horizontal, so the hinge axis is -y_i.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from cosim.errors import InputError
from cosim.kinematics import DEFAULT_GEOMETRY, Geometry, inverse_kinematics, leg_directions
from cosim.plant.params import PlantParams

N_LEGS = 4
_SIDES = (-1.0, 1.0)          # rod j = 1, 2 sits at -w/2, +w/2 along y_i

_INTEGRATOR = {"euler": mujoco.mjtIntegrator.mjINT_EULER,
               "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}

# colours of the scene: carbon arms and rods, aluminium platform, dark motors
_RGBA = {"base": (0.55, 0.57, 0.60, 1.0), "motor": (0.15, 0.15, 0.17, 1.0),
         "arm": (0.20, 0.22, 0.25, 1.0), "elbow": (0.70, 0.70, 0.72, 1.0),
         "rod": (0.10, 0.10, 0.10, 1.0), "platform": (0.78, 0.80, 0.83, 1.0)}
_MOTOR_RADIUS_M, _MOTOR_LENGTH_M = 0.06, 0.12       # visual only
_Z_TO_X = [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0]     # +90 deg about y: local z along x
_Z_TO_Y = [np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0]    # -90 deg about x: local z along y
_BASE_RADIUS_M, _BASE_THICKNESS_M = 0.42, 0.03      # visual only, above the motors


def _frame_quat(x, y, z) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the rotation whose columns are the axes x, y, z."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x, y, z]).ravel())
    return quat


def _mat_quat(R) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R, dtype=float).ravel())
    return quat


def _unit(v) -> np.ndarray:
    return v / np.linalg.norm(v)


def arm_frame(q: float, e, y) -> np.ndarray:
    """Rotation (3, 3) of arm body i at actuator angle q: columns v_i, y_i, v_perp_i."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cos(q) * e + np.sin(q) * z
    v_perp = -np.sin(q) * e + np.cos(q) * z
    return np.column_stack([v, y, v_perp])


def rod_frame(u, y) -> np.ndarray:
    """Rotation (3, 3) of a rod with its z axis along u; x = y_i x u, normal to the parallelogram's plane."""
    x = _unit(np.cross(y, u))
    return np.column_stack([x, np.cross(u, x), u])


@dataclass(frozen=True)
class Layout:
    """Indices into the compiled model, so that hot paths never look names up.

    All arrays are int, 0-based leg order 1..4 (rods i1, i2 interleaved).
    """

    hinge_qpos: np.ndarray        # (4,)  qpos address of q_i
    hinge_dof: np.ndarray         # (4,)  dof address of q_i
    ball_qpos: np.ndarray         # (8,)  qpos address of each rod ball quaternion (w first)
    free_qpos: int                # qpos address of the platform free joint (xyz, then quat wxyz)
    sens_q: slice                 # sensordata: q_i (4)
    sens_qdot: slice              # qdot_i (4)
    sens_tau: slice               # total actuator torque on hinge i (4)
    sens_B: slice                 # B_i (4 x 3)
    sens_rod_end: slice           # far ends of rods i1, i2 (8 x 3)
    sens_anchor: slice            # platform anchor points C_ij (8 x 3)
    sens_quat: slice              # platform orientation (4)
    act_int: np.ndarray           # (4,)  actuator of the integral (reference) path of drive i
    act_vel: np.ndarray           # (4,)  actuator of the velocity (proportional) path of drive i
    act_state: np.ndarray         # (4,)  mjData.act address of drive i's reference
    visual_geoms: np.ndarray      # (n,)  geoms drawn in the recorder's scene


def build_spec(start, params: PlantParams, geometry: Geometry = DEFAULT_GEOMETRY,
               gravity_torque=None) -> mujoco.MjSpec:
    """The Quattro as an MjSpec, assembled at platform position ``start`` (m).

    ``gravity_torque`` (4,) N m is the drive's static feed-forward (see
    cosim.plant.drive.static_torques); None leaves it zero. Raises
    UnreachablePoseError for a start out of reach.
    """
    g, p = geometry, params
    P0 = np.asarray(start, dtype=float)
    if P0.shape != (3,) or not np.all(np.isfinite(P0)):
        raise InputError(f"plant start must be a finite position (x, y, z) in m, got {start!r}")
    q0 = inverse_kinematics(P0, g)                       # raises UnreachablePoseError
    u0 = leg_directions(P0, q0, g)
    tau_ff = np.zeros(N_LEGS) if gravity_torque is None else np.asarray(gravity_torque, dtype=float)

    spec = mujoco.MjSpec()
    spec.modelname = "adept_quattro"
    spec.compiler.degree = False            # every angle below is in radians
    spec.compiler.autolimits = True
    opt = spec.option
    opt.timestep = p.step_ns * 1e-9
    opt.integrator = _INTEGRATOR[p.integrator]
    opt.gravity = [0.0, 0.0, -p.gravity_mps2]
    opt.iterations = p.solver_iterations
    opt.tolerance = p.solver_tolerance
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    # 34 dofs and 24 constraint rows: dense algebra beats sparse at this size
    opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    # nothing touches anything: the rods and arms pass by each other in the real robot too
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    # one constraint island (the whole robot): island discovery is pure overhead, ~8 % of a step
    opt.disableflags |= int(getattr(mujoco.mjtDisableBit, "mjDSBL_ISLAND", 0))
    spec.stat.center = [0.0, 0.0, float(P0[2]) / 2]
    spec.stat.extent = 1.6

    world = spec.worldbody
    world.add_light(name="top", pos=[0.0, 0.0, 1.5], dir=[0.0, 0.0, -1.0])
    world.add_geom(name="base", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                   size=[_BASE_RADIUS_M, _BASE_THICKNESS_M / 2, 0.0],
                   pos=[0.0, 0.0, _MOTOR_RADIUS_M + _BASE_THICKNESS_M / 2], rgba=_RGBA["base"],
                   contype=0, conaffinity=0)

    z = np.array([0.0, 0.0, 1.0])
    hw = g.rod_spacing / 2
    r_arm, r_rod = p.arm_radius_m, p.rod_radius_m
    # thin-walled tubes: axial r^2 m, transverse m (r^2/2 + l^2/12) about the centre
    arm_inertia = [p.arm_mass_kg * r_arm ** 2,
                   p.arm_mass_kg * (r_arm ** 2 / 2 + g.l1 ** 2 / 12)]
    rod_inertia = [p.rod_mass_kg * r_rod ** 2,
                   p.rod_mass_kg * (r_rod ** 2 / 2 + g.l2 ** 2 / 12)]
    for i in range(N_LEGS):
        e, y, A = g.e[i], g.y[i], g.A[i]
        n = i + 1
        # motor housing: a cylinder along the motor axis y_i
        world.add_geom(name=f"motor{n}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                       size=[_MOTOR_RADIUS_M, _MOTOR_LENGTH_M / 2, 0.0], pos=A,
                       quat=_frame_quat(e, -z, y), rgba=_RGBA["motor"], contype=0, conaffinity=0)
        R_arm = arm_frame(q0[i], e, y)
        arm = world.add_body(name=f"arm{n}", pos=A, quat=_mat_quat(R_arm))
        arm.explicitinertial = True
        arm.mass = p.arm_mass_kg
        arm.ipos = [g.l1 / 2, 0.0, 0.0]
        arm.inertia = [arm_inertia[0], arm_inertia[1], arm_inertia[1]]
        arm.add_joint(name=f"q{n}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, -1.0, 0.0],
                      ref=float(q0[i]), armature=p.motor_armature_kgm2,
                      actfrclimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                      actfrcrange=[-p.torque_limit_Nm, p.torque_limit_Nm])
        # shapes have their axis along the local z (MuJoCo's and the recorder's convention)
        arm.add_geom(name=f"arm{n}_tube", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r_arm, g.l1 / 2, 0.0],
                     pos=[g.l1 / 2, 0.0, 0.0], quat=_Z_TO_X, rgba=_RGBA["arm"], contype=0, conaffinity=0)
        arm.add_geom(name=f"arm{n}_elbow", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.6 * r_arm, hw, 0.0],
                     pos=[g.l1, 0.0, 0.0], quat=_Z_TO_Y, rgba=_RGBA["elbow"], contype=0, conaffinity=0)
        arm.add_site(name=f"B{n}", pos=[g.l1, 0.0, 0.0])
        # the rods' orientation, expressed in the arm frame at q0
        R_rod = R_arm.T @ rod_frame(u0[i], y)
        for j, side in enumerate(_SIDES):
            m = f"{n}{j + 1}"
            rod = arm.add_body(name=f"rod{m}", pos=[g.l1, side * hw, 0.0], quat=_mat_quat(R_rod))
            rod.explicitinertial = True
            rod.mass = p.rod_mass_kg
            rod.ipos = [0.0, 0.0, g.l2 / 2]
            rod.inertia = [rod_inertia[1], rod_inertia[1], rod_inertia[0]]
            rod.add_joint(name=f"rod{m}_ball", type=mujoco.mjtJoint.mjJNT_BALL,
                          armature=p.rod_armature_kgm2, damping=p.rod_damping_Nms)
            rod.add_geom(name=f"rod{m}_tube", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r_rod, g.l2 / 2, 0.0],
                         pos=[0.0, 0.0, g.l2 / 2], rgba=_RGBA["rod"], contype=0, conaffinity=0)
            rod.add_site(name=f"rod{m}_end", pos=[0.0, 0.0, g.l2])

    plat = world.add_body(name="platform", pos=P0)
    plat.add_freejoint(name="platform_free")
    plat.explicitinertial = True
    plat.mass = p.platform_mass_kg
    rp, hp = p.platform_radius_m, p.platform_thickness_m
    i_xy = p.platform_mass_kg * (3 * rp ** 2 + hp ** 2) / 12     # solid disc
    plat.inertia = [i_xy, i_xy, p.platform_mass_kg * rp ** 2 / 2]
    plat.add_geom(name="platform_disc", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[rp, hp / 2, 0.0],
                  rgba=_RGBA["platform"], contype=0, conaffinity=0)
    for i in range(N_LEGS):
        for j, side in enumerate(_SIDES):
            plat.add_site(name=f"platform_C{i + 1}{j + 1}", pos=g.PC[i] + side * hw * g.y[i])

    for i in range(N_LEGS):
        for j in range(2):
            m = f"{i + 1}{j + 1}"
            spec.add_equality(name=f"close{m}", type=mujoco.mjtEq.mjEQ_CONNECT,
                              objtype=mujoco.mjtObj.mjOBJ_SITE, name1=f"rod{m}_end",
                              name2=f"platform_C{m}", solref=list(p.eq_solref), solimp=list(p.eq_solimp))

    # The drive of motor i is a PI velocity loop on qdot_cmd, as two native actuators
    # sharing the command (see cosim.plant.drive):
    #   int: act_dot = ctrl, force = ki act + (ki q0 + tau_ff) - ki q   (act = reference - q0)
    #   vel: force = b kv ctrl - kv qdot                                 (b: setpoint weight)
    # and the joint's actfrcrange limits their sum, as a drive limits its output torque.
    for i in range(N_LEGS):
        n = i + 1
        spec.add_actuator(name=f"drive{n}_int", target=f"q{n}", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR, gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          gainprm=[p.servo_ki_Nm] + [0.0] * 9,
                          biasprm=[p.servo_ki_Nm * float(q0[i]) + float(tau_ff[i]), -p.servo_ki_Nm]
                          + [0.0] * 8,
                          ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                          actlimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                          forcelimited=mujoco.mjtLimited.mjLIMITED_FALSE)
    for i in range(N_LEGS):
        n = i + 1
        spec.add_actuator(name=f"drive{n}_vel", target=f"q{n}", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          dyntype=mujoco.mjtDyn.mjDYN_NONE, gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          gainprm=[p.servo_setpoint_weight * p.servo_kv_Nms] + [0.0] * 9,
                          biasprm=[0.0, 0.0, -p.servo_kv_Nms] + [0.0] * 7,
                          ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                          forcelimited=mujoco.mjtLimited.mjLIMITED_FALSE)

    S = mujoco.mjtSensor
    for i in range(N_LEGS):
        spec.add_sensor(name=f"q{i + 1}", type=S.mjSENS_JOINTPOS, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                        objname=f"q{i + 1}")
    for i in range(N_LEGS):
        spec.add_sensor(name=f"qdot{i + 1}", type=S.mjSENS_JOINTVEL, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                        objname=f"q{i + 1}")
    for i in range(N_LEGS):
        spec.add_sensor(name=f"tau{i + 1}", type=S.mjSENS_JOINTACTFRC, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                        objname=f"q{i + 1}")
    for i in range(N_LEGS):
        spec.add_sensor(name=f"B{i + 1}", type=S.mjSENS_FRAMEPOS, objtype=mujoco.mjtObj.mjOBJ_SITE,
                        objname=f"B{i + 1}")
    for i in range(N_LEGS):
        for j in range(2):
            spec.add_sensor(name=f"rod{i + 1}{j + 1}_end", type=S.mjSENS_FRAMEPOS,
                            objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"rod{i + 1}{j + 1}_end")
    for i in range(N_LEGS):
        for j in range(2):
            spec.add_sensor(name=f"C{i + 1}{j + 1}", type=S.mjSENS_FRAMEPOS,
                            objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"platform_C{i + 1}{j + 1}")
    spec.add_sensor(name="platform_quat", type=S.mjSENS_FRAMEQUAT, objtype=mujoco.mjtObj.mjOBJ_BODY,
                    objname="platform")
    return spec


def layout(model: mujoco.MjModel) -> Layout:
    """Addresses of the joints, actuators and sensors of a compiled Quattro model."""
    def jid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    def aid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

    def sens(first, count):
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, first)
        adr = int(model.sensor_adr[sid])
        return slice(adr, adr + count)

    hinges = [jid(f"q{i + 1}") for i in range(N_LEGS)]
    balls = [jid(f"rod{i + 1}{j + 1}_ball") for i in range(N_LEGS) for j in range(2)]
    act_int = np.array([aid(f"drive{i + 1}_int") for i in range(N_LEGS)])
    visual = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name) for name in visual_geom_names()]
    return Layout(
        hinge_qpos=model.jnt_qposadr[hinges].copy(), hinge_dof=model.jnt_dofadr[hinges].copy(),
        ball_qpos=model.jnt_qposadr[balls].copy(),
        free_qpos=int(model.jnt_qposadr[jid("platform_free")]),
        sens_q=sens("q1", 4), sens_qdot=sens("qdot1", 4), sens_tau=sens("tau1", 4),
        sens_B=sens("B1", 12), sens_rod_end=sens("rod11_end", 24), sens_anchor=sens("C11", 24),
        sens_quat=sens("platform_quat", 4),
        act_int=act_int, act_vel=np.array([aid(f"drive{i + 1}_vel") for i in range(N_LEGS)]),
        act_state=model.actuator_actadr[act_int].copy(),
        visual_geoms=np.array(visual),
    )


def visual_geom_names() -> list[str]:
    """The geoms of the recorder's scene, in the order of body_poses()."""
    names = ["base"] + [f"motor{i + 1}" for i in range(N_LEGS)]
    for i in range(N_LEGS):
        names += [f"arm{i + 1}_tube", f"arm{i + 1}_elbow"]
    names += [f"rod{i + 1}{j + 1}_tube" for i in range(N_LEGS) for j in range(2)]
    return names + ["platform_disc"]


def assembled_qpos(model: mujoco.MjModel, lay: Layout, P, geometry: Geometry = DEFAULT_GEOMETRY,
                   out: np.ndarray | None = None) -> np.ndarray:
    """The generalised position of the assembled Quattro with its platform at P (m).

    Arms from the inverse kinematics (elbow-out), rods along u_i with zero spin
    relative to the reference configuration, platform at P with its reference
    orientation. Every closure point coincides to rounding (~1e-16 m).
    """
    g = geometry
    P = np.asarray(P, dtype=float)
    q = inverse_kinematics(P, g)
    u = leg_directions(P, q, g)
    qpos = model.qpos0.copy() if out is None else out
    qpos[lay.hinge_qpos] = q
    ref = np.empty(9)
    for i in range(N_LEGS):
        # the rod's orientation in the arm frame is R_arm(q)^T R_rod(u); its ball joint turns it
        # there from the reference orientation the body was defined with (the body's quat)
        R_now = arm_frame(q[i], g.e[i], g.y[i]).T @ rod_frame(u[i], g.y[i])
        for j in range(2):
            mujoco.mju_quat2Mat(ref, model.body(f"rod{i + 1}{j + 1}").quat)
            adr = lay.ball_qpos[2 * i + j]
            qpos[adr:adr + 4] = _mat_quat(ref.reshape(3, 3).T @ R_now)
    qpos[lay.free_qpos:lay.free_qpos + 3] = P
    qpos[lay.free_qpos + 3:lay.free_qpos + 7] = (1.0, 0.0, 0.0, 0.0)
    return qpos

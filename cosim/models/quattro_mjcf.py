"""The MuJoCo model of the Adept Quattro, built in code with mujoco.MjSpec, written as MJCF into the plant FMU.

Two models of the same mechanism (``rod_model``; docs/plant.md measures both).
``"two_rods"``, the parallelograms as they are built (names in brackets are the
MJCF names the plant FMU looks up)::

    world ── motor housings [motor1..4] and base plate [base] (geoms only)
      ├─ arm i [arm1..4]     hinge [q1..4] at A_i about -y_i, angle == q_i of eq. (2)
      │    ├─ rod i1 [rod11] ball joint [rod11_ball] at B_i1 = B_i - (w/2) y_i
      │    └─ rod i2 [rod12] ball joint [rod12_ball] at B_i2 = B_i + (w/2) y_i
      └─ platform [platform] free joint [platform_free], origin at P (barycentre of the C_i)

Each rod's far end (site [rodij_end]) is closed on the platform (site
[platform_Cij] at C_ij = C_i -/+ (w/2) y_i) by a ``connect`` equality
[closeij]: eight point constraints, 24 rows, of which one is redundant (the
rigid-platform Quattro is over-constrained as a mechanism). The spin of each
rod about its own axis is an unconstrained dof; the ball joints' armature and
damping keep it well conditioned. 34 dofs.

``"centreline"`` (the plant FMU's default): a parallelogram's two rods stay
parallel at a fixed offset +-(w/2) y_i, and y_i never turns, so they move as one
rigid rod along the centre line B_i C_i with twice a rod's mass and inertia (no
parallel-axis term: the offset does not turn). Each leg is that rod [rod1..4]
on a universal joint [rodi_u1 about y_i, rodi_u2 about the normal of the
parallelogram's plane] at B_i, closed on the platform at C_i by one
``connect`` [closei1] (4 constraints, 12 rows, none redundant), and the
platform translates on three slides [platform_x, _y, _z]: what holds its
orientation in the robot is the parallelograms' second rods. The rod sites and
sensors keep their names (both "rod ends" of leg i are the centre line's end,
both anchors C_i), so the plant's outputs are computed alike. Same kinematics,
the dynamics of the ideal mechanism, 15 dofs: half the instructions per step.

The model is defined assembled at :data:`BUILD_START`: the arm bodies at
q_i(BUILD_START) with hinge ``ref = q_i(BUILD_START)``, so that the hinge value
is q_i itself, sign included, whatever the pose; the rod bodies along
u_i(BUILD_START). The plant FMU assembles the robot at its own ``start``
parameter when it initialises. The MJCF opens assembled in MuJoCo's viewer,
and its keyframe "start" holds that state.

Frames: arm body i has x along the arm (v_i), y = y_i, z = v_perp_i. A
rotation by +a about +y_i would turn x_i *down* (R_y(a) x = (cos a, 0, -sin a)),
while q_i > 0 is the arm above the horizontal, so the hinge axis is -y_i.

The physics options and drive gains written here are the plant FMU's parameter
defaults (:data:`PHYSICS`); the FMU writes its parameters into the model when it
initialises, so the MJCF only says what a viewer shows. The masses, inertias and
shapes (:class:`BodyParams`) are fixed when the FMU is built.
"""
from __future__ import annotations

import functools
import glob
import json
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import mujoco
import numpy as np

from cosim.errors import InputError
from cosim.kinematics import DEFAULT_GEOMETRY, Geometry, inverse_kinematics, leg_directions

N_LEGS = 4
_SIDES = (-1.0, 1.0)          # rod j = 1, 2 sits at -w/2, +w/2 along y_i

#: where the model is defined assembled (m): the middle of the working range, on the axis
BUILD_START = (0.0, 0.0, -0.85)

#: the models of the parallelograms, as the plant FMU's ``rod_model`` parameter numbers them, and the
#: resource each is written to
ROD_MODELS = {"centreline": 0, "two_rods": 1}
MJCF_FILES = {"centreline": "quattro.xml", "two_rods": "quattro_two_rods.xml"}

#: physics options and drive settings: the plant FMU's parameter defaults (docs/plant.md gives the reasons)
PHYSICS = {
    "rod_model": ROD_MODELS["centreline"],
    "timestep": 0.0005,                 # s
    "integrator": int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST),
    "solver_iterations": 50,
    "solver_tolerance": 1e-10,
    "gravity": 9.81,                    # m/s2, along -z
    "servo_kv": 80.0,                   # N m s/rad
    "servo_ki": 4000.0,                 # N m/rad
    "servo_setpoint_weight": 0.8,
    "torque_limit": 150.0,              # N m
    "drive_resync": 0.01,               # s
    "eq_solref": (0.001, 1.0),
    "eq_solimp": (0.9999, 0.9999, 0.001, 0.5, 2.0),
}

#: integrators the plant accepts (MuJoCo's numbers); RK4 is left out on purpose: the plant
#: splits every step into mj_step1/mj_step2 to read sensors at the communication point, and
#: MuJoCo's split step does not run RK4
INTEGRATORS = {"euler": int(mujoco.mjtIntegrator.mjINT_EULER),
               "implicit": int(mujoco.mjtIntegrator.mjINT_IMPLICIT),
               "implicitfast": int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)}

# colours of the scene: carbon arms and rods, aluminium platform, dark motors
_RGBA = {"base": (0.55, 0.57, 0.60, 1.0), "motor": (0.15, 0.15, 0.17, 1.0),
         "arm": (0.20, 0.22, 0.25, 1.0), "elbow": (0.70, 0.70, 0.72, 1.0),
         "rod": (0.10, 0.10, 0.10, 1.0), "platform": (0.78, 0.80, 0.83, 1.0)}
_MOTOR_RADIUS_M, _MOTOR_LENGTH_M = 0.06, 0.12       # visual only
_Z_TO_X = [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0]     # +90 deg about y: local z along x
_Z_TO_Y = [np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0]    # -90 deg about x: local z along y
_BASE_RADIUS_M, _BASE_THICKNESS_M = 0.42, 0.03      # visual only, above the motors


@dataclass(frozen=True)
class BodyParams:
    """Masses, inertias and shapes of the MuJoCo Quattro (SI units; the suffix names the unit).

    The paper gives none of these: they are plausible values for a
    carbon-fibre Quattro, not measurements (docs/plant.md).

    arm_mass_kg, arm_radius_m: proximal arm, a thin-walled tube from A_i to B_i
    (its ball studs and the elbow bar included in the mass). rod_mass_kg,
    rod_radius_m: one parallelogram rod, thin-walled tube. platform_mass_kg,
    platform_radius_m, platform_thickness_m: the rigid platform, a solid disc.
    motor_armature_kgm2: rotor and gearbox inertia reflected to the arm axis.
    rod_armature_kgm2, rod_damping_Nms: armature and viscous damping of every
    rod ball joint (a rod spins freely about its own axis; its axial inertia
    alone would make that dof three orders of magnitude lighter than its swing).
    """

    arm_mass_kg: float = 0.8
    arm_radius_m: float = 0.02
    rod_mass_kg: float = 0.1
    rod_radius_m: float = 0.008
    platform_mass_kg: float = 0.6
    platform_radius_m: float = 0.125
    platform_thickness_m: float = 0.02
    motor_armature_kgm2: float = 0.05
    rod_armature_kgm2: float = 1e-4
    rod_damping_Nms: float = 1e-3

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            zero_ok = f.name in ("rod_armature_kgm2", "rod_damping_Nms", "motor_armature_kgm2")
            if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
                    or value < 0 or (value == 0 and not zero_ok)):
                raise InputError(f"body parameter {f.name} must be a {'non-negative' if zero_ok else 'positive'} "
                                 f"number, got {value!r}")

    def as_dict(self) -> dict:
        return asdict(self)


#: the bodies the plant FMU reports poses of, in the order of its pose outputs
MOVING_BODIES = ([f"arm{i + 1}" for i in range(N_LEGS)]
                 + [f"rod{i + 1}{j + 1}" for i in range(N_LEGS) for j in range(2)] + ["platform"])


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


def _add_universal(rod, R_rod, name: str, armature: float, damping: float) -> None:
    """A universal joint at the rod's arm end: a hinge about y_i, then one about the rod's own x.

    y_i is the elbow bar's axis, fixed in the arm; x = y_i x u is the normal of the
    parallelogram's plane, carried by the first hinge. Together they reach every rod
    direction (singular only with the rod along y_i, which a parallelogram never is)
    without a ball joint's third dof, the rod's spin, which carries no load.
    """
    a1 = R_rod.T @ np.array([0.0, 1.0, 0.0])
    for k, axis in enumerate((a1, np.array([1.0, 0.0, 0.0]))):
        rod.add_joint(name=f"{name}_u{k + 1}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis,
                      armature=armature, damping=damping)


def build_spec(bodies: BodyParams = BodyParams(), geometry: Geometry = DEFAULT_GEOMETRY,
               start=BUILD_START, rod_model: str = "centreline") -> mujoco.MjSpec:
    """The Quattro as an MjSpec, assembled at platform position ``start`` (m), physics at :data:`PHYSICS`."""
    if rod_model not in ROD_MODELS:
        raise InputError(f"rod model {rod_model!r} is not one of {', '.join(ROD_MODELS)}")
    g, p, ph = geometry, bodies, PHYSICS
    centreline = rod_model == "centreline"
    P0 = np.asarray(start, dtype=float)
    q0 = inverse_kinematics(P0, g)                       # raises UnreachablePoseError
    u0 = leg_directions(P0, q0, g)

    spec = mujoco.MjSpec()
    spec.modelname = "adept_quattro"
    spec.compiler.degree = False            # every angle below is in radians
    spec.compiler.autolimits = True
    opt = spec.option
    opt.timestep = ph["timestep"]
    opt.integrator = ph["integrator"]
    opt.gravity = [0.0, 0.0, -ph["gravity"]]
    opt.iterations = ph["solver_iterations"]
    opt.tolerance = ph["solver_tolerance"]
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    # at most 34 dofs and 24 constraint rows (the two-rod model): dense algebra beats sparse at this size
    opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    # nothing touches anything: the rods and arms pass by each other in the real robot too
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    # one constraint island (the whole robot): island discovery is pure overhead (docs/plant.md measures it)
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
    arm_inertia = [p.arm_mass_kg * r_arm ** 2, p.arm_mass_kg * (r_arm ** 2 / 2 + g.l1 ** 2 / 12)]
    rod_inertia = [p.rod_mass_kg * r_rod ** 2, p.rod_mass_kg * (r_rod ** 2 / 2 + g.l2 ** 2 / 12)]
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
                      actfrcrange=[-ph["torque_limit"], ph["torque_limit"]])
        # shapes have their axis along the local z (MuJoCo's and the recorder's convention)
        arm.add_geom(name=f"arm{n}_tube", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r_arm, g.l1 / 2, 0.0],
                     pos=[g.l1 / 2, 0.0, 0.0], quat=_Z_TO_X, rgba=_RGBA["arm"], contype=0, conaffinity=0)
        arm.add_geom(name=f"arm{n}_elbow", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.6 * r_arm, hw, 0.0],
                     pos=[g.l1, 0.0, 0.0], quat=_Z_TO_Y, rgba=_RGBA["elbow"], contype=0, conaffinity=0)
        arm.add_site(name=f"B{n}", pos=[g.l1, 0.0, 0.0])
        # the rods' orientation, expressed in the arm frame at q0
        R_rod = R_arm.T @ rod_frame(u0[i], y)
        if centreline:
            # one rod along the parallelogram's centre line stands for its two rods
            rod = arm.add_body(name=f"rod{n}", pos=[g.l1, 0.0, 0.0], quat=_mat_quat(R_rod))
            rod.explicitinertial = True
            rod.mass = 2 * p.rod_mass_kg
            rod.ipos = [0.0, 0.0, g.l2 / 2]
            rod.inertia = [2 * rod_inertia[1], 2 * rod_inertia[1], 2 * rod_inertia[0]]
            _add_universal(rod, R_rod, f"rod{n}", 2 * p.rod_armature_kgm2, 2 * p.rod_damping_Nms)
            a1 = R_rod.T @ np.array([0.0, 1.0, 0.0])       # y_i in the rod's frame
            for j, side in enumerate(_SIDES):
                m = f"{n}{j + 1}"
                # for a viewer of the MJCF: the two tubes where they are at rest (the FMU's pose outputs
                # place them exactly, at +-(w/2) y_i from the centre line, in every pose)
                rod.add_geom(name=f"rod{m}_tube", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                             size=[r_rod, g.l2 / 2, 0.0], pos=side * hw * a1 + [0.0, 0.0, g.l2 / 2],
                             rgba=_RGBA["rod"], contype=0, conaffinity=0)
                # both "rod ends" are the centre line's end, so that P, u_i and the residual are its
                rod.add_site(name=f"rod{m}_end", pos=[0.0, 0.0, g.l2])
            continue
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
    if centreline:
        # one rod per leg cannot hold the platform's orientation (a parallelogram's two rods do)
        for k, axis in enumerate(np.eye(3)):
            plat.add_joint(name=f"platform_{'xyz'[k]}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis,
                           ref=float(P0[k]))
    else:
        plat.add_freejoint(name="platform_free")
    plat.explicitinertial = True
    # MuJoCo's MJCF writer leaves out an inertial element whose frame is the default one, and the
    # model read back would take its mass from the geom: say the frame, so it is written
    plat.ipos = [0.0, 0.0, 0.0]
    plat.iquat = [1.0, 0.0, 0.0, 0.0]
    plat.mass = p.platform_mass_kg
    rp, hp = p.platform_radius_m, p.platform_thickness_m
    i_xy = p.platform_mass_kg * (3 * rp ** 2 + hp ** 2) / 12     # solid disc
    plat.inertia = [i_xy, i_xy, p.platform_mass_kg * rp ** 2 / 2]
    plat.add_geom(name="platform_disc", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[rp, hp / 2, 0.0],
                  rgba=_RGBA["platform"], contype=0, conaffinity=0)
    for i in range(N_LEGS):
        for j, side in enumerate(_SIDES):
            offset = 0.0 if centreline else side * hw
            plat.add_site(name=f"platform_C{i + 1}{j + 1}", pos=g.PC[i] + offset * g.y[i])

    for i in range(N_LEGS):
        for j in range(1 if centreline else 2):
            m = f"{i + 1}{j + 1}"
            spec.add_equality(name=f"close{m}", type=mujoco.mjtEq.mjEQ_CONNECT,
                              objtype=mujoco.mjtObj.mjOBJ_SITE, name1=f"rod{m}_end",
                              name2=f"platform_C{m}", solref=list(ph["eq_solref"]), solimp=list(ph["eq_solimp"]))

    # The drive of motor i is a PI velocity loop on the projected command, as two native actuators
    # sharing it (plants/quattro_mujoco/drive.c; the FMU sets the gains and the feed-forward):
    #   int: act_dot = ctrl, force = ki act + (ki q0 + tau_ff) - ki q   (act = reference - q0)
    #   vel: force = b kv ctrl - kv qdot                                 (b: setpoint weight)
    # and the joint's actfrcrange limits their sum, as a drive limits its output torque.
    ki, kv, b = ph["servo_ki"], ph["servo_kv"], ph["servo_setpoint_weight"]
    for i in range(N_LEGS):
        n = i + 1
        spec.add_actuator(name=f"drive{n}_int", target=f"q{n}", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR, gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          gainprm=[ki] + [0.0] * 9, biasprm=[ki * float(q0[i]), -ki] + [0.0] * 8,
                          ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                          actlimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                          forcelimited=mujoco.mjtLimited.mjLIMITED_FALSE)
    for i in range(N_LEGS):
        n = i + 1
        spec.add_actuator(name=f"drive{n}_vel", target=f"q{n}", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          dyntype=mujoco.mjtDyn.mjDYN_NONE, gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          gainprm=[b * kv] + [0.0] * 9, biasprm=[0.0, 0.0, -kv] + [0.0] * 7,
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


#: the compiled model's arrays that must survive the trip through MJCF exactly
_EXACT = ("qpos0", "body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass", "body_inertia", "jnt_pos",
          "jnt_axis", "dof_armature", "dof_damping", "geom_size", "geom_pos", "geom_quat", "site_pos", "site_quat",
          "eq_data", "eq_solref", "eq_solimp", "actuator_gainprm", "actuator_biasprm", "jnt_actfrcrange",
          "sensor_adr")


def mjcf(bodies: BodyParams = BodyParams(), geometry: Geometry = DEFAULT_GEOMETRY,
         rod_model: str = "centreline") -> str:
    """The model as MJCF XML, assembled at :data:`BUILD_START`, with the keyframe "start".

    Numbers are written with 17 significant digits (MuJoCo writes 6 by default, which moves
    the motor points by up to 5e-7 m and opens the loops by 2e-6 m), and the XML is read back
    and compared with the model it came from, array by array: an MJCF that is not the model
    exactly is an error here rather than a wrong plant.
    """
    spec = build_spec(bodies, geometry, rod_model=rod_model)
    model = spec.compile()
    spec.add_key(name="start", qpos=model.qpos0.tolist(), act=[0.0] * model.na, ctrl=[0.0] * model.nu)
    with _full_precision():
        xml = spec.to_xml()
    back = mujoco.MjModel.from_xml_string(xml)
    for name in _EXACT:
        a, b = getattr(model, name), getattr(back, name)
        if a.shape != b.shape or not np.array_equal(a, b):
            from cosim.errors import FMUError
            raise FMUError(f"MuJoCo {mujoco.__version__} does not write the Quattro as MJCF exactly ({name} "
                           f"differs by up to {np.max(np.abs(a - b)) if a.shape == b.shape else 'a shape'}): "
                           "the plant FMU cannot be built with this MuJoCo")
    return xml


class _full_precision:
    """MuJoCo's MJCF writer at 17 significant digits (a round trip of every double), for a block.

    MuJoCo has no public setting for it; its library exports the precision its own tests use.
    """

    def __enter__(self):
        import ctypes
        lib = ctypes.CDLL(str(mujoco_library()))
        self._get = getattr(lib, "_mjPRIVATE__get_xml_precision", None)
        self._set = getattr(lib, "_mjPRIVATE__set_xml_precision", None)
        if self._set is not None and self._get is not None:
            self._before = self._get()
            self._set(ctypes.c_int(17))
        return self

    def __exit__(self, *exc):
        if self._set is not None and self._get is not None:
            import ctypes
            self._set(ctypes.c_int(self._before))
        return False


_KIND = {int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule", int(mujoco.mjtGeom.mjGEOM_BOX): "box",
         int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder", int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere"}


def scene(model: mujoco.MjModel) -> dict:
    """The 3D drawing of the robot, for a viewer: frames and the shapes fixed to them.

    Returns {"frames": [body names, in the order of the plant FMU's pose outputs],
    "pose_outputs": "body_pose" (the FMU's outputs body_pose[i,k] are frame i's x, y, z (m),
    qw, qx, qy, qz), "shapes": [{"name", "frame" (a body name, or "world"), "kind" ("capsule",
    "cylinder", "box", "sphere"), "size" (full extents along the shape's local x,
    y, z in m; a capsule's or a cylinder's axis is z, a capsule's length includes
    its caps), "position" (m, in the frame), "orientation" (w, x, y, z), "rgba"}]}.
    """
    shapes = []
    for gid in range(model.ngeom):
        kind = _KIND.get(int(model.geom_type[gid]))
        if kind is None:
            continue
        s = model.geom_size[gid]
        if kind == "capsule":
            size = (2 * s[0], 2 * s[0], 2 * (s[1] + s[0]))
        elif kind == "cylinder":
            size = (2 * s[0], 2 * s[0], 2 * s[1])
        elif kind == "sphere":
            size = (2 * s[0],) * 3
        else:
            size = tuple(2 * s)
        body = int(model.geom_bodyid[gid])
        shapes.append({"name": mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, gid),
                       "frame": "world" if body == 0 else mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body),
                       "kind": kind, "size": [float(v) for v in size],
                       "position": [float(v) for v in model.geom_pos[gid]],
                       "orientation": [float(v) for v in model.geom_quat[gid]],
                       "rgba": [round(float(v), 4) for v in model.geom_rgba[gid]]})
    return {"frames": list(MOVING_BODIES), "pose_outputs": "body_pose", "shapes": shapes}


def assembled_poses(P, bodies: BodyParams = BodyParams(), geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """The world poses (13, 7) of :data:`MOVING_BODIES` (x, y, z in m, qw, qx, qy, qz) with the robot
    assembled at platform position P (m), as the plant FMU's ``body_pose`` outputs report them.

    For pictures of a pose without a simulation (the FMU assembles itself the same way).
    """
    model = build_spec(bodies, geometry, start=P, rod_model="two_rods").compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in MOVING_BODIES]
    return np.hstack([data.xpos[ids], data.xquat[ids]])


def scene_json(bodies: BodyParams = BodyParams(), geometry: Geometry = DEFAULT_GEOMETRY) -> str:
    """The scene of both rod models: the two-rod model's bodies are the frames the FMU reports."""
    return json.dumps(scene(build_spec(bodies, geometry, rod_model="two_rods").compile()), indent=1)


@functools.cache
def mujoco_dir() -> Path:
    """The installed mujoco package's folder (its library and C headers)."""
    return Path(mujoco.__file__).resolve().parent


def mujoco_library() -> Path:
    """The libmujoco of the installed mujoco wheel."""
    here = mujoco_dir()
    found = sorted(glob.glob(str(here / "libmujoco.so.*")) + glob.glob(str(here / "libmujoco*.dylib"))
                   + glob.glob(str(here / "mujoco.dll")))
    if not found:
        from cosim.errors import FMUError
        raise FMUError(f"no libmujoco in the mujoco package at {here}: reinstall mujoco")
    return Path(found[0])

"""The plant FMU (plants/quattro_mujoco/): the MuJoCo Quattro with its drives, as an FMI 2.0 and 3.0 FMU.

MuJoCo runs inside the FMU through its C API. The model is the MjSpec Quattro
of cosim.models.quattro_mjcf, written as ``resources/quattro.xml`` when the FMU
is built, with ``resources/scene.json`` (what a viewer draws, see
:func:`cosim.models.quattro_mjcf.scene`). ``libmujoco`` from the ``mujoco``
wheel goes into the FMU's ``binaries/<platform>/`` and is found relative to
the FMU's own library, so the FMU runs with no Python and no mujoco package;
in a process that already loaded the same libmujoco (same SONAME, after
``import mujoco``) that copy is used. The FMU checks at instantiation that the
MuJoCo it runs with is the one its headers came from.

Outputs are read at communication points; a doStep may span several physics
steps (``timestep``), so a communication step equal to the physics step
exposes every physics step. docs/plant.md describes the model, the drives and
the numbers behind the defaults.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.kinematics import DEFAULT_GEOMETRY, N_LEGS, inverse_kinematics, leg_directions
from cosim.models import quattro_mjcf as Q
from cosim.models.quattro_mjcf import mujoco_dir, mujoco_library
from cosim.models.variables import Block, ModelSpec, _c_array, _c_double

_POSE = ("x", "y", "z", "qw", "qx", "qy", "qz")


def _pose_description(idx) -> str:
    if idx == "":
        return "poses of the moving bodies (base frame): x, y, z (m), then the orientation qw, qx, qy, qz"
    body, k = Q.MOVING_BODIES[idx[0]], idx[1]
    what = f"{_POSE[k]} (m)" if k < 3 else f"orientation {_POSE[k]}"
    return f"pose of body {body} in the base frame: {what}"


def _c_strings(names) -> str:
    return "{ " + ", ".join(f'"{n}"' for n in names) + " }"


def _spec() -> ModelSpec:
    g, ph = DEFAULT_GEOMETRY, Q.PHYSICS
    P0 = np.asarray(Q.BUILD_START)
    q0 = inverse_kinematics(P0, g)
    u0 = leg_directions(P0, q0, g)
    legs4, dirs = (N_LEGS,), (N_LEGS, 3)
    n_bodies = len(Q.MOVING_BODIES)
    blocks = (
        Block("time", "Float64", "independent", "continuous", "simulation time", unit="s"),
        Block("qdot_cmd", "Float64", "input", "continuous", "commanded rate of motor {i}", 0.0, legs4,
              unit="rad/s"),
        Block("q", "Float64", "output", "continuous", "angle of motor {i} (eq. 2: below the horizontal is < 0)",
              q0, legs4, unit="rad", depends=(), initial="calculated"),
        Block("qdot", "Float64", "output", "continuous", "rate of motor {i}", 0.0, legs4, unit="rad/s",
              depends=(), initial="calculated"),
        Block("tau", "Float64", "output", "continuous",
              "torque of drive {i} on its motor over the last physics step", 0.0, legs4, unit="N.m", depends=(), initial="calculated"),
        Block("P", "Float64", "output", "continuous",
              "controlled point P, {axis} (barycentre of the platform points C_i, base frame)", P0, (3,),
              unit="m", depends=(), initial="calculated"),
        Block("quat", "Float64", "output", "continuous",
              lambda idx: ("platform orientation relative to its initial one, w x y z" if idx == "" else
                           f"platform orientation relative to its initial one, {'wxyz'[idx[0]]}"),
              [1.0, 0.0, 0.0, 0.0], (4,), depends=(), initial="calculated"),
        Block("tilt", "Float64", "output", "continuous", "rotation angle of the platform from its initial "
              "orientation", 0.0, unit="rad", depends=(), initial="calculated"),
        Block("u", "Float64", "output", "continuous",
              "direction of leg {i}, {axis} (eq. 10: (C_i - B_i) / l2 from the rod end points, not normalised)",
              u0, dirs, depends=(), initial="calculated"),
        Block("residual", "Float64", "output", "continuous",
              "largest distance between the two points of the eight loop closures", 0.0, unit="m", depends=(), initial="calculated"),
        Block("drive_rate", "Float64", "output", "continuous",
              "rate drive {i} followed over the last physics step: qdot_cmd projected onto rates of one "
              "platform motion", 0.0, legs4, unit="rad/s", depends=(), initial="calculated"),
        Block("drive_offset", "Float64", "output", "continuous",
              "reference angle of drive {i} minus its start angle, at the start of the last physics step",
              0.0, legs4, unit="rad", depends=(), initial="calculated"),
        Block("body_pose", "Float64", "output", "continuous", _pose_description, Q.assembled_poses(P0), (n_bodies, 7),
              depends=(), initial="calculated"),
        Block("gravity_torque", "Float64", "calculatedParameter", "fixed",
              "static torque of drive {i} that holds the robot at the start with no internal force "
              "(the drives' feed-forward)", None, legs4, unit="N.m"),
        Block("start", "Float64", "parameter", "fixed", "platform position P at the start, {axis}",
              P0, (3,), unit="m"),
        Block("rod_model", "Int32", "parameter", "fixed",
              "the parallelograms: 0 one rod along each centre line (15 dofs, the default), 1 two rods on ball "
              "joints (34 dofs, the fine model); docs/plant.md", ph["rod_model"]),
        Block("timestep", "Float64", "parameter", "fixed",
              "physics step; a communication step must be a whole number of them", ph["timestep"], unit="s"),
        Block("integrator", "Int32", "parameter", "fixed",
              "MuJoCo integrator: 0 Euler, 2 implicit, 3 implicitfast (RK4 cannot run split steps)",
              ph["integrator"]),
        Block("solver_iterations", "Int32", "parameter", "fixed", "Newton solver: most iterations per step",
              ph["solver_iterations"]),
        Block("solver_tolerance", "Float64", "parameter", "fixed", "Newton solver: tolerance",
              ph["solver_tolerance"]),
        Block("gravity", "Float64", "parameter", "fixed", "gravity along -z", ph["gravity"], unit="m/s2"),
        Block("servo_kv", "Float64", "parameter", "fixed", "drive: gain on the rate error",
              ph["servo_kv"], unit="N.m.s/rad"),
        Block("servo_ki", "Float64", "parameter", "fixed", "drive: gain on the integrated rate error",
              ph["servo_ki"], unit="N.m/rad"),
        Block("servo_setpoint_weight", "Float64", "parameter", "fixed",
              "drive: weight b of the command in kv (b qdot_cmd - qdot), 0..1", ph["servo_setpoint_weight"]),
        Block("torque_limit", "Float64", "parameter", "fixed", "drive: limit of the torque on a motor",
              ph["torque_limit"], unit="N.m"),
        Block("drive_resync", "Float64", "parameter", "fixed",
              "period of the exact re-projection of the drive references onto one platform position; 0: never "
              "(the drives then build internal forces)", ph["drive_resync"], unit="s"),
        Block("eq_solref", "Float64", "parameter", "fixed",
              lambda idx: ("MuJoCo solref of the loop closures" if idx == "" else
                           ["MuJoCo solref of the loop closures: time constant (s)",
                            "MuJoCo solref of the loop closures: damping ratio"][idx[0]]),
              list(ph["eq_solref"]), (2,)),
        Block("eq_solimp", "Float64", "parameter", "fixed",
              lambda idx: ("MuJoCo solimp of the loop closures" if idx == "" else
                           "MuJoCo solimp of the loop closures: " + ["dmin", "dmax", "width (m)", "midpoint",
                                                                      "power"][idx[0]]),
              list(ph["eq_solimp"]), (5,)),
    )
    n = range(1, N_LEGS + 1)
    constants = (
        ("QMJ_L1", _c_double(g.l1), "proximal arm length (m), cosim.kinematics.DEFAULT_GEOMETRY"),
        ("QMJ_L2", _c_double(g.l2), "rod length (m)"),
        ("QMJ_DR", _c_double(g.r_C - g.r_A), "r_C - r_A (m)"),
        ("QMJ_ROD_HALF_SPACING", _c_double(g.rod_spacing / 2), "half the spacing of a parallelogram's rods (m)"),
        ("QMJ_LEG_COS", _c_array(g.e[:, 0]), "cos theta_i"),
        ("QMJ_LEG_SIN", _c_array(g.e[:, 1]), "sin theta_i"),
        ("QMJ_MJCF", _c_strings(Q.MJCF_FILES[name] for name in sorted(Q.ROD_MODELS, key=Q.ROD_MODELS.get)),
         "the models, in resources/, by rod_model"),
        ("QMJ_N_BODIES", str(n_bodies), "bodies with a pose output"),
        ("QMJ_BODY_NAMES", _c_strings(Q.MOVING_BODIES), ""),
        ("QMJ_HINGE_NAMES", _c_strings(f"q{i}" for i in n), ""),
        ("QMJ_CENTRELINE_NAMES", _c_strings(f"rod{i}" for i in n), "the rods of the centre-line model"),
        ("QMJ_FREE_JOINT", '"platform_free"', "the two-rod model's platform joint"),
        ("QMJ_SLIDE_NAMES", _c_strings(f"platform_{a}" for a in "xyz"), "the centre-line model's platform joints"),
        ("QMJ_ACT_INT_NAMES", _c_strings(f"drive{i}_int" for i in n), ""),
        ("QMJ_ACT_VEL_NAMES", _c_strings(f"drive{i}_vel" for i in n), ""),
        ("QMJ_SENSOR_Q", '"q1"', "first of 4"),
        ("QMJ_SENSOR_QDOT", '"qdot1"', "first of 4"),
        ("QMJ_SENSOR_TAU", '"tau1"', "first of 4"),
        ("QMJ_SENSOR_B", '"B1"', "first of 4 x 3"),
        ("QMJ_SENSOR_END", '"rod11_end"', "first of 8 x 3"),
        ("QMJ_SENSOR_ANCHOR", '"C11"', "first of 8 x 3"),
        ("QMJ_SENSOR_QUAT", '"platform_quat"', "4"),
    )
    return ModelSpec(
        identifier="quattro_mujoco", prefix="QMJ", name="quattro_mujoco",
        description=("The Adept Quattro with rigid platform and its real closed loops (four arms, their "
                     "parallelograms as centre-line rods by default or as eight rods on ball joints, closed on the "
                     "platform by equality constraints) and four PI velocity drives, simulated by MuJoCo; a "
                     "quattro-cosim plant"),
        blocks=blocks, sources=("plant.c", "drive.c", "guard.c"), source_dir="plants/quattro_mujoco",
        log_categories=(("logStatusError", "invalid parameter, call out of sequence, MuJoCo error or instability"),
                        ("logStatusWarning", "a MuJoCo warning")),
        can_get_set_state=True, step_size=ph["timestep"], constants=constants, c_standard="C11")


SPEC: ModelSpec = _spec()


# -- build extras (cosim.models.Model) -----------------------------------------------------------

def extra_inputs():
    return [mujoco_library()]


def extra_sources() -> dict:
    """MuJoCo's headers, so that the source FMU compiles anywhere next to this MuJoCo's library."""
    include = mujoco_dir() / "include" / "mujoco"
    return {f"mujoco/{h.name}": h.read_bytes() for h in sorted(include.glob("*.h"))}


def resources() -> dict:
    out = {Q.MJCF_FILES[name]: Q.mjcf(rod_model=name).encode() for name in Q.ROD_MODELS}
    out["scene.json"] = Q.scene_json().encode()
    return out


def cmake_options() -> dict:
    lib = mujoco_library()
    return {"libraries": [f"-L{lib.parent}", f"-l:{lib.name}"],
            # the binary finds the libmujoco copied next to it
            "CMAKE_BUILD_WITH_INSTALL_RPATH:BOOL": "ON", "CMAKE_INSTALL_RPATH:STRING": "$ORIGIN",
            "CMAKE_SHARED_LINKER_FLAGS:STRING": "-Wl,--disable-new-dtags"}


def binaries() -> list[Path]:
    return [mujoco_library()]

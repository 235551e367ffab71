"""The camera FMU (sensors/camera/): leg directions measured from the images of the rods, as an FMI 2.0 and
3.0 FMU.

A drop-in for the leg-direction measurement (cosim.models.directions): its outputs ``u[i,j]`` and
``angle_error[i]`` have the same names, so the controller takes it in the measurement's place. Its
input is what the plant FMU outputs, ``body_pose[13,7]`` (the arms, the eight rods and the platform,
cosim.models.quattro_mjcf.MOVING_BODIES): a rod body's origin is the rod's arm end B_ij and its z axis
the rod's direction, so C_ij = B_ij + l2 z; an arm body's origin is A_i and its x axis points to B_i.

Inside, the C core of the camera model (sensors/camera/camera_model.c, derivation in docs/camera.md)
does what the numpy reference cosim.kinematics.camera does: per camera and observed rod, the two
contour lines, the visible edge points (image border, other rods and the arms hiding them), pixel
noise and quantisation, the line fits, back-projection through the camera the measurement assumes
(which differs from the one that formed the image by the calibration errors), the direction, and per
leg the fusion of every plane of its visible rods in every camera. The camera takes a frame every
``frame_period`` and its result is output ``latency`` after the exposure (docs/camera.md, "The FMU").
"""
from __future__ import annotations

import math

import numpy as np

from cosim.kinematics import DEFAULT_GEOMETRY, N_LEGS
from cosim.kinematics import camera as cm
from cosim.models.variables import Block, ModelSpec

#: cameras the FMU has room for (``n_cameras`` uses the first ones)
MAX_CAMERAS = 4
N_RODS = 2
#: default pose of cameras 3 and 4 (when n_cameras says so): the study's four-post ring, 90 and 270 deg
_EXTRA_AZIMUTHS_DEG = (90.0, 270.0)
DEFAULT_FRAME_PERIOD = 0.001
DEFAULT_LATENCY = 0.0


def rotation_quat(R) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (w >= 0)."""
    R = np.asarray(R, dtype=float)
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2
    y = math.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2
    z = math.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2
    x = math.copysign(x, R[2, 1] - R[1, 2])
    y = math.copysign(y, R[0, 2] - R[2, 0])
    z = math.copysign(z, R[1, 0] - R[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def quat_rotation(q) -> np.ndarray:
    """Rotation matrix of a quaternion (w, x, y, z), normalised first (as the FMU does)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def default_cameras() -> tuple:
    """The FMU's start values: the default rig (cosim.kinematics.camera.default_rig), then two more posts."""
    rig = list(cm.default_rig())
    intr = rig[0].intrinsics
    for k, az in enumerate(_EXTRA_AZIMUTHS_DEG):
        rig.append(cm.post_camera(math.radians(az), cm.DEFAULT_RIG_HEIGHT_M, cm.DEFAULT_RIG_RADIUS_M,
                                  cm.DEFAULT_RIG_TARGET_M, intr, name=f"cam{len(rig) + 1}"))
    return tuple(rig[:MAX_CAMERAS])


def camera_parameters(rig) -> dict:
    """FMU parameters of a rig (cameras with their poses and intrinsics, as cosim.kinematics.camera.Camera).
    Unused camera slots keep their start values."""
    rig = cm.as_rig(rig)
    if len(rig) > MAX_CAMERAS:
        from cosim.errors import InputError
        raise InputError(f"the camera FMU takes at most {MAX_CAMERAS} cameras, got {len(rig)}")
    out = {"n_cameras": len(rig)}
    for k, cam in enumerate(rig):
        n = k + 1
        intr = cam.intrinsics
        for a in range(3):
            out[f"camera_position[{n},{a + 1}]"] = float(cam.position_m[a])
        for a, value in enumerate(rotation_quat(cam.R_base_cam)):
            out[f"camera_orientation[{n},{a + 1}]"] = float(value)
        out[f"focal_length[{n}]"] = float(intr.focal_length_m)
        out[f"pixel_size[{n}]"] = float(intr.pixel_size_m)
        out[f"resolution[{n},1]"], out[f"resolution[{n},2]"] = (int(v) for v in intr.resolution_px)
        out[f"principal_point[{n},1]"], out[f"principal_point[{n},2]"] = (float(v) for v in intr.principal_point_px)
    return out


def _camera_description(text):
    def describe(idx):
        if idx == "":
            return text.format(c="c", i="i", j="j", k="k", a="")
        names = ("c", "i", "j", "k", "a")
        words = {n: idx[p] + 1 for p, n in enumerate(names[:len(idx)])}
        words.setdefault("a", "")
        return text.format(**{n: words.get(n, "") for n in names})
    return describe


def _spec() -> ModelSpec:
    from cosim.models.plant import SPEC as PLANT_SPEC
    from cosim.models.quattro_mjcf import MOVING_BODIES, BodyParams

    g, body, edge = DEFAULT_GEOMETRY, BodyParams(), cm.EdgeModel()
    rig = default_cameras()
    n_bodies = len(MOVING_BODIES)
    cams, legs4, dirs = (MAX_CAMERAS,), (N_LEGS,), (N_LEGS, 3)
    pose0 = PLANT_SPEC.block("body_pose").start     # the plant's start values: the robot at BUILD_START
    positions = np.array([c.position_m for c in rig])
    quats = np.array([rotation_quat(c.R_base_cam) for c in rig])
    focal = [c.intrinsics.focal_length_m for c in rig]
    pixel = [c.intrinsics.pixel_size_m for c in rig]
    res = np.array([c.intrinsics.resolution_px for c in rig])
    pp = np.array([c.intrinsics.principal_point_px for c in rig])
    everything = ("body_pose",)

    def pose_text(idx):
        if idx == "":
            return "poses of the plant's moving bodies (base frame): x, y, z (m), qw, qx, qy, qz"
        what = ("x", "y", "z", "qw", "qx", "qy", "qz")[idx[1]]
        return f"pose of body {MOVING_BODIES[idx[0]]} (the plant's body_pose): {what}"

    blocks = (
        Block("time", "Float64", "independent", "continuous", "simulation time", unit="s"),
        Block("body_pose", "Float64", "input", "continuous", pose_text, pose0, (n_bodies, 7)),
        Block("u", "Float64", "output", "discrete",
              "measured direction of leg {i}, {axis} component (unit vector, base frame; 0 for a leg not observed)",
              0.0, dirs, depends=everything, initial="calculated"),
        Block("angle_error", "Float64", "output", "discrete",
              "angle between the measured and the true direction of leg {i}", 0.0, legs4, unit="rad",
              depends=everything, initial="calculated"),
        Block("visible", "Int32", "output", "discrete",
              "1 if leg {i} is observed and seen in the frame the outputs come from, else 0", 0, legs4,
              depends=everything, initial="calculated"),
        Block("predicted_error", "Float64", "output", "discrete",
              "first-order RMS angle of leg {i}'s measured direction, sqrt(trace Cov), from the line fits",
              0.0, legs4, unit="rad", depends=everything, initial="calculated"),
        Block("frame_time", "Float64", "output", "discrete",
              "exposure time of the frame the outputs come from", 0.0, unit="s", depends=everything,
              initial="calculated"),
        Block("rod_status", "Int32", "output", "discrete",
              _camera_description("what camera {c} sees of rod {j} of leg {i}: 0 seen; 1 camera inside the "
                                  "rod, 2 end-on, 3 behind, 4 outside the image, 5 too thin, 6 hidden, 7 too few "
                                  "edge points; -1 not looked at (leg not observed, camera not used)"),
              -1, (MAX_CAMERAS, N_LEGS, N_RODS), depends=everything, initial="calculated"),
        Block("line", "Float64", "output", "discrete",
              _camera_description("fitted image line of edge {k} of rod {j} of leg {i} in camera {c}, coefficient "
                                  "{a} of (a_u, a_v, l_3): a_u u + a_v v + l_3 = 0 (px), |(a_u, a_v)| = 1; 0 when "
                                  "not seen"),
              0.0, (MAX_CAMERAS, N_LEGS, N_RODS, 2, 3), depends=everything, initial="calculated"),
        Block("n_cameras", "Int32", "parameter", "fixed", f"cameras in use, 1 to {MAX_CAMERAS} (the first ones)", 2),
        Block("camera_position", "Float64", "parameter", "fixed",
              "optical centre of camera {i}, {axis} (base frame)", positions, (MAX_CAMERAS, 3), unit="m"),
        Block("camera_orientation", "Float64", "parameter", "fixed",
              lambda idx: ("orientation of the cameras" if idx == "" else
                           f"orientation of camera {idx[0] + 1}: quaternion {'wxyz'[idx[1]]} of the rotation whose "
                           "columns are the camera's x (image right), y (image down), z (optical axis) in the base "
                           "frame"), quats, (MAX_CAMERAS, 4)),
        Block("focal_length", "Float64", "parameter", "fixed", "focal length of camera {i}", focal, cams, unit="m"),
        Block("pixel_size", "Float64", "parameter", "fixed", "pixel pitch of camera {i} (square pixels)", pixel, cams,
              unit="m"),
        Block("resolution", "Int32", "parameter", "fixed",
              lambda idx: ("image size" if idx == "" else
                           f"image {'width' if idx[1] == 0 else 'height'} of camera {idx[0] + 1} (px)"),
              res, (MAX_CAMERAS, 2)),
        Block("principal_point", "Float64", "parameter", "fixed",
              lambda idx: ("principal point" if idx == "" else
                           f"principal point of camera {idx[0] + 1}, {'u' if idx[1] == 0 else 'v'} (pixel centres "
                           "at whole numbers)"), pp, (MAX_CAMERAS, 2), unit="px"),
        Block("calibration_position_error", "Float64", "parameter", "fixed",
              "where the measurement believes camera {i} is minus where it is, {axis} (base frame)", 0.0,
              (MAX_CAMERAS, 3), unit="m"),
        Block("calibration_rotation_error", "Float64", "parameter", "fixed",
              "rotation vector w, {axis} in camera {i}'s frame: the measurement believes the camera's axes are "
              "R exp([w]x)", 0.0, (MAX_CAMERAS, 3), unit="rad"),
        Block("calibration_focal_length_error", "Float64", "parameter", "fixed",
              "focal length the measurement believes camera {i} has minus its focal length", 0.0, cams, unit="m"),
        Block("calibration_principal_point_error", "Float64", "parameter", "fixed",
              lambda idx: ("principal point error" if idx == "" else
                           f"principal point the measurement believes camera {idx[0] + 1} has minus its own, "
                           f"{'u' if idx[1] == 0 else 'v'}"), 0.0, (MAX_CAMERAS, 2), unit="px"),
        Block("observe", "Boolean", "parameter", "fixed", "leg {i} is measured (and must stay in view)",
              [True, False, True, False], legs4),
        Block("rod_radius", "Float64", "parameter", "fixed", "radius of a parallelogram rod", body.rod_radius_m,
              unit="m"),
        Block("arm_radius", "Float64", "parameter", "fixed",
              "radius of a proximal arm (it hides rods behind it; 0: arms hide nothing)", body.arm_radius_m, unit="m"),
        Block("l1", "Float64", "parameter", "fixed", "proximal arm length |A_i B_i| (the arms' extent)", g.l1,
              unit="m"),
        Block("l2", "Float64", "parameter", "fixed", "rod length |B_ij C_ij|", g.l2, unit="m"),
        Block("pixel_noise", "Float64", "parameter", "fixed",
              "standard deviation of the Gaussian noise on each coordinate of each edge point", edge.sigma_px,
              unit="px"),
        Block("quantisation", "Float64", "parameter", "fixed",
              "edge coordinates are rounded to multiples of this (0: none); forces per-point sampling",
              edge.quantisation_px, unit="px"),
        Block("edge_spacing", "Float64", "parameter", "fixed", "distance between edge points along a line",
              edge.spacing_px, unit="px"),
        Block("end_margin", "Float64", "parameter", "fixed", "length of each rod end left out (its ball joints)",
              edge.end_margin_m, unit="m"),
        Block("min_points", "Int32", "parameter", "fixed", "fewest edge points per line for a rod to be seen (>= 4)",
              edge.min_points),
        Block("min_width", "Float64", "parameter", "fixed",
              "narrowest rod image (distance between its lines) the edge detector resolves", edge.min_width_px,
              unit="px"),
        Block("min_view_angle", "Float64", "parameter", "fixed",
              "a rod within this angle of the line of sight to its middle is seen end-on", edge.min_view_angle_rad,
              unit="rad"),
        Block("near", "Float64", "parameter", "fixed", "nearest depth imaged", edge.near_m, unit="m"),
        Block("per_point", "Boolean", "parameter", "fixed",
              "draw the noise of every edge point and fit them (slow) instead of drawing each line fit from its "
              "exact distribution (the default; per-point sampling is used anyway with quantisation)", False),
        Block("seed", "Int32", "parameter", "fixed", "seed of the pixel noise", 0),
        Block("frame_period", "Float64", "parameter", "fixed",
              "time between frames; frame n is exposed at n frame_period", DEFAULT_FRAME_PERIOD, unit="s"),
        Block("latency", "Float64", "parameter", "fixed",
              "exposure-to-result delay: frame n's measurement is output from n frame_period + latency "
              "(at most 15 frame periods)", DEFAULT_LATENCY, unit="s"),
        Block("max_unseen_frames", "Int32", "parameter", "fixed",
              "consecutive frames an observed leg may go unseen (its last direction held, visible 0) before the "
              "FMU fails", 0),
    )
    return ModelSpec(
        identifier="leg_camera", prefix="CAM", name="leg_camera",
        description=("Leg directions of the Adept Quattro measured by calibrated pinhole cameras from the image "
                     "lines of its rods (edge noise, quantisation, hiding, calibration errors, frame rate and "
                     "latency), from the plant's body poses; a quattro-cosim measurement"),
        blocks=blocks, sources=("camera_fmu.c", "camera_model.c"), source_dir="sensors/camera",
        log_categories=(("logStatusError", "invalid parameter, call out of sequence, an observed leg out of view"),
                        ("logStatusWarning", "something the importer should know, the step went on")),
        can_get_set_state=True, step_size=DEFAULT_FRAME_PERIOD,
        constants=(("CAM_MAX_CAMERAS", str(MAX_CAMERAS), "camera slots"),))


SPEC: ModelSpec = _spec()

"""A scenario's ``[camera]`` table: the camera rig that measures the leg directions instead of ``[noise]``.

Every key has a default (the recommended rig, cosim.kinematics.camera.default_rig; SI units, the unit in
the name; degrees only where the name says so):

=========================  ===================================================================  ==============
key                        meaning                                                              default
=========================  ===================================================================  ==============
mode                       "geometric" (the leg_camera FMU) or "image" (directions measured     "geometric"
                           from MuJoCo renders, a Python participant: the Python engine only)
pixel_noise_px             edge noise, standard deviation per coordinate of each edge point      0.5
seed                       seed of the pixel noise                                               0
image_rate_hz              rendered views in the log (0: none); a divisor of frame_rate_hz       0
image_scale                rendered image size as a fraction of the camera's resolution          0.5
frame_rate_hz              frames per second; the frame period is a whole number of controller  100
                           periods
latency_s                  exposure-to-result delay, a multiple of plant_timestep, under 15      0
                           frame periods
quantisation_px            edge coordinates rounded to multiples of this (0: none)               0
edge_spacing_px            edge points along a line                                              1
per_point                  draw every edge point's noise (slow) instead of each fit's law       false
max_unseen_frames          frames an observed leg may go unseen (held) before the run fails      0
azimuths_deg               cameras on posts around the z axis: their azimuths (deg)              [0, 180]
distance_m                 the posts' horizontal distance from the z axis                        1.5
height_m                   the cameras' height                                                   0
target_m                   the point every camera looks at                                       [0, 0, -0.6]
resolution_px              image width and height                                                [2048, 1536]
fov_deg                    horizontal field of view (deg), or "fit": the longest lens that       60
                           frames every rod of the camera study's poses (5 % margin)
pixel_size_m               pixel pitch                                                           3.45e-6
cameras                    instead of posts: a list of tables with position_m, target_m and      —
                           optionally up_m, resolution_px, fov_deg or focal_length_m,
                           pixel_size_m, principal_point_px
position_error_m           calibration: where the measurement believes a camera is minus        0
                           where it is (base frame); [x, y, z], or one per camera
rotation_error_rad         calibration: rotation vector in the camera's frame, R exp([w]x)       0
focal_length_error_m       calibration: believed focal length minus the true one                 0
principal_point_error_px   calibration: believed principal point minus the true one              0
=========================  ===================================================================  ==============

:func:`check` validates a scenario's table against the rest of the scenario (one line, InputError,
exit 2): types and ranges, intrinsics, the frame and image rates against the controller's, and what
the rig sees at the start and the goal (every observed leg by at least one camera, every camera at
least one observed leg), with the numpy reference.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.errors import InputError, ScenarioError
from cosim.kinematics import camera as cm

MODES = ("geometric", "image")
DEFAULTS = {
    "mode": "geometric", "pixel_noise_px": 0.5, "seed": 0, "image_rate_hz": 0.0, "image_scale": 0.5,
    "frame_rate_hz": 100.0, "latency_s": 0.0, "quantisation_px": 0.0, "edge_spacing_px": 1.0,
    "per_point": False, "max_unseen_frames": 0,
    "azimuths_deg": list(cm.DEFAULT_RIG_AZIMUTHS_DEG), "distance_m": cm.DEFAULT_RIG_RADIUS_M,
    "height_m": cm.DEFAULT_RIG_HEIGHT_M, "target_m": list(cm.DEFAULT_RIG_TARGET_M),
    "resolution_px": list(cm.DEFAULT_RIG_RESOLUTION_PX), "fov_deg": cm.DEFAULT_RIG_FOV_DEG,
    "pixel_size_m": cm.DEFAULT_PIXEL_SIZE_M, "cameras": None,
    "position_error_m": 0.0, "rotation_error_rad": 0.0, "focal_length_error_m": 0.0,
    "principal_point_error_px": 0.0,
}
KEYS = tuple(DEFAULTS)
_CAMERA_TABLE_KEYS = ("position_m", "target_m", "up_m", "resolution_px", "fov_deg", "focal_length_m",
                      "pixel_size_m", "principal_point_px", "name")
#: the FMU's camera slots
MAX_CAMERAS = 4


@dataclass(frozen=True)
class CameraSetup:
    """A resolved ``[camera]`` table (SI units)."""

    mode: str
    rig: tuple            # the cameras that form the images (cosim.kinematics.camera.Camera)
    assumed: tuple        # the cameras the measurement believes in (calibration errors applied)
    calibration: tuple    # per camera: dict of the four errors
    edge: cm.EdgeModel
    seed: int
    frame_period_s: float
    latency_s: float
    image_rate_hz: float
    image_scale: float
    per_point: bool
    max_unseen_frames: int

    @property
    def frame_period_ns(self) -> int:
        return int(round(self.frame_period_s * 1e9))

    @property
    def latency_ns(self) -> int:
        return int(round(self.latency_s * 1e9))

    @property
    def step_ns(self) -> int:
        """The participant's communication step: every frame and every result's output time."""
        return math.gcd(self.frame_period_ns, self.latency_ns) if self.latency_ns else self.frame_period_ns

    @property
    def image_period_ns(self) -> int:
        return int(round(1e9 / self.image_rate_hz)) if self.image_rate_hz > 0 else 0

    def fmu_parameters(self, legs) -> dict:
        """The leg_camera FMU's parameters for this setup, observing ``legs`` (1-based)."""
        from cosim.models.camera import camera_parameters
        from cosim.models.quattro_mjcf import BodyParams
        out = camera_parameters(self.rig)
        for n, err in enumerate(self.calibration, start=1):
            for a in range(3):
                out[f"calibration_position_error[{n},{a + 1}]"] = float(err["position_error_m"][a])
                out[f"calibration_rotation_error[{n},{a + 1}]"] = float(err["rotation_error_rad"][a])
            out[f"calibration_focal_length_error[{n}]"] = float(err["focal_length_error_m"])
            for a in range(2):
                out[f"calibration_principal_point_error[{n},{a + 1}]"] = float(err["principal_point_error_px"][a])
        e, body = self.edge, BodyParams()
        out.update({"pixel_noise": e.sigma_px, "quantisation": e.quantisation_px, "edge_spacing": e.spacing_px,
                    "end_margin": e.end_margin_m, "min_points": e.min_points, "min_width": e.min_width_px,
                    "min_view_angle": e.min_view_angle_rad, "near": e.near_m, "per_point": self.per_point,
                    "seed": self.seed, "frame_period": self.frame_period_s, "latency": self.latency_s,
                    "max_unseen_frames": self.max_unseen_frames, "rod_radius": body.rod_radius_m,
                    "arm_radius": body.arm_radius_m})
        for i in range(1, 5):
            out[f"observe[{i}]"] = i in legs
        return out

    def describe(self) -> dict:
        """For logs and reports: every camera as it is and as the measurement believes it is."""
        return {"mode": self.mode, "cameras": [c.as_dict() for c in self.rig],
                "assumed": [c.as_dict() for c in self.assumed], "calibration": list(self.calibration),
                "pixel_noise_px": self.edge.sigma_px, "quantisation_px": self.edge.quantisation_px,
                "edge_spacing_px": self.edge.spacing_px, "seed": self.seed, "frame_period_s": self.frame_period_s,
                "latency_s": self.latency_s, "image_rate_hz": self.image_rate_hz, "per_point": self.per_point,
                "max_unseen_frames": self.max_unseen_frames}


def _bad(key, text):
    return ScenarioError(f"camera.{key} {text}")


def _number(table, key, low=None, strict=False):
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _bad(key, f"must be a finite number, got {v!r}")
    v = float(v)
    if low is not None and (v < low or (strict and v == low)):
        raise _bad(key, f"must be {'>' if strict else '>='} {low:g}, got {v:g}")
    return v


def _integer(table, key, low=None):
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, int):
        raise _bad(key, f"must be a whole number, got {v!r}")
    if low is not None and v < low:
        raise _bad(key, f"must be >= {low}, got {v}")
    return v


def _vector(value, key, n, what):
    try:
        out = [float(x) for x in value]
    except (TypeError, ValueError):
        raise _bad(key, f"must be {what}, got {value!r}") from None
    if len(out) != n or not all(math.isfinite(x) for x in out):
        raise _bad(key, f"must be {what}, got {value!r}")
    return out


def _per_camera(table, key, n_cam, size, what):
    """A calibration error: 0, one vector for every camera, or a list of one vector per camera."""
    v = table[key]
    if isinstance(v, (int, float)) and not isinstance(v, bool) and v == 0:
        return [[0.0] * size if size else 0.0 for _ in range(n_cam)]
    if size == 0:
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return [_number(table, key)] * n_cam
        values = v if isinstance(v, (list, tuple)) else None
        if values is None or len(values) != n_cam:
            raise _bad(key, f"must be {what} (one number, or a list of {n_cam}, one per camera), got {v!r}")
        return [_number({key: x}, key) for x in values]
    if isinstance(v, (list, tuple)) and v and all(isinstance(x, (list, tuple)) for x in v):
        if len(v) != n_cam:
            raise _bad(key, f"must give one {what} per camera ({n_cam}), got {len(v)}")
        return [_vector(x, key, size, what) for x in v]
    return [_vector(v, key, size, what)] * n_cam


def _intrinsics(key, resolution, fov_deg=None, focal_length_m=None, pixel_size_m=cm.DEFAULT_PIXEL_SIZE_M,
                principal_point_px=None):
    try:
        res = tuple(resolution)
        if focal_length_m is not None:
            return cm.Intrinsics(focal_length_m=float(focal_length_m), pixel_size_m=float(pixel_size_m),
                                 resolution_px=res, principal_point_px=principal_point_px)
        if isinstance(fov_deg, bool) or not isinstance(fov_deg, (int, float)):
            raise InputError(f"fov_deg must be a number of degrees or \"fit\", got {fov_deg!r}")
        intr = cm.Intrinsics.from_fov(math.radians(float(fov_deg)), res, float(pixel_size_m))
        return intr if principal_point_px is None else intr.replace(principal_point_px=principal_point_px)
    except (InputError, TypeError, ValueError) as exc:
        raise ScenarioError(f"camera.{key}: {exc}") from None


def _rig(t: dict) -> tuple:
    if t["cameras"] is not None:
        cams = t["cameras"]
        if not isinstance(cams, list) or not cams or not all(isinstance(c, dict) for c in cams):
            raise _bad("cameras", "must be a list of tables ([[camera.cameras]]) with position_m and target_m")
        if len(cams) > MAX_CAMERAS:
            raise _bad("cameras", f"lists {len(cams)} cameras; the camera FMU takes at most {MAX_CAMERAS}")
        rig = []
        for n, c in enumerate(cams, start=1):
            key = f"cameras[{n}]"
            unknown = sorted(set(c) - set(_CAMERA_TABLE_KEYS))
            if unknown:
                raise _bad(key, f"has unknown key(s) {', '.join(unknown)}; valid: {', '.join(_CAMERA_TABLE_KEYS)}")
            for need in ("position_m", "target_m"):
                if need not in c:
                    raise _bad(key, f"needs {need}")
            pos = _vector(c["position_m"], f"{key}.position_m", 3, "[x, y, z] in m")
            target = _vector(c["target_m"], f"{key}.target_m", 3, "[x, y, z] in m")
            up = _vector(c.get("up_m", [0.0, 0.0, 1.0]), f"{key}.up_m", 3, "a direction [x, y, z]")
            res = c.get("resolution_px", t["resolution_px"])
            pp = c.get("principal_point_px")
            if pp is not None:
                pp = tuple(_vector(pp, f"{key}.principal_point_px", 2, "[u, v] in px"))
            intr = _intrinsics(key, res, c.get("fov_deg", t["fov_deg"] if t["fov_deg"] != "fit" else 60.0),
                               c.get("focal_length_m"), c.get("pixel_size_m", t["pixel_size_m"]), pp)
            try:
                rig.append(cm.Camera.look_at(pos, target, intr, up_base=up, name=str(c.get("name", f"cam{n}"))))
            except InputError as exc:
                raise ScenarioError(f"camera.{key}: {exc}") from None
        return tuple(rig)
    az = t["azimuths_deg"]
    if not isinstance(az, (list, tuple)) or not az or len(az) > MAX_CAMERAS:
        raise _bad("azimuths_deg", f"must list 1 to {MAX_CAMERAS} azimuths in degrees, got {az!r}")
    az = _vector(az, "azimuths_deg", len(az), "a list of azimuths in degrees")
    distance = _number(t, "distance_m", 0.0, strict=True)
    height = _number(t, "height_m")
    target = _vector(t["target_m"], "target_m", 3, "[x, y, z] in m")
    res = t["resolution_px"]
    if t["fov_deg"] == "fit":
        from cosim.analysis.camera_study import post_rig, study_poses
        try:
            rig = post_rig(az, height, distance, study_poses(), tuple(int(v) for v in res), target)
        except (InputError, TypeError, ValueError) as exc:
            raise ScenarioError(f"camera.resolution_px: {exc}") from None
        pixel = _number(t, "pixel_size_m", 0.0, strict=True)
        return tuple(c.replace(intrinsics=c.intrinsics.replace(
            focal_length_m=c.intrinsics.f_px * pixel, pixel_size_m=pixel)) for c in rig)
    _number(t, "pixel_size_m", 0.0, strict=True)
    intr = _intrinsics("resolution_px, camera.fov_deg", res, t["fov_deg"], None, t["pixel_size_m"])
    try:
        return tuple(cm.post_camera(math.radians(a), height, distance, target, intr, name=f"cam{k + 1}")
                     for k, a in enumerate(az))
    except InputError as exc:
        raise ScenarioError(f"camera: {exc}") from None


def setup(table: dict, *, controller_period_s: float, plant_timestep_s: float) -> CameraSetup:
    """The resolved setup of a ``[camera]`` table; ScenarioError (one line) for anything invalid."""
    unknown = sorted(set(table) - set(KEYS))
    if unknown:
        raise ScenarioError(f"unknown camera key(s) {', '.join('camera.' + k for k in unknown)}; valid: "
                            f"{', '.join('camera.' + k for k in KEYS)}")
    t = {**DEFAULTS, **table}
    if t["mode"] not in MODES:
        raise _bad("mode", f"must be one of {', '.join(MODES)}, got {t['mode']!r}")
    for key in ("per_point",):
        if not isinstance(t[key], bool):
            raise _bad(key, f"must be true or false, got {t[key]!r}")
    rig = _rig(t)
    n = len(rig)
    calibration = []
    errs = {"position_error_m": _per_camera(t, "position_error_m", n, 3, "[x, y, z] in m"),
            "rotation_error_rad": _per_camera(t, "rotation_error_rad", n, 3, "a rotation vector [x, y, z] in rad"),
            "focal_length_error_m": _per_camera(t, "focal_length_error_m", n, 0, "a length in m"),
            "principal_point_error_px": _per_camera(t, "principal_point_error_px", n, 2, "[u, v] in px")}
    assumed = []
    for k, cam in enumerate(rig):
        e = {name: values[k] for name, values in errs.items()}
        calibration.append(e)
        try:
            assumed.append(cm.miscalibrated(cam, **e))
        except InputError as exc:
            raise ScenarioError(f"camera.focal_length_error_m: {exc}") from None
    sigma, q = _number(t, "pixel_noise_px", 0.0), _number(t, "quantisation_px", 0.0)
    edge = cm.EdgeModel(sigma_px=sigma, quantisation_px=q, spacing_px=_number(t, "edge_spacing_px", 0.0, strict=True))
    seed = _integer(t, "seed")
    if not -2 ** 31 <= seed < 2 ** 31:
        raise _bad("seed", f"must fit in 32 bits, got {seed}")
    max_unseen = _integer(t, "max_unseen_frames", 0)
    # frames: a whole number of controller periods
    rate = _number(t, "frame_rate_hz", 0.0, strict=True)
    controller_hz = 1.0 / controller_period_s
    T_ns = int(round(controller_period_s * 1e9))
    if rate > controller_hz * (1 + 1e-9):
        raise _bad("frame_rate_hz", f"= {rate:g} Hz is above the controller's rate ({controller_hz:g} Hz, "
                                    f"controller_period {controller_period_s:g} s): a camera faster than its "
                                    "controller is never read")
    k = round(controller_hz / rate)
    frame_ns = k * T_ns
    if k < 1 or abs(1e9 / rate - frame_ns) > 1e-3 * T_ns:
        nearby = ", ".join(f"{controller_hz / m:g}" for m in sorted({max(1, k - 1), max(1, k), k + 1}))
        raise _bad("frame_rate_hz", f"= {rate:g} Hz: the frame period must be a whole number of controller periods "
                                    f"({1e3 * controller_period_s:g} ms); nearby valid rates: {nearby} Hz")
    latency = _number(t, "latency_s", 0.0)
    lat_ns = int(round(latency * 1e9))
    step_ns = int(round(plant_timestep_s * 1e9))
    if lat_ns % step_ns:
        raise _bad("latency_s", f"= {latency:g} s must be a multiple of plant_timestep {plant_timestep_s:g} s")
    if lat_ns >= 15 * frame_ns:
        raise _bad("latency_s", f"= {latency:g} s must be below 15 frame periods ({15 * frame_ns * 1e-9:g} s)")
    image_rate = _number(t, "image_rate_hz", 0.0)
    if image_rate > 0:
        if image_rate > controller_hz * (1 + 1e-9):
            raise _bad("image_rate_hz", f"= {image_rate:g} Hz is above the controller's rate ({controller_hz:g} Hz)")
        m = round(1e9 / image_rate / frame_ns)
        if m < 1 or abs(1e9 / image_rate - m * frame_ns) > 1e-3 * frame_ns:
            raise _bad("image_rate_hz", f"= {image_rate:g} Hz: an image is a camera frame, so its period must be a "
                                        f"whole number of frame periods ({frame_ns * 1e-6:g} ms at "
                                        f"frame_rate_hz {1e9 / frame_ns:g}); e.g. "
                                        f"{', '.join(f'{1e9 / (j * frame_ns):g}' for j in (1, 2, 5, 10))} Hz")
        image_rate = 1e9 / (m * frame_ns)
    if image_rate > 0 or t["mode"] == "image":
        # renders need MuJoCo's headless OpenGL, which it picks when first imported: ask for it now, before
        # anything loads it
        from cosim.camera import prefer_headless_gl
        prefer_headless_gl()
    scale = _number(t, "image_scale", 0.0, strict=True)
    if scale > 1:
        raise _bad("image_scale", f"must be in (0, 1], got {scale:g}")
    if (image_rate > 0 or t["mode"] == "image"):
        for cam in rig:
            w, h = cam.intrinsics.resolution_px
            if not np.allclose(cam.intrinsics.principal_point_px, ((w - 1) / 2, (h - 1) / 2)):
                raise ScenarioError(f"camera {cam.name}: rendering (images in the log, mode \"image\") needs a "
                                    f"centred principal point, got {cam.intrinsics.principal_point_px} px for a "
                                    f"{w}x{h} image; give the believed one's offset as principal_point_error_px")
    return CameraSetup(mode=t["mode"], rig=rig, assumed=tuple(assumed), calibration=tuple(calibration), edge=edge,
                       seed=seed, frame_period_s=frame_ns * 1e-9, latency_s=latency, image_rate_hz=image_rate,
                       image_scale=scale, per_point=t["per_point"], max_unseen_frames=max_unseen)


def check_views(cam_setup: CameraSetup, legs, poses: dict) -> None:
    """Every observed leg seen by some camera, and every camera seeing some observed leg, at each named pose
    (e.g. {"start": (x, y, z), "goal": ...}); ScenarioError naming the leg or camera, the pose and the reasons.

    What a camera sees depends on the camera that forms the image alone; it is evaluated with the
    reference's vectorised first order (cosim.kinematics.camera.leg_direction_covariance: hiding tested at
    32 stations a line), a few milliseconds a pose."""
    from cosim.kinematics.camera_accuracy import camera_leg_covariance, rods_unseen
    from cosim.models.quattro_mjcf import BodyParams
    body = BodyParams()
    useful = [False] * len(cam_setup.rig)
    reasons = {}
    for where, P in poses.items():
        _, visible, status = camera_leg_covariance(np.asarray(P, dtype=float), cam_setup.rig, body.rod_radius_m,
                                                   cam_setup.edge, body.arm_radius_m)
        at = f"({', '.join(f'{1e3 * v:.0f}' for v in P)}) mm"
        for i in legs:
            if not visible[i - 1]:
                seen = rods_unseen(status, i, cam_setup.rig)
                raise ScenarioError(f"camera: observed leg {i} is not seen at the {where} {at}: {seen}")
        for k, cam in enumerate(cam_setup.rig):
            if any(status[k, i - 1, j] == cm.VISIBLE for i in legs for j in range(2)):
                useful[k] = True
            else:
                reasons.setdefault(k, (where, at, "; ".join(
                    f"leg {i}: {cm.VISIBILITY[status[k, i - 1, 0]]}" for i in legs)))
    for k, cam in enumerate(cam_setup.rig):
        if not useful[k]:
            where, at, why = reasons[k]
            raise ScenarioError(f"camera {cam.name} sees none of the observed legs {', '.join(map(str, legs))} at the "
                                f"start or the goal ({why} at the {where} {at}); remove it or turn it towards "
                                "the robot")


def check(s) -> CameraSetup:
    """Validate a scenario's ``[camera]`` table against the scenario; returns the setup."""
    cs = setup(s.camera, controller_period_s=s.controller_period, plant_timestep_s=s.plant_timestep)
    if cs.mode == "image" and s.engine == "compiled":
        raise ScenarioError("camera.mode = \"image\" runs a Python participant (MuJoCo renders and edge fits), "
                            "which the compiled engine cannot run; use engine = \"auto\" or \"python\"")
    if s.noise_kind != "none":
        raise ScenarioError("a scenario takes [noise] (angular errors on the true directions) or [camera] (the "
                            "camera rig measures them), not both")
    if s.measurement_fmu:
        raise ScenarioError("measurement_fmu and [camera] both replace the measurement; give one")
    check_views(cs, s.legs, {"start": s.start, "goal": s.goal})
    return cs

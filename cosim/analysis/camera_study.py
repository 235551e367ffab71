"""The camera study: direction error against placement, resolution and pixel noise, from the kinematics alone.

For a camera rig the first-order covariance of every leg's measured
direction (cosim.kinematics.camera, docs/camera.md) is evaluated at a fixed
set of study poses: the straight paths of the paper's Simulations 1 and 2
and a grid over the plane z = -0.85 m (reachable points within 0.3 m of the
axis). Per leg set ({1,2}, {1,3}, all four) a rig is scored by

* whether every observed leg is seen at every study pose;
* the worst direction standard deviation over poses and observed legs (the
  largest axis of the error ellipse, deg), and its median;
* at the Simulation 2 goal: the equivalent cone half-angle (the cone whose
  uniform cap has the same RMS angle, sqrt(2 trace Sigma); compare with the
  paper's 0.01 deg), eq. 21 with the camera (worst case over the 1-sigma
  ellipsoids, mm), the platform's largest standard deviation (mm), and eq. 21
  with the paper's cone and with the equivalent cone, side by side.

Placements: each camera stands on a post at horizontal radius rho from the
z axis, azimuth alpha (from x, about z) and height z_cam, and looks at the
target (0, 0, -0.6) m, with the image's up along the base z. Heights stay
at or below the motors' plane z = 0: the base plate and the motors, which
the occlusion model leaves out, sit above it, so they hide nothing from
there (and a real Quattro hangs from a frame above its base). Each
placement gets the lens that frames it: a centred principal point and the
longest focal length that keeps every rod of every study pose inside the
image with a 5 % margin (capped at a 120 deg horizontal field), so
placements are compared with the optics each would have.

Sweeps (at 640 x 480 px, 0.5 px edge noise unless stated): one camera over
azimuth and height at rho = 1.5 m; pairs over their first azimuth, their
separation and their (common) height; the best pair's radius; the number of
cameras on the best pair's ring; resolution for the best single camera and
the best pair; pixel noise (the first order is linear in it; a Monte Carlo
run of the full pipeline at the recommended rig checks it).

The recommendation: the rig with the fewest cameras that sees every leg at
every study pose and reaches, at the lowest resolution of the sweep that
does it, the paper's 0.01 deg equivalent cone for every leg at the goal;
among those, the one with the smallest worst direction error. The shipped
default (:func:`cosim.kinematics.camera.default_rig`) is that rig.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.errors import InputError
from cosim.kinematics import DEFAULT_GEOMETRY, format_legs, max_position_error, reachable
from cosim.kinematics import camera as cm
from cosim.kinematics.camera_accuracy import camera_leg_covariance, equivalent_cone_rad, position_error

SIM1_START, SIM1_GOAL = (0.1, 0.04, -0.93), (0.0, -0.25, -0.7)
SIM2_GOAL = (0.0, -0.3, -0.85)
LEG_SETS = ((1, 2), (1, 3), (1, 2, 3, 4))
#: the key of all four legs in a RigResult's per-leg-set scores
ALL_LEGS = format_legs(LEG_SETS[-1])
TARGET_M = cm.DEFAULT_RIG_TARGET_M
STUDY_RESOLUTION = (640, 480)
RESOLUTIONS = ((640, 480), (1280, 960), (2048, 1536), (4096, 3072))
NOISES_PX = (0.05, 0.1, 0.2, 0.5, 1.0)
PAPER_PHI_RAD = math.radians(0.01)
MAX_FOV_RAD = math.radians(120.0)
FRAME_MARGIN = 0.95


def study_poses(n_path: int = 11, grid: int = 7, geometry=DEFAULT_GEOMETRY) -> np.ndarray:
    """Platform positions (n, 3) m: both simulations' straight paths and a grid on z = -0.85 m (r <= 0.3 m)."""
    s = np.linspace(0.0, 1.0, n_path)[:, None]
    start = np.asarray(SIM1_START)
    paths = [start + s * (np.asarray(SIM1_GOAL) - start), start + s * (np.asarray(SIM2_GOAL) - start)]
    x = np.linspace(-0.3, 0.3, grid)
    X, Y = np.meshgrid(x, x)
    plane = np.stack([X.ravel(), Y.ravel(), np.full(X.size, -0.85)], axis=-1)
    plane = plane[(np.hypot(plane[:, 0], plane[:, 1]) <= 0.3 + 1e-12) & reachable(plane, geometry)]
    return np.concatenate(paths + [plane])


def fitted_camera(position_m, poses, resolution_px=STUDY_RESOLUTION, target_m=TARGET_M, name="camera",
                  geometry=DEFAULT_GEOMETRY) -> cm.Camera:
    """A camera at ``position_m`` looking at ``target_m`` with the longest focal length that frames every
    rod of every pose (ends and middles) with a 5 % margin, the horizontal field capped at 120 deg."""
    rods = cm.quattro_rods(poses, geometry=geometry)
    pts = np.concatenate([rods[..., 0, :].reshape(-1, 3), rods[..., 1, :].reshape(-1, 3),
                          (0.5 * (rods[..., 0, :] + rods[..., 1, :])).reshape(-1, 3)])
    w, h = resolution_px
    probe = cm.Camera.look_at(position_m, target_m, cm.Intrinsics.from_fov(1.0, resolution_px), name=name)
    Xc = probe.to_camera(pts)
    f_min = 0.5 * w / math.tan(0.5 * MAX_FOV_RAD)
    front = Xc[:, 2] > 1e-3
    if not front.all():
        f_px = f_min
    else:
        x, y = np.abs(Xc[:, 0] / Xc[:, 2]).max(), np.abs(Xc[:, 1] / Xc[:, 2]).max()
        f_px = max(f_min, FRAME_MARGIN * min(0.5 * w / x, 0.5 * h / y))
    intr = cm.Intrinsics(focal_length_m=f_px * cm.DEFAULT_PIXEL_SIZE_M, pixel_size_m=cm.DEFAULT_PIXEL_SIZE_M,
                         resolution_px=resolution_px)
    return probe.replace(intrinsics=intr)


def turned(camera: cm.Camera, pitch_rad: float = 0.0, pan_rad: float = 0.0) -> cm.Camera:
    """The camera turned about its own x axis (pitch; positive looks up, the scene moves down the image), then
    about its y axis (pan; positive looks right, the scene moves left)."""
    cx, sx, cy, sy = math.cos(pitch_rad), math.sin(pitch_rad), math.cos(pan_rad), math.sin(pan_rad)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    Ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    return camera.replace(R_base_cam=camera.R_base_cam @ Rx @ Ry)


def post_rig(azimuths_deg, height_m, radius_m, poses, resolution_px=STUDY_RESOLUTION, target_m=TARGET_M,
             geometry=DEFAULT_GEOMETRY) -> tuple[cm.Camera, ...]:
    """Cameras on posts at horizontal radius ``radius_m``, height ``height_m`` and the given azimuths (deg),
    looking at the target, each with its fitted lens."""
    rig = []
    for k, az in enumerate(azimuths_deg):
        probe = cm.post_camera(math.radians(az), height_m, radius_m, target_m, cm.Intrinsics.from_fov(1.0))
        rig.append(fitted_camera(probe.position_m, poses, resolution_px, target_m, f"cam{k + 1}", geometry))
    return tuple(rig)


@dataclass
class RigResult:
    """The scores of one rig (see the module docstring). Per leg set (keys format_legs(legs))."""

    sweep: str
    label: str
    azimuths_deg: tuple
    height_m: float
    radius_m: float
    resolution_px: tuple
    sigma_px: float
    fov_deg: tuple
    visible_all: dict = field(default_factory=dict)
    visible_fraction: dict = field(default_factory=dict)
    worst_std_deg: dict = field(default_factory=dict)
    median_std_deg: dict = field(default_factory=dict)
    goal_cone_deg: dict = field(default_factory=dict)
    goal_eq21_mm: dict = field(default_factory=dict)
    goal_std_mm: dict = field(default_factory=dict)
    goal_eq21_equivalent_mm: dict = field(default_factory=dict)

    @property
    def n_cameras(self) -> int:
        return len(self.azimuths_deg)

    def row(self) -> dict:
        out = {"sweep": self.sweep, "rig": self.label, "n_cameras": self.n_cameras,
               "azimuths_deg": " ".join(f"{a:g}" for a in self.azimuths_deg), "height_m": self.height_m,
               "radius_m": self.radius_m, "resolution_px": f"{self.resolution_px[0]}x{self.resolution_px[1]}",
               "sigma_px": self.sigma_px, "fov_deg": " ".join(f"{f:.1f}" for f in self.fov_deg)}
        for legs in LEG_SETS:
            tag = "".join(map(str, legs))
            key = format_legs(legs)
            out[f"visible_all_{tag}"] = self.visible_all[key]
            out[f"visible_fraction_{tag}"] = self.visible_fraction[key]
            for name in ("worst_std_deg", "median_std_deg", "goal_cone_deg", "goal_eq21_mm", "goal_std_mm",
                         "goal_eq21_equivalent_mm"):
                out[f"{name}_{tag}"] = getattr(self, name)[key]
        return out


def evaluate_rig(rig, poses, edge: cm.EdgeModel, rod_radius_m: float, arm_radius_m: float | None, *,
                 sweep: str, label: str, azimuths_deg, height_m, radius_m, goal=SIM2_GOAL,
                 geometry=DEFAULT_GEOMETRY) -> RigResult:
    """Score one rig at the study poses and the goal (module docstring)."""
    rig = cm.as_rig(rig)
    P = np.concatenate([np.asarray(poses, dtype=float), np.asarray(goal, dtype=float)[None]])
    cov, visible, _ = camera_leg_covariance(P, rig, rod_radius_m, edge, arm_radius_m, geometry)
    vals = np.linalg.eigvalsh(np.where(visible[..., None, None], cov, 0.0))
    std = np.where(visible, np.sqrt(np.maximum(vals[..., -1], 0.0)), np.inf)        # (n, 4) rad
    res = RigResult(sweep=sweep, label=label, azimuths_deg=tuple(azimuths_deg), height_m=float(height_m),
                    radius_m=float(radius_m), resolution_px=tuple(rig[0].intrinsics.resolution_px),
                    sigma_px=edge.sigma_px, fov_deg=tuple(math.degrees(c.intrinsics.fov_rad[0]) for c in rig))
    for legs in LEG_SETS:
        key = format_legs(legs)
        idx = np.asarray(legs) - 1
        seen = visible[:, idx].all(axis=-1)
        res.visible_all[key] = bool(seen.all())
        res.visible_fraction[key] = float(seen[:-1].mean())
        s = std[:-1][seen[:-1]][:, idx]
        res.worst_std_deg[key] = float(np.degrees(s.max())) if s.size else math.inf
        res.median_std_deg[key] = float(np.degrees(np.median(s.max(axis=-1)))) if s.size else math.inf
        if seen[-1]:
            cone = float(equivalent_cone_rad(cov[-1, idx]).max())
            worst, sd = position_error(P[-1], legs, cov[-1], 1.0, geometry)
            res.goal_cone_deg[key] = math.degrees(cone)
            res.goal_eq21_mm[key] = 1e3 * float(worst)
            res.goal_std_mm[key] = 1e3 * float(sd)
            res.goal_eq21_equivalent_mm[key] = 1e3 * float(max_position_error(P[-1], legs, cone, geometry))
        else:
            for name in ("goal_cone_deg", "goal_eq21_mm", "goal_std_mm", "goal_eq21_equivalent_mm"):
                getattr(res, name)[key] = math.inf
    return res


def _score(r: RigResult) -> float:
    """The objective: worst direction error over all four legs and the study poses (inf if any is unseen)."""
    return r.worst_std_deg[ALL_LEGS] if r.visible_all[ALL_LEGS] else math.inf


@dataclass
class CameraStudy:
    """Every rig evaluated, by sweep, and the recommendation (``recommended``, with ``reason``)."""

    results: list
    recommended: RigResult
    reason: str
    poses: np.ndarray
    edge: cm.EdgeModel
    rod_radius_m: float
    monte_carlo: dict | None = None

    def by_sweep(self, sweep: str) -> list:
        return [r for r in self.results if r.sweep == sweep]


def camera_study(quick: bool = False, edge: cm.EdgeModel | None = None, rod_radius_m: float | None = None,
                 arm_radius_m: float | None = None, monte_carlo_draws: int = 200, seed: int = 0,
                 geometry=DEFAULT_GEOMETRY) -> CameraStudy:
    """Run the sweeps of the module docstring and pick the recommended rig.

    Parameters
    ----------
    quick : bool
        Coarser sweeps (for tests): fewer azimuths, elevations, separations.
    edge : EdgeModel, optional
        Default EdgeModel() (0.5 px noise, 1 px edge spacing).
    rod_radius_m, arm_radius_m : float, optional
        Default the plant FMU's (cosim.models.quattro_mjcf.BodyParams).
    monte_carlo_draws : int
        Draws of the full pipeline at the recommended rig (0: none).
    """
    from cosim.models.quattro_mjcf import BodyParams
    plant = BodyParams()
    edge = cm.EdgeModel() if edge is None else edge
    r_rod = plant.rod_radius_m if rod_radius_m is None else rod_radius_m
    r_arm = plant.arm_radius_m if arm_radius_m is None else arm_radius_m
    poses = study_poses(7 if quick else 11, 5 if quick else 7, geometry)
    results = []

    def run(sweep, label, azimuths, height, radius, resolution=STUDY_RESOLUTION, e=edge, pitch=0.0, pan=0.0):
        rig = post_rig(azimuths, height, radius, poses, resolution, geometry=geometry)
        if pitch or pan:
            rig = tuple(turned(c, math.radians(pitch), math.radians(pan)) for c in rig)
        r = evaluate_rig(rig, poses, e, r_rod, r_arm, sweep=sweep, label=label, azimuths_deg=azimuths,
                         height_m=height, radius_m=radius, geometry=geometry)
        results.append(r)
        return r

    rho = 1.5
    azimuths = range(0, 360, 45 if quick else 15)
    heights = (-1.0, -0.5, 0.0) if quick else (-1.2, -1.0, -0.8, -0.6, -0.4, -0.2, 0.0)
    singles = [run("single", f"1 camera az {az} z {z:g}", (az,), z, rho) for z in heights for az in azimuths]
    bases = (0.0, 45.0) if quick else tuple(np.arange(0.0, 180.0, 22.5))
    seps = (90, 180) if quick else (45, 60, 90, 120, 135, 180)
    pair_heights = (-0.5, 0.0) if quick else (-0.8, -0.4, -0.2, 0.0)
    pairs = [run("pair", f"2 cameras az {b:g},{b + s:g} z {z:g}", (b, b + s), z, rho)
             for z in pair_heights for b in bases for s in seps]
    best_single = min(singles, key=_score)
    best_pair = min(pairs, key=_score)
    a0, z0 = best_pair.azimuths_deg, best_pair.height_m
    for radius in ((1.0, 2.0) if quick else (1.0, 1.25, 1.5, 2.0, 2.5, 3.0)):
        run("radius", f"best pair at rho {radius:g} m", a0, z0, radius)
    sep = a0[1] - a0[0]
    for n in (1, 2, 3, 4):
        step = sep if n == 2 else 360.0 / n
        run("count", f"{n} camera(s)", tuple(a0[0] + k * step for k in range(n)), z0, rho)
    for angle in ((-10, 10) if quick else (-10, -5, -2, 2, 5, 10)):
        run("orientation", f"best pair pitched {angle:+g} deg", a0, z0, rho, pitch=angle)
        run("orientation", f"best pair panned {angle:+g} deg", a0, z0, rho, pan=angle)
    for base in (best_single, best_pair):
        for res in RESOLUTIONS[:2] if quick else RESOLUTIONS:
            run("resolution", f"{base.n_cameras} camera(s) at {res[0]}x{res[1]}", base.azimuths_deg,
                base.height_m, base.radius_m, res)

    best, reason = recommend(results)
    # the first order is linear in the noise: the recommended rig at each noise level
    for sigma in NOISES_PX:
        run("noise", f"recommended at {sigma:g} px", best.azimuths_deg, best.height_m, best.radius_m,
            best.resolution_px, edge.replace(sigma_px=sigma))
    mc = None
    if monte_carlo_draws:
        rig = post_rig(best.azimuths_deg, best.height_m, best.radius_m, poses, best.resolution_px,
                       geometry=geometry)
        mc = monte_carlo_check(rig, SIM2_GOAL, edge, r_rod, r_arm, monte_carlo_draws, seed, geometry)
    return CameraStudy(results=results, recommended=best, reason=reason, poses=poses, edge=edge,
                       rod_radius_m=r_rod, monte_carlo=mc)


def recommend(results) -> tuple[RigResult, str]:
    """The recommended rig among the single, pair, count and resolution sweeps, and why (module docstring).

    Among the rigs that see all four legs at every study pose and whose equivalent cone at the goal is at most
    the paper's 0.01 deg for every leg: the fewest cameras, then the lowest resolution, then the smallest worst
    direction error. If none reaches 0.01 deg: the smallest worst direction error among those that see everything.
    """
    def reaches(r):
        return r.visible_all[ALL_LEGS] and r.goal_cone_deg[ALL_LEGS] <= math.degrees(PAPER_PHI_RAD)
    candidates = [r for r in results if r.sweep in ("single", "pair", "count", "resolution")]
    ok = [r for r in candidates if reaches(r)]
    if ok:
        n_min = min(r.n_cameras for r in ok)
        w_min = min(r.resolution_px[0] for r in ok if r.n_cameras == n_min)
        best = min((r for r in ok if r.n_cameras == n_min and r.resolution_px[0] == w_min), key=_score)
        return best, (f"the fewest cameras ({n_min}) and the lowest resolution ({best.resolution_px[0]}x"
                      f"{best.resolution_px[1]} px) of the sweep that see all four legs at every study pose and "
                      f"reach the paper's 0.01 deg equivalent cone for every leg at the Simulation 2 goal; among "
                      f"those, the smallest worst direction error ({_score(best):.4f} deg)")
    seen = [r for r in candidates if math.isfinite(_score(r))]
    if not seen:
        raise InputError("no rig of the study sees all four legs at every study pose")
    return min(seen, key=_score), ("no rig of the sweep reaches the paper's 0.01 deg: the one with the smallest "
                                   "worst direction error that sees all four legs everywhere")


def monte_carlo_check(rig, P, edge, rod_radius_m, arm_radius_m, draws, seed, geometry=DEFAULT_GEOMETRY) -> dict:
    """RMS angle of the full pipeline's error over ``draws`` measurements at P, against the first order."""
    P = np.asarray(P, dtype=float)
    rods = cm.quattro_rods(P, geometry=geometry)
    occ = cm.quattro_occluders(rods, rod_radius_m, arm_radius_m, geometry)
    rng = np.random.default_rng(seed)
    err = np.array([cm.measure_legs(rig, rods, rod_radius_m, edge, rng=rng, occ=occ).angle_error_rad
                    for _ in range(draws)])
    cov, visible, _ = camera_leg_covariance(P, rig, rod_radius_m, edge, arm_radius_m, geometry)
    predicted = np.sqrt(np.trace(cov, axis1=-2, axis2=-1))
    return {"position_m": P.tolist(), "draws": draws, "seed": seed,
            "rms_angle_deg": np.degrees(np.sqrt(np.nanmean(err ** 2, axis=0))).tolist(),
            "predicted_rms_angle_deg": np.degrees(predicted).tolist(), "visible": visible.tolist()}


# -- output --------------------------------------------------------------------------------------------
def _fmt(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:.4g}"
    return str(v)


def write_study(study: CameraStudy, out_dir, pdf: bool = False) -> list[Path]:
    """camera_study.csv (every rig), camera_study.md (summary, recommendation), camera_study.png (figure)."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the output directory {out}: {exc.strerror}") from None
    rows = [r.row() for r in study.results]
    header = list(rows[0])
    csv = out / "camera_study.csv"
    csv.write_text("# camera study: direction errors (deg) from the first-order covariance; eq. 21 at the "
                   "Simulation 2 goal (mm); inf = an observed leg unseen\n" + ",".join(header) + "\n"
                   + "\n".join(",".join(_fmt(r[h]).replace(",", ";") for h in header) for r in rows) + "\n")
    md = out / "camera_study.md"
    md.write_text(summary_markdown(study))
    files = [csv, md]
    files += camera_study_figure(study, out / "camera_study", pdf=pdf)
    return files


def summary_markdown(study: CameraStudy) -> str:
    """The study's key rows and its recommendation, for people (deg, mm)."""
    r = study.recommended
    lines = ["# Camera study", "",
             f"Edge model: {study.edge.sigma_px:g} px noise per coordinate, one edge point every "
             f"{study.edge.spacing_px:g} px, quantisation {study.edge.quantisation_px:g} px; rod radius "
             f"{1e3 * study.rod_radius_m:g} mm; {len(study.poses)} study poses (Simulations 1 and 2 paths, "
             "plane z = -850 mm). Direction errors are standard deviations of the largest axis of the "
             "first-order error ellipse; the equivalent cone is sqrt(2 trace Sigma) (the paper's cone has the "
             "same RMS angle); eq. 21 (camera) is the worst case over the 1-sigma ellipsoids.", "",
             f"**Recommended:** cameras at azimuths " + ", ".join(f"{a:g}" for a in r.azimuths_deg)
             + f" deg, height {r.height_m:g} m, radius {r.radius_m:g} m, looking at {TARGET_M} m, "
             f"{r.resolution_px[0]}x{r.resolution_px[1]} px, fields of view "
             + ", ".join(f"{f:.1f}" for f in r.fov_deg) + f" deg: {study.reason}.", ""]
    head = ("rig", "res (px)", "noise (px)", "legs", "seen", "worst dir (deg)", "median dir (deg)",
            "cone at goal (deg)", "eq.21 camera (mm)", "platform std (mm)", "eq.21 0.01 deg (mm)",
            "eq.21 equiv. cone (mm)")
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    # eq. 21 with the paper's 0.01 deg cone at the goal: the same for every rig
    paper = {legs: 1e3 * float(max_position_error(np.asarray(SIM2_GOAL), legs, PAPER_PHI_RAD)) for legs in LEG_SETS}

    def add(res):
        for legs in LEG_SETS:
            key = format_legs(legs)
            lines.append("| " + " | ".join([
                res.label, f"{res.resolution_px[0]}x{res.resolution_px[1]}", f"{res.sigma_px:g}", key,
                f"{100 * res.visible_fraction[key]:.0f}%", _fmt(res.worst_std_deg[key]), _fmt(res.median_std_deg[key]),
                _fmt(res.goal_cone_deg[key]), _fmt(res.goal_eq21_mm[key]), _fmt(res.goal_std_mm[key]),
                f"{paper[legs]:.4g}", _fmt(res.goal_eq21_equivalent_mm[key])]) + " |")
    shown = [min(study.by_sweep("single"), key=_score), min(study.by_sweep("pair"), key=_score)]
    shown += study.by_sweep("count") + study.by_sweep("orientation") + study.by_sweep("resolution")
    shown += study.by_sweep("noise")
    seen = set()
    for res in shown:
        k = (res.label, res.resolution_px, res.sigma_px, res.sweep)
        if k not in seen:
            seen.add(k)
            add(res)
    if study.monte_carlo:
        mc = study.monte_carlo
        lines += ["", f"Monte Carlo of the full pipeline at the recommended rig, Simulation 2 goal, {mc['draws']} "
                  f"draws (seed {mc['seed']}): RMS angle per leg "
                  + ", ".join(f"{a:.4g}" for a in mc["rms_angle_deg"]) + " deg; first order "
                  + ", ".join(f"{a:.4g}" for a in mc["predicted_rms_angle_deg"]) + " deg."]
    return "\n".join(lines) + "\n"


def camera_study_figure(study: CameraStudy, stem, pdf: bool = False) -> list[Path]:
    """Four panels: single camera over azimuth and elevation; pairs over separation; distance and camera
    count; resolution and noise. Worst direction error (deg) over all four legs and the study poses."""
    from cosim.analysis import figures
    return figures.camera_study_figure(study, Path(stem), pdf=pdf)

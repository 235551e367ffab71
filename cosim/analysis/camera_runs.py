"""Simulation 2 with a camera: the servo's final error against the edge noise, the cameras' distance, their
calibration and frame rate, beside eq. 21 at the equivalent angular error; and the image-based check.

Each row is one co-simulation of the paper's Simulation 2 (start (0.1, 0.04, -0.93) m, goal
(0, -0.3, -0.85) m, lambda = 5, 1 ms controller) with the leg directions measured by the camera FMU
(cosim.camera, the recommended rig unless the row says otherwise) for legs {1,2}, {1,3} and all four:

* ``noise``: edge noise 0.1 to 2 px at the default posts (1.5 m);
* ``distance``: the posts at 1.5, 2.25 and 3 m, each camera with the lens that frames the robot
  (``fov_deg = "fit"``), 0.5 px;
* ``calibration``: 0.5 px with a fixed calibration error per camera (rotation 0.5 mrad, position 1 mm,
  focal length 0.1 %, principal point 0.5 px, in directions drawn once, seeded);
* ``rate``: legs {1,3} at 0.5 px with 1000, 100 and 20 frames per second, and 100 with a 30 ms latency.

Each run lasts 10 s; measured from 3 s on (the loop has settled by then; 7 s are about 35 correlation
times 1 / lambda, so the RMS values are uncertain by about 12 %): the RMS platform error from the goal, and
the RMS angle between the measured and true directions of the observed legs. Predicted from
the first order at the goal (cosim.kinematics.camera_accuracy): the direction RMS sqrt(trace Sigma_i),
the equivalent cone phi_eq = sqrt(2 trace Sigma_i) (the cone whose uniform cap, the project's angular
noise model, has the same RMS angle; the largest over the observed legs), eq. 21 at phi_eq (the paper's
worst case for a constant error inside that cone), eq. 21 with the camera's own error ellipses, and the
RMS platform error of the sampled loop: the platform follows the direction errors' image through
eq. 21's mapping, Sigma_P = G Sigma G^T, with the loop's first-order lag (rate lambda) over errors held
for a frame period T_f, so its variance is trace(Sigma_P) (1 - a) / (1 + a), a = exp(-lambda T_f):
about trace(Sigma_P) lambda T_f / 2, the averaging of the noise by a loop much slower than the camera.

The image-based check (:func:`image_check`) measures the directions from MuJoCo renders at poses along
Simulation 2's path with cosim.camera.image_mode and compares them with the truth and with the geometric
model's first order at the edge scatter the fits found.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from cosim.analysis.camera_study import LEG_SETS, SIM2_GOAL
from cosim.kinematics import format_legs, max_position_error
from cosim.master.execution import Observer

SIM2_START = (0.1, 0.04, -0.93)
SCENARIO_DIR = Path(__file__).resolve().parents[2] / "scenarios"
NOISES_PX = (0.1, 0.5, 1.0, 2.0)
DISTANCES_M = (1.5, 2.25, 3.0)
CALIBRATION = {"rotation_rad": 0.5e-3, "position_m": 1e-3, "focal_fraction": 1e-3, "principal_point_px": 0.5}
RATES = ((1000.0, 0.0), (100.0, 0.0), (20.0, 0.0), (100.0, 0.03))
#: each run's length, and the time from which it has settled (its errors are averaged from there: about 35
#: correlation times 1 / lambda, so an RMS uncertain by about 12 %)
DURATION_S = 10.0
SETTLED_FROM_S = 3.0


@dataclass
class RunRow:
    """One Simulation 2 run with a camera (module docstring). SI units."""

    group: str
    legs: str
    pixel_noise_px: float
    distance_m: float
    frame_rate_hz: float
    latency_s: float
    calibration: str
    stop_reason: str = ""
    converged: bool = False
    final_error_m: float = math.nan
    rms_error_m: float = math.nan
    direction_rms_rad: float = math.nan
    predicted_direction_rms_rad: float = math.nan
    cone_eq_rad: float = math.nan
    eq21_cone_m: float = math.nan
    eq21_camera_m: float = math.nan
    predicted_rms_error_m: float = math.nan
    predicted_bias_m: float = 0.0
    wall_s: float = math.nan


class _Settled(Observer):
    """Reads the platform position and the camera's angle errors over the last seconds of a run (read only)."""

    sample_every_ns = 10_000_000

    def __init__(self, from_ns: int, legs):
        self.from_ns = from_ns
        self.legs = tuple(legs)
        self.P, self.angles = [], []

    def start(self, system, t_ns):
        self.system = system
        self._P = [system.signal("plant", f"P[{j}]") for j in (1, 2, 3)]
        self._a = [system.signal("measurement", f"angle_error[{i}]") for i in self.legs]

    def sample(self, t_ns, phase):
        if t_ns >= self.from_ns:
            out = self.system.outputs
            self.P.append([out[k] for k in self._P])
            self.angles.append([out[k] for k in self._a])


def _calibration(n_cameras: int, seed: int = 7) -> dict:
    rng = np.random.default_rng(seed)
    def unit():
        v = rng.normal(size=3)
        return v / np.linalg.norm(v)
    from cosim.kinematics.camera import default_rig
    f = default_rig()[0].intrinsics.focal_length_m
    return {"rotation_error_rad": [list(CALIBRATION["rotation_rad"] * unit()) for _ in range(n_cameras)],
            "position_error_m": [list(CALIBRATION["position_m"] * unit()) for _ in range(n_cameras)],
            "focal_length_error_m": [float(CALIBRATION["focal_fraction"] * f * rng.choice([-1, 1]))
                                     for _ in range(n_cameras)],
            "principal_point_error_px": [list(CALIBRATION["principal_point_px"] * unit()[:2]) for _ in range(n_cameras)]}


def plan(quick: bool = False) -> list[RunRow]:
    """The runs of the study (module docstring); ``quick``: fewer noises and distances."""
    noises = (0.5, 2.0) if quick else NOISES_PX
    distances = (1.5, 3.0) if quick else DISTANCES_M
    rows = []
    for legs in LEG_SETS:
        key = format_legs(legs)
        for sigma in noises:
            rows.append(RunRow("noise", key, sigma, 1.5, 100.0, 0.0, "none"))
        for d in distances:
            if d != 1.5:
                rows.append(RunRow("distance", key, 0.5, d, 100.0, 0.0, "none"))
        rows.append(RunRow("calibration", key, 0.5, 1.5, 100.0, 0.0, "0.5 mrad, 1 mm, 0.1 %, 0.5 px"))
    for rate, latency in (RATES[:1] + RATES[2:3] if quick else RATES):
        if (rate, latency) != (100.0, 0.0):
            rows.append(RunRow("rate", "{1,3}", 0.5, 1.5, rate, latency, "none"))
    return rows


def _scenario(row: RunRow, duration_s: float):
    from cosim import scenario
    legs = {"{1,2}": "12", "{1,3}": "13", "{1,2,3,4}": "1234"}[row.legs]
    camera = {"pixel_noise_px": row.pixel_noise_px, "seed": 1, "frame_rate_hz": row.frame_rate_hz,
              "latency_s": row.latency_s, "image_rate_hz": 0, "distance_m": row.distance_m}
    if row.distance_m != 1.5:
        camera["fov_deg"] = "fit"
    if row.calibration != "none":
        camera.update(_calibration(2))
    base = scenario.load(SCENARIO_DIR / f"sim2_legs{legs}_camera.toml")
    flat = {f"camera.{k}": v for k, v in camera.items()}
    return base.with_values(duration=duration_s, tolerance=5e-3, **flat)


def _predict(row: RunRow, s, lam: float) -> None:
    """The first-order predictions of a row at the goal (module docstring)."""
    from cosim.camera.config import setup
    from cosim.kinematics.camera_accuracy import camera_leg_covariance, equivalent_cone_rad, platform_covariance
    from cosim.kinematics.camera_accuracy import position_error
    from cosim.models.quattro_mjcf import BodyParams
    cs = setup(s.camera, controller_period_s=s.controller_period, plant_timestep_s=s.plant_timestep)
    body = BodyParams()
    cov, visible, _ = camera_leg_covariance(np.asarray(SIM2_GOAL), cs.rig, body.rod_radius_m, cs.edge,
                                            body.arm_radius_m)
    idx = np.asarray(s.legs) - 1
    if not visible[idx].all():
        return
    row.predicted_direction_rms_rad = float(np.mean(np.sqrt(np.trace(cov[idx], axis1=-2, axis2=-1))))
    row.cone_eq_rad = float(equivalent_cone_rad(cov[idx]).max())
    row.eq21_cone_m = float(max_position_error(SIM2_GOAL, s.legs, row.cone_eq_rad))
    row.eq21_camera_m = float(position_error(SIM2_GOAL, s.legs, cov)[0])
    Sp = platform_covariance(SIM2_GOAL, s.legs, cov)
    a = math.exp(-lam * cs.frame_period_s)
    noise = float(np.trace(Sp) * (1 - a) / (1 + a))
    if row.calibration != "none":
        row.predicted_bias_m = _calibration_bias(cs, s.legs)
    row.predicted_rms_error_m = float(math.sqrt(noise + row.predicted_bias_m ** 2))


def _calibration_bias(cs, legs) -> float:
    """The platform's offset at the goal that the calibration errors cause, to first order: the loop zeroes
    the measured errors, so the true directions end off the desired ones by the noise-free measurement's
    error du, and the platform by G du (eq. 21's mapping, cosim.kinematics.accuracy)."""
    from cosim.kinematics import camera as cm
    from cosim.kinematics import leg_directions, leg_index, stacked_interaction_matrix
    from cosim.models.quattro_mjcf import BodyParams
    body = BodyParams()
    P = np.asarray(SIM2_GOAL)
    rods = cm.quattro_rods(P)
    occ = cm.quattro_occluders(rods, body.rod_radius_m, body.arm_radius_m)
    m = cm.measure_legs(cs.assumed, rods, body.rod_radius_m, cs.edge.replace(sigma_px=0.0), legs=legs, occ=occ,
                        seen=cs.rig)
    MT = stacked_interaction_matrix(P, legs)
    du = (m.u - leg_directions(P))[leg_index(legs)].ravel()
    return float(np.linalg.norm(np.linalg.pinv(MT) @ du))


def camera_runs(quick: bool = False, duration_s: float = DURATION_S, progress=None) -> list[RunRow]:
    """Run the study (module docstring); returns its rows."""
    from cosim import simulation
    say = progress or (lambda text: None)
    rows = plan(quick)
    for n, row in enumerate(rows, start=1):
        s = _scenario(row, duration_s)
        say(f"[{n}/{len(rows)}] Simulation 2 with a camera: legs {row.legs}, {row.group}: {row.pixel_noise_px:g} px, "
            f"{row.distance_m:g} m, {row.frame_rate_hz:g} Hz, latency {1e3 * row.latency_s:g} ms, "
            f"calibration {row.calibration}")
        settled = _Settled(int(round(min(SETTLED_FROM_S, duration_s / 2) * 1e9)), s.legs)
        out = simulation.run(s, record=False, quiet=True, observers=[settled])
        row.stop_reason, row.converged, row.final_error_m = out.stop_reason, out.converged, out.final_error_m
        row.wall_s = out.wall_s
        if settled.P:
            err = np.linalg.norm(np.array(settled.P) - np.asarray(SIM2_GOAL), axis=-1)
            row.rms_error_m = float(np.sqrt(np.mean(err ** 2)))
            row.direction_rms_rad = float(np.sqrt(np.mean(np.array(settled.angles) ** 2)))
        _predict(row, s, s.lam)
    return rows


# -- the image-based check ---------------------------------------------------------------------------
@dataclass
class ImageCheck:
    """The image-based measurement against the truth and the geometric model at poses of Simulation 2's path."""

    poses_m: list
    legs: tuple
    resolution_px: tuple
    angle_error_rad: list = field(default_factory=list)       # per pose, per leg
    predicted_rad: list = field(default_factory=list)         # first order at the fits' edge scatter
    edge_rms_px: float = math.nan
    frame_s: float = math.nan


def image_check(n_poses: int = 6, legs=(1, 2, 3, 4), resolution_px=None, progress=None) -> ImageCheck:
    """Directions measured from renders (cosim.camera.image_mode) at ``n_poses`` poses along Simulation 2's
    straight path, the default rig (optionally at another resolution)."""
    import time

    from cosim.camera.config import setup
    from cosim.camera.image_mode import ImageCamera
    from cosim.camera.images import require_headless
    from cosim.models import quattro_mjcf as Q
    require_headless()
    say = progress or (lambda text: None)
    table = {"pixel_noise_px": 0.0}
    if resolution_px is not None:
        table["resolution_px"] = list(resolution_px)
    cs = setup(table, controller_period_s=0.001, plant_timestep_s=0.0005)
    cam = ImageCamera(cs, legs)
    cam.initialize(0)
    frac = np.linspace(0.0, 1.0, n_poses)
    path = np.asarray(SIM2_START) + frac[:, None] * (np.asarray(SIM2_GOAL) - np.asarray(SIM2_START))
    idx = {p.name: k for k, p in enumerate(cam.outputs)}
    check = ImageCheck(poses_m=path.tolist(), legs=tuple(legs), resolution_px=tuple(cs.rig[0].intrinsics.resolution_px))
    t0 = time.perf_counter()
    for n, P in enumerate(path):
        say(f"image-based measurement at pose {n + 1}/{n_poses}")
        out = cam.measure(Q.assembled_poses(P), n)
        check.angle_error_rad.append([float(out[idx[f"angle_error[{i}]"]]) for i in legs])
        check.predicted_rad.append([float(out[idx[f"predicted_error[{i}]"]]) for i in legs])
    check.frame_s = (time.perf_counter() - t0) / n_poses
    check.edge_rms_px = float(np.median(cam.edge_rms_px)) if cam.edge_rms_px else math.nan
    cam.terminate()
    return check


def image_run(duration_s: float = 5.0, frame_rate_hz: float = 20.0, progress=None) -> list[RunRow]:
    """Simulation 2, legs {1,3}, with the image-based camera (cosim.camera.image_mode, the Python engine), and the
    geometric camera FMU at the same frame rate with the edge scatter the image-based fits found, for comparison.
    The image mode adds no pixel noise of its own: the rendered image is its noise."""
    from cosim import simulation
    say = progress or (lambda text: None)
    out = []
    scatter = None
    for mode in ("image", "geometric"):
        row = RunRow(f"{mode} mode", "{1,3}", 0.0, 1.5, frame_rate_hz, 0.0, "none")
        s = _scenario(row, duration_s)
        if mode == "image":
            s = s.with_values(**{"camera.mode": "image"})
        else:
            row.pixel_noise_px = round(scatter, 3)
            s = s.with_values(**{"camera.pixel_noise_px": row.pixel_noise_px})
        say(f"Simulation 2, legs {{1,3}}, {mode} camera at {frame_rate_hz:g} Hz, {duration_s:g} s")
        settled = _Settled(int(round(duration_s / 2 * 1e9)), s.legs)
        res = simulation.run(s, record=False, quiet=True, observers=[settled])
        row.stop_reason, row.converged, row.final_error_m, row.wall_s = (res.stop_reason, res.converged,
                                                                          res.final_error_m, res.wall_s)
        if settled.P:
            err = np.linalg.norm(np.array(settled.P) - np.asarray(SIM2_GOAL), axis=-1)
            row.rms_error_m = float(np.sqrt(np.mean(err ** 2)))
            row.direction_rms_rad = float(np.sqrt(np.mean(np.array(settled.angles) ** 2)))
        if mode == "image":
            scatter = row_scatter = _edge_scatter(s)
            row.calibration = f"edge scatter {row_scatter:.3f} px"
        _predict(row, s, s.lam) if mode == "geometric" else None
        out.append(row)
    return out


def _edge_scatter(s) -> float:
    """The median scatter of the edge points about their fitted lines that the image-based mode finds at the
    goal (px)."""
    from cosim.camera.config import setup
    from cosim.camera.image_mode import ImageCamera
    from cosim.models import quattro_mjcf as Q
    cs = setup(s.camera, controller_period_s=s.controller_period, plant_timestep_s=s.plant_timestep)
    cam = ImageCamera(cs, s.legs)
    cam.initialize(0)
    cam.measure(Q.assembled_poses(SIM2_GOAL))
    cam.terminate()
    return float(np.median(cam.edge_rms_px))


# -- the report ---------------------------------------------------------------------------------------------
def _mm(x):
    return "n/a" if not np.isfinite(x) else f"{1e3 * x:.4f}"


def _deg(x):
    return "n/a" if not np.isfinite(x) else f"{math.degrees(x):.5f}"


def markdown(rows: list[RunRow], check: ImageCheck | None = None) -> str:
    lines = ["# Simulation 2 with a camera", "",
             "Goal (0, -300, -850) mm, lambda = 5, 1 ms controller, 10 s runs; the camera FMU with the recommended rig "
             "unless the row says otherwise. Run: RMS from 3 s on (uncertain by about 12 %). Predicted at the goal, first order: direction RMS "
             "sqrt(trace Sigma_i) (mean over the observed legs), the equivalent cone phi_eq = sqrt(2 trace Sigma_i) "
             "(largest), eq. 21 at phi_eq, eq. 21 with the camera's ellipses, and the loop's RMS error "
             "sqrt(trace(G Sigma G^T) (1 - a)/(1 + a) + b^2), a = exp(-lambda T_frame), b the platform offset the "
             "calibration errors cause (G du, du the noise-free measurement's direction errors).", "",
             "| group | legs | noise (px) | posts (m) | frames (Hz) | latency (ms) | calibration error | converged | "
             "RMS error, run (mm) | RMS error, predicted (mm) | of which offset b (mm) | dir. RMS, run (deg) | dir. RMS, predicted (deg) | "
             "phi_eq (deg) | eq. 21 at phi_eq (mm) | eq. 21 camera (mm) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.group} | {r.legs} | {r.pixel_noise_px:g} | {r.distance_m:g} | {r.frame_rate_hz:g} | "
                     f"{1e3 * r.latency_s:g} | {r.calibration} | {'yes' if r.converged else 'no: ' + r.stop_reason} | "
                     f"{_mm(r.rms_error_m)} | {_mm(r.predicted_rms_error_m)} | {_mm(r.predicted_bias_m)} | "
                     f"{_deg(r.direction_rms_rad)} | "
                     f"{_deg(r.predicted_direction_rms_rad)} | {_deg(r.cone_eq_rad)} | {_mm(r.eq21_cone_m)} | "
                     f"{_mm(r.eq21_camera_m)} |")
    if check is not None:
        err = np.degrees(np.array(check.angle_error_rad))
        pred = np.degrees(np.array(check.predicted_rad))
        lines += ["", "## The image-based check", "",
                  f"Directions measured from MuJoCo renders ({check.resolution_px[0]} x {check.resolution_px[1]} px, "
                  f"the default rig) at {len(check.poses_m)} poses along Simulation 2's straight path; edge scatter "
                  f"about the fitted lines {check.edge_rms_px:.3f} px (median); {check.frame_s:.2f} s a frame.", "",
                  "| leg | angle to the truth, median (deg) | max (deg) | first order at the edge scatter, median (deg) |",
                  "|---|---|---|---|"]
        for n, leg in enumerate(check.legs):
            lines.append(f"| {leg} | {np.median(err[:, n]):.5f} | {err[:, n].max():.5f} | {np.median(pred[:, n]):.5f} |")
    return "\n".join(lines) + "\n"


def figure(rows: list[RunRow], stem, pdf: bool = False) -> list[Path]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(9.0, 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    colours = {"{1,2}": "#d62728", "{1,3}": "#1f77b4", "{1,2,3,4}": "#2ca02c"}
    for legs, colour in colours.items():
        for ax, group, x_of in ((ax1, "noise", lambda r: r.pixel_noise_px), (ax2, "distance", lambda r: r.distance_m)):
            sel = [r for r in rows if r.legs == legs and (r.group == group or (r.group == "noise" and group ==
                   "distance" and r.pixel_noise_px == 0.5))]
            sel.sort(key=x_of)
            if not sel:
                continue
            x = [x_of(r) for r in sel]
            ax.plot(x, [1e3 * r.rms_error_m for r in sel], "o-", color=colour, label=f"{legs} run")
            ax.plot(x, [1e3 * r.predicted_rms_error_m for r in sel], "x--", color=colour, lw=0.8,
                    label=f"{legs} first order")
            ax.plot(x, [1e3 * r.eq21_cone_m for r in sel], ":", color=colour, lw=0.8, label=f"{legs} eq. 21 at phi_eq")
    for ax, xlabel in ((ax1, "edge noise (px)"), (ax2, "cameras' distance from the axis (m), fitted lenses, 0.5 px")):
        ax.set_xlabel(xlabel, fontsize=8)
        ax.set_ylabel("platform error (mm)", fontsize=8)
        ax.set_yscale("log")
        ax.grid(True, which="both", lw=0.3)
        ax.tick_params(labelsize=7)
    ax1.set_xscale("log")
    ax1.legend(fontsize=6, ncol=1)
    fig.suptitle("Simulation 2 with the camera: RMS final error of the run (o), the first order (x) and eq. 21 at the "
                 "equivalent cone (dotted)", fontsize=8)
    stem = Path(stem)
    out = [stem.with_suffix(".png")]
    fig.savefig(out[0], dpi=160)
    if pdf:
        out.append(stem.with_suffix(".pdf"))
        fig.savefig(out[1])
    return out


def write(rows: list[RunRow], out_dir, check: ImageCheck | None = None, pdf: bool = False) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    path = out / "camera_runs.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(asdict(rows[0])))
        w.writeheader()
        for r in rows:
            w.writerow(asdict(r))
    files.append(path)
    path = out / "camera_runs.md"
    path.write_text(markdown(rows, check))
    files.append(path)
    if check is not None:
        path = out / "image_check.json"
        path.write_text(json.dumps(asdict(check), indent=1) + "\n")
        files.append(path)
    files += figure(rows, out / "camera_runs", pdf)
    return files

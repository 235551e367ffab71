"""The report on one run: what happened, in which assembly mode it ended, how close it came to singularities.

:func:`analyze_run` computes a :class:`RunReport` from a
:class:`~cosim.analysis.rundata.RunData` (pure arrays, no I/O);
:meth:`RunReport.as_json` gives its JSON (SI units) and
:func:`report_markdown` the Markdown for people (mm, degrees).
:func:`analyze_log` is the whole job of ``cosim analyze``: read the log,
analyse, write report.md, report.json and the figures with their data.

Choices (see docs/analysis.md):

* the error is |P - goal| with P the plant's platform position; the time to
  converge is the first plant sample after which it stays below the
  scenario's tolerance (None if the last sample is not below it);
* the hidden robot's solutions are those of the observed legs at the final
  reference's leg directions; the desired solution is the one nearest the
  final reference position, the platform's the one nearest its final position;
* singularity measures and sigma_min of the stacked M^T are computed from the
  plant's recorded q and u at every plant sample (not from the controller's
  sigma_min, which is that of N^T and is reported beside);
* the eq. 21 accuracy uses phi = noise.angle_deg of the scenario when the run
  had noise, else the paper's 0.01 deg.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.analysis._text import mm, point_mm
from cosim.analysis.metrics import SingularityTrack, leg_errors, singularity_track, time_to_converge
from cosim.analysis.rundata import RunData, hold
from cosim.kinematics import DEFAULT_GEOMETRY, format_legs, hidden_forward_kinematics, max_position_error

#: cone half-angle used for eq. 21 when the run had no measurement noise (the paper's, deg)
DEFAULT_PHI_DEG = 0.01


@dataclass(frozen=True)
class Mode:
    """One solution of the hidden robot's forward kinematics.

    position (3,) m; angles (k,) hidden arm angles of the observed legs (rad);
    indicators (n_pairs,) sin(q_i + q_j) of the observed pairs.
    """

    position: np.ndarray
    angles: np.ndarray
    indicators: np.ndarray


@dataclass
class RunReport:
    """The analysis of one run (SI units). See :meth:`as_json` for the keys."""

    log: str
    scenario: dict
    legs: tuple[int, ...]
    start: np.ndarray
    goal: np.ndarray
    final_position: np.ndarray
    final_time_s: float
    final_error_m: float
    final_reference: np.ndarray
    tolerance_m: float
    time_to_converge_s: float | None
    stop_reason: str | None
    truncated: bool
    problems: list[str]
    #: byte offset where the file's damage begins; None when the file is whole
    damaged_at: int | None
    modes: list[Mode]
    modes_infinite: bool
    desired_mode_index: int | None
    final_mode_index: int | None
    final_mode_distance_m: float | None
    singularities: SingularityTrack
    controller_sigma_min: float | None
    accuracy_m: float
    accuracy_at_goal_m: float
    phi_rad: float
    phi_source: str
    error_events: list[tuple[float, str, str]]
    n_events: int
    #: derived time series for the figures (not in the JSON)
    series: dict = field(default_factory=dict, repr=False)

    @property
    def converged(self) -> bool:
        return bool(np.isfinite(self.final_error_m) and self.final_error_m < self.tolerance_m)

    @property
    def in_desired_mode(self) -> bool | None:
        if self.final_mode_index is None:
            return None
        return self.final_mode_index == self.desired_mode_index

    @property
    def min_sigma(self) -> float:
        return self.singularities.sigma_min.value

    def as_json(self) -> dict:
        """The report as plain JSON values, SI units.

        ``assembly_modes`` lists [x, y, z] (m); ``final_mode_index`` and
        ``desired_mode_index`` are 0-based indices into it (None when the
        hidden robot has no isolated solution).
        """
        return {
            "log": self.log,
            "truncated": self.truncated,
            "problems": self.problems,
            "damaged_at_byte": self.damaged_at,
            "stop_reason": self.stop_reason,
            "legs": list(self.legs),
            "start": self.start.tolist(),
            "goal": self.goal.tolist(),
            "final_position": self.final_position.tolist(),
            "final_time_s": self.final_time_s,
            "final_error_m": self.final_error_m,
            "final_reference": self.final_reference.tolist(),
            "tolerance_m": self.tolerance_m,
            "converged": self.converged,
            "time_to_converge_s": self.time_to_converge_s,
            "assembly_modes": [m.position.tolist() for m in self.modes],
            "assembly_mode_angles_rad": [m.angles.tolist() for m in self.modes],
            "assembly_mode_indicators": [m.indicators.tolist() for m in self.modes],
            "assembly_modes_infinite": self.modes_infinite,
            "desired_mode_index": self.desired_mode_index,
            "final_mode_index": self.final_mode_index,
            "final_mode_distance_m": self.final_mode_distance_m,
            "in_desired_mode": self.in_desired_mode,
            "min_sigma": self.min_sigma,
            "min_sigma_t_s": self.singularities.sigma_min.t_s,
            "singularities": self.singularities.as_dict(),
            "controller_sigma_min": self.controller_sigma_min,
            "accuracy_m": self.accuracy_m,
            "accuracy_at_goal_m": self.accuracy_at_goal_m,
            "accuracy_phi_rad": self.phi_rad,
            "accuracy_phi_source": self.phi_source,
            "error_events": [{"t_s": t, "level": level, "message": msg} for t, level, msg in self.error_events],
            "events": self.n_events,
            "scenario": self.scenario,
        }


def accuracy_phi(scenario: dict, phi_deg: float | None = None) -> tuple[float, str]:
    """Cone half-angle (rad) for eq. 21, and where it came from.

    ``phi_deg`` if given; else the scenario's noise.angle_deg when the run had
    noise (kind not "none" and angle > 0); else the paper's 0.01 deg.
    """
    if phi_deg is not None:
        return math.radians(phi_deg), "given"
    angle = float(scenario.get("noise.angle_deg", 0.0) or 0.0)
    if angle > 0 and scenario.get("noise.kind", "none") != "none":
        return math.radians(angle), "the scenario's noise.angle_deg"
    if _camera(scenario):
        return math.radians(DEFAULT_PHI_DEG), ("the paper's value; the run measured with a camera (its own accuracy: "
                                               "cosim camera-study --runs)")
    return math.radians(DEFAULT_PHI_DEG), "the paper's value; the run had no measurement noise"


def _camera(scenario: dict) -> bool:
    return "camera" in scenario or any(str(k).startswith("camera.") for k in scenario)


def hidden_modes(u_d: np.ndarray, legs, geometry=DEFAULT_GEOMETRY) -> tuple[list[Mode], bool]:
    """Solutions of the hidden robot of ``legs`` at leg directions u_d (4, 3), with their mode labels.

    Returns (modes sorted as :func:`cosim.kinematics.hidden_forward_kinematics`
    sorts them, infinite).
    """
    sol = hidden_forward_kinematics(u_d, legs, geometry)
    pairs = list(itertools.combinations(range(len(sol.legs)), 2))
    modes = [Mode(position=X, angles=a, indicators=np.array([math.sin(a[i] + a[j]) for i, j in pairs]))
             for X, a in zip(sol.points, sol.angles)]
    return modes, sol.infinite


def _nearest(modes: list[Mode], P: np.ndarray) -> tuple[int | None, float | None]:
    if not modes:
        return None, None
    d = np.linalg.norm(np.array([m.position for m in modes]) - P, axis=-1)
    i = int(np.argmin(d))
    return i, float(d[i])


def analyze_run(data: RunData, *, phi_deg: float | None = None, geometry=DEFAULT_GEOMETRY) -> RunReport:
    """Analyse one run (see the module docstring for the definitions).

    Parameters
    ----------
    data : RunData
    phi_deg : float, optional
        Cone half-angle for eq. 21 (deg); default from the scenario.

    Returns
    -------
    RunReport
    """
    legs, goal = data.legs, data.goal
    plant = data.plant
    t, P = plant.t, plant["P"]
    error = np.linalg.norm(P - goal, axis=-1)
    series = {"t_plant": t, "position_error": error}
    if data.reference is not None and len(data.reference):
        P_d = hold(data.reference.t, data.reference["P_d"], t)
        series["tracking_error"] = np.linalg.norm(P - P_d, axis=-1)
        # all four legs, as in the paper's fig. 5: measured directions if recorded, else the plant's
        if data.measurement is not None and len(data.measurement):
            t_e, u = data.measurement.t, data.measurement["u"]
        else:
            t_e = data.reference.t
            u = hold(t, plant["u"], t_e)
            u = u / np.linalg.norm(u, axis=-1, keepdims=True)
        series["t_legs"] = t_e
        series["leg_errors"] = leg_errors(u, hold(data.reference.t, data.reference["u_d"], t_e))

    final_reference, u_d_final = data.final_reference()
    modes, infinite = hidden_modes(u_d_final, legs, geometry)
    desired, _ = _nearest(modes, final_reference)
    final_index, final_dist = _nearest(modes, P[-1])

    phi, phi_source = accuracy_phi(data.scenario, phi_deg)
    accuracy = max_position_error(np.stack([P[-1], goal]), legs, phi, geometry, strict=False)
    ctrl = data.controller
    ctrl_sigma = float(np.nanmin(ctrl["sigma_min"])) if ctrl is not None and len(ctrl) else None
    return RunReport(
        log=str(data.path), scenario=data.scenario, legs=legs, start=data.start, goal=goal,
        final_position=P[-1].copy(), final_time_s=float(t[-1]), final_error_m=float(error[-1]),
        final_reference=np.asarray(final_reference, dtype=float), tolerance_m=data.tolerance,
        time_to_converge_s=time_to_converge(t, error, data.tolerance), stop_reason=data.stop_reason,
        truncated=data.truncated, problems=data.problems, damaged_at=data.damaged_at, modes=modes, modes_infinite=infinite,
        desired_mode_index=desired, final_mode_index=final_index, final_mode_distance_m=final_dist,
        singularities=singularity_track(t, plant["q"], plant["u"], legs, geometry),
        controller_sigma_min=ctrl_sigma, accuracy_m=float(accuracy[0]), accuracy_at_goal_m=float(accuracy[1]),
        phi_rad=phi, phi_source=phi_source,
        error_events=[e for e in data.events if e[1] in ("error", "fatal")], n_events=len(data.events),
        series=series)


# -- Markdown ---------------------------------------------------------------------------------------
def report_markdown(r: RunReport, figures=()) -> str:
    """The report for people (mm, degrees).

    ``figures``: (title, image file, [data files]) relative to the report's directory.
    """
    name = Path(r.log).name
    lines = [f"# Run analysis: {name}", ""]
    if r.truncated:
        lines += [f"> **Truncated log.** {'; '.join(r.problems) or 'The file is incomplete.'} "
                  f"Everything below covers t = 0 to {r.final_time_s:.3f} s only: the final position is the "
                  "last one recorded, not necessarily the end of the run.", ""]
    if r.damaged_at is not None:
        from cosim.recording.recover import recover_command
        lines += [f"> The file is damaged from byte {r.damaged_at} on, and Foxglove does not open it. "
                  f"`{recover_command(r.log)}` writes a valid copy with every complete message.", ""]
    s = r.scenario
    noise = s.get("noise.kind", "none")
    if noise != "none":
        noise += f", {s.get('noise.angle_deg', 0):g} deg"
    elif _camera(s):
        noise = f"a camera rig, {s.get('camera.pixel_noise_px', 0.5):g} px of edge noise"
    lines += [f"Legs observed: {format_legs(r.legs)}; lambda = {s.get('lambda', '?')} 1/s; "
              f"trajectory {s.get('trajectory', '?')}; measurement noise: {noise}.", ""]
    if r.time_to_converge_s is not None:
        conv = f"{r.time_to_converge_s:.4f} s"
    else:
        conv = "not converged" + (" (so far)" if r.truncated else "")
    rows = [("start", point_mm(r.start)), ("goal", point_mm(r.goal)),
            (f"final position (t = {r.final_time_s:.3f} s)", point_mm(r.final_position)),
            ("final error |P - goal|", f"{mm(r.final_error_m)} mm (tolerance {mm(r.tolerance_m)} mm)"),
            ("time to converge", conv),
            ("stop reason", r.stop_reason or "unknown (the log has no result record)")]
    lines += ["| quantity | value |", "|---|---|"] + [f"| {a} | {b} |" for a, b in rows] + [""]

    lines += ["## Hidden robot at the desired leg directions", ""]
    pair_names = [f"sin(q{i}+q{j})" for i, j in itertools.combinations(r.legs, 2)]
    if r.modes_infinite:
        lines += [f"The hidden robot of legs {format_legs(r.legs)} has infinitely many solutions at the final "
                  "reference's leg directions (the observed circles coincide).", ""]
    elif not r.modes:
        lines += [f"The hidden robot of legs {format_legs(r.legs)} has no solution at the final reference's "
                  "leg directions.", ""]
    else:
        lines += [f"Solutions of the hidden robot of legs {format_legs(r.legs)} (eq. 20) at the leg directions "
                  f"of the final reference {point_mm(r.final_reference)}:", "",
                  "| # | x (mm) | y (mm) | z (mm) | hidden q (deg) | " + " | ".join(pair_names)
                  + " | from final position (mm) | |",
                  "|---|---|---|---|---|" + "---|" * len(pair_names) + "---|---|"]
        for k, m in enumerate(r.modes):
            tags = [t for t, on in (("desired", k == r.desired_mode_index), ("final", k == r.final_mode_index)) if on]
            lines.append(f"| {k + 1} | " + " | ".join(mm(c) for c in m.position) + " | "
                         + ", ".join(f"{math.degrees(a):.3f}" for a in m.angles) + " | "
                         + " | ".join(f"{v:+.4f}" for v in m.indicators) + " | "
                         + f"{mm(np.linalg.norm(m.position - r.final_position))} | {', '.join(tags)} |")
        verdict = "the desired one" if r.in_desired_mode else f"**not** the desired one (#{r.desired_mode_index + 1})"
        lines += ["", f"The platform ended nearest solution #{r.final_mode_index + 1}, "
                  f"{mm(r.final_mode_distance_m)} mm from it: {verdict}.", ""]

    sg = r.singularities
    lines += ["## Singularities along the run", "",
              "Computed from the plant's recorded q and u at every plant sample.", "",
              "| measure | closest approach | at t (s) | leg |", "|---|---|---|---|",
              f"| Type 1: smallest \\|u_i . v_perp_i\\| (0 = arm and rod aligned) | {sg.type1.value:.4g} | "
              f"{sg.type1.t_s:.4f} | {sg.type1.leg} |",
              f"| Type 2: smallest largest-sine between plane normals v_perp_i (0 = planes parallel) | "
              f"{sg.type2.value:.4g} | {sg.type2.t_s:.4f} | |",
              f"| smallest sigma_min of the stacked M^T (1/m) | {sg.sigma_min.value:.4g} | {sg.sigma_min.t_s:.4f} | |"]
    if r.controller_sigma_min is not None:
        lines.append("| smallest sigma_min of N^T recorded by the controller (1/m) | "
                     f"{r.controller_sigma_min:.4g} | | |")
    lines.append("")
    if sg.sign_changes:
        lines += ["The mode indicator changes sign (a change of assembly mode of the pair's hidden robot): "
                  + "; ".join(f"sin(q{c['pair'][0]}+q{c['pair'][1]}) at t = {c['t_s']:.4f} s"
                              for c in sg.sign_changes) + ".", ""]
    else:
        lines += ["No observed pair's mode indicator sin(q_i+q_j) changes sign along the run.", ""]

    lines += ["## Accuracy (eq. 21)", "",
              f"With every observed leg direction inside a cone of half-angle {math.degrees(r.phi_rad):g} deg "
              f"({r.phi_source}), the platform error is at most {mm(r.accuracy_m)} mm at the final position "
              f"({mm(r.accuracy_at_goal_m)} mm at the goal).", ""]

    lines += ["## Events", ""]
    if r.error_events:
        lines += [f"- t = {t:.4f} s, {level}: {msg}" for t, level, msg in r.error_events] + [""]
    else:
        lines += [f"No error events ({r.n_events} event(s) in all).", ""]
    if figures:
        lines += ["## Figures", ""]
        for title, image, tables in figures:
            links = ", ".join(f"[{t}]({t})" for t in tables)
            lines += [f"### {title}", "", f"![{title}]({image})", "", f"Data (CSV, SI units): {links}", ""]
    return "\n".join(lines)


def analyze_log(path, outdir=None, *, pdf: bool = False, figures: bool = True,
                phi_deg: float | None = None) -> tuple[RunReport, Path, list[Path]]:
    """``cosim analyze``: read a log, analyse it, write the report and figures.

    Parameters
    ----------
    path : path-like
        The MCAP log.
    outdir : path-like, optional
        Output directory; default ``<log stem>_analysis`` next to the log.
    pdf : bool
        Also write each figure as PDF.
    figures : bool
        Write the figures (PNG + CSV data); False writes only the report.
    phi_deg : float, optional
        Cone half-angle for eq. 21 (deg), 1e-6 to 10.

    The output directory is checked (made) before the log is analysed.

    Returns
    -------
    (RunReport, output directory, files written)
    """
    import json

    from cosim.analysis.rundata import load_run
    from cosim.jsonable import to_jsonable
    from cosim.outputs import output_dir
    from cosim.ranges import CONE_HALF_ANGLE
    path = Path(path)
    if phi_deg is not None:
        CONE_HALF_ANGLE.check(math.radians(phi_deg))
    out = Path(outdir) if outdir is not None else path.with_name(path.stem + "_analysis")
    # only for a log that is there: load_run refuses anything that is not a file (LogError, and no
    # directory is made), so past it the directory has been checked and made
    if path.is_file():
        out = output_dir(out)
    data = load_run(path)
    report = analyze_run(data, phi_deg=phi_deg)
    written: list[Path] = []
    figure_list = []
    if figures:
        from cosim.analysis import figures as fig
        for title, images, tables in fig.run_figures(report, data, out, pdf=pdf):
            written += images + tables
            figure_list.append((title, images[0].name, [t.name for t in tables]))
    (out / "report.json").write_text(json.dumps(to_jsonable(report.as_json()), indent=2, allow_nan=False) + "\n")
    (out / "report.md").write_text(report_markdown(report, figure_list))
    written += [out / "report.json", out / "report.md"]
    return report, out, written

"""The sweep report (sweep.md): prediction and simulation side by side.

For people: periods and latencies in ms, positions and errors in mm, times
in s, all labelled. The numbers come from the result table (SI units).

What the report calls agreement:

* stability: the model predicts the loop stable (spectral radius < 1) and
  the run converged (completed, final error within tolerance), or predicts it
  unstable and the run did not converge. A run predicted stable that completed
  but ended outside the tolerance while still settling is listed apart
  ("too short"), as is one predicted stable that diverged or faulted (large
  steps leave the region where the linear model holds);
* settling time: the measured time against the predicted one, as a ratio and
  as a difference (s), per combination of the swept keys that change the
  response (the figures' panels). The model sees its response only at the
  sample instants, so its settling time is a whole number of periods and the
  measured one may be up to one period shorter.
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

from cosim.kinematics import format_legs


def _fmt_value(key: str, value) -> str:
    if key == "legs":
        return format_legs(value)
    if key in ("controller_period", "latency", "plant_timestep"):
        return f"{1e3 * value:g} ms"
    if key == "latency_fraction":
        return f"{100 * value:g} %"
    if key in ("start", "goal"):
        return "(" + ", ".join(f"{1e3 * v:g}" for v in value) + ") mm"
    if key == "duration":
        return f"{value:g} s"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _s(x: float) -> str:
    return "∞" if x == math.inf else ("—" if not math.isfinite(x) else f"{x:.3f}")


def _mm(x: float) -> str:
    if x == math.inf:
        return "∞"
    if not math.isfinite(x):
        return "—"
    v = 1e3 * x
    return f"{v:.3g}" if abs(v) < 0.01 else f"{v:.2f}"


def _outcome(row) -> str:
    if row["converged"]:
        return "converged"
    if row["stop_reason"] == "completed":
        return "not converged"
    return row["stop_reason"].split(":", 1)[0]


def classify(row) -> str:
    """agree-stable, agree-unstable, too-short, stable-but-stopped, unstable-but-converged, not-run."""
    if row["stop_reason"].startswith("interrupted: not run"):
        return "not-run"
    if row["predicted_stable"]:
        if row["converged"]:
            return "agree-stable"
        if row["stop_reason"] == "completed" and math.isfinite(row["settling_time_s"]):
            return "too-short"
        if row["stop_reason"] == "completed":
            return "stable-not-settled"
        return "stable-but-stopped"
    return "unstable-but-converged" if row["converged"] else "agree-unstable"


_CLASSES = {
    "agree-stable": "predicted stable, converged",
    "agree-unstable": "predicted unstable, did not converge",
    "too-short": "predicted stable, settled to 2 % but not to the tolerance by the end (run too short)",
    "stable-not-settled": "predicted stable, completed without settling to 2 %",
    "stable-but-stopped": "predicted stable, but the run diverged or faulted",
    "unstable-but-converged": "predicted unstable, but converged",
    "not-run": "not run: the sweep was interrupted",
}


def settling_comparison(pairs) -> dict:
    """Measured against predicted settling time over the runs predicted stable that completed and settled.

    ``pairs``: (point, row) pairs. Returns n and the median / min / max of
    the ratio measured / predicted and of the difference measured - predicted (s).
    """
    ratio, diff = [], []
    for point, row in pairs:
        p, m = row["predicted_settling_time_s"], row["settling_time_s"]
        if row["predicted_stable"] and math.isfinite(p) and p > 0 and math.isfinite(m) and \
                row["stop_reason"] == "completed":
            ratio.append(m / p)
            diff.append(m - p)
    if not ratio:
        return {"n": 0}
    return {"n": len(ratio), "ratio_median": float(np.median(ratio)), "ratio_min": float(np.min(ratio)),
            "ratio_max": float(np.max(ratio)), "diff_median_s": float(np.median(diff)),
            "diff_min_s": float(np.min(diff)), "diff_max_s": float(np.max(diff))}


def _comparison_cells(cmp) -> list[str]:
    if not cmp["n"]:
        return ["0", "—", "—"]
    return [str(cmp["n"]), f"{cmp['ratio_median']:.3f} ({cmp['ratio_min']:.3f} to {cmp['ratio_max']:.3f})",
            f"{cmp['diff_median_s']:+.3f} ({cmp['diff_min_s']:+.3f} to {cmp['diff_max_s']:+.3f})"]


def _panel_rows(sweep, table) -> list[str]:
    """One line per combination of the structural swept keys (the figures' panels): agreement and settling."""
    from cosim.sweep.plots import _label, groups
    out = ["| runs of | runs | agree: stable | agree: unstable | disagree | settled (n) | "
           "settling sim / model, median (range) | sim - model (s), median (range) |",
           "|---|---:|---:|---:|---:|---:|---:|---:|"]
    panels = groups(sweep, table) if sweep.keys else {(): {None: list(zip(sweep.points, table))}}
    for panel, lines in panels.items():
        pairs = [m for members in lines.values() for m in members]
        kinds = [classify(r) for _, r in pairs]
        agree_s, agree_u = kinds.count("agree-stable"), kinds.count("agree-unstable")
        disagree = len(pairs) - agree_s - agree_u - kinds.count("not-run")
        title = ", ".join(_label(k, v) for k, v in panel) if panel else "all"
        out.append(f"| {title} | {len(pairs)} | {agree_s} | {agree_u} | {disagree} | "
                   + " | ".join(_comparison_cells(settling_comparison(pairs))) + " |")
    return out


def report_markdown(sweep, table, *, files=(), cluster=None, run_s=None, limits=(), plot_note=None) -> str:
    """sweep.md as text."""
    from cosim import __version__
    from cosim.models.servo import SERVO_TIME_CONSTANT_S
    from cosim.provenance import git_revision
    lines = [f"# Sweep {sweep.name}", ""]
    base = sweep.base
    shown = {"legs": format_legs(base.legs), "start": _fmt_value("start", base.start),
             "goal": _fmt_value("goal", base.goal), "lambda": f"{base.lam:g} 1/s",
             "controller_period": _fmt_value("controller_period", base.controller_period),
             "latency": _fmt_value("latency", base.latency), "plant_timestep": f"{1e3 * base.plant_timestep:g} ms",
             "duration": f"{base.duration:g} s", "tolerance": f"{1e3 * base.tolerance:g} mm",
             "noise": f"{base.noise_kind} {base.noise_angle_deg:g} deg"}
    swept = set(sweep.keys) | ({"latency"} if "latency_fraction" in sweep.keys else set())
    swept |= {"noise"} if any(k.startswith("noise.") for k in sweep.keys) else set()
    fixed = ", ".join(f"{k} {v}" for k, v in shown.items() if k not in swept)
    where = os.path.normpath(sweep.base_path) if sweep.base_path else base.name
    lines += [f"{len(sweep)} runs of the base scenario `{where}` ({fixed}); swept: "
              f"{', '.join(sweep.keys) or 'nothing'}.", ""]
    when = time.strftime("%Y-%m-%d %H:%M:%S")
    lines.append(f"cosim {__version__}, git {git_revision()}, {when}.")
    if cluster is not None:
        lines.append(f"Ran on {cluster.workers} Dask worker(s) ({cluster.kind} cluster {cluster.address}): "
                     f"start-up {cluster.startup_s:.1f} s, runs {run_s:.1f} s wall.")
    lines += ["", "The model (`cosim predict`, cosim.sweep.model) is the linear sampled loop: zero-order hold at "
              f"the period T, the latency L, a first-order velocity servo of time constant "
              f"{1e3 * SERVO_TIME_CONSTANT_S:g} ms. Settling time: the first time after which the position "
              "error stays within 2 % of the initial error (simulation: at the plant's rate; model: at the "
              "sample instants). Overshoot: the largest excursion past the goal along the initial error "
              "direction.", ""]
    if limits:
        lines += ["| lambda (1/s) | latency (% of T) | stability limit: T below (ms) | lambda T limit |",
                  "|---:|---:|---:|---:|"]
        for lim in limits:
            T = lim["stability_limit_period_s"]
            lines.append(f"| {lim['lambda']:g} | {100 * lim['latency_fraction']:g} | {1e3 * T:.1f} | "
                         f"{lim['lambda'] * T:.3f} |")
        lines.append("")

    counts: dict[str, list[int]] = {}
    for row in table:
        counts.setdefault(classify(row), []).append(row["point"])
    lines += ["## Agreement", "", "| outcome | runs | points |", "|---|---:|---|"]
    for key, text in _CLASSES.items():
        if key in counts:
            pts = counts[key]
            shown = ", ".join(str(p) for p in pts[:40]) + (" ..." if len(pts) > 40 else "")
            lines.append(f"| {text} | {len(pts)} | {shown} |")
    lines += ["", "By condition (settling time over the runs predicted stable that completed and settled to "
              "2 %; the model's settling time is a whole number of periods, the simulation's is not):", ""]
    lines += _panel_rows(sweep, table)
    lines.append("")
    if plot_note:
        lines += [f"No figures: {plot_note}.", ""]
    for f in files:
        if str(f).endswith(".png"):
            lines += [f"![{f.stem.replace('_', ' ')}]({f.name})", ""]

    shown_keys = list(sweep.keys) + (["latency"] if "latency_fraction" in sweep.keys else [])
    lines += ["## Runs", "",
              "Prediction (model) | simulation. Settling to 2 %; overshoot past the goal along the initial "
              "error direction; the full table (SI units) is `results.csv`.", ""]
    header = (["point"] + shown_keys
              + ["model: stable (radius)", "model: settling (s)", "sim: settling (s)", "model: overshoot (mm)",
                 "sim: overshoot (mm)", "sim: final error (mm)", "sim: peak qdot (rad/s)", "sim: outcome"])
    lines += ["| " + " | ".join(header) + " |", "|" + "---:|" * len(header)]
    for row in table:
        cells = [str(row["point"])] + [_fmt_value(k, row[k]) for k in shown_keys]
        cells += [f"{'yes' if row['predicted_stable'] else 'no'} ({row['predicted_spectral_radius']:.3f})",
                  _s(row["predicted_settling_time_s"]), _s(row["settling_time_s"]),
                  _mm(row["predicted_overshoot_m"]), _mm(row["overshoot_m"]), _mm(row["final_error_m"]),
                  _s(row["peak_qdot_rad_s"]) if math.isfinite(row["peak_qdot_rad_s"]) else "—", _outcome(row)]
        lines.append("| " + " | ".join(cells) + " |")
    stopped = [r for r in table if r["stop_reason"] != "completed"]
    if stopped:
        lines += ["", "Stop reasons of the runs that ended early:", ""]
        for r in stopped:
            lines.append(f"- point {r['point']}: {r['stop_reason']}")
    if sweep.source:
        lines += ["", "## The sweep file", "", "```toml", sweep.source.rstrip(), "```"]
    return "\n".join(lines) + "\n"

"""Figures of a sweep against the sample period, with the model's prediction drawn on them.

Two figures (matplotlib, Agg canvases, no pyplot state; the print style of
:mod:`cosim.analysis.figures`), each with one panel per combination of the
swept keys that change the response (legs, start, goal, lambda, trajectory,
plant parameters) and one colour per latency (``latency_fraction`` or
``latency``):

``settling_time.png``
    measured settling time (s, 2 % band) against the period (ms), markers
    joined by a solid line (the median where other keys, e.g. noise seeds,
    give several runs per period); the model's predicted settling time as a
    dashed line of the same colour on a dense period grid; the model's
    stability limit as a dotted vertical line of that colour (for a latency
    given as a fraction of the period, and for zero latency). Runs that did
    not settle are crosses at the top edge.
``final_error.png``
    final position error (mm) against the period, the tolerance as a grey
    line, the stability limits as above; crosses for runs that stopped
    early (diverged or faulted).

Their data: the result table itself, and ``prediction.csv`` (the dense
predicted curves: lambda, latency_fraction or latency, period, stable,
spectral radius, settling time) and ``stability_limits.csv``, beside them.
"""
from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from cosim.kinematics import format_legs

#: swept keys that change the response or the prediction: one panel per combination
PANEL_KEYS = ("legs", "start", "goal", "lambda", "trajectory", "trajectory_time", "plant_timestep")
_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
#: periods on the dense prediction curves
CURVE_POINTS = 160


def line_key(sweep) -> str | None:
    """The key that gives the lines their colour: latency_fraction, else latency, else none."""
    for key in ("latency_fraction", "latency"):
        if key in sweep.keys:
            return key
    return None


def panel_keys(sweep) -> list[str]:
    return [k for k in sweep.keys if k in PANEL_KEYS or k.startswith("plant.")]


def can_plot(sweep) -> str | None:
    """None when the sweep can be plotted, else why not."""
    if "controller_period" not in sweep.keys:
        return "controller_period is not swept (the figures are against the sample period)"
    if len({p.scenario.controller_period for p in sweep.points}) < 2:
        return "only one controller_period"
    return None


def _label(key: str, value) -> str:
    if key == "legs":
        return f"legs {format_legs(value)}"
    if key in ("start", "goal"):
        return f"{key} ({', '.join(f'{1e3 * v:.0f}' for v in value)}) mm"
    if key == "lambda":
        return f"lambda {value:g} 1/s"
    if key == "latency_fraction":
        return f"latency {100 * value:g} % of T"
    if key == "latency":
        return f"latency {1e3 * value:g} ms"
    return f"{key} {value}"


def _key(value):
    return tuple(value) if isinstance(value, list) else value


def groups(sweep, table):
    """{panel: {line: [(point, row), ...]}} in first-appearance order."""
    pkeys = panel_keys(sweep)
    lkey = line_key(sweep)
    out: dict = {}
    for point, row in zip(sweep.points, table):
        panel = tuple((k, _key(row[k])) for k in pkeys)
        line = _key(row[lkey]) if lkey else None
        out.setdefault(panel, {}).setdefault(line, []).append((point, row))
    return out


def _latency_spec(sweep, line, points):
    """(fraction or None, absolute latency or None) of a line, for its prediction curve."""
    lkey = line_key(sweep)
    if lkey == "latency_fraction":
        return float(line), None
    if lkey == "latency":
        return (0.0, None) if float(line) == 0 else (None, float(line))
    s = points[0].scenario
    return (0.0, None) if s.latency == 0 else (None, s.latency)


def prediction_curve(lam: float, periods: np.ndarray, fraction: float | None, latency: float | None,
                     band: float = 0.02) -> dict:
    """Predicted stability, spectral radius and settling time (s) on a grid of periods (s).

    The same closed loop and definitions as :func:`cosim.sweep.model.predict`
    (``closed_loop``, unit initial error, settling at the sample instants,
    horizon max(40 / lambda, 400 T)), iterated with numpy: predict's
    python-control simulation costs about 0.5 s at T = 1 ms, too slow for a
    dense curve. tests/sweep check the two agree.
    """
    from cosim.sweep.model import closed_loop, default_servo_time_constant
    tau = default_servo_time_constant()
    T = np.asarray(periods, dtype=float)
    stable, radius, settle = [], [], []
    for t in T:
        L = fraction * t if fraction is not None else latency
        if not L < t:
            stable.append(False)
            radius.append(math.nan)
            settle.append(math.inf)
            continue
        A = np.asarray(closed_loop(lam, float(t), float(L), tau).A)
        r = float(np.max(np.abs(np.linalg.eigvals(A))))
        stable.append(r < 1.0)
        radius.append(r)
        settle.append(_settling(A, float(t), lam, band) if r < 1.0 else math.inf)
    return {"period_s": T, "stable": np.array(stable), "spectral_radius": np.array(radius),
            "settling_time_s": np.array(settle)}


def _settling(A: np.ndarray, T: float, lam: float, band: float) -> float:
    """First sample time from which |z| stays within band, from x0 = (1, 0, ...), as predict() does."""
    n = int(np.ceil(max(40.0 / lam, 400 * T) / T)) + 1
    x = np.zeros(len(A))
    x[0] = 1.0
    z = np.empty(n)
    for k in range(n):
        z[k] = x[0]
        x = A @ x
    outside = np.flatnonzero(np.abs(z) > band)
    if not len(outside):
        return 0.0
    return float((outside[-1] + 1) * T) if outside[-1] + 1 < n else math.inf


def stability_limit_for(lam: float, fraction: float | None) -> float | None:
    """The model's largest stable period (s) at a latency fraction; None for a fixed nonzero latency."""
    if fraction is None:
        return None
    from cosim.sweep.model import stability_limit
    return stability_limit(lam, fraction)


def plot_sweep(sweep, table, outdir: Path) -> list[Path]:
    """Write the figures and their prediction data into ``outdir``; returns the files written."""
    import matplotlib
    from cosim.analysis.figures import _RC, DPI, WIDTH_IN
    outdir = Path(outdir)
    why = can_plot(sweep)
    if why is not None:
        return []
    grouped = groups(sweep, table)
    periods = sorted({p.scenario.controller_period for p in sweep.points})
    dense = np.geomspace(periods[0], periods[-1] * 1.15, CURVE_POINTS)
    limits = {}
    for panel, lines in grouped.items():
        for line, members in lines.items():
            lam = float(members[0][0].scenario.lam)
            fraction, latency = _latency_spec(sweep, line, [m[0] for m in members])
            key = (lam, fraction, latency)
            if key not in limits:
                limits[key] = (stability_limit_for(lam, fraction), prediction_curve(lam, dense, fraction, latency))
    files = [_write_prediction_csv(outdir / "prediction.csv", limits),
             _write_limits_csv(outdir / "stability_limits.csv", limits)]
    with matplotlib.rc_context(_RC):
        for name, what in (("settling_time", "settling"), ("final_error", "error")):
            fig = _panels_figure(len(grouped), WIDTH_IN)
            axes = fig.axes
            for ax, (panel, lines) in zip(axes, grouped.items()):
                _draw_panel(ax, sweep, panel, lines, limits, what)
            _legend(fig, axes[0], what)
            path = outdir / f"{name}.png"
            fig.savefig(path, dpi=DPI)
            files.append(path)
    return files


def _panels_figure(n: int, width_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    ncols = 1 if n == 1 else 2
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(width_in, 0.4 + 2.6 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.remove()
    return fig


def _draw_panel(ax, sweep, panel, lines, limits, what):
    lkey = line_key(sweep)
    tops = []
    for colour_index, (line, members) in enumerate(lines.items()):
        colour = _COLOURS[colour_index % len(_COLOURS)]
        lam = float(members[0][0].scenario.lam)
        fraction, latency = _latency_spec(sweep, line, [m[0] for m in members])
        limit, curve = limits[(lam, fraction, latency)]
        label = _label(lkey, line) if lkey else "simulation"
        by_period = defaultdict(list)
        for point, row in members:
            by_period[point.scenario.controller_period].append(row)
        xs, ys = [], []
        for T in sorted(by_period):
            rows = by_period[T]
            if what == "settling":
                values = [r["settling_time_s"] for r in rows]
            else:
                values = [1e3 * r["final_error_m"] for r in rows]
            good = [v for v in values if math.isfinite(v)]
            for r, v in zip(rows, values):
                stopped = r["stop_reason"] != "completed"
                if what == "settling" and not math.isfinite(v):
                    tops.append((1e3 * T, colour, colour_index))
                elif math.isfinite(v):
                    ax.plot([1e3 * T], [max(v, 1e-9)], linestyle="none", color=colour,
                            marker="x" if stopped else "o", markersize=5 if stopped else 4,
                            markerfacecolor=colour if r["converged"] else "white")
            if good:
                xs.append(1e3 * T)
                ys.append(float(np.median(good)))
        ax.plot(xs, ys, color=colour, linewidth=1.2, label=label)
        if what == "settling":
            ok = curve["stable"] & np.isfinite(curve["settling_time_s"])
            ax.plot(1e3 * curve["period_s"][ok], curve["settling_time_s"][ok], color=colour, linestyle="--",
                    linewidth=1.0)
        if limit is not None:
            ax.axvline(1e3 * limit, color=colour, linestyle=":", linewidth=1.1)
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(_plain_label))  # 1, 10, 100 rather than 10^0, 10^1, 10^2
    ax.set_xlabel("sample period T (ms)")
    if what == "settling":
        ax.set_ylabel("settling time to 2 % (s)")
        ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(FuncFormatter(_plain_label))
        ax.yaxis.set_minor_formatter(NullFormatter())
        # the predicted curve grows without bound at the limit: keep the axis to the runs' scale
        finite = [v for m in lines.values() for _, r in m
                  for v in (r["settling_time_s"], r["predicted_settling_time_s"]) if math.isfinite(v) and v > 0]
        if finite:
            ax.set_ylim(min(finite) / 1.5, max(finite) * 2.0)
        if tops:
            ymax = ax.get_ylim()[1]
            for x, colour, k in tops:     # staggered by colour, so that coincident crosses stay visible
                ax.plot([x], [ymax * 0.87 ** k], marker="x", color=colour, markersize=5, clip_on=False,
                        linestyle="none")
            ax.set_ylim(top=ymax)
    else:
        ax.set_ylabel("final position error (mm)")
        tolerances = {p.scenario.tolerance for m in lines.values() for p, _ in m}
        for tol in sorted(tolerances):
            ax.axhline(1e3 * tol, color="0.5", linewidth=0.9, linestyle="-.")
    title = ", ".join(_label(k, v) for k, v in panel) if panel else sweep.name
    ax.set_title(title)


def _plain_label(value, _pos=None) -> str:
    return f"{value:g}"


def _legend(fig, ax, what):
    from matplotlib.lines import Line2D
    handles, labels = ax.get_legend_handles_labels()
    extra = [Line2D([], [], color="0.3", linestyle=":", label="model: stability limit")]
    if what == "settling":
        extra.insert(0, Line2D([], [], color="0.3", linestyle="--", label="model: predicted settling time"))
        extra.append(Line2D([], [], color="0.3", marker="x", linestyle="none", label="did not settle (at top)"))
    else:
        extra.append(Line2D([], [], color="0.5", linestyle="-.", label="tolerance"))
        extra.append(Line2D([], [], color="0.3", marker="o", markerfacecolor="white", linestyle="none",
                            label="completed, not converged"))
        extra.append(Line2D([], [], color="0.3", marker="x", linestyle="none", label="stopped (diverged/fault)"))
    fig.legend(handles=handles + extra, loc="outside lower center", ncols=3, frameon=False)


def _write_prediction_csv(path: Path, limits) -> Path:
    lines = ["# model predictions on a dense period grid (cosim.sweep.model.predict, plant servo time constant)",
             "lambda,latency_fraction,latency,controller_period,predicted_stable,predicted_spectral_radius,"
             "predicted_settling_time_s"]
    for (lam, fraction, latency), (_, curve) in limits.items():
        for i, T in enumerate(curve["period_s"]):
            lines.append(",".join([repr(lam), "" if fraction is None else repr(fraction),
                                   repr(fraction * T if fraction is not None else latency), repr(float(T)),
                                   "true" if curve["stable"][i] else "false", repr(float(curve["spectral_radius"][i])),
                                   repr(float(curve["settling_time_s"][i]))]))
    path.write_text("\n".join(lines) + "\n")
    return path


def _write_limits_csv(path: Path, limits) -> Path:
    lines = ["lambda,latency_fraction,latency,stability_limit_period_s"]
    for (lam, fraction, latency), (limit, _) in limits.items():
        lines.append(",".join([repr(lam), "" if fraction is None else repr(fraction),
                               "" if latency is None else repr(latency), "" if limit is None else repr(limit)]))
    path.write_text("\n".join(lines) + "\n")
    return path


def stability_limits(sweep) -> list[dict]:
    """The model's stability limit per (lambda, latency fraction) of the sweep's lines."""
    seen, out = set(), []
    for point in sweep.points:
        s = point.scenario
        lkey = line_key(sweep)
        if lkey == "latency_fraction":
            fraction = float(point.values["latency_fraction"])
        elif s.latency == 0:
            fraction = 0.0
        else:
            continue
        key = (float(s.lam), fraction)
        if key not in seen:
            seen.add(key)
            out.append({"lambda": key[0], "latency_fraction": fraction,
                        "stability_limit_period_s": stability_limit_for(*key)})
    return out

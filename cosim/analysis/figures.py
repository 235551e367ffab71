"""Figures of a run and of accuracy maps (matplotlib, Agg, no pyplot state).

Every figure is drawn on its own :class:`matplotlib.figure.Figure` with an
Agg canvas, so this module never touches pyplot's global backend. Sizes and
fonts are for print: 6.5 in wide (a page column pair), 9 pt text, PNG at
200 dpi (PDF optional). Each leg keeps one colour and one line style in
every figure (readable in grey print too). Each figure's data are written
beside it as CSV in SI units; long series are thinned to at most
``MAX_POINTS`` samples (a fixed stride, noted in the CSV header) for both the
plot and the CSV; the full-rate signals stay in the log.
"""
from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from cosim.kinematics import DEFAULT_GEOMETRY, format_legs

#: most samples drawn (and written) per series
MAX_POINTS = 20_000
DPI = 200
WIDTH_IN = 6.5
_LEG_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd")
_LEG_STYLES = ("-", "--", "-.", ":")
_RC = {"font.size": 9, "axes.labelsize": 9, "axes.titlesize": 9, "legend.fontsize": 8, "xtick.labelsize": 8,
       "ytick.labelsize": 8, "lines.linewidth": 1.2, "axes.grid": True, "grid.alpha": 0.3,
       "legend.framealpha": 0.9}


def _styled(draw):
    """Run a drawing function with the print style (matplotlib reads rcParams as artists are made)."""
    @functools.wraps(draw)
    def wrapper(*args, **kw):
        import matplotlib
        with matplotlib.rc_context(_RC):
            return draw(*args, **kw)
    return wrapper


def _figure(height_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(WIDTH_IN, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, stem: Path, pdf: bool) -> list[Path]:
    out = [stem.with_suffix(".png")]
    fig.savefig(out[0], dpi=DPI)
    if pdf:
        out.append(stem.with_suffix(".pdf"))
        fig.savefig(out[1])
    return out


def thin(n: int, max_points: int = MAX_POINTS) -> tuple[np.ndarray, int]:
    """Indices of every k-th of n samples (k the smallest stride giving <= max_points), always the last."""
    stride = max(1, math.ceil(n / max_points))
    idx = np.arange(0, n, stride)
    if n and idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx, stride


def write_csv(path: Path, columns: list[tuple[str, np.ndarray]], comment: str = "") -> Path:
    """Columns of equal length to CSV: ``# comment`` lines (commas made semicolons), a header row, the data."""
    data = np.column_stack([np.asarray(c, dtype=float) for _, c in columns])
    header = "".join(f"# {line.replace(',', ';')}\n" for line in comment.splitlines())
    header += ",".join(name for name, _ in columns)
    np.savetxt(path, data, delimiter=",", fmt="%.10g", header=header, comments="")
    return path


def _leg_line(ax, t, y, leg: int, observed: bool, label_extra: str = ""):
    ax.plot(t, y, color=_LEG_COLOURS[leg - 1], linestyle=_LEG_STYLES[leg - 1],
            linewidth=1.6 if observed else 1.0,
            label=f"leg {leg}" + (" (observed)" if observed else "") + label_extra)


def _log_floor(ax, values):
    v = np.asarray(values)
    v = v[np.isfinite(v) & (v > 0)]
    if len(v):
        top = v.max()
        ax.set_ylim(max(v.min(), top * 1e-10) * 0.5, top * 2.0)


def _run_title(report) -> str:
    cut = " (truncated log)" if report.truncated else ""
    return f"{Path(report.log).name}: legs {format_legs(report.legs)}{cut}"


# -- a run ------------------------------------------------------------------------------------------
@_styled
def leg_errors_figure(report, outdir: Path, pdf: bool = False):
    """Fig. 5: |e_i| = |u_i x u_di| of all four legs vs time, linear and log scales."""
    s = report.series
    if "leg_errors" not in s:
        return None
    idx, stride = thin(len(s["t_legs"]))
    t, e = s["t_legs"][idx], s["leg_errors"][idx]
    fig = _figure(4.6)
    top, bottom = fig.subplots(2, 1, sharex=True)
    for leg in range(1, 5):
        for ax in (top, bottom):
            _leg_line(ax, t, e[:, leg - 1], leg, leg in report.legs)
    bottom.set_yscale("log")
    _log_floor(bottom, e)
    top.set_ylabel("|e_i| = |u_i × u_di|  (–)")
    bottom.set_ylabel("|e_i|  (–, log scale)")
    bottom.set_xlabel("time t (s)")
    top.set_title(f"Leg direction errors (paper fig. 5) — {_run_title(report)}")
    top.legend(loc="upper right", ncol=2)
    stem = outdir / "leg_errors"
    images = _save(fig, stem, pdf)
    csv = write_csv(stem.with_suffix(".csv"), [("t_s", t)] + [(f"e_norm_{i}", e[:, i - 1]) for i in range(1, 5)],
                    comment=f"|e_i| = |u_i x u_di| (eq. 15), measured u, all legs; observed legs "
                            f"{format_legs(report.legs)}; every {stride} sample(s) of the controller period")
    return "Leg direction errors |e_i| (fig. 5)", images, [csv]


@_styled
def trajectory_figure(report, data, outdir: Path, pdf: bool = False):
    """Fig. 6: the platform's path in 3D with start, goal, final position and the hidden robot's solutions,
    and a side view near the goal."""
    P = data.plant["P"]
    idx, stride = thin(len(P))
    path, t = P[idx], data.plant.t[idx]
    goal, start, final = report.goal, report.start, report.final_position
    modes = [m.position for m in report.modes]
    mm = 1e3
    fig = _figure(3.9)
    grid = fig.add_gridspec(1, 2, width_ratios=(1.25, 1.0), wspace=0.12)   # room for the 3D z label
    ax3 = fig.add_subplot(grid[0], projection="3d")
    ax2 = fig.add_subplot(grid[1])
    ax3.plot(*(path * mm).T, color="0.3", linewidth=1.0, label="platform path")
    points = [("start", start, "o", "#2ca02c"), ("desired (goal)", goal, "*", "#1f77b4"),
              ("final", final, "X", "#d62728")]
    for label, X, marker, colour in points:
        ax3.scatter(*(X * mm), marker=marker, s=60 if marker == "*" else 36, color=colour, label=label,
                    depthshade=False)
    for k, X in enumerate(modes):
        ax3.scatter(*(X * mm), marker="^", s=50, facecolors="none", edgecolors="k", depthshade=False,
                    label="hidden-robot solutions (#k)" if k == 0 else None)
    # solutions closer than a few percent of the drawing share one label (at the goal of Sim. 1, {1,2}
    # the two are 2 mm apart on a 400 mm path: their labels were drawn on top of each other)
    span = max(np.ptp(np.vstack([path, start, goal, final] + [np.atleast_2d(X) for X in modes]), axis=0).max(),
               1e-3)
    for group in _close_groups(modes, 0.04 * span):
        X = np.mean([modes[k] for k in group], axis=0)
        ax3.text(*(X * mm), "  " + ", ".join(f"#{k + 1}" for k in group), fontsize=7)
    ax3.set_xlabel("x (mm)")
    ax3.set_ylabel("y (mm)")
    ax3.set_zlabel("z (mm)", labelpad=8)          # clear of the tick labels
    from matplotlib.ticker import MaxNLocator
    for axis in (ax3.xaxis, ax3.yaxis, ax3.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax3.tick_params(axis="z", pad=6)
    ax3.set_box_aspect(None, zoom=0.8)            # room for the axis labels
    ax3.set_title("(a) path in the base frame")
    ax3.legend(loc="upper left", fontsize=7)

    # side view near the goal: horizontal offset along the start's direction, and height
    d = start[:2] - goal[:2]
    d = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0.0])

    def side(X):
        X = np.atleast_2d(X) - goal
        return np.stack([X[:, :2] @ d, X[:, 2]], axis=-1) * mm
    near = [np.linalg.norm(final - goal)] + [np.linalg.norm(X - goal) for X in modes
                                             if np.linalg.norm(X - goal) < 0.02]
    half = 1.6 * max(max(near), 5e-4) * mm
    ax2.plot(*side(path).T, color="0.3", linewidth=1.0)
    for label, X, marker, colour in points[1:]:
        ax2.scatter(*side(X).T, marker=marker, s=60 if marker == "*" else 36, color=colour, zorder=3)
    for k, X in enumerate(modes):
        xy = side(X)[0]
        ax2.scatter(*xy, marker="^", s=70, facecolors="none", edgecolors="k", zorder=4)
        if abs(xy[0]) < half and abs(xy[1]) < half:
            ax2.annotate(f"#{k + 1}", xy, xytext=(6, 4), textcoords="offset points", fontsize=8)
    ax2.set_xlim(-half, half)
    ax2.set_ylim(-half, half)
    ax2.set_aspect("equal")
    ax2.set_xlabel("horizontal offset towards the start (mm)")
    ax2.set_ylabel("height above the goal (mm)")
    ax2.yaxis.set_label_position("right")          # clear of the 3D panel's z label
    ax2.yaxis.tick_right()
    ax2.set_title("(b) side view near the goal")
    fig.suptitle(f"Platform trajectory (paper fig. 6) — {_run_title(report)}", fontsize=9)
    stem = outdir / "trajectory"
    images = _save(fig, stem, pdf)
    csv = write_csv(stem.with_suffix(".csv"), [("t_s", t), ("x_m", path[:, 0]), ("y_m", path[:, 1]),
                                               ("z_m", path[:, 2])],
                    comment=f"platform position P (plant), every {stride} plant sample(s)")
    labelled = [("start", start), ("goal", goal), ("final", final)]
    labelled += [(f"mode_{k + 1}", X) for k, X in enumerate(modes)]
    pts = stem.with_name("trajectory_points.csv")
    pts.write_text("# start; goal; final position; the hidden robot's solutions at the final reference\n"
                   "label,x_m,y_m,z_m\n" + "".join(f"{name},{X[0]:.10g},{X[1]:.10g},{X[2]:.10g}\n"
                                                    for name, X in labelled))
    return "Platform trajectory (fig. 6)", images, [csv, pts]


def _close_groups(points, within: float) -> list[list[int]]:
    """Indices of points grouped with every point within ``within`` of one already in the group."""
    groups: list[list[int]] = []
    for k, X in enumerate(points):
        near = [g for g in groups if any(np.linalg.norm(np.asarray(points[j]) - X) <= within for j in g)]
        merged = [k] + [j for g in near for j in g]
        groups = [g for g in groups if g not in near] + [sorted(merged)]
    return sorted(groups)


@_styled
def position_error_figure(report, outdir: Path, pdf: bool = False):
    """Fig. 7: |P - goal| in mm vs time, linear and log, with the tolerance and the time to converge."""
    s = report.series
    idx, stride = thin(len(s["t_plant"]))
    t, err = s["t_plant"][idx], s["position_error"][idx]
    track = s.get("tracking_error")
    moving = track is not None and not np.allclose(track, s["position_error"], rtol=0, atol=1e-12)
    fig = _figure(4.6)
    top, bottom = fig.subplots(2, 1, sharex=True)
    for ax in (top, bottom):
        ax.plot(t, err * 1e3, color="k", label="|P − goal|")
        if moving:
            ax.plot(t, track[idx] * 1e3, color="#1f77b4", linestyle="--", label="|P − P_d(t)| (to the reference)")
        ax.axhline(report.tolerance_m * 1e3, color="#d62728", linestyle=":", label="tolerance")
        if report.time_to_converge_s is not None:
            ax.axvline(report.time_to_converge_s, color="#2ca02c", linestyle="-.", linewidth=1.0,
                       label=f"converged at {report.time_to_converge_s:.3f} s")
    bottom.set_yscale("log")
    _log_floor(bottom, np.append(err * 1e3, report.tolerance_m * 1e3))
    top.set_ylabel("position error (mm)")
    bottom.set_ylabel("position error (mm, log scale)")
    bottom.set_xlabel("time t (s)")
    top.set_title(f"Platform position error (paper fig. 7) — {_run_title(report)}")
    top.legend(loc="upper right")
    stem = outdir / "position_error"
    images = _save(fig, stem, pdf)
    cols = [("t_s", t), ("error_to_goal_m", err)]
    if track is not None:
        cols.append(("error_to_reference_m", track[idx]))
    csv = write_csv(stem.with_suffix(".csv"), cols, comment=f"every {stride} plant sample(s)")
    return "Platform position error (fig. 7)", images, [csv]


@_styled
def actuators_figure(report, data, outdir: Path, pdf: bool = False):
    """Actuator angles q_i (deg), commanded rates qdot_cmd_i (deg/s) and drive torques (N m) vs time."""
    plant, ctrl = data.plant, data.controller
    idx, stride = thin(len(plant))
    t, q, tau = plant.t[idx], plant["q"][idx], plant["tau"][idx]
    has_cmd = ctrl is not None and len(ctrl)
    fig = _figure(6.0)
    axes = fig.subplots(3, 1, sharex=True)
    for leg in range(1, 5):
        obs = leg in report.legs
        _leg_line(axes[0], t, np.degrees(q[:, leg - 1]), leg, obs)
        _leg_line(axes[2], t, tau[:, leg - 1], leg, obs)
    tables = []
    if has_cmd:
        cidx, cstride = thin(len(ctrl))
        tc, cmd = ctrl.t[cidx], ctrl["qdot_cmd"][cidx]
        for leg in range(1, 5):
            _leg_line(axes[1], tc, np.degrees(cmd[:, leg - 1]), leg, leg in report.legs)
    axes[0].set_ylabel("angle q_i (deg)")
    axes[1].set_ylabel("command q̇_cmd,i (deg/s)")
    axes[2].set_xlabel("time t (s)")
    fig.suptitle(f"Actuators — {_run_title(report)}", fontsize=9)
    # one legend for the three panels, below them: inside a panel it hid two of the curves
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=4)
    clip = clipped_limits(tau)
    if clip is None:
        axes[2].set_ylabel("drive torque τ_i (N m)")
    else:
        # a start-up spike (150 N m against a few N m of gravity load) flattened every other curve
        axes[2].set_ylim(*clip)
        axes[2].set_ylabel("drive torque τ_i (N m, clipped)")
        k, leg = np.unravel_index(np.argmax(np.abs(tau)), tau.shape)
        axes[2].set_title(f"scale clipped to the central 99 % of the samples; peak {tau[k, leg]:.0f} N m (leg {leg + 1}) at "
                          f"t = {t[k]:.3f} s, beyond the scale", fontsize=8, loc="left")
    stem = outdir / "actuators"
    images = _save(fig, stem, pdf)
    tables.append(write_csv(stem.with_name("actuators_plant.csv"),
                            [("t_s", t)] + [(f"q_{i}_rad", q[:, i - 1]) for i in range(1, 5)]
                            + [(f"tau_{i}_Nm", tau[:, i - 1]) for i in range(1, 5)],
                            comment=f"plant: angles and drive torques, every {stride} plant sample(s)"))
    if has_cmd:
        tables.append(write_csv(stem.with_name("actuators_commands.csv"),
                                [("t_s", tc)] + [(f"qdot_cmd_{i}_rad_s", cmd[:, i - 1]) for i in range(1, 5)],
                                comment=f"controller: commanded rates, every {cstride} controller sample(s)"))
    return "Actuator angles, commands and torques", images, tables


def clipped_limits(values: np.ndarray, keep: float = 0.99, spread: float = 3.0) -> tuple[float, float] | None:
    """y limits for a series whose few extreme samples would flatten the rest, or None.

    The limits hold the central ``keep`` fraction of the samples with a 30 % margin; they are
    returned only when the whole range is more than ``spread`` times theirs (a spike, not a
    smooth transient). ``values``: any shape, NaN ignored.
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return None
    lo, hi = np.quantile(v, [(1 - keep) / 2, (1 + keep) / 2])
    pad = 0.3 * max(hi - lo, 1e-9 + 1e-3 * max(abs(lo), abs(hi)))
    lo, hi = float(lo - pad), float(hi + pad)
    if v.max() - v.min() <= spread * (hi - lo):
        return None
    return lo, hi


def run_figures(report, data, outdir, pdf: bool = False) -> list[tuple[str, list[Path], list[Path]]]:
    """Every figure of a run into ``outdir``: [(title, image files, CSV files)]."""
    outdir = Path(outdir)
    made = [leg_errors_figure(report, outdir, pdf), trajectory_figure(report, data, outdir, pdf),
            position_error_figure(report, outdir, pdf), actuators_figure(report, data, outdir, pdf)]
    return [m for m in made if m is not None]


# -- accuracy maps ----------------------------------------------------------------------------------
#: the colour scale spans at most this ratio; larger errors (near singularities) saturate
MAX_DECADES = 3


def map_norm(values_m: np.ndarray):
    """The log colour scale (mm) for accuracy maps: from the smallest error up to at most
    10**MAX_DECADES times it; returns (LogNorm, extend) for the colour bar."""
    from matplotlib.colors import LogNorm
    v = values_m[np.isfinite(values_m) & (values_m > 0)] * 1e3
    if not len(v):
        return LogNorm(1e-3, 1.0), "neither"
    lo, hi = float(v.min()), float(v.max())
    cap = lo * 10 ** MAX_DECADES
    if hi <= lo * 1.01:
        hi = lo * 1.01
    return LogNorm(lo, min(hi, cap)), ("max" if hi > cap else "neither")


def _plain_log_ticks(bar):
    """Colour-bar labels as plain numbers (0.2, 0.5, 1, 2) rather than 2 x 10^-1; minor ticks
    labelled only when the scale spans less than a decade and a half (else they crowd)."""
    from matplotlib.ticker import FuncFormatter, NullFormatter
    fmt = FuncFormatter(lambda v, _: f"{v:g}")
    bar.ax.yaxis.set_major_formatter(fmt)
    narrow = bar.norm.vmax / bar.norm.vmin < 30
    bar.ax.yaxis.set_minor_formatter(fmt if narrow else NullFormatter())


def _map_panel(ax, amap, k, norm, geometry):
    import matplotlib
    X, Y = np.meshgrid(amap.x * 1e3, amap.y * 1e3)
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.85", over="#ffff99")
    img = ax.pcolormesh(X, Y, np.ma.masked_invalid(amap.max_error_m[k] * 1e3), norm=norm, cmap=cmap,
                        shading="nearest", rasterized=True)
    if amap.visible is not None:                 # reachable but not seen by the camera: pink
        unseen = np.where(amap.reachable & ~amap.visible[k], 1.0, np.nan)
        ax.pcolormesh(X, Y, np.ma.masked_invalid(unseen), cmap=matplotlib.colors.ListedColormap(["#f4a6a6"]),
                      shading="nearest", rasterized=True)
    for leg in range(1, 5):           # where each leg's motor is, to orient the reader
        A = geometry.A[leg - 1] * 1e3
        observed = leg in amap.leg_sets[k]
        ax.plot(*A[:2], marker="s", markersize=4, color="k" if observed else "0.5",
                markerfacecolor="k" if observed else "none")
        ax.annotate(str(leg), A[:2], xytext=(3, 3), textcoords="offset points", fontsize=7,
                    color="k" if observed else "0.4")
    ax.set_aspect("equal")
    ax.grid(False)
    return img


@_styled
def accuracy_map_figure(amap, stem, pdf: bool = False, geometry=DEFAULT_GEOMETRY,
                        linear_max_m: float | None = None) -> list[Path]:
    """Heat map(s) of the worst position error (mm), one colour scale shared by all panels.

    The scale is logarithmic (up to MAX_DECADES decades from the smallest error)
    unless ``linear_max_m`` is given: then linear from 0 to that value, which shows
    variations inside the workspace that a log scale flattens. One set: one
    panel; two or three: one row; more: small multiples on a 3 x 4 grid. Grey:
    unreachable; pale yellow: beyond the top of the scale. Squares: the motor
    positions A_i (filled: observed legs).
    """
    from matplotlib.colors import Normalize
    stem = Path(stem)
    n = len(amap.leg_sets)
    if linear_max_m is not None:
        finite = amap.max_error_m[np.isfinite(amap.max_error_m)]
        norm = Normalize(0.0, linear_max_m * 1e3)
        extend = "max" if finite.size and finite.max() > linear_max_m else "neither"
        scale = "linear"
    else:
        norm, extend = map_norm(amap.max_error_m)
        scale = "log scale"
    title = f"Maximal position error of eq. 21 at z = {amap.z * 1e3:.0f} mm, cone {math.degrees(amap.phi_rad):g} deg"
    grey = "grey: unreachable"
    if amap.camera is not None:
        cams = amap.camera["cameras"]
        w, h = cams[0]["intrinsics"]["resolution_px"]
        title = (f"Maximal position error of eq. 21 at z = {amap.z * 1e3:.0f} mm with {len(cams)} camera(s), "
                 f"{w}x{h} px, {amap.camera['sigma_px']:g} px noise, {amap.camera['k_sigma']:g}-sigma")
        grey += "; pink: an observed leg unseen"
    label = f"max. position error (mm, {scale})"
    if n == 1:
        fig = _figure(5.4)
        ax = fig.subplots()
        img = _map_panel(ax, amap, 0, norm, geometry)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_title(f"{title}\nobserved legs {format_legs(amap.leg_sets[0])}; squares: motors A_i (filled: observed); "
                     f"{grey}", fontsize=8)
        bar = fig.colorbar(img, ax=ax, extend=extend, label=label)
    else:
        rows, cols = (1, n) if n <= 3 else (math.ceil(n / 4), 4)
        fig = _figure(3.9 if n <= 3 else 1.5 * rows + 0.5)
        axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True)).ravel()
        small = n > 3
        for k in range(n):
            img = _map_panel(axes[k], amap, k, norm, geometry)
            axes[k].set_title(f"legs {format_legs(amap.leg_sets[k])}", fontsize=8 if small else 9)
            axes[k].tick_params(labelsize=6 if small else 7)
        for ax in axes[n:]:
            ax.set_visible(False)
        for ax in axes[::cols]:
            ax.set_ylabel("y (mm)", fontsize=7 if small else 8)
        for c in range(cols):                      # the lowest panel of each column
            bottom = max(k for k in range(c, n, cols))
            axes[bottom].set_xlabel("x (mm)", fontsize=7 if small else 8)
            axes[bottom].xaxis.set_tick_params(labelbottom=True)
        bar = fig.colorbar(img, ax=list(axes[:n]), extend=extend, shrink=0.9, label=label)
        fig.suptitle(f"{title}\nsquares: motors A_i (filled: observed legs); {grey}", fontsize=9)
    if linear_max_m is None:
        _plain_log_ticks(bar)
    return _save(fig, stem, pdf)


@_styled
def camera_study_figure(study, stem, pdf: bool = False) -> list[Path]:
    """The camera study (cosim.analysis.camera_study) in six panels.

    Every value is the worst direction standard deviation (deg, largest axis of the first-order error
    ellipse) over all four legs and the study poses; grey or missing: some leg unseen at some pose.
    """
    import matplotlib
    from matplotlib.colors import LogNorm
    from cosim.analysis.camera_study import LEG_SETS, PAPER_PHI_RAD
    key = format_legs(LEG_SETS[-1])
    paper = math.degrees(PAPER_PHI_RAD)

    def worst(r):
        return r.worst_std_deg[key] if r.visible_all[key] else math.nan

    fig = _figure(8.2)
    axes = fig.subplots(3, 2)
    # (a) one camera over azimuth and height
    ax = axes[0, 0]
    singles = study.by_sweep("single")
    az = sorted({r.azimuths_deg[0] for r in singles})
    el = sorted({r.height_m for r in singles})
    grid = np.full((len(el), len(az)), np.nan)
    for r in singles:
        grid[el.index(r.height_m), az.index(r.azimuths_deg[0])] = worst(r)
    finite = grid[np.isfinite(grid)]
    norm = LogNorm(finite.min(), finite.max()) if finite.size else LogNorm(1e-3, 1)
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")
    img = ax.pcolormesh(az, [1e3 * z for z in el], np.ma.masked_invalid(grid), norm=norm, cmap=cmap,
                        shading="nearest")
    for t in DEFAULT_GEOMETRY.theta:
        ax.axvline(math.degrees(t) % 360, color="w", lw=0.8, ls=":")
    ax.set_xlabel("azimuth (deg; dotted: legs)")
    ax.set_ylabel("camera height (mm)")
    ax.set_title("(a) one camera, radius 1.5 m", fontsize=8)
    fig.colorbar(img, ax=ax, label="worst dir. std (deg)")
    # (b) pairs over their separation, best first azimuth, per height
    ax = axes[0, 1]
    pairs = study.by_sweep("pair")
    for k, e in enumerate(sorted({r.height_m for r in pairs})):
        seps = sorted({r.azimuths_deg[1] - r.azimuths_deg[0] for r in pairs})
        best = [np.nanmin([worst(r) for r in pairs if r.height_m == e
                           and r.azimuths_deg[1] - r.azimuths_deg[0] == s] + [np.nan]) for s in seps]
        ax.plot(seps, best, marker="o", ms=3, color=_LEG_COLOURS[k % 4], ls=_LEG_STYLES[k % 4],
                label=f"height {1e3 * e:g} mm")
    ax.set_yscale("log")
    ax.axhline(paper, color="k", lw=0.8, ls="--", label="0.01 deg (paper's cone)")
    ax.set_xlabel("azimuth separation (deg)")
    ax.set_ylabel("worst dir. std (deg)")
    ax.set_title("(b) two cameras, best first azimuth", fontsize=8)
    ax.legend(fontsize=6)
    # (c) the best pair's radius
    ax = axes[1, 0]
    dist = study.by_sweep("radius")
    ax.plot([r.radius_m for r in dist], [worst(r) for r in dist], marker="o", ms=3)
    ax.axhline(paper, color="k", lw=0.8, ls="--")
    ax.set_yscale("log")
    ax.set_xlabel("post radius (m)")
    ax.set_ylabel("worst dir. std (deg)")
    ax.set_title("(c) best pair, radius (lens refitted)", fontsize=8)
    # (d) number of cameras on the best pair's ring
    ax = axes[1, 1]
    count = study.by_sweep("count")
    ax.plot([r.n_cameras for r in count], [worst(r) for r in count], marker="o", ms=3)
    ax.axhline(paper, color="k", lw=0.8, ls="--")
    ax.set_yscale("log")
    ax.set_xticks([1, 2, 3, 4])
    ax.set_xlabel("cameras")
    ax.set_ylabel("worst dir. std (deg)")
    ax.set_title("(d) number of cameras", fontsize=8)
    # (e) resolution
    ax = axes[2, 0]
    res = study.by_sweep("resolution")
    for k, n in enumerate(sorted({r.n_cameras for r in res})):
        rows = [r for r in res if r.n_cameras == n]
        ax.plot([r.resolution_px[0] for r in rows], [worst(r) for r in rows], marker="o", ms=3,
                color=_LEG_COLOURS[k], ls=_LEG_STYLES[k], label=f"best {n}-camera rig")
    ax.axhline(paper, color="k", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_yscale("log")
    widths = sorted({r.resolution_px[0] for r in res})
    ax.set_xticks(widths, [str(w) for w in widths])
    ax.minorticks_off()
    ax.set_xlabel("image width (px; 4:3, same field of view)")
    ax.set_ylabel("worst dir. std (deg)")
    ax.set_title("(e) resolution", fontsize=8)
    ax.legend(fontsize=6)
    # (f) pixel noise at the recommended rig
    ax = axes[2, 1]
    noise = study.by_sweep("noise")
    ax.plot([r.sigma_px for r in noise], [worst(r) for r in noise], marker="o", ms=3,
            label="worst std, study poses")
    # RMS angle = equivalent cone / sqrt(2) (the largest over the legs, at the Simulation 2 goal)
    ax.plot([r.sigma_px for r in noise], [r.goal_cone_deg[key] / math.sqrt(2) for r in noise], marker="s", ms=3,
            ls="--", color=_LEG_COLOURS[1], label="RMS at the goal, first order")
    mc = study.monte_carlo
    if mc:
        ax.plot([study.edge.sigma_px], [max(mc["rms_angle_deg"])], marker="x", ls="none", color="k",
                label=f"RMS at the goal, Monte Carlo ({mc['draws']})")
    ax.axhline(paper, color="k", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("edge noise (px)")
    ax.set_ylabel("worst dir. std (deg)")
    r = study.recommended
    ax.set_title(f"(f) noise, recommended ({r.resolution_px[0]}x{r.resolution_px[1]})", fontsize=8)
    ax.legend(fontsize=6)
    fig.suptitle("Camera study: worst leg-direction error over the study poses (first order)", fontsize=9)
    stem = Path(stem)
    files = _save(fig, stem, pdf)
    return files

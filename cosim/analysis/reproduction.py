"""The paper's section V, reproduced: runs, analyses, and a table paper against project.

``reproduce(outdir)`` runs the shipped scenarios of Simulations 1 and 2 (and
Simulation 2 with ten times the noise), analyses their logs, draws figure 4
for legs {1,2} and {1,3}, and writes ``reproduction.md`` and
``reproduction.json``: every number the paper reports beside the project's,
with the reason where they differ.

Two things the paper leaves open are measured rather than assumed:

* its "random noise of 0.01 deg" could be new at every sample (white) or a
  fixed error of each camera measurement (a bias). Both are run: white noise
  is averaged away by the loop (its bandwidth lambda is far below the 1 kHz
  sampling), a bias is not, and only the bias reproduces the paper's
  ordering and size. The bias runs use several seeds and are compared with
  the eq. 21 bound, the largest error any bias inside the cone can cause;
* figure 4's axes are not given; the maps cover the whole reachable plane,
  and the statistics are given inside radius 0.6 m too, away from the reach
  boundary where every observed leg becomes singular (Type 1).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from cosim.kinematics import (DEFAULT_GEOMETRY, hidden_forward_kinematics, leg_directions, max_position_error,
                              sigma_min)

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "scenarios"
#: the paper's own figures (section V), the only numbers of the report that are typed in
PAPER = {
    "sim1_goal": (0.0, -0.25, -0.7),
    "sim1_legs12_final": (0.0, -0.25, -0.958),
    "sim2_goal": (0.0, -0.3, -0.85),
    "sim2_final_error_m": {"12": 1.6e-3, "13": 0.22e-3, "1234": 0.15e-3},
    "fig4_z": -0.85,
}
#: radius (m) inside which figure 4's statistics are also given, away from the reach boundary
FIG4_INNER_RADIUS_M = 0.6
#: the paper's figure counts as the eq. 21 bound when within this fraction of it
SAME_AS_BOUND = 0.05
RUNS = ["sim1_legs13", "sim1_legs12", "sim2_legs12", "sim2_legs13", "sim2_legs1234", "sim2_legs1234_noise10"]


def _mm(x) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{1e3 * x:.3f}"


def _point_mm(P) -> str:
    return "(" + ", ".join(f"{round(1e3 * v, 1) + 0.0:.1f}" for v in P) + ") mm"


def kinematic_facts(geometry=DEFAULT_GEOMETRY) -> dict:
    """The figures the report's reasons quote, computed from the geometry (SI units, JSON values).

    ``sim1_legs12``: at the paper's Simulation 1 goal with legs {1,2}, the
    hidden robot's solutions (m), the other one's distance from the goal (m)
    and height difference (m, negative below), the hidden arm angle at the
    goal (rad; the {1,2} Type 2 singularity has both arms horizontal, angle 0)
    and the smallest singular value of M^T there (1/m).
    ``legs12_type2_lowest_z_m``: the lowest platform height with both arms of
    legs 1 and 2 horizontal (their motor axes at z = 0, the rods at most
    vertical): -l2.
    """
    goal = np.asarray(PAPER["sim1_goal"])
    sol = hidden_forward_kinematics(leg_directions(goal, geometry=geometry), (1, 2), geometry)
    here = int(np.argmin(np.linalg.norm(sol.points - goal, axis=-1)))
    others = [k for k in range(len(sol.points)) if k != here]
    other = sol.points[others[0]] if others else np.full(3, np.nan)
    return {"sim1_legs12": {"modes_m": sol.points.tolist(), "other_mode_m": other.tolist(),
                            "other_distance_m": float(np.linalg.norm(other - goal)),
                            "other_dz_m": float(other[2] - goal[2]),
                            "goal_hidden_angle_rad": float(np.max(np.abs(sol.angles[here]))),
                            "goal_sigma_min_per_m": float(sigma_min(goal, (1, 2), geometry))},
            "legs12_type2_lowest_z_m": -float(geometry.l2)}


def reproduce(outdir, *, seeds: int = 12, bias_duration_s: float = 3.0, figures: bool = True,
              progress=None) -> dict:
    """Run and analyse the paper's simulations; write the report into ``outdir``.

    Parameters
    ----------
    outdir : path-like
    seeds : int
        Runs with a constant (bias) measurement error per leg set of Simulation 2 (1 to 1000).
    bias_duration_s : float
        Duration of each bias run (s); the loop settles in about 1 s.
    progress : callable(str), optional
        Told what is running.

    Returns
    -------
    dict, the content of reproduction.json (SI units).
    """
    from cosim import scenario, simulation
    from cosim.analysis.maps import accuracy_map
    from cosim.analysis.report import analyze_log

    from cosim.errors import InputError
    from cosim.outputs import output_dir
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= 1000:
        raise InputError(f"seeds must be a whole number of runs from 1 to 1000, got {seeds!r}")
    out = output_dir(outdir)
    output_dir(out / "logs")
    say = progress or (lambda text: None)
    runs = {}
    for name in RUNS:
        say(f"running {name}")
        s = scenario.load(SCENARIO_DIR / f"{name}.toml")
        summary = simulation.run(s, output=out / "logs" / f"{name}.mcap", quiet=True)
        report, _, _ = analyze_log(summary.log, out / name, figures=figures)
        runs[name] = {"summary": summary.as_json(), "report": report.as_json()}

    bias = {}
    for legs in ("12", "13", "1234"):
        base = scenario.load(SCENARIO_DIR / f"sim2_legs{legs}.toml", [f"duration={bias_duration_s}"])
        errors = []
        for seed in range(seeds):
            say(f"sim2 legs {legs}: constant error, seed {seed}")
            s = base.with_values(**{"noise.kind": "constant", "noise.seed": seed})
            errors.append(simulation.run(s, record=False, quiet=True).final_error_m)
        bound = float(max_position_error(PAPER["sim2_goal"], base.legs, math.radians(base.noise_angle_deg)))
        bias[legs] = {"final_error_m": errors, "median_m": float(np.median(errors)), "max_m": float(np.max(errors)),
                      "eq21_bound_m": bound}

    say(f"figure 4: accuracy maps at z = {PAPER['fig4_z']} m")
    amap = accuracy_map([(1, 2), (1, 3)], z=PAPER["fig4_z"], phi_rad=math.radians(0.01), grid=201)
    fig4 = {}
    X, Y = np.meshgrid(amap.x, amap.y)
    inner = np.hypot(X, Y) <= FIG4_INNER_RADIUS_M
    for k, legs in enumerate(amap.leg_sets):
        values = amap.max_error_m[k]
        ok = np.isfinite(values)
        fig4["".join(map(str, legs))] = {
            "min_m": float(np.nanmin(values)), "max_m": float(np.nanmax(values)),
            "inner_min_m": float(np.nanmin(values[ok & inner])), "inner_max_m": float(np.nanmax(values[ok & inner]))}
    if figures:
        from cosim.analysis.figures import accuracy_map_figure
        # linear up to 1 mm: the variation inside the workspace is what figure 4 is about
        accuracy_map_figure(amap, out / "figure4", linear_max_m=1e-3)
        np.savez_compressed(out / "figure4.npz", x=amap.x, y=amap.y, max_error_m=amap.max_error_m,
                            legs=np.array([list(map(int, ls)) + [0] * (4 - len(ls)) for ls in amap.leg_sets]))

    sim2 = scenario.load(SCENARIO_DIR / "sim2_legs13.toml")
    result = {"runs": runs, "sim2_bias": bias, "figure4": fig4, "kinematics": kinematic_facts(),
              "sim2_loop": {"lambda_per_s": sim2.lam, "period_s": sim2.controller_period,
                            "noise_angle_deg": sim2.noise_angle_deg},
              "paper": PAPER}
    result["table"] = comparison_table(result)
    (out / "reproduction.json").write_text(json.dumps(_jsonable(result), indent=1) + "\n")
    (out / "reproduction.md").write_text(markdown(result))
    return result


def _jsonable(obj):
    from cosim.jsonable import to_jsonable
    return to_jsonable(obj)


def comparison_table(r: dict) -> list[dict]:
    """Rows (what, paper, project, agrees, reason) from a result of :func:`reproduce`.

    Every figure of the project column and of the reasons comes from ``r``:
    the runs' reports, the bias runs, figure 4's statistics, the scenario's
    loop and :func:`kinematic_facts`; the paper's figures come from PAPER.
    """
    runs, bias, fig4, kin, loop = r["runs"], r["sim2_bias"], r["figure4"], r["kinematics"], r["sim2_loop"]
    rows = []
    s13 = runs["sim1_legs13"]["report"]
    rows.append({"what": "Sim. 1, legs {1,3}: platform reaches the goal",
                 "paper": "yes, all leg errors go to 0",
                 "project": f"yes: final error {_mm(s13['final_error_m'])} mm, converged at "
                            f"{s13['time_to_converge_s']:.2f} s, in the desired mode: {s13['in_desired_mode']}",
                 "agrees": bool(s13["in_desired_mode"] and s13["final_error_m"] < 1e-4), "reason": ""})
    s12 = runs["sim1_legs12"]["report"]
    final12 = np.array(s12["final_position"])
    rows.append({"what": "Sim. 1, legs {1,2}: observed errors go to 0 but the platform stops elsewhere",
                 "paper": "yes, in the other assembly mode of the hidden robot",
                 "project": f"yes: stops at {_point_mm(final12)}, {_mm(s12['final_error_m'])} mm from the goal, on "
                            f"hidden-robot solution #{(s12['final_mode_index'] or 0) + 1} "
                            f"(in desired mode: {s12['in_desired_mode']})",
                 "agrees": s12["in_desired_mode"] is False, "reason": ""})
    m12 = kin["sim1_legs12"]
    z_other = m12["other_mode_m"][2]
    paper_z = PAPER["sim1_legs12_final"][2]
    side = "below" if m12["other_dz_m"] < 0 else "above"
    rows.append({"what": "Sim. 1, legs {1,2}: where the other assembly mode is",
                 "paper": f"z = {paper_z:g} m",
                 "project": f"z = {z_other:.5f} m ({1e3 * m12['other_distance_m']:.2f} mm {side} the goal)",
                 "agrees": bool(abs(z_other - paper_z) < 1e-3),
                 "reason": f"the stated geometry puts the goal {math.degrees(m12['goal_hidden_angle_rad']):.2f} deg "
                           "from the {1,2} Type 2 singularity (both arms almost horizontal, smallest singular value "
                           f"of M^T {m12['goal_sigma_min_per_m']:.2g} 1/m), so the second solution is the mirror of "
                           f"the goal about the circles' centre height, {1e3 * m12['other_distance_m']:.2f} mm away; "
                           f"a second mode at z = {paper_z:g} m needs a different geometry (e.g. of the ADAMS "
                           "mock-up). The geometry is not tuned to meet the paper's figure (conventions)."})
    for legs, label in (("12", "{1,2}"), ("13", "{1,3}"), ("1234", "all four")):
        rep = runs[f"sim2_legs{legs}"]["report"]
        b = bias[legs]
        paper = PAPER["sim2_final_error_m"][legs]
        rows.append({"what": f"Sim. 2, legs {label}: final error with {loop['noise_angle_deg']:g} deg noise",
                     "paper": f"{_mm(paper)} mm",
                     "project": f"white noise: {_mm(rep['final_error_m'])} mm; constant error (bias), {len(b['final_error_m'])} "
                                f"seeds: median {_mm(b['median_m'])}, max {_mm(b['max_m'])} mm; eq. 21 bound "
                                f"{_mm(b['eq21_bound_m'])} mm",
                     # consistent when an error inside the cone can cause the paper's figure
                     "agrees": bool(paper <= b["eq21_bound_m"] * 1.02),
                     "reason": _sim2_reason(legs, rep, b, paper, loop, bias)})
    noisy = runs["sim2_legs1234_noise10"]["report"]
    rows.append({"what": "Sim. 2, all four legs, noise x 10: still converges", "paper": "yes",
                 "project": f"yes: final error {_mm(noisy['final_error_m'])} mm (white noise, "
                            f"{10 * loop['noise_angle_deg']:g} deg)",
                 "agrees": bool(noisy["final_error_m"] < 5e-3), "reason": ""})
    f12, f13 = fig4["12"], fig4["13"]
    z4, lowest = PAPER["fig4_z"], kin["legs12_type2_lowest_z_m"]
    r12, r13 = f12["inner_max_m"] / f12["inner_min_m"], f13["inner_max_m"] / f13["inner_min_m"]
    inner = f"r = {FIG4_INNER_RADIUS_M:g} m"
    if z4 < lowest:
        locus = (f"the {{1,2}} Type 2 locus (both arms horizontal) does not cross z = {z4:g} m with the stated "
                 f"geometry (both arms horizontal puts the platform at z >= {lowest:.3f} m), so {{1,2}} varies by a "
                 f"factor {r12:.1f} inside {inner} but has no peak in this plane")
    else:
        locus = (f"the {{1,2}} Type 2 locus (both arms horizontal) can cross z = {z4:g} m (both arms horizontal "
                 f"allows z down to {lowest:.3f} m); {{1,2}} varies by a factor {r12:.1f} inside {inner}")
    rows.append({"what": f"Fig. 4, z = {z4:g} m: {{1,2}} varies quickly, {{1,3}} smoothly",
                 "paper": "{1,2} steep near a singularity; {1,3} smooth",
                 "project": f"inside {inner}: {{1,2}} {_mm(f12['inner_min_m'])} to {_mm(f12['inner_max_m'])} mm, "
                            f"{{1,3}} {_mm(f13['inner_min_m'])} to {_mm(f13['inner_max_m'])} mm; over the whole "
                            f"reachable plane {{1,3}} reaches {_mm(f13['max_m'])} mm at the reach boundary",
                 "agrees": r12 > r13,
                 "reason": f"{locus}; {{1,3}} varies by a factor {r13:.1f} inside {inner} and grows only at the edge "
                           f"of the workspace (to {_mm(f13['max_m'])} mm), where leg 1 or 3 reaches a Type 1 "
                           "configuration (any set observing that leg does)."})
    return rows


def _sim2_reason(legs: str, rep: dict, b: dict, paper: float, loop: dict, bias: dict) -> str:
    ratio_max = b["max_m"] / b["eq21_bound_m"]
    below = (f"which the bias runs stay below (their largest is {100 * ratio_max:.0f} % of it)" if ratio_max <= 1
             else f"which a bias run exceeds ({100 * ratio_max:.0f} % of it: the loop is not linear that far)")
    base = (f"white noise per sample is averaged by the loop (bandwidth lambda = {loop['lambda_per_s']:g} 1/s "
            f"against {1 / loop['period_s']:g} Hz sampling), leaving {_mm(rep['final_error_m'])} mm; a constant "
            f"error inside the {loop['noise_angle_deg']:g} deg cone is not averaged, and its worst case is the "
            f"eq. 21 bound, {below}. ")
    ratio = paper / b["eq21_bound_m"]
    paper_mm = f"{1e3 * paper:g} mm"
    if abs(ratio - 1) <= SAME_AS_BOUND:
        return base + (f"The paper's {paper_mm} is the eq. 21 bound ({_mm(b['eq21_bound_m'])} mm), which a bias in "
                       "the worst direction reaches and white noise cannot: the paper's noise behaved like a bias.")
    if ratio < 1:
        text = (f"The paper's {paper_mm} is below the bound ({100 * ratio:.0f} % of it), as a typical bias is")
        if legs == "1234" and b["median_m"] < bias["13"]["median_m"]:
            text += "; observing all four legs also lowers the median error below that of {1,3}"
        return base + text + "."
    text = (f"The paper's {paper_mm} is {ratio:.1f} times the eq. 21 bound of the stated geometry: no error inside "
            "the cone causes it here")
    if legs == "12":
        text += "; near the {1,2} singularity the error depends strongly on the geometry, as for the Sim. 1 mode above"
    return base + text + "."


#: the figures the report shows: (caption, path relative to the output folder)
FIGURES = [
    ("Simulation 1, legs {1,3}: leg error norms (paper fig. 5b)", "sim1_legs13/leg_errors.png"),
    ("Simulation 1, legs {1,2}: leg error norms (paper fig. 5a): both observed errors go to zero",
     "sim1_legs12/leg_errors.png"),
    ("Simulation 1, legs {1,2}: the trajectory ends on the other hidden-robot solution (paper fig. 6)",
     "sim1_legs12/trajectory.png"),
    ("Simulation 1, legs {1,3}: trajectory", "sim1_legs13/trajectory.png"),
    ("Simulation 2, legs {1,2}: position error (paper fig. 7a)", "sim2_legs12/position_error.png"),
    ("Simulation 2, legs {1,3}: position error (paper fig. 7a)", "sim2_legs13/position_error.png"),
    ("Simulation 2, all four legs, noise x 10 (paper fig. 7b)", "sim2_legs1234_noise10/position_error.png"),
    ("Figure 4: eq. 21 at z = -0.85 m, legs {1,2} and {1,3}, linear scale to 1 mm", "figure4.png"),
]


def markdown(r: dict, figure_prefix: str = "", origin: str = "") -> str:
    """The report as Markdown; ``figure_prefix`` is prepended to the figure paths."""
    lines = ["# Reproduction of the paper's section V", "",
             f"Generated by `cosim paper` (cosim/analysis/reproduction.py) from the shipped scenarios{origin}. "
             "Every number below comes from a co-simulation log or from the kinematics; none is typed in but "
             "the paper's own.", "",
             "| quantity | paper | project | agrees | why it differs |", "|---|---|---|---|---|"]
    for row in r["table"]:
        lines.append(f"| {row['what']} | {row['paper']} | {row['project']} | "
                     f"{'yes' if row['agrees'] else 'no'} | {row['reason']} |")
    lines += ["", "## Runs", "", "| scenario | final position | final error (mm) | converged | stop reason | log |",
              "|---|---|---|---|---|---|"]
    for name, run in r["runs"].items():
        s = run["summary"]
        lines.append(f"| {name} | {_point_mm(s['final_position'])} | {_mm(s['final_error_m'])} | {s['converged']} | "
                     f"{s['stop_reason']} | `{Path(s['log']).name}` |")
    lines += ["", "## Simulation 2 with a constant measurement error", "",
              "| legs | eq. 21 bound (mm) | median (mm) | max (mm) | every run (mm) |", "|---|---|---|---|---|"]
    for legs, b in r["sim2_bias"].items():
        every = ", ".join(f"{1e3 * e:.3f}" for e in b["final_error_m"])
        lines.append(f"| {{{','.join(legs)}}} | {_mm(b['eq21_bound_m'])} | {_mm(b['median_m'])} | {_mm(b['max_m'])} | "
                     f"{every} |")
    lines += ["", "## Figures", "",
              "Each run's folder holds figures 5-7 with their data (CSV); `figure4.png` the accuracy maps, "
              "`figure4.npz` their data.", ""]
    for caption, path in FIGURES:
        lines += [f"{caption}:", "", f"![{caption}]({figure_prefix}{path})", ""]
    return "\n".join(lines)

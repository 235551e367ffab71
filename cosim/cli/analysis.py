"""Verbs on logs, leg sets and cameras: analyze, accuracy-map, select-legs, camera-study (cosim.analysis does the work)."""
from __future__ import annotations

import math
from pathlib import Path

from cosim.cli._common import (add_camera, add_json, camera_from_args, finite_float, legs_type, mm, positive_float,
                               print_json, table, whole_type)
from cosim.errors import InputError, LogError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "analyze", help="report and figures of one run from its MCAP log",
        description="Analyse a run's log: final position and error, time to converge, the hidden robot's "
                    "solutions at the desired leg directions and the one the platform ended in, the closest "
                    "approach to Type 1 and Type 2 singularities, the eq. 21 accuracy at the final position; "
                    "figures (PNG, optionally PDF) with their data as CSV, report.md and report.json. "
                    "Exit status 2 when the file is not a readable quattro-cosim log.")
    p.add_argument("log", help="the run's MCAP log, e.g. logs/sim1_legs12.mcap")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="output directory (default: <log stem>_analysis next to the log)")
    p.add_argument("--pdf", action="store_true", help="also write each figure as PDF")
    p.add_argument("--no-figures", action="store_true", help="write only report.md and report.json")
    p.add_argument("--phi-deg", type=positive_float,
                   help="cone half-angle for eq. 21 (deg, 1e-6 to 10; default: the scenario's noise angle, else 0.01)")
    add_json(p)
    p.set_defaults(handler=_analyze)

    p = subparsers.add_parser(
        "accuracy-map", help="heat map of the eq. 21 worst position error over a horizontal plane (fig. 4)",
        description="Worst platform position error of eq. 21 over the plane z = Z, for direction errors inside a "
                    "cone of half-angle phi, as a PNG heat map in mm (log colour scale, unreachable points grey) "
                    "with the data as NPZ and CSV. JSON: max_error_m[iy][ix], rows indexed by y, columns by x, "
                    "null where unreachable. With a camera (--camera or --camera-at) the direction errors are the "
                    "camera's k-sigma ellipsoids for its pixel noise, and points where it does not see every "
                    "observed leg are null too (pink in the figure); the grid then defaults to 61 points.")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--legs", type=legs_type, help="observed legs, e.g. 1,2")
    which.add_argument("--all", action="store_true", help="all 11 leg sets side by side (shared colour scale)")
    p.add_argument("--z", type=finite_float, default=-0.85,
                   help="height of the plane (m, from -1.189 up to 0, below the base; default -0.85, the paper's)")
    p.add_argument("--phi-deg", type=positive_float, default=0.01, help="cone half-angle (deg, 1e-6 to 10; default 0.01)")
    p.add_argument("--grid", type=_grid_type, help="points along each axis (default 201; 61 with a camera)")
    p.add_argument("--extent", type=positive_float,
                   help="half-width of the square about the z axis (m, at most 1.501; default: the reachable part "
                        "of the plane)")
    p.add_argument("-o", "--output", metavar="DIR", default=".", help="output directory (default: .)")
    p.add_argument("--pdf", action="store_true", help="also write the figure as PDF")
    add_camera(p)
    add_json(p)
    p.set_defaults(handler=_accuracy_map)

    p = subparsers.add_parser(
        "select-legs", help="choose the legs to observe for a displacement (section IV-B)",
        description="For all 11 leg sets: the hidden robot's solutions at start and goal, the mode indicator "
                    "and sigma_min along the straight path, the ideal kinematic closed loop (decisive: does it "
                    "reach the goal or another solution?), then the kept sets ranked by the eq. 21 accuracy at "
                    "the goal; with --simulate, the best set is co-simulated (then the next, until one "
                    "converges). With a camera (--camera or --camera-at) a set must also keep every observed leg in "
                    "view along the ideal loop, and the kept sets are ranked by eq. 21 with the camera at the goal. "
                    "Exit status 0 when a set is retained, 1 when none is.")
    p.add_argument("--start", nargs=3, type=finite_float, required=True, metavar=("X", "Y", "Z"),
                   help="start position (m)")
    p.add_argument("--goal", nargs=3, type=finite_float, required=True, metavar=("X", "Y", "Z"),
                   help="goal position (m)")
    p.add_argument("--phi-deg", type=positive_float, default=0.01,
                   help="cone half-angle of the direction errors for eq. 21 (deg, 1e-6 to 10; default 0.01)")
    p.add_argument("--trajectory", choices=("step", "line"), default="step", help="reference (default step)")
    p.add_argument("--trajectory-time", type=positive_float, default=2.0,
                   help="duration of the line reference (s; default 2; lambda x time at most 200)")
    p.add_argument("--lambda", dest="lam", type=positive_float, default=5.0,
                   help="gain (1/s, 0.001 to 10000; default 5)")
    p.add_argument("--sets", nargs="+", type=legs_type, metavar="LEGS",
                   help="candidate leg sets, e.g. --sets 1,2 1,3 (default: all 11)")
    p.add_argument("--simulate", action="store_true",
                   help="step 4: co-simulate the best set (MuJoCo plant + controller FMU) and go down the ranking "
                        "until one converges")
    p.add_argument("--duration", type=positive_float, default=4.0,
                   help="simulated time with --simulate (s, at most 600; default 4)")
    p.add_argument("--tolerance", type=positive_float, default=1e-4,
                   help="final error that counts as converged with --simulate (m, at most 1; default 1e-4)")
    add_camera(p)
    add_json(p)
    p.set_defaults(handler=_select_legs)
    register_camera_study(subparsers)


def register_camera_study(subparsers) -> None:
    p = subparsers.add_parser(
        "camera-study", help="leg-direction error against camera placement, resolution and pixel noise",
        description="From the kinematics alone (no co-simulation): the first-order error of the leg directions "
                    "measured by cameras, over the paths of the paper's Simulations 1 and 2 and the plane "
                    "z = -0.85 m, for one camera over azimuth and height, pairs over azimuth, separation and height, "
                    "the pair's radius, the number of cameras, resolution and pixel noise; for legs {1,2}, {1,3} and "
                    "all four: visibility, worst and median direction error, the equivalent cone at the "
                    "Simulation 2 goal beside the paper's 0.01 deg, and eq. 21 with the camera. Writes "
                    "camera_study.csv, camera_study.md and camera_study.png, and prints the recommended rig "
                    "(the project's default, docs/camera.md). Takes about two minutes (--quick: about 15 s).")
    p.add_argument("-o", "--output", metavar="DIR", default="camera_study", help="output directory (default: camera_study)")
    p.add_argument("--quick", action="store_true", help="coarse sweeps, no Monte Carlo check (for a first look)")
    p.add_argument("--pixel-noise-px", type=positive_float, default=0.5,
                   help="edge-point noise of the sweeps, per coordinate (px; default 0.5)")
    p.add_argument("--monte-carlo", type=int, default=100, metavar="N",
                   help="draws of the full pipeline checking the first order at the recommended rig (default 100)")
    p.add_argument("--pdf", action="store_true", help="also write the figure as PDF")
    p.add_argument("--runs", action="store_true",
                   help="also co-simulate Simulation 2 with the camera FMU: the final error against edge noise, the "
                        "cameras' distance, calibration errors and frame rate for {1,2}, {1,3} and all legs, beside "
                        "eq. 21 at the equivalent cone (camera_runs.csv, .md, .png; 24 runs of 10 s, about a minute)")
    p.add_argument("--image-check", action="store_true",
                   help="also measure the directions from MuJoCo renders (the image-based mode) at poses of "
                        "Simulation 2 and compare them with the geometric model, and run Simulation 2 ({1,3}, 20 frames "
                        "a second, 5 s) with it and with the geometric FMU (a few minutes; needs MUJOCO_GL=egl or "
                        "osmesa)")
    p.add_argument("--only-runs", action="store_true", help="skip the placement study (with --runs, --image-check)")
    add_json(p)
    p.set_defaults(handler=_camera_study)


def _camera_runs(args) -> dict:
    """The co-simulations and the image-based check of camera-study --runs / --image-check."""
    import sys

    from cosim.analysis import camera_runs as cr
    if args.image_check:
        from cosim.camera.images import require_headless
        require_headless()
    say = None if args.json else (lambda text: print(text, file=sys.stderr, flush=True))
    rows = cr.camera_runs(quick=args.quick, progress=say) if args.runs else []
    check = cr.image_check(progress=say) if args.image_check else None
    if args.image_check:
        rows += cr.image_run(duration_s=2.0 if args.quick else 5.0, progress=say)
    files = []
    if rows:
        files = cr.write(rows, args.output, check, pdf=args.pdf)
    return {"rows": rows, "check": check, "files": files}


def _camera_study(args) -> int:
    from cosim.analysis.camera_study import camera_study, write_study
    from cosim.kinematics.camera import EdgeModel
    if args.monte_carlo < 0:
        raise InputError(f"--monte-carlo must be a whole number >= 0, got {args.monte_carlo}")
    if args.only_runs and not (args.runs or args.image_check):
        raise InputError("--only-runs needs --runs or --image-check")
    from cosim.outputs import output_dir
    output_dir(args.output)      # before minutes of work, not after
    extra = _camera_runs(args) if (args.runs or args.image_check) else None
    if extra is not None and args.only_runs:
        from dataclasses import asdict
        if args.json:
            print_json({"runs": [asdict(r) for r in extra["rows"]],
                        "image_check": asdict(extra["check"]) if extra["check"] else None,
                        "files": [str(f) for f in extra["files"]]})
        else:
            _print_runs(extra)
        return 0
    study = camera_study(quick=args.quick, edge=EdgeModel(sigma_px=args.pixel_noise_px),
                         monte_carlo_draws=0 if args.quick else args.monte_carlo)
    files = write_study(study, args.output, pdf=args.pdf)
    r = study.recommended
    if args.json:
        print_json({"recommended": r.row(), "reason": study.reason, "monte_carlo": study.monte_carlo,
                    "rigs": [x.row() for x in study.results], "files": [str(f) for f in files]})
        return 0
    print(f"recommended: {r.n_cameras} camera(s) at azimuths {', '.join(f'{a:g}' for a in r.azimuths_deg)} deg, "
          f"height {1e3 * r.height_m:.0f} mm, radius {1e3 * r.radius_m:.0f} mm, "
          f"{r.resolution_px[0]}x{r.resolution_px[1]} px")
    print(f"  because: {study.reason}")
    rows = []
    for legs in ("{1,2}", "{1,3}", "{1,2,3,4}"):
        rows.append([legs, f"{r.worst_std_deg[legs]:.4g}", f"{r.goal_cone_deg[legs]:.4g}", "0.01",
                     f"{r.goal_eq21_mm[legs]:.4g}", f"{r.goal_eq21_equivalent_mm[legs]:.4g}"])
    print(table(rows, ["legs", "worst dir. std (deg)", "equiv. cone at goal (deg)", "paper (deg)",
                       "eq.21 camera (mm)", "eq.21 equiv. cone (mm)"]))
    print("wrote " + ", ".join(str(f) for f in files))
    if extra is not None:
        _print_runs(extra)
    return 0


def _print_runs(extra) -> None:
    rows = []
    for r in extra["rows"]:
        rows.append([r.group, r.legs, f"{r.pixel_noise_px:g}", f"{r.distance_m:g}", f"{r.frame_rate_hz:g}",
                     f"{1e3 * r.latency_s:g}", "yes" if r.converged else "no", f"{1e3 * r.rms_error_m:.4f}",
                     f"{1e3 * r.predicted_rms_error_m:.4f}", f"{1e3 * r.eq21_cone_m:.4f}"])
    if rows:
        print(table(rows, ["group", "legs", "noise (px)", "posts (m)", "frames (Hz)", "latency (ms)", "converged",
                           "RMS error (mm)", "predicted (mm)", "eq.21 at phi_eq (mm)"]))
    c = extra["check"]
    if c is not None:
        import numpy as np
        err = np.degrees(np.array(c.angle_error_rad))
        print(f"image-based directions at {len(c.poses_m)} poses: median angle to the truth "
              + ", ".join(f"leg {leg} {np.median(err[:, n]):.5f} deg" for n, leg in enumerate(c.legs))
              + f"; edge scatter {c.edge_rms_px:.3f} px")
    print("wrote " + ", ".join(str(f) for f in extra["files"]))


def _grid_type(text: str) -> int:
    from cosim.analysis.maps import MAX_GRID          # at parse time: the verbs' registration stays light
    return whole_type(2, MAX_GRID)(text)


def _point(P) -> str:
    return "(" + ", ".join(mm(c) for c in P) + ") mm"


# -- analyze ----------------------------------------------------------------------------------------
def _analyze(args) -> int:
    from cosim.analysis.report import analyze_log
    try:
        report, out, files = analyze_log(args.log, args.output, pdf=args.pdf, figures=not args.no_figures,
                                         phi_deg=args.phi_deg)
    except LogError as exc:        # a file that is not a readable log is bad input
        raise InputError(str(exc)) from None
    if args.json:
        print_json({**report.as_json(), "output_dir": str(out), "files": [str(f) for f in files]})
        return 0
    r = report
    if r.truncated:
        print(f"TRUNCATED LOG: {'; '.join(r.problems)}")
    if r.damaged_at is not None:
        from cosim.recording.recover import recover_command
        print(f"Foxglove cannot open the damaged file; to write a valid copy with every complete message: "
              f"{recover_command(r.log)}")
    print(f"run             {Path(r.log).name}: legs {','.join(map(str, r.legs))}, stop reason: "
          f"{r.stop_reason or 'unknown (no result record)'}")
    print(f"final position  {_point(r.final_position)} at t = {r.final_time_s:.3f} s")
    print(f"goal            {_point(r.goal)}")
    conv = (f"converged at t = {r.time_to_converge_s:.4f} s" if r.time_to_converge_s is not None
            else "not converged")
    print(f"final error     {mm(r.final_error_m)} mm (tolerance {mm(r.tolerance_m)} mm): {conv}")
    if r.modes:
        rows = [[str(k + 1), *(mm(c) for c in m.position), mm(math.dist(m.position, r.final_position)),
                 ", ".join(t for t, on in (("desired", k == r.desired_mode_index),
                                           ("final", k == r.final_mode_index)) if on)]
                for k, m in enumerate(r.modes)]
        print(f"hidden robot of legs {','.join(map(str, r.legs))} at the desired leg directions:")
        print(table(rows, ["#", "x (mm)", "y (mm)", "z (mm)", "from final (mm)", ""]))
        print(f"ended in the desired assembly mode: {'yes' if r.in_desired_mode else 'NO'}")
    sg = r.singularities
    print(f"closest to Type 1: |u.v_perp| = {sg.type1.value:.4g} (leg {sg.type1.leg}) at t = {sg.type1.t_s:.4f} s; "
          f"Type 2: sine = {sg.type2.value:.4g} at t = {sg.type2.t_s:.4f} s")
    print(f"smallest sigma_min of M^T: {sg.sigma_min.value:.4g} 1/m at t = {sg.sigma_min.t_s:.4f} s")
    print(f"accuracy (eq. 21) at the final position: {mm(r.accuracy_m)} mm for {math.degrees(r.phi_rad):g} deg "
          f"({r.phi_source})")
    for t, level, msg in r.error_events:
        print(f"{level} at t = {t:.4f} s: {msg}")
    print(f"wrote {len(files)} files to {out} (see {out / 'report.md'})")
    return 0


# -- accuracy-map -----------------------------------------------------------------------------------
def _accuracy_map(args) -> int:
    import numpy as np

    from cosim.analysis import figures
    from cosim.analysis.maps import accuracy_map
    from cosim.outputs import output_dir
    out = output_dir(args.output)
    camera = camera_from_args(args)
    grid = args.grid or (61 if camera is not None else 201)
    amap = accuracy_map("all" if args.all else args.legs, args.z, math.radians(args.phi_deg), grid, args.extent,
                        camera=camera)
    tag = "all" if args.all else "legs" + "".join(map(str, args.legs))
    stem = out / f"accuracy_map_{tag}_z{1e3 * args.z:.0f}mm{'_camera' if camera is not None else ''}"
    files = figures.accuracy_map_figure(amap, stem, pdf=args.pdf)
    files += [amap.save_npz(stem.with_suffix(".npz")), amap.save_csv(stem.with_suffix(".csv"))]
    if args.json:
        print_json(amap.as_json())
        return 0
    ok = amap.reachable
    what = (f"camera ({len(camera.rig)} camera(s), {args.pixel_noise_px:g} px, {args.k_sigma:g}-sigma)"
            if camera is not None else f"cone {args.phi_deg:g} deg")
    print(f"eq. 21 worst position error at z = {mm(args.z)} mm, {what}, {grid} x {grid} "
          f"points over +-{mm(amap.x[-1])} mm ({100 * ok.mean():.0f}% reachable)")
    rows = []
    for k, (legs, m) in enumerate(zip(amap.leg_sets, amap.max_error_m)):
        v = m[ok & np.isfinite(m)]
        row = ["{" + ",".join(map(str, legs)) + "}", mm(np.min(v)), mm(np.median(v)), mm(np.max(v))]
        if camera is not None:
            row.append(f"{100 * amap.visible[k][ok].mean():.0f}%")
        rows.append(row)
    print(table(rows, ["legs", "min (mm)", "median (mm)", "max (mm)"] + (["seen"] if camera is not None else [])))
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


# -- select-legs ------------------------------------------------------------------------------------
def _select_legs(args) -> int:
    from cosim.analysis.selection import select_legs, selection_summary
    from cosim.kinematics import ALL_LEG_SETS
    simulate = None
    if args.simulate:
        from cosim.analysis.confirm import cosimulation_check
        simulate = cosimulation_check(args.start, args.goal, trajectory=args.trajectory,
                                      trajectory_time=args.trajectory_time, lam=args.lam, duration=args.duration,
                                      tolerance=args.tolerance)
    sel = select_legs(args.start, args.goal, phi_rad=math.radians(args.phi_deg), trajectory=args.trajectory,
                      trajectory_time=args.trajectory_time, lam=args.lam, leg_sets=args.sets or ALL_LEG_SETS,
                      simulate=simulate, camera=camera_from_args(args))
    if args.json:
        print_json(sel.as_json())
    else:
        print(selection_summary(sel))
    return 0 if sel.chosen is not None else 1

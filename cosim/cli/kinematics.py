"""Verbs on the pure kinematics: ik, modes, accuracy."""
from __future__ import annotations

import numpy as np

from cosim.cli._common import (add_camera, add_json, add_pose, camera_from_args, legs_type, mm, positive_float,
                               print_json, table)
from cosim.kinematics import (format_legs, hidden_forward_kinematics, inverse_kinematics, leg_directions,
                              max_position_error, sigma_min)


def register(subparsers) -> None:
    p = subparsers.add_parser("ik", help="inverse kinematics: actuator angles and leg directions of a pose",
                              description="Actuator angles q_i (elbow-out branch) and leg directions u_i "
                                          "(eq. 10) of a platform position.")
    add_pose(p)
    add_json(p)
    p.set_defaults(handler=_ik)

    p = subparsers.add_parser("modes", help="hidden-robot solutions for the leg directions of a pose",
                              description="Every platform position the hidden robot of the observed legs "
                                          "allows for the leg directions the Quattro has at (X, Y, Z) (eq. 20).")
    add_pose(p)
    p.add_argument("--legs", type=legs_type, required=True, help="observed legs, e.g. 1,2")
    add_json(p)
    p.set_defaults(handler=_modes)

    p = subparsers.add_parser("accuracy", help="maximal position error of eq. 21 at a pose",
                              description="Largest platform position error when each observed leg direction "
                                          "may lie anywhere in a cone of half-angle phi about its value (eq. 21); "
                                          "with a camera, in its k-sigma error ellipsoid for its pixel noise (exit "
                                          "status 2 when the camera does not see an observed leg there).")
    add_pose(p)
    p.add_argument("--legs", type=legs_type, required=True, help="observed legs, e.g. 1,3")
    p.add_argument("--phi-deg", type=positive_float, default=0.01,
                   help="cone half-angle in degrees, 1e-6 to 10 (default 0.01, the paper's)")
    add_camera(p)
    add_json(p)
    p.set_defaults(handler=_accuracy)


def _pose(args) -> np.ndarray:
    return np.array([args.X, args.Y, args.Z])


def _ik(args) -> int:
    P = _pose(args)
    q = inverse_kinematics(P)
    u = leg_directions(P, q)
    if args.json:
        print_json({"q": q, "u": u})
        return 0
    rows = [[str(i + 1), f"{np.degrees(q[i]):.3f}", *(f"{c:+.5f}" for c in u[i])] for i in range(4)]
    print(f"platform at ({mm(P[0])}, {mm(P[1])}, {mm(P[2])}) mm")
    print(table(rows, ["leg", "q (deg)", "u_x", "u_y", "u_z"]))
    return 0


def _modes(args) -> int:
    P = _pose(args)
    sol = hidden_forward_kinematics(leg_directions(P), args.legs)
    if args.json:
        print_json({"legs": list(args.legs), "solutions": sol.points, "infinite": sol.infinite})
        return 0
    print(f"hidden robot of legs {format_legs(args.legs)} at the leg directions of "
          f"({mm(P[0])}, {mm(P[1])}, {mm(P[2])}) mm:")
    if sol.infinite:
        print("infinitely many solutions (the observed circles coincide)")
        return 0
    rows = []
    for n, X in enumerate(sol.points):
        dist = np.linalg.norm(X - P)
        angles = ", ".join(f"{np.degrees(a):.3f}" for a in sol.angles[n])
        rows.append([str(n + 1), mm(X[0]), mm(X[1]), mm(X[2]), mm(dist), angles,
                     "this pose" if dist < 1e-9 else ""])
    print(table(rows, ["#", "x (mm)", "y (mm)", "z (mm)", "from pose (mm)", "hidden q (deg)", ""]))
    print(f"{len(sol.points)} solution(s); smallest singular value of M^T here: "
          f"{float(sigma_min(P, args.legs)):.4g} 1/m")
    return 0


def _accuracy(args) -> int:
    P = _pose(args)
    camera = camera_from_args(args)
    if camera is not None:
        return _camera_accuracy(args, P, camera)
    err = float(max_position_error(P, args.legs, np.radians(args.phi_deg)))
    if args.json:
        print_json({"legs": list(args.legs), "phi_rad": np.radians(args.phi_deg), "max_error_m": err})
        return 0
    print(f"maximal position error at ({mm(P[0])}, {mm(P[1])}, {mm(P[2])}) mm, legs {format_legs(args.legs)}, "
          f"cone half-angle {args.phi_deg:g} deg: {mm(err)} mm")
    return 0


def _camera_accuracy(args, P, camera) -> int:
    from cosim.kinematics.camera_accuracy import check_visibility
    check_visibility(P, args.legs, camera)              # InputError: which leg, which camera, why
    acc = camera.accuracy(P, args.legs)
    # camera_accuracy.equivalent_cone_rad of the legs' covariances, sqrt(2 trace), is sqrt(2) x their RMS angle
    cone = np.sqrt(2.0) * acc.direction_rms_rad
    if args.json:
        print_json({"legs": list(args.legs), "camera": camera.as_dict(), "max_error_m": float(acc.max_error_m),
                    "std_m": float(acc.std_m), "direction_std_rad": acc.direction_std_rad,
                    "direction_rms_rad": acc.direction_rms_rad, "equivalent_cone_rad": cone})
        return 0
    print(f"eq. 21 with the camera at ({mm(P[0])}, {mm(P[1])}, {mm(P[2])}) mm, legs {format_legs(args.legs)}, "
          f"{len(camera.rig)} camera(s), {args.pixel_noise_px:g} px, {args.k_sigma:g}-sigma: worst "
          f"{mm(float(acc.max_error_m))} mm, platform std {mm(float(acc.std_m))} mm")
    rows = [[str(leg), f"{np.degrees(s):.5f}", f"{np.degrees(r):.5f}", f"{np.degrees(c):.5f}"]
            for leg, s, r, c in zip(args.legs, acc.direction_std_rad, acc.direction_rms_rad, cone)]
    print(table(rows, ["leg", "dir. std max (deg)", "RMS angle (deg)", "equiv. cone (deg)"]))
    return 0

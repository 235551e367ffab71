"""Which legs to observe: the procedure of section IV-B, for all 11 leg sets.

For a displacement from ``start`` to ``goal`` and each set of observed legs:

1. the hidden robot's solutions (eq. 20) at the leg directions of the start
   and of the goal;
2. whether start and goal lie in the same assembly mode, checked twice:

   a. *along the planned path*: the straight segment start -> goal, sampled
      finely; for every observed pair, the sign of the mode indicator
      sin(q_i + q_j) (cosim/kinematics/hidden.py derives it); a sign change
      is a change of the pair's assembly mode (reported with where it
      happens), and sigma_min of the stacked M^T along the segment says how
      close the path comes to a Type 2 singularity;
   b. *decisive*: the ideal kinematic closed loop P' = tau_p(P), with tau_p
      from the control law's Python twin
      (:func:`cosim.control.law.control_law`) at the true leg directions of
      P, from the start, with the step or the line reference, integrated by
      fixed-step RK4 until it settles; it reaches the goal or another
      solution of the hidden robot (what the hidden-robot model predicts the
      controller does).

   A set is discarded when the ideal loop does not reach the goal (or leaves
   the workspace); the indicator's verdict is reported beside it (for
   adjacent pairs the indicator's zero set is wider than the Type 2 locus,
   so a sign change alone does not discard a set whose loop reaches the goal;
   for three or four legs a pair's sign change is only information);
3. the kept sets ranked by the eq. 21 accuracy at the goal (smallest worst
   error first);

   with a camera (:class:`cosim.kinematics.camera_accuracy.CameraSetup`, the
   paper's open point of section IV-B: the image-to-direction mapping has
   singularities of its own), also: every observed leg must be seen along
   the displacement, the ideal loop's positions (the paper's first
   condition, "the legs must be observable during the whole robot
   displacement"), else the set is discarded with where and why it is lost;
   the conditioning along it is reported (the camera's worst eq. 21 error and
   the largest direction standard deviation along the loop); and the kept
   sets are ranked by eq. 21 *with the camera* at the goal;
4. optionally a check in co-simulation of the best set, then the next, until
   one converges (:mod:`cosim.analysis.confirm` provides the check; any
   callable ``legs -> SimulationCheck`` will do).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from cosim.analysis._text import mm, point_mm
from cosim.analysis.metrics import sign_changes
from cosim import ranges
from cosim.errors import CosimError, InputError
from cosim.kinematics import (ALL_LEG_SETS, DEFAULT_GEOMETRY, check_position, format_legs, hidden_forward_kinematics,
                              interaction_matrices, inverse_kinematics, leg_directions, max_position_error,
                              mode_indicator, parse_legs, reachable, stack)

#: samples of the straight path start -> goal for the indicator and sigma_min
PATH_SAMPLES = 2001
#: the ideal loop has settled when the remaining distance |tau_p| / lambda is below this (m)
SETTLE_M = 1e-7
#: the ideal loop "ends at" a hidden-robot solution when it settles within this distance of it (m)
REACH_M = 1e-5
#: most positions of the ideal loop at which the camera is evaluated (evenly spaced, both ends kept)
CAMERA_PATH_SAMPLES = 201


@dataclass(frozen=True)
class PathCheck:
    """The straight path start -> goal for one leg set.

    Attributes
    ----------
    s : ndarray, shape (n,)
        Path parameter, 0 at the start, 1 at the goal.
    sign_changes : list of dict
        ``{"pair": (i, j), "s": s, "position": (3,) m}`` where sin(q_i + q_j)
        changes sign (first sample with the new sign).
    min_sigma : float
        Smallest sigma_min of the stacked M^T along the path (1/m).
    min_sigma_s : float
    first_unreachable_s : float or None
        Where the path first leaves the workspace (None if it does not).
    """

    s: np.ndarray
    sign_changes: list
    min_sigma: float
    min_sigma_s: float
    first_unreachable_s: float | None

    def as_json(self, start, goal) -> dict:
        return {"sign_changes": [{"pair": list(c["pair"]), "s": c["s"], "position": c["position"].tolist()}
                                 for c in self.sign_changes],
                "min_sigma": self.min_sigma, "min_sigma_s": self.min_sigma_s,
                "min_sigma_position": (start + self.min_sigma_s * (goal - start)).tolist(),
                "first_unreachable_s": self.first_unreachable_s}


def straight_path_check(start, goal, legs, n: int = PATH_SAMPLES, geometry=DEFAULT_GEOMETRY) -> PathCheck:
    """Mode indicator signs and sigma_min along the straight segment start -> goal.

    Parameters
    ----------
    start, goal : array_like, shape (3,)
        Platform positions (m).
    legs : observed legs (1-based)
    n : int
        Number of samples, both ends included.
    """
    legs = parse_legs(legs)
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    s = np.linspace(0.0, 1.0, n)
    P = start + s[:, None] * (goal - start)
    ok = reachable(P, geometry)
    bad = np.flatnonzero(~ok)
    first_bad = float(s[bad[0]]) if len(bad) else None
    Pk, sk = P[ok], s[ok]
    q = inverse_kinematics(Pk, geometry)
    u = leg_directions(Pk, q, geometry)
    changes = [{"pair": c["pair"], "s": c["t_s"], "position": Pk[c["index"]]}
               for c in sign_changes(sk, mode_indicator(q, legs), legs)]
    sig = np.linalg.svd(stack(interaction_matrices(q=q, u=u, geometry=geometry), legs), compute_uv=False)[:, -1]
    k = int(np.argmin(sig)) if len(sig) else 0
    return PathCheck(s=s, sign_changes=changes, min_sigma=float(sig[k]) if len(sig) else math.nan,
                     min_sigma_s=float(sk[k]) if len(sig) else math.nan, first_unreachable_s=first_bad)


@dataclass(frozen=True)
class IdealLoop:
    """The ideal kinematic closed loop P' = tau_p(P) of one leg set.

    Attributes
    ----------
    t : ndarray, shape (m,)
        Times of the RK4 steps (s).
    P : ndarray, shape (m, 3)
        Platform positions (m).
    settled : bool
        |tau_p| / lambda fell below SETTLE_M (after the reference ended).
    stopped : str
        Why the integration ended ("settled", "left the workspace: ...",
        "not settled after T s", or the control law's error).
    """

    t: np.ndarray
    P: np.ndarray
    settled: bool
    stopped: str

    @property
    def end(self) -> np.ndarray:
        return self.P[-1]


def _reference_time(trajectory: str, trajectory_time, lam: float) -> float:
    """The reference's duration (s): 0 for a step, the checked ``trajectory_time`` of a line.

    A line's is cosim.ranges.TRAJECTORY_TIME and at most LINE_TIME_CONSTANTS time constants 1 / lam (the
    ideal loop's RK4 takes ten steps per time constant); another trajectory is an InputError.
    """
    if trajectory == "step":
        return 0.0
    if trajectory != "line":
        raise InputError(f"trajectory must be 'step' or 'line', got {trajectory!r}")
    trajectory_time = ranges.TRAJECTORY_TIME.check(trajectory_time)
    ranges.LINE_TIME_CONSTANTS.check(lam * trajectory_time, "lambda x trajectory time")
    return trajectory_time


def _reference(start, goal, t_ref: float, geometry):
    """u_d(t) (4, 3) of the step (t_ref = 0) or line reference of duration t_ref (s), as
    cosim.simulation.reference_table makes them, in continuous time."""
    if t_ref == 0:
        u_goal = leg_directions(goal, geometry=geometry)
        return lambda t: u_goal

    def u_d(t):
        frac = min(max(t / t_ref, 0.0), 1.0)
        return leg_directions(start + frac * (goal - start), geometry=geometry)
    return u_d


def ideal_closed_loop(start, goal, legs, *, trajectory: str = "step", trajectory_time: float = 2.0,
                      lam: float = 5.0, sigma_threshold: float | None = None, dt: float | None = None,
                      t_max: float | None = None, geometry=DEFAULT_GEOMETRY) -> IdealLoop:
    """Integrate P' = tau_p(P) with the control law at the true leg directions of P.

    Parameters
    ----------
    start, goal : array_like, shape (3,)
        Platform positions (m).
    legs : observed legs
    trajectory : "step" or "line"
        The reference: the goal's directions at once, or those of a point
        moving along the straight line in ``trajectory_time`` seconds.
    lam : float
        Gain lambda (1/s).
    sigma_threshold : float, optional
        The law's damping threshold (1/m); default the law's.
    dt : float, optional
        RK4 step (s); default 0.1 / lam (ten steps per time constant).
    t_max : float, optional
        Give up after this time (s); default the reference's duration + 50 / lam.

    Returns
    -------
    IdealLoop
    """
    from cosim.control.law import SIGMA_THRESHOLD, control_law
    legs = parse_legs(legs)
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    lam = ranges.GAIN.check(lam)
    t_ref = _reference_time(trajectory, trajectory_time, lam)
    u_d = _reference(start, goal, t_ref, geometry)
    dt = 0.1 / lam if dt is None else float(dt)
    t_max = t_ref + 50.0 / lam if t_max is None else float(t_max)
    sigma_t = SIGMA_THRESHOLD if sigma_threshold is None else sigma_threshold
    observe = np.zeros(4, dtype=bool)
    observe[np.asarray(legs) - 1] = True

    def f(t, P):
        q = inverse_kinematics(P, geometry)
        return control_law(leg_directions(P, q, geometry), u_d(t), q, observe, lam, geometry, sigma_t).tau_p

    P, t = start.copy(), 0.0
    ts, Ps = [t], [P]
    settled, stopped = False, f"not settled after {t_max:g} s"
    try:
        while t < t_max:
            k1 = f(t, P)
            if t >= t_ref and np.linalg.norm(k1) / lam < SETTLE_M:
                settled, stopped = True, "settled"
                break
            k2 = f(t + dt / 2, P + dt / 2 * k1)
            k3 = f(t + dt / 2, P + dt / 2 * k2)
            k4 = f(t + dt, P + dt * k3)
            P = P + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += dt
            ts.append(t)
            Ps.append(P)
    except CosimError as exc:          # out of reach (UnreachablePoseError) or a Type 1 configuration
        stopped = f"left the workspace: {exc}"
    return IdealLoop(t=np.array(ts), P=np.array(Ps), settled=settled, stopped=stopped)


@dataclass(frozen=True)
class CameraCheck:
    """The camera along the ideal loop of one leg set and at the goal.

    ``seen_along_loop``: every observed leg seen at every evaluated loop
    position; ``first_unseen``: None or {"t_s", "position", "leg", "why"};
    ``worst_error_m``, ``worst_dir_std_rad``: the largest camera eq. 21 error
    and direction standard deviation along the loop (where seen);
    ``goal_error_m``, ``goal_std_m``: eq. 21 with the camera and the platform's
    largest standard deviation at the goal (NaN if unseen there).
    """

    seen_along_loop: bool
    first_unseen: dict | None
    worst_error_m: float
    worst_dir_std_rad: float
    goal_error_m: float
    goal_std_m: float

    def as_json(self) -> dict:
        first = None if self.first_unseen is None else {
            **self.first_unseen, "position": np.asarray(self.first_unseen["position"]).tolist()}
        return {"seen_along_loop": self.seen_along_loop, "first_unseen": first, "worst_error_m": self.worst_error_m,
                "worst_dir_std_rad": self.worst_dir_std_rad, "goal_error_m": self.goal_error_m,
                "goal_std_m": self.goal_std_m}


def camera_check(loop: IdealLoop, goal, legs, camera, geometry=DEFAULT_GEOMETRY,
                 samples: int = CAMERA_PATH_SAMPLES) -> CameraCheck:
    """Visibility and conditioning of the camera along an ideal loop and at the goal."""
    from cosim.kinematics.camera_accuracy import why_unseen
    legs = parse_legs(legs)
    n = len(loop.P)
    idx = np.unique(np.linspace(0, n - 1, min(n, samples)).round().astype(int))
    P = loop.P[idx]
    ok = reachable(P, geometry)
    acc = camera.accuracy(P[ok], legs, geometry, strict=False)
    seen = np.zeros(len(P), dtype=bool)
    seen[ok] = acc.visible
    first = None
    if not seen.all():
        k = int(np.argmin(seen))
        _, vis, status = camera.covariance(P[k], geometry, strict=False)
        leg = next((leg for leg in legs if not vis[leg - 1]), legs[0])
        first = {"t_s": float(loop.t[idx[k]]), "position": P[k], "leg": leg,
                 "why": why_unseen(status, leg, camera.rig) if ok[k] else "out of reach"}
    worst = float(np.nanmax(acc.max_error_m)) if np.any(acc.visible) else math.nan
    dstd = float(np.nanmax(acc.direction_std_rad)) if np.any(acc.visible) else math.nan
    at_goal = camera.accuracy(np.asarray(goal, dtype=float), legs, geometry, strict=False)
    return CameraCheck(seen_along_loop=bool(seen.all()), first_unseen=first, worst_error_m=worst,
                       worst_dir_std_rad=dstd, goal_error_m=float(at_goal.max_error_m),
                       goal_std_m=float(at_goal.std_m))


@dataclass(frozen=True)
class SimulationCheck:
    """Result of co-simulating one leg set (step 4)."""

    legs: tuple[int, ...]
    converged: bool
    final_position: np.ndarray
    final_error_m: float
    stop_reason: str

    def as_json(self) -> dict:
        return {"legs": list(self.legs), "converged": self.converged,
                "final_position": np.asarray(self.final_position).tolist(), "final_error_m": self.final_error_m,
                "stop_reason": self.stop_reason}


@dataclass
class LegSetAssessment:
    """Everything the procedure found for one leg set.

    ``start_modes``, ``goal_modes``: (n, 3) hidden-robot solutions (m);
    ``loop_mode_index``: index into goal_modes of the solution the ideal loop
    ends at (None: none within REACH_M); ``accuracy_m``: eq. 21 at the goal;
    ``rank``: 1-based among the kept sets (None if discarded).
    """

    legs: tuple[int, ...]
    start_modes: np.ndarray
    goal_modes: np.ndarray
    goal_mode_index: int | None
    path: PathCheck
    loop: IdealLoop
    loop_mode_index: int | None
    accuracy_m: float
    kept: bool
    reason: str
    notes: list = field(default_factory=list)
    rank: int | None = None
    simulation: SimulationCheck | None = None
    camera: CameraCheck | None = None

    @property
    def ranking_error_m(self) -> float:
        """What the ranking sorts by: eq. 21 at the goal, with the camera when there is one."""
        return self.accuracy_m if self.camera is None else self.camera.goal_error_m

    @property
    def reaches_goal(self) -> bool:
        return self.loop_mode_index is not None and self.loop_mode_index == self.goal_mode_index

    def as_json(self, start, goal) -> dict:
        loop = self.loop
        return {"legs": list(self.legs), "kept": self.kept, "rank": self.rank, "reason": self.reason,
                "notes": list(self.notes),
                "modes_start": self.start_modes.tolist(), "modes_goal": self.goal_modes.tolist(),
                "goal_mode_index": self.goal_mode_index,
                "path": self.path.as_json(start, goal),
                "ideal_loop": {"end": loop.end.tolist(), "settled": loop.settled, "stopped": loop.stopped,
                               "t_end_s": float(loop.t[-1]), "reached_goal": self.reaches_goal,
                               "end_mode_index": self.loop_mode_index,
                               "distance_to_goal_m": float(np.linalg.norm(loop.end - goal))},
                "accuracy_m": self.accuracy_m,
                "camera": None if self.camera is None else self.camera.as_json(),
                "simulation": None if self.simulation is None else self.simulation.as_json()}


@dataclass
class Selection:
    """The outcome of the procedure. ``sets`` in ALL_LEG_SETS order; ``ranking`` the kept sets, best first;
    ``chosen`` the set retained (the best kept one, or with simulation the best that converged)."""

    start: np.ndarray
    goal: np.ndarray
    phi_rad: float
    trajectory: str
    trajectory_time: float
    lam: float
    sets: list[LegSetAssessment]
    ranking: list[tuple[int, ...]]
    chosen: tuple[int, ...] | None
    simulated: bool
    camera: dict | None = None

    def assessment(self, legs) -> LegSetAssessment:
        legs = parse_legs(legs)
        return next(a for a in self.sets if a.legs == legs)

    def as_json(self) -> dict:
        return {"start": self.start.tolist(), "goal": self.goal.tolist(), "phi_rad": self.phi_rad,
                "trajectory": self.trajectory,
                "trajectory_time": self.trajectory_time if self.trajectory == "line" else None,
                "lambda": self.lam, "ranking": [list(s) for s in self.ranking],
                "chosen": None if self.chosen is None else list(self.chosen), "feasible": bool(self.ranking),
                "simulated": self.simulated, "camera": self.camera,
                "sets": [a.as_json(self.start, self.goal) for a in self.sets]}


def assess_leg_set(start, goal, legs, *, phi_rad: float, trajectory: str = "step", trajectory_time: float = 2.0,
                   lam: float = 5.0, sigma_threshold: float | None = None, dt: float | None = None,
                   n_path: int = PATH_SAMPLES, geometry=DEFAULT_GEOMETRY, camera=None) -> LegSetAssessment:
    """Steps 1-3 of the procedure for one leg set (see the module docstring)."""
    legs = parse_legs(legs)
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    start_modes = hidden_forward_kinematics(leg_directions(start, geometry=geometry), legs, geometry).points
    goal_modes = hidden_forward_kinematics(leg_directions(goal, geometry=geometry), legs, geometry).points

    def nearest(P, within):
        if not len(goal_modes):
            return None
        d = np.linalg.norm(goal_modes - P, axis=-1)
        k = int(np.argmin(d))
        return k if d[k] <= within else None

    goal_index = nearest(goal, 1e-9)
    path = straight_path_check(start, goal, legs, n_path, geometry)
    loop = ideal_closed_loop(start, goal, legs, trajectory=trajectory, trajectory_time=trajectory_time, lam=lam,
                             sigma_threshold=sigma_threshold, dt=dt, geometry=geometry)
    loop_index = nearest(loop.end, REACH_M) if loop.settled else None
    accuracy = float(max_position_error(goal, legs, phi_rad, geometry))

    notes = []
    pair_changes = "; ".join(f"sin(q{c['pair'][0]}+q{c['pair'][1]}) changes sign at s = {c['s']:.4f}, "
                             f"P = {point_mm(c['position'])}" for c in path.sign_changes)
    if path.first_unreachable_s is not None:
        notes.append(f"the straight path leaves the workspace at s = {path.first_unreachable_s:.4f}")
    if path.sign_changes:
        notes.append("along the straight path " + pair_changes)
    notes.append(f"smallest sigma_min of M^T along the straight path: {path.min_sigma:.4g} 1/m at "
                 f"s = {path.min_sigma_s:.4f}")
    distance = float(np.linalg.norm(loop.end - goal))
    if loop_index is not None and loop_index == goal_index:
        kept, reason = True, f"the ideal closed loop reaches the goal (to {1e3 * distance:.2g} mm)"
        if path.sign_changes and len(legs) == 2:
            notes.append("the mode indicator changes sign on the straight path, but the ideal loop (which "
                         "does not follow it) reaches the goal")
    elif not loop.settled:
        kept, reason = False, f"the ideal closed loop {loop.stopped} at {point_mm(loop.end)}"
    elif loop_index is not None:
        kept = False
        other = goal_modes[loop_index]
        reason = (f"the ideal closed loop ends at another assembly mode of the hidden robot, {point_mm(other)}, "
                  f"{1e3 * np.linalg.norm(other - goal):.3f} mm from the goal")
        if path.sign_changes:
            reason += "; " + pair_changes
    else:
        kept, reason = False, f"the ideal closed loop settles at {point_mm(loop.end)}, on no hidden-robot solution"
    cam = None
    if camera is not None:
        cam = camera_check(loop, goal, legs, camera, geometry)
        if cam.seen_along_loop:
            notes.append(f"camera: every observed leg seen along the ideal loop; worst eq. 21 with the camera along it "
                         f"{1e3 * cam.worst_error_m:.4g} mm, largest direction std "
                         f"{math.degrees(cam.worst_dir_std_rad):.3g} deg")
        elif kept:
            f = cam.first_unseen
            kept, reason = False, (f"the camera loses leg {f['leg']} at t = {f['t_s']:.3f} s, "
                                   f"P = {point_mm(f['position'])} ({f['why']})")
    return LegSetAssessment(legs=legs, start_modes=start_modes, goal_modes=goal_modes, goal_mode_index=goal_index,
                            path=path, loop=loop, loop_mode_index=loop_index, accuracy_m=accuracy, kept=kept,
                            reason=reason, notes=notes, camera=cam)


def select_legs(start, goal, *, phi_rad: float = math.radians(0.01), trajectory: str = "step",
                trajectory_time: float = 2.0, lam: float = 5.0, sigma_threshold: float | None = None,
                dt: float | None = None, leg_sets=ALL_LEG_SETS,
                simulate: Callable[[tuple[int, ...]], SimulationCheck] | None = None,
                geometry=DEFAULT_GEOMETRY, camera=None) -> Selection:
    """The leg-selection procedure of section IV-B for a displacement start -> goal.

    Parameters
    ----------
    start, goal : array_like, shape (3,)
        Platform positions (m); both below the base and in reach (cosim.kinematics.check_position).
    phi_rad : float
        Cone half-angle of the direction errors for eq. 21 (rad), 1e-6 to 10 degrees.
    trajectory : "step" or "line"
        Reference of the ideal closed loop (and of the simulation).
    trajectory_time : float
        Duration of the line (s), up to 600 s and 200 time constants 1 / lambda
        (cosim.ranges.LINE_TIME_CONSTANTS: the ideal loop's RK4 takes ten steps per time constant).
    lam : float
        Gain lambda (1/s), 0.001 to 10000.
    dt : float, optional
        RK4 step of the ideal loop (s), default 0.1 / lam.
    leg_sets : iterable of leg sets
        Candidates (default all 11).
    simulate : callable, optional
        Step 4: ``simulate(legs) -> SimulationCheck``, tried on the kept sets
        best first until one converges.
    camera : CameraSetup, optional
        Rank with the camera (module docstring). InputError when it sees none
        of the four legs at the start or at the goal.

    Returns
    -------
    Selection
    """
    start = check_position(start, "start", geometry)      # below the base, in reach: else one line
    goal = check_position(goal, "goal", geometry)
    phi_rad = ranges.CONE_HALF_ANGLE.check(phi_rad)
    lam = ranges.GAIN.check(lam)
    t_ref = _reference_time(trajectory, trajectory_time, lam)
    if trajectory == "line":
        trajectory_time = t_ref
    if camera is not None:
        for name, P in (("start", start), ("goal", goal)):
            _, visible, _ = camera.covariance(P, geometry)
            if not visible.any():
                raise InputError(f"the camera rig sees none of the four legs at the {name} {point_mm(P)}; place the "
                                 "cameras so that the legs are in view (cosim camera-study recommends a rig)")
    sets = [assess_leg_set(start, goal, legs, phi_rad=phi_rad, trajectory=trajectory,
                           trajectory_time=trajectory_time, lam=lam, sigma_threshold=sigma_threshold, dt=dt,
                           geometry=geometry, camera=camera) for legs in dict.fromkeys(parse_legs(s) for s in leg_sets)]
    # ties (symmetric sets, equal to rounding) keep the order of ALL_LEG_SETS
    kept = sorted((a for a in sets if a.kept), key=lambda a: round(a.ranking_error_m, 12))
    for rank, a in enumerate(kept, start=1):
        a.rank = rank
    chosen = kept[0].legs if kept else None
    if simulate is not None:
        chosen = None
        for a in kept:
            a.simulation = simulate(a.legs)
            if a.simulation.converged:
                chosen = a.legs
                break
            a.notes.append(f"discarded in simulation: {a.simulation.stop_reason}, final error "
                           f"{1e3 * a.simulation.final_error_m:.3f} mm")
    return Selection(start=start, goal=goal, phi_rad=float(phi_rad), trajectory=trajectory,
                     trajectory_time=float(trajectory_time), lam=float(lam), sets=sets,
                     ranking=[a.legs for a in kept], chosen=chosen, simulated=simulate is not None,
                     camera=None if camera is None else camera.as_dict())


def selection_summary(sel: Selection) -> str:
    """A plain-text account of the procedure (mm, degrees) for people."""
    head = ["legs", "modes@start", "modes@goal", "indicator on path", "min sigma (1/m)", "ideal loop ends at (mm)",
            "accuracy (mm)", "verdict"]
    cam = sel.camera is not None
    if cam:
        head[-1:-1] = ["camera: seen", "cam. eq.21 goal (mm)", "worst on loop (mm)"]
    rows = []
    for a in sel.sets:
        if a.path.sign_changes:
            ind = ", ".join(f"q{c['pair'][0]}+q{c['pair'][1]} flips at s={c['s']:.3f}" for c in a.path.sign_changes)
        else:
            ind = "no sign change"
        end = ", ".join(mm(c) for c in a.loop.end)
        if a.loop_mode_index is not None:
            end += "  (goal)" if a.reaches_goal else "  (other mode)"
        verdict = f"rank {a.rank}" if a.kept else "discarded"
        if a.simulation is not None:
            verdict += ", sim " + ("converged" if a.simulation.converged else "failed")
        row = [format_legs(a.legs), str(len(a.start_modes)), str(len(a.goal_modes)), ind,
               f"{a.path.min_sigma:.4g}", end, f"{1e3 * a.accuracy_m:.4f}", verdict]
        if cam:
            c = a.camera
            row[-1:-1] = ["yes" if c.seen_along_loop else "NO", f"{1e3 * c.goal_error_m:.4f}",
                          f"{1e3 * c.worst_error_m:.4f}"]
        rows.append(row)
    widths = [max(len(r[c]) for r in rows + [head]) for c in range(len(head))]
    text_cols = (0, 3, 5, 7, len(head) - 1) if cam else (0, 3, 5, 7)

    def fmt(row):          # text columns left-aligned, numbers right-aligned
        return "  ".join(x.ljust(w) if c in text_cols else x.rjust(w)
                         for c, (x, w) in enumerate(zip(row, widths))).rstrip()
    traj = sel.trajectory + (f" over {sel.trajectory_time:g} s" if sel.trajectory == "line" else "")
    lines = [f"Leg selection (paper, section IV-B) from {point_mm(sel.start)} to {point_mm(sel.goal)}: "
             f"{traj} reference, lambda {sel.lam:g} 1/s, accuracy for direction errors within "
             f"{math.degrees(sel.phi_rad):g} deg", ""]
    if cam:
        c = sel.camera
        w, h = c["cameras"][0]["intrinsics"]["resolution_px"]
        lines[-1:] = [f"camera: {len(c['cameras'])} camera(s), {w}x{h} px, {c['sigma_px']:g} px edge noise, "
                      f"{c['k_sigma']:g}-sigma direction ellipsoids; sets ranked by eq. 21 with the camera at the goal",
                      ""]
    lines += [fmt(head), "  ".join("-" * w for w in widths)] + [fmt(r) for r in rows] + [""]
    others = []
    for a in sel.sets:
        for where, P, modes in (("start", sel.start, a.start_modes), ("goal", sel.goal, a.goal_modes)):
            extra = [X for X in modes if np.linalg.norm(X - P) > 1e-9]
            if extra:
                others.append(f"  {format_legs(a.legs):11s} at the {where}'s leg directions: "
                              + ", ".join(point_mm(X) for X in extra))
    if others:
        lines += ["other solutions of the hidden robot (besides the start and the goal themselves):"] + others + [""]
    if sel.ranking:
        lines.append("ranking by accuracy at the goal (eq. 21" + (" with the camera" if cam else "") + "), best first:")
        for a in sorted((a for a in sel.sets if a.kept), key=lambda a: a.rank):
            lines.append(f"  {a.rank:2d}. {format_legs(a.legs):11s} {1e3 * a.ranking_error_m:.4f} mm")
    else:
        lines.append("no leg set reaches the goal: the displacement is not feasible without a special trajectory")
    discarded = [a for a in sel.sets if not a.kept]
    if discarded:
        lines += ["", "discarded:"]
        lines += [f"  {format_legs(a.legs)}: {a.reason}" for a in discarded]
    if sel.simulated:
        lines.append("")
        for a in sel.sets:
            if a.simulation is not None:
                s = a.simulation
                verdict = "converged" if s.converged else "did not converge"
                lines.append(f"simulation of {format_legs(a.legs)}: {verdict}"
                             f", final error {1e3 * s.final_error_m:.3f} mm ({s.stop_reason})")
    lines.append("")
    lines.append(f"chosen: {format_legs(sel.chosen)}" if sel.chosen else "chosen: none")
    return "\n".join(lines)

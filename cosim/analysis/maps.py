"""Accuracy maps: the worst platform error of eq. 21 over a horizontal plane (paper, fig. 4).

The map is a square grid centred on the z axis at height z. Points the
Quattro does not reach, or reaches only on its boundary (a Type 1
configuration, where M^T does not exist), are NaN. With a camera
(:class:`cosim.kinematics.camera_accuracy.CameraSetup`) the direction errors
are the camera's k-sigma ellipsoids for its pixel noise instead of the cone
(the paper's open point, section IV-B, last paragraph), and points where the
camera does not see every observed leg are NaN too (``visible`` tells them
apart from the unreachable ones). Arrays are indexed ``[iy, ix]``: rows follow y, columns x
(as ``numpy.meshgrid(x, y)`` and as an image is drawn).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.errors import InputError
from cosim.kinematics import (ALL_LEG_SETS, DEFAULT_GEOMETRY, format_legs, lowest_reach_z, max_position_error,
                              parse_legs, reach_margin)
from cosim.ranges import CONE_HALF_ANGLE, plain


@dataclass(frozen=True)
class AccuracyMap:
    """One or more accuracy maps on a common grid.

    Attributes
    ----------
    x, y : ndarray, shape (n,)
        Grid coordinates (m).
    z : float
        Height of the plane (m).
    phi_rad : float
        Cone half-angle of the direction errors (rad).
    leg_sets : tuple of tuple of int
        The observed leg sets, one map each.
    max_error_m : ndarray, shape (n_sets, n, n)
        Worst position error (m), ``[set, iy, ix]``; NaN where unreachable (or unseen).
    camera : dict or None
        With a camera: its description (CameraSetup.as_dict); phi_rad is then unused.
    visible : ndarray (n_sets, n, n) bool, or None
        With a camera: every observed leg of the set is seen at the point.
    reach : ndarray (n, n) bool, or None
        Reachable points (None: where max_error_m[0] is finite).
    """

    x: np.ndarray
    y: np.ndarray
    z: float
    phi_rad: float
    leg_sets: tuple[tuple[int, ...], ...]
    max_error_m: np.ndarray
    camera: dict | None = None
    visible: np.ndarray | None = None
    reach: np.ndarray | None = None

    @property
    def reachable(self) -> np.ndarray:
        """(n, n) bool: the Quattro reaches the grid point."""
        return self.reach if self.reach is not None else np.isfinite(self.max_error_m[0])

    def for_legs(self, legs) -> np.ndarray:
        """The (n, n) map of one leg set."""
        return self.max_error_m[self.leg_sets.index(parse_legs(legs))]

    def as_json(self) -> dict:
        """{"x", "y", "z", "phi_rad", "max_error_m"} for one set (rows by y, columns by x; None where
        unreachable); for several sets "max_error_m" is replaced by "maps": [{"legs", "max_error_m"}]."""
        def grid(a):
            return [[None if not math.isfinite(v) else v for v in row] for row in a.tolist()]
        out = {"x": self.x.tolist(), "y": self.y.tolist(), "z": self.z, "phi_rad": self.phi_rad,
               "layout": "max_error_m[iy][ix]: rows indexed by y, columns by x; null where unreachable"}
        if self.camera is not None:
            out["phi_rad"] = None
            out["camera"] = self.camera
            out["layout"] += " or where the camera does not see every observed leg (visible[iy][ix] false)"
        if len(self.leg_sets) == 1:
            out["legs"] = list(self.leg_sets[0])
            out["max_error_m"] = grid(self.max_error_m[0])
            if self.visible is not None:
                out["visible"] = self.visible[0].tolist()
        else:
            out["maps"] = [{"legs": list(legs), "max_error_m": grid(m)}
                           for legs, m in zip(self.leg_sets, self.max_error_m)]
            if self.visible is not None:
                for entry, v in zip(out["maps"], self.visible):
                    entry["visible"] = v.tolist()
        return out

    def save_npz(self, path) -> Path:
        """x, y, z, phi_rad, legs (n_sets, 4; 0-padded), max_error_m (n_sets, n, n) to an NPZ file."""
        legs = np.zeros((len(self.leg_sets), 4), dtype=int)
        for k, s in enumerate(self.leg_sets):
            legs[k, :len(s)] = s
        extra = {} if self.visible is None else {"visible": self.visible, "reachable": self.reachable}
        np.savez_compressed(path, x=self.x, y=self.y, z=self.z, phi_rad=self.phi_rad, legs=legs,
                            max_error_m=self.max_error_m, **extra)
        return Path(path)

    def save_csv(self, path) -> Path:
        """Long format: x_m, y_m, then one column per leg set (m); empty where unreachable."""
        X, Y = np.meshgrid(self.x, self.y)
        cols = [X.ravel(), Y.ravel()] + [m.ravel() for m in self.max_error_m]
        header = "x_m,y_m," + ",".join("max_error_m_legs_" + "".join(map(str, s)) for s in self.leg_sets)
        lines = [header]
        for row in np.stack(cols, axis=-1):
            lines.append(",".join("" if not math.isfinite(v) else f"{v:.9g}" for v in row))
        what = (f"camera, pixel noise {self.camera['sigma_px']} px, {self.camera['k_sigma']}-sigma ellipsoids"
                if self.camera is not None else f"phi = {self.phi_rad} rad")
        Path(path).write_text(f"# eq. 21 worst position error at z = {self.z} m, {what}; empty where unreachable"
                              + (" or unseen" if self.camera is not None else "") + "\n" + "\n".join(lines) + "\n")
        return Path(path)


#: reach margin (1 - |gamma| / R of every leg) below which a point counts as unreachable
_MARGIN = 1e-9
#: most points along each axis of a map (2001 x 2001 takes about a minute per leg set)
MAX_GRID = 2001


def _inside(P, geometry):
    return np.all(reach_margin(P, geometry) > _MARGIN, axis=-1) & (P[..., 2] < 0.0)


def check_plane(z: float, geometry=DEFAULT_GEOMETRY) -> float:
    """The height of a map's plane (m), validated: finite, below the base plane, not below the workspace."""
    lowest = lowest_reach_z(geometry)
    valid = f"the platform works from z = {lowest:.3f} m up to (not including) the base plane z = 0 m"
    try:
        z = float(z)
    except (TypeError, ValueError):
        raise InputError(f"the plane's height z must be a number in m, got {z!r}") from None
    if not math.isfinite(z):
        raise InputError(f"the plane's height z must be a finite number in m, got {plain(z)}; {valid}")
    if z >= 0.0:
        raise InputError(f"no platform position at z = {plain(z)} m is reachable: it is not below the base; {valid}")
    if z <= lowest:
        raise InputError(f"no platform position at z = {plain(z)} m is reachable: it is below the lowest reach; "
                         f"{valid}")
    return z


def reach_extent(z: float, geometry=DEFAULT_GEOMETRY, resolution: float = 0.005) -> float:
    """Half-width (m) of the smallest square about the z axis holding every reachable point at height z.

    Raises InputError when no point of the plane is reachable.
    """
    z = check_plane(z, geometry)
    r_max = geometry.l1 + geometry.l2 + geometry.r_A          # nothing is reachable beyond this radius
    x = np.arange(-r_max, r_max + resolution, resolution)
    X, Y = np.meshgrid(x, x)
    ok = _inside(np.stack([X, Y, np.full_like(X, z)], axis=-1), geometry)
    if not ok.any():       # only within a grid step of the lowest point
        raise InputError(f"no platform position at z = {plain(z)} m is reachable on a {1e3 * resolution:g} mm "
                         f"grid; the lowest reachable height is z = {lowest_reach_z(geometry):.3f} m")
    half = max(np.abs(X[ok]).max(), np.abs(Y[ok]).max()) + resolution
    return math.ceil(half / 0.01) * 0.01


def accuracy_map(leg_sets, z: float, phi_rad: float = math.radians(0.01), grid: int = 201,
                 extent: float | None = None, geometry=DEFAULT_GEOMETRY, camera=None) -> AccuracyMap:
    """Worst platform error of eq. 21 over the plane at height z, for one or more leg sets.

    Parameters
    ----------
    leg_sets : leg set, list of leg sets, or "all"
        ``(1, 2)``, ``[(1, 2), (1, 3)]`` or ``"all"`` (the 11 sets).
    z : float
        Height of the plane (m, base frame), below the base and above the
        lowest reach (:func:`check_plane`).
    phi_rad : float
        Cone half-angle of each observed direction's error (rad), from 1e-6 to 10
        degrees (cosim.ranges.CONE_HALF_ANGLE).
    grid : int
        Points along each axis, 2 to 2001.
    extent : float, optional
        Half-width of the square (m), up to l1 + l2 + r_A (nothing is
        reachable beyond); default :func:`reach_extent`.
    camera : CameraSetup, optional
        Eq. 21 with this camera's direction errors instead of the cone (phi_rad
        unused). InputError when the camera sees every observed leg of a set at
        no reachable point.

    Returns
    -------
    AccuracyMap
    """
    if isinstance(leg_sets, str) and leg_sets == "all":
        sets = ALL_LEG_SETS
    elif isinstance(leg_sets, (list, tuple)) and leg_sets and isinstance(leg_sets[0], (list, tuple, str)):
        sets = tuple(parse_legs(s) for s in leg_sets)
    else:
        sets = (parse_legs(leg_sets),)
    try:
        whole = not isinstance(grid, bool) and int(grid) == grid
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not (whole and 2 <= grid <= MAX_GRID):
        raise InputError(f"grid must be a whole number of points from 2 to {MAX_GRID}, got {grid!r}")
    grid = int(grid)
    phi_rad = CONE_HALF_ANGLE.check(phi_rad)
    z = check_plane(z, geometry)
    r_max = geometry.l1 + geometry.l2 + geometry.r_A
    if extent is None:
        half = reach_extent(z, geometry)
    else:
        try:
            half = float(extent)
        except (TypeError, ValueError):
            raise InputError(f"extent must be a half-width in m, got {extent!r}") from None
        if not (math.isfinite(half) and 0 < half <= r_max):
            raise InputError(f"extent must be a half-width above 0 and at most {r_max:g} m (nothing is reachable "
                             f"beyond), got {plain(half)} m")
    x = np.linspace(-half, half, int(grid))
    X, Y = np.meshgrid(x, x)
    P = np.stack([X, Y, np.full_like(X, z)], axis=-1)
    ok = _inside(P, geometry)
    out = np.full((len(sets),) + X.shape, np.nan)
    if camera is None:
        if ok.any():
            for k, legs in enumerate(sets):
                out[k][ok] = max_position_error(P[ok], legs, phi_rad, geometry)
        return AccuracyMap(x=x, y=x.copy(), z=float(z), phi_rad=float(phi_rad), leg_sets=tuple(sets),
                           max_error_m=out)
    from cosim.kinematics.camera_accuracy import position_error
    visible = np.zeros((len(sets),) + X.shape, dtype=bool)
    if ok.any():
        cov, seen, _ = camera.covariance(P[ok], geometry)          # once for all sets
        for k, legs in enumerate(sets):
            both = np.all(seen[:, np.asarray(legs) - 1], axis=-1)
            mask = np.zeros(X.shape, dtype=bool)
            mask[ok] = both
            visible[k] = mask
            if both.any():
                worst, _ = position_error(P[mask], legs, cov[both], camera.k_sigma, geometry)
                out[k][mask] = worst
    unseen = [format_legs(legs) for k, legs in enumerate(sets) if not visible[k].any()]
    if unseen:
        raise InputError(f"the camera rig sees every leg of {', '.join(unseen)} at no reachable point of the plane "
                         f"z = {z} m; place the cameras so that the observed legs are in view (cosim camera-study "
                         "recommends a rig)")
    return AccuracyMap(x=x, y=x.copy(), z=float(z), phi_rad=float(phi_rad), leg_sets=tuple(sets), max_error_m=out,
                       camera=camera.as_dict(), visible=visible, reach=ok)

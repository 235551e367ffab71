"""Eq. (21) with a camera: the platform error that pixel noise causes through the image-to-direction mapping.

The paper's accuracy analysis bounds each observed direction's error by a
cone of half-angle phi; with a camera the error is not isotropic. To first
order (cosim.kinematics.camera, docs/camera.md) the fused direction of leg i
has a Gaussian error of covariance Sigma_i (rad^2, rank 2, tangent to the
sphere) proportional to the edge noise sigma_n^2: large across the line of
sight (the depth tilt, amplified by about d / 2r) and small in the image
plane. Its k-sigma confidence ellipsoid {du : du^T Sigma_i^+ du <= k^2} takes
the cone's place, and eq. (21)'s worst platform error over the product of
these ellipsoids is max_{|d| = 1} sum_i k sqrt(d^T G_i Sigma_i G_i^T d), with
M^T+ = [G_1 .. G_k]: :func:`cosim.kinematics.accuracy.worst_direction_gain`
with ``shape = k^2 Sigma``. The same first order gives the platform's
covariance G Sigma G^T (sum over the observed legs), whose largest standard
deviation is reported beside the worst case.

The image-to-direction mapping has singular configurations of its own (the
paper's last paragraph of section IV): a rod seen end-on (its image lines
shrink and their angles are undetermined), a rod far away or seen edge-on in
a way that makes its two interpretation planes nearly parallel (the gain
d / 2r grows), and a rod leaving the image or hidden. The first two make
Sigma_i grow without bound; the last two remove the leg. Positions where an
observed leg is not seen give NaN.

Equivalent angular error (to compare with the paper's 0.01 deg cone): the
project's angular noise model draws each error uniformly over the spherical
cap of half-angle phi, whose RMS angle is phi / sqrt(2) for small phi
(E[theta^2] = phi^2 / 2 for a uniform disc of radius phi). A camera whose
direction error has RMS angle sqrt(trace Sigma_i) is therefore matched, in
RMS, by the cone of half-angle phi_eq = sqrt(2 trace Sigma_i)
(:func:`equivalent_cone_rad`). The 1-sigma ellipse itself lies inside the
cone of half-angle sqrt(lambda_max(Sigma_i)).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.errors import InputError
from cosim.kinematics.accuracy import worst_direction_gain
from cosim.kinematics.camera import (VISIBILITY, EdgeModel, as_rig, leg_direction_covariance, quattro_occluders,
                                     quattro_rods)
from cosim.kinematics.geometry import DEFAULT_GEOMETRY, Geometry, leg_index, parse_legs
from cosim.kinematics.jacobians import stacked_interaction_matrix
from cosim.kinematics.quattro import inverse_kinematics


def camera_leg_covariance(P, cameras, rod_radius_m: float, edge: EdgeModel = EdgeModel(),
                          arm_radius_m: float | None = None, geometry: Geometry = DEFAULT_GEOMETRY,
                          strict: bool = True):
    """First-order covariance of every leg's measured direction at platform positions P.

    Parameters
    ----------
    P : array_like (..., 3)
        Platform positions (m).
    cameras : Camera or sequence of Camera
    rod_radius_m : float
        Radius of the parallelogram rods (m), the plant's ``rod_radius_m``.
    edge : EdgeModel
        Edge extraction, with the pixel noise ``sigma_px``.
    arm_radius_m : float, optional
        Radius of the proximal arms (m); given, they may hide rods.
    strict : bool
        False: unreachable positions give NaN instead of raising.

    Returns
    -------
    cov : ndarray (..., 4, 3, 3)
        rad^2; NaN where a leg is not seen or P unreachable.
    visible : ndarray (..., 4) bool
    status : ndarray (..., n_cam, 4, 2) int
        Every rod's visibility code (cosim.kinematics.camera.VISIBILITY).
    """
    rig = as_rig(cameras)
    P = np.asarray(P, dtype=float)
    q = inverse_kinematics(P, geometry, strict=strict)
    ok = np.all(np.isfinite(q), axis=-1)
    cov = np.full(P.shape[:-1] + (4, 3, 3), np.nan)
    visible = np.zeros(P.shape[:-1] + (4,), dtype=bool)
    status = np.zeros(P.shape[:-1] + (len(rig), 4, 2), dtype=int)
    if np.any(ok):
        rods = quattro_rods(P[ok], q[ok], geometry)
        occ = quattro_occluders(rods, rod_radius_m, arm_radius_m, geometry)
        cov[ok], visible[ok], status[ok] = leg_direction_covariance(rig, rods, rod_radius_m, edge, occ)
    return cov, visible, status


@dataclass(frozen=True)
class CameraAccuracy:
    """Eq. (21) with a camera at platform positions (arrays over the positions' shape ``...``).

    Attributes
    ----------
    max_error_m : ndarray (...)
        Worst platform position error over the observed legs' k-sigma
        direction ellipsoids (m); NaN where unreachable or a leg is unseen.
    std_m : ndarray (...)
        Largest standard deviation of the platform position (m).
    visible : ndarray (...) bool
        Every observed leg is seen.
    direction_std_rad : ndarray (..., k)
        Each observed leg's largest direction standard deviation (rad).
    direction_rms_rad : ndarray (..., k)
        Each observed leg's RMS direction error, sqrt(trace Sigma_i) (rad).
    k_sigma : float
    """

    max_error_m: np.ndarray
    std_m: np.ndarray
    visible: np.ndarray
    direction_std_rad: np.ndarray
    direction_rms_rad: np.ndarray
    k_sigma: float


def position_error(P, legs, cov, k_sigma: float = 1.0,
                   geometry: Geometry = DEFAULT_GEOMETRY) -> tuple[np.ndarray, np.ndarray]:
    """Worst-case (k-sigma ellipsoids) and largest standard deviation of the platform error.

    Parameters
    ----------
    P : array_like (..., 3)
        Reachable platform positions (m).
    legs : observed legs (1-based)
    cov : array_like (..., 4, 3, 3)
        Direction covariances of all four legs (rad^2); only the observed are used.
    k_sigma : float
        Confidence level of the ellipsoids.

    Returns
    -------
    max_error_m, std_m : ndarray (...)
    """
    legs = parse_legs(legs)
    if not (math.isfinite(k_sigma) and k_sigma > 0):
        raise InputError(f"k_sigma must be a positive number, got {k_sigma!r}")
    MT = stacked_interaction_matrix(np.asarray(P, dtype=float), legs, geometry)
    S = np.asarray(cov, dtype=float)[..., leg_index(legs), :, :]
    gain, _ = worst_direction_gain(MT, shape=k_sigma ** 2 * S)
    Sp = _platform_covariance(MT, S, len(legs))
    std = np.sqrt(np.maximum(np.linalg.eigvalsh(Sp)[..., -1], 0.0))
    return gain, std


def _platform_covariance(MT, S, k):
    G = np.linalg.pinv(MT)                                                   # (..., 3, 3k)
    Gb = G.reshape(G.shape[:-1] + (k, 3))                                   # (..., 3, k, 3)
    return np.einsum("...aic,...icd,...bid->...ab", Gb, S, Gb)


def platform_covariance(P, legs, cov, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """First-order covariance (..., 3, 3) (m^2) of the platform position that eq. (21)'s mapping M^T+ gives the
    observed legs' direction errors of covariance cov (..., 4, 3, 3) at reachable positions P (..., 3)."""
    legs = parse_legs(legs)
    MT = stacked_interaction_matrix(np.asarray(P, dtype=float), legs, geometry)
    return _platform_covariance(MT, np.asarray(cov, dtype=float)[..., leg_index(legs), :, :], len(legs))


def max_position_error_camera(P, legs, cameras, rod_radius_m: float, edge: EdgeModel = EdgeModel(),
                              k_sigma: float = 1.0, arm_radius_m: float | None = None,
                              geometry: Geometry = DEFAULT_GEOMETRY, strict: bool = True) -> CameraAccuracy:
    """Eq. (21) with the camera: the worst platform error for pixel noise ``edge.sigma_px``.

    Parameters
    ----------
    P : array_like (..., 3)
        Platform positions (m).
    legs : observed legs
    cameras : Camera or sequence of Camera
    rod_radius_m : float
    edge : EdgeModel
    k_sigma : float
        The direction errors range over their k-sigma ellipsoids (default 1).
    arm_radius_m : float, optional
        The arms may hide rods when given.
    strict : bool
        False: unreachable positions give NaN instead of raising.

    Returns
    -------
    CameraAccuracy
    """
    legs = parse_legs(legs)
    if not (math.isfinite(k_sigma) and k_sigma > 0):
        raise InputError(f"k_sigma must be a positive number, got {k_sigma!r}")
    P = np.asarray(P, dtype=float)
    cov, visible, _ = camera_leg_covariance(P, cameras, rod_radius_m, edge, arm_radius_m, geometry, strict)
    idx = leg_index(legs)
    seen = np.all(visible[..., idx], axis=-1)
    S = cov[..., idx, :, :]
    vals = np.linalg.eigvalsh(np.where(seen[..., None, None, None], S, 0.0))
    dir_std = np.where(seen[..., None], np.sqrt(np.maximum(vals[..., -1], 0.0)), np.nan)
    dir_rms = np.where(seen[..., None], np.sqrt(np.maximum(vals.sum(axis=-1), 0.0)), np.nan)
    worst = np.full(P.shape[:-1], np.nan)
    std = np.full(P.shape[:-1], np.nan)
    if np.any(seen):
        worst[seen], std[seen] = position_error(P[seen], legs, cov[seen], k_sigma, geometry)
    return CameraAccuracy(max_error_m=worst, std_m=std, visible=seen, direction_std_rad=dir_std,
                          direction_rms_rad=dir_rms, k_sigma=float(k_sigma))


def equivalent_cone_rad(cov) -> np.ndarray:
    """Half-angle (rad) of the cone whose uniform cap has the RMS angle of a direction error of
    covariance cov (..., 3, 3): sqrt(2 trace cov) (module docstring)."""
    return np.sqrt(2.0 * np.trace(np.asarray(cov, dtype=float), axis1=-2, axis2=-1))


@dataclass(frozen=True, eq=False)
class CameraSetup:
    """Everything eq. (21) with a camera needs: the rig, the edge model (with its pixel noise), the rod and
    arm radii (m) and the confidence level of the direction ellipsoids."""

    rig: tuple
    edge: EdgeModel
    rod_radius_m: float
    arm_radius_m: float | None = None
    k_sigma: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "rig", as_rig(self.rig))
        if not (math.isfinite(self.rod_radius_m) and self.rod_radius_m > 0):
            raise InputError(f"rod radius must be a positive length in m, got {self.rod_radius_m!r}")
        if not (math.isfinite(self.k_sigma) and self.k_sigma > 0):
            raise InputError(f"k_sigma must be a positive number, got {self.k_sigma!r}")

    def covariance(self, P, geometry: Geometry = DEFAULT_GEOMETRY, strict: bool = True):
        """:func:`camera_leg_covariance` for this setup."""
        return camera_leg_covariance(P, self.rig, self.rod_radius_m, self.edge, self.arm_radius_m, geometry, strict)

    def accuracy(self, P, legs, geometry: Geometry = DEFAULT_GEOMETRY, strict: bool = True) -> CameraAccuracy:
        """:func:`max_position_error_camera` for this setup."""
        return max_position_error_camera(P, legs, self.rig, self.rod_radius_m, self.edge, self.k_sigma,
                                         self.arm_radius_m, geometry, strict)

    def as_dict(self) -> dict:
        return {"cameras": [c.as_dict() for c in self.rig], "sigma_px": self.edge.sigma_px,
                "quantisation_px": self.edge.quantisation_px, "spacing_px": self.edge.spacing_px,
                "rod_radius_m": self.rod_radius_m, "arm_radius_m": self.arm_radius_m, "k_sigma": self.k_sigma}


def why_unseen(status, leg: int, rig) -> str:
    """Why leg ``leg`` (1-based) is not seen, from the status (n_cam, 4, 2) of one pose, for people."""
    parts = []
    for k, cam in enumerate(as_rig(rig)):
        reasons = [VISIBILITY[int(s)] for s in status[k, leg - 1]]
        parts.append(f"{cam.name}: " + (reasons[0] if reasons[0] == reasons[1]
                                        else f"rod 1 {reasons[0]}, rod 2 {reasons[1]}"))
    return "; ".join(parts)


def rods_unseen(status, leg: int, rig) -> str:
    """Each camera's view of both rods of leg ``leg`` (1-based), from the status (n_cam, 4, 2) of one pose
    ("cam1: rod 11 <reason>, rod 12 <reason>; cam2: ..."; '?' for a negative code: not evaluated)."""
    return "; ".join(f"{cam.name}: " + ", ".join(
        f"rod {leg}{j + 1} {VISIBILITY[status[k, leg - 1, j]] if status[k, leg - 1, j] >= 0 else '?'}"
        for j in range(2)) for k, cam in enumerate(as_rig(rig)))


def check_visibility(P, legs, setup: CameraSetup, geometry: Geometry = DEFAULT_GEOMETRY) -> None:
    """InputError naming the first observed leg the rig does not see at platform position P (3,), and why."""
    legs = parse_legs(legs)
    P = np.asarray(P, dtype=float)
    _, visible, status = setup.covariance(P, geometry)
    for leg in legs:
        if not visible[leg - 1]:
            raise InputError(
                f"the camera rig does not see leg {leg} at ({1e3 * P[0]:.1f}, {1e3 * P[1]:.1f}, {1e3 * P[2]:.1f}) mm "
                f"({why_unseen(status, leg, setup.rig)}); place the cameras so that each observed leg has a rod "
                f"inside the image, in front of the camera, unhidden and at least "
                f"{math.degrees(setup.edge.min_view_angle_rad):g} deg off its line of sight")

"""A calibrated pinhole camera that measures leg directions from the image of the rods (numpy only, no I/O).

The derivation is in docs/camera.md; the short version, with the names used below:

Frames and pixels
    A camera has its optical centre ``c`` (base frame, m) and the rotation
    ``R_base_cam`` whose columns are the camera axes in the base frame:
    x to the right of the image, y down the image, z along the optical axis
    (the OpenCV convention, the one ROS and Foxglove calibrations use). A point
    X has camera coordinates X_cam = R_base_cam^T (X - c) and, in front of the
    camera (z_cam > 0), pixel coordinates (u, v) = f_px (x, y) / z + (c_u, c_v).
    Pixel (i, j) (column i, row j, from the top left) is centred on (i, j):
    the image spans [-0.5, W - 0.5] x [-0.5, H - 0.5] px. K is the usual
    3 x 3 matrix, f_px = focal length / pixel size (square pixels).

Image lines and interpretation planes
    A homogeneous image line l = (a_u, a_v, l_3), a point p on it when
    l . (p, 1) = 0, is scaled to |(a_u, a_v)| = 1, so l . (p, 1) is the signed
    distance from p to the line in pixels. The plane through c that projects
    onto l (its interpretation plane) has the base-frame normal
    n ~ R_base_cam K^T l; conversely l ~ K^-T R_base_cam^T n.

A rod's apparent contour
    A rod of radius r with axis through B and C (u = (C - B)/|C - B|) is a
    cylinder; seen from c it is bounded by the two planes through c tangent
    to it. With w = B - c, d the distance from c to the axis line,
    e1 = (w - (w.u) u)/d and e2 = u x e1, their unit normals are
    n_1,2 = (r/d) e1 +- s e2, s = sqrt(1 - r^2/d^2), each with n.(B - c) = r,
    and they touch the cylinder along the contour generators B - r n_j + t u.
    n_1 x n_2 = -2 (r/d) s u: the direction is the normalised cross product,
    and |n_1 x n_2| = 2 (r/d) s, about 2r/d, is the angle between the planes.

The sign of the direction
    The cross product gives u up to its sign. The camera knows which end of
    a rod is the arm end B (the elbow is in the image beside it, and it moves
    little from frame to frame), so it knows the order of the edge points
    along the rod; with rays r_0, r_1 to the first and last edge point
    (from the B end), (r_0 x u) . (r_0 x r_1) > 0 for the true u (see
    docs/camera.md), which fixes the sign from the image alone.

Edges, line fit, first order
    Edge points are placed every ``spacing_px`` along the visible part of each
    contour line (inside the image, in front of the camera, not hidden by
    another rod or an arm), Gaussian noise of sigma_px per coordinate is
    added, then quantisation to a grid of ``quantisation_px``. A total-least-
    squares fit gives each line; to first order its covariance is
    sigma_n^2 (v v^T / S2 + e_3 e_3^T / N) with v = (t, -t . m), t the line's
    unit tangent, m the centroid, N the number of points, S2 the sum of their
    squared distances from the centroid along the line, and
    sigma_n^2 = sigma_px^2 + quantisation_px^2 / 12. Only the lines' angles
    matter for the direction to first order (a line's offset moves its plane
    about an axis parallel to u), and their common-mode error is amplified by
    about d / (2 r): the rod's tilt in depth comes from the convergence of its
    two edges.

Two rods per leg
    The parallelogram's two rods stay parallel, so both measure u_i; each
    visible rod is an independent measurement and they are fused (with any
    other camera's) by their information: the first-order covariances are
    inverted in the plane tangent to u and added (:func:`fuse_directions`).

Shapes: points (..., 3) in m, base frame; pixels (..., 2) in px; directions
unit (..., 3); covariances (..., 3, 3) in rad^2 (of the tangent components).
Per-leg arrays have the leg on axis -2 (0-based: leg 1 is index 0) and rods
(j = 1, 2 at -w/2, +w/2 along y_i, as in the MuJoCo plant) next.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from cosim.errors import InputError
from cosim.kinematics.geometry import DEFAULT_GEOMETRY, N_LEGS, Geometry
from cosim.kinematics.jacobians import skew, tangent_basis
from cosim.kinematics.quattro import inverse_kinematics, leg_points

#: a common industrial sensor's pixel pitch; only f / pixel size enters the geometry
DEFAULT_PIXEL_SIZE_M = 3.45e-6
N_RODS = 2
_SIDES = (-1.0, 1.0)            # rod j = 1, 2 at -w/2, +w/2 along y_i (the plant's two-rod model)

#: visibility codes of a rod seen by a camera (index into VISIBILITY)
VISIBLE, INSIDE, END_ON, BEHIND, OUTSIDE, TOO_THIN, OCCLUDED, TOO_FEW = range(8)
VISIBILITY = ("visible", "camera inside the rod's cylinder", "seen end-on", "behind the camera",
              "outside the image", "narrower than the edge detector resolves", "hidden by another part",
              "too few edge points in the image")


def _resolution(value, shape_error: bool = True) -> tuple[int, int]:
    """(width, height) in px from ``value``, or InputError unless they are two whole numbers >= 2.

    ``shape_error``: a ``value`` that is not two numbers gets its own message (else the common one).
    """
    try:
        w, h = (int(v) for v in value)
        whole = all(float(v) == int(v) for v in value)
    except (TypeError, ValueError):
        if shape_error:
            raise InputError(f"camera intrinsics: resolution_px must be (width, height) in px, "
                             f"got {value!r}") from None
        whole = False
    if not whole or w < 2 or h < 2:
        raise InputError(f"camera intrinsics: resolution_px must be two whole numbers >= 2 (px), got {value!r}")
    return w, h


# -- the camera ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics with square pixels.

    Attributes
    ----------
    focal_length_m : float
        Focal length (m).
    pixel_size_m : float
        Pixel pitch (m).
    resolution_px : (int, int)
        Image width and height (px).
    principal_point_px : (float, float), optional
        (c_u, c_v) in px; default the image centre ((W - 1)/2, (H - 1)/2).
    """

    focal_length_m: float
    pixel_size_m: float
    resolution_px: tuple[int, int]
    principal_point_px: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("focal_length_m", "pixel_size_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (math.isfinite(value) and value > 0):
                raise InputError(f"camera intrinsics: {name} must be a positive length in m, got {value!r}")
        w, h = _resolution(self.resolution_px)
        object.__setattr__(self, "resolution_px", (w, h))
        pp = ((w - 1) / 2, (h - 1) / 2) if self.principal_point_px is None else self.principal_point_px
        try:
            cu, cv = (float(v) for v in pp)
        except (TypeError, ValueError):
            raise InputError(f"camera intrinsics: principal_point_px must be (c_u, c_v) in px, got {pp!r}") from None
        if not (math.isfinite(cu) and math.isfinite(cv)):
            raise InputError(f"camera intrinsics: principal_point_px must be finite, got {pp!r}")
        object.__setattr__(self, "principal_point_px", (cu, cv))

    @classmethod
    def from_fov(cls, fov_rad: float, resolution_px=(640, 480), pixel_size_m: float = DEFAULT_PIXEL_SIZE_M,
                 axis: str = "horizontal") -> "Intrinsics":
        """Intrinsics whose image spans ``fov_rad`` across its width (or height), principal point centred."""
        if not (math.isfinite(fov_rad) and 0 < fov_rad < math.pi):
            raise InputError(f"camera field of view must be in (0, 180) degrees, got {math.degrees(fov_rad)!r}")
        if axis not in ("horizontal", "vertical"):
            raise InputError(f"field-of-view axis must be 'horizontal' or 'vertical', got {axis!r}")
        w, h = _resolution(resolution_px, shape_error=False)
        span = w if axis == "horizontal" else h
        f_px = 0.5 * span / math.tan(0.5 * fov_rad)
        return cls(focal_length_m=f_px * pixel_size_m, pixel_size_m=pixel_size_m, resolution_px=(w, h))

    @property
    def f_px(self) -> float:
        """Focal length in pixels."""
        return self.focal_length_m / self.pixel_size_m

    @property
    def width_px(self) -> int:
        return self.resolution_px[0]

    @property
    def height_px(self) -> int:
        return self.resolution_px[1]

    @property
    def fov_rad(self) -> tuple[float, float]:
        """Horizontal and vertical field of view (rad), for a centred principal point."""
        return (2 * math.atan(0.5 * self.width_px / self.f_px), 2 * math.atan(0.5 * self.height_px / self.f_px))

    @property
    def K(self) -> np.ndarray:
        """The 3 x 3 camera matrix (px)."""
        f, (cu, cv) = self.f_px, self.principal_point_px
        return np.array([[f, 0.0, cu], [0.0, f, cv], [0.0, 0.0, 1.0]])

    def replace(self, **changes) -> "Intrinsics":
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        return {"focal_length_m": self.focal_length_m, "pixel_size_m": self.pixel_size_m,
                "resolution_px": list(self.resolution_px), "principal_point_px": list(self.principal_point_px),
                "f_px": self.f_px}


def _unit(v, axis=-1):
    return v / np.linalg.norm(v, axis=axis, keepdims=True)


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera fixed in the base frame.

    Attributes
    ----------
    position_m : ndarray (3,)
        Optical centre c (m, base frame).
    R_base_cam : ndarray (3, 3)
        Columns: the camera's x (image right), y (image down) and z (optical
        axis) in the base frame; X_cam = R_base_cam^T (X - c).
    intrinsics : Intrinsics
    name : str
    """

    position_m: np.ndarray
    R_base_cam: np.ndarray
    intrinsics: Intrinsics
    name: str = "camera"

    def __post_init__(self) -> None:
        c = np.array(self.position_m, dtype=float)
        R = np.array(self.R_base_cam, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise InputError(f"camera {self.name}: position must be three finite coordinates in m, got {c!r}")
        if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                or np.linalg.det(R) < 0:
            raise InputError(f"camera {self.name}: R_base_cam must be a rotation matrix (orthonormal, det +1)")
        if not isinstance(self.intrinsics, Intrinsics):
            raise InputError(f"camera {self.name}: intrinsics must be an Intrinsics, got "
                             f"{type(self.intrinsics).__name__}")
        for name, value in (("position_m", c), ("R_base_cam", R)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def look_at(cls, position_m, target_m, intrinsics: Intrinsics, up_base=(0.0, 0.0, 1.0),
                name: str = "camera") -> "Camera":
        """A camera at ``position_m`` whose optical axis passes through ``target_m``, with the
        base direction ``up_base`` pointing up the image (it must not be along the optical axis)."""
        c = np.asarray(position_m, dtype=float)
        z = np.asarray(target_m, dtype=float) - c
        if not np.linalg.norm(z) > 0:
            raise InputError(f"camera {name}: the target must differ from the camera position")
        z = z / np.linalg.norm(z)
        up = np.asarray(up_base, dtype=float)
        down = -(up - (up @ z) * z)
        if not np.linalg.norm(down) > 1e-9 * max(np.linalg.norm(up), 1e-300):
            raise InputError(f"camera {name}: up_base {tuple(float(v) for v in up)} is along the optical axis; give an image-up "
                             "direction that is not")
        y = down / np.linalg.norm(down)
        return cls(position_m=c, R_base_cam=np.column_stack([np.cross(y, z), y, z]), intrinsics=intrinsics,
                   name=name)

    def replace(self, **changes) -> "Camera":
        return dataclasses.replace(self, **changes)

    def to_camera(self, X) -> np.ndarray:
        """Camera coordinates (..., 3) of base-frame points X (..., 3) (m)."""
        return (np.asarray(X, dtype=float) - self.position_m) @ self.R_base_cam

    def project(self, X):
        """Pixel coordinates (..., 2) and depth z_cam (...,) (m) of points X (..., 3).

        Points behind the camera (depth <= 0) get pixel coordinates too (those
        of the mirrored point); callers test the depth.
        """
        Xc = self.to_camera(X)
        k = self.intrinsics
        uv = k.f_px * Xc[..., :2] / Xc[..., 2:3] + np.asarray(k.principal_point_px)
        return uv, Xc[..., 2]

    def rays(self, uv) -> np.ndarray:
        """Unit rays (..., 3) in the base frame through pixels uv (..., 2)."""
        k = self.intrinsics
        uv = np.asarray(uv, dtype=float)
        xy = (uv - np.asarray(k.principal_point_px)) / k.f_px
        d = np.concatenate([xy, np.ones(uv.shape[:-1] + (1,))], axis=-1) @ self.R_base_cam.T
        return _unit(d)

    def in_image(self, uv) -> np.ndarray:
        """(...,) bool: pixel coordinates inside the image rectangle."""
        w, h = self.intrinsics.resolution_px
        uv = np.asarray(uv)
        return (uv[..., 0] >= -0.5) & (uv[..., 0] <= w - 0.5) & (uv[..., 1] >= -0.5) & (uv[..., 1] <= h - 0.5)

    def as_dict(self) -> dict:
        return {"name": self.name, "position_m": self.position_m.tolist(), "R_base_cam": self.R_base_cam.tolist(),
                "intrinsics": self.intrinsics.as_dict()}


#: the camera study's recommendation (cosim.analysis.camera_study; reasons in docs/camera.md): two cameras on
#: posts 1.5 m from the z axis at azimuths 0 and 180 deg (between legs 2 and 3, and 1 and 4), at the height of the
#: motor axes, looking at (0, 0, -0.6) m; 2048 x 1536 px over a 60 deg horizontal field (the study's fitted
#: lens, 58.8 deg, rounded up to keep a margin)
DEFAULT_RIG_AZIMUTHS_DEG = (0.0, 180.0)
DEFAULT_RIG_HEIGHT_M = 0.0
DEFAULT_RIG_RADIUS_M = 1.5
DEFAULT_RIG_TARGET_M = (0.0, 0.0, -0.6)
DEFAULT_RIG_FOV_DEG = 60.0
DEFAULT_RIG_RESOLUTION_PX = (2048, 1536)


def post_camera(azimuth_rad: float, height_m: float, radius_m: float, target_m, intrinsics: Intrinsics,
                name: str = "camera") -> Camera:
    """A camera on a post at horizontal radius ``radius_m`` and azimuth (from x, about z), at height
    ``height_m``, looking at ``target_m`` with the base z up the image."""
    if not (math.isfinite(radius_m) and radius_m > 0):
        raise InputError(f"camera {name}: post radius must be positive in m, got {radius_m!r}")
    position = np.array([radius_m * math.cos(azimuth_rad), radius_m * math.sin(azimuth_rad), float(height_m)])
    return Camera.look_at(position, target_m, intrinsics, name=name)


def default_rig(resolution_px=None, fov_rad: float | None = None) -> tuple[Camera, ...]:
    """The recommended rig (DEFAULT_RIG_*), optionally at another resolution or field of view."""
    res = DEFAULT_RIG_RESOLUTION_PX if resolution_px is None else tuple(resolution_px)
    fov = math.radians(DEFAULT_RIG_FOV_DEG) if fov_rad is None else fov_rad
    intr = Intrinsics.from_fov(fov, res)
    return tuple(post_camera(math.radians(a), DEFAULT_RIG_HEIGHT_M, DEFAULT_RIG_RADIUS_M, DEFAULT_RIG_TARGET_M,
                             intr, name=f"cam{k + 1}") for k, a in enumerate(DEFAULT_RIG_AZIMUTHS_DEG))


def rotation_exp(w) -> np.ndarray:
    """exp([w]x) (Rodrigues): the rotation by |w| rad about w."""
    w = np.asarray(w, dtype=float)
    a = float(np.linalg.norm(w))
    if a == 0.0:
        return np.eye(3)
    K = skew(w / a)
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * (K @ K)


def miscalibrated(camera: Camera, position_error_m=(0.0, 0.0, 0.0), rotation_error_rad=(0.0, 0.0, 0.0),
                  focal_length_error_m: float = 0.0, principal_point_error_px=(0.0, 0.0)) -> Camera:
    """The camera a measurement believes in when its calibration is off by these errors.

    Position: ``position_m + position_error_m`` (base frame). Orientation:
    ``R_base_cam exp([w]x)``, w = ``rotation_error_rad`` in the camera's frame.
    Focal length: ``focal_length_m + focal_length_error_m`` over the same pixel
    pitch. Principal point: ``principal_point_px + principal_point_error_px``.
    """
    k = camera.intrinsics
    f = k.focal_length_m + float(focal_length_error_m)
    if not (math.isfinite(f) and f > 0):
        raise InputError(f"camera {camera.name}: the focal length with its calibration error, {f!r} m, must be "
                         "positive")
    pp = np.asarray(k.principal_point_px, dtype=float) + np.asarray(principal_point_error_px, dtype=float)
    intr = k.replace(focal_length_m=f, principal_point_px=(float(pp[0]), float(pp[1])))
    R = camera.R_base_cam @ rotation_exp(rotation_error_rad)
    return Camera(position_m=camera.position_m + np.asarray(position_error_m, dtype=float), R_base_cam=R,
                  intrinsics=intr, name=camera.name)


def as_rig(cameras) -> tuple[Camera, ...]:
    """A camera or a sequence of cameras as a tuple; InputError when empty or not cameras."""
    if isinstance(cameras, Camera):
        return (cameras,)
    rig = tuple(cameras)
    if not rig or not all(isinstance(c, Camera) for c in rig):
        raise InputError("a camera rig must be one or more Camera objects")
    return rig


# -- planes, lines, directions -----------------------------------------------------------------------
def tangent_planes(c, B, C, radius_m: float):
    """The two interpretation planes through the optical centre tangent to a rod's cylinder.

    Parameters
    ----------
    c : array_like (..., 3)
        Optical centre (m, base frame).
    B, C : array_like (..., 3)
        Two points of the rod's axis, C - B along the rod (m).
    radius_m : float
        Rod radius (m).

    Returns
    -------
    n : ndarray (..., 2, 3)
        Unit normals n_1, n_2 = (r/d) e1 +- s e2, with n_j . (B - c) = r and
        n_1 x n_2 = -2 (r/d) s u (docs/camera.md). NaN where d <= r.
    d : ndarray (...,)
        Distance from c to the axis line (m).
    """
    c, B, C = (np.asarray(a, dtype=float) for a in (c, B, C))
    u = _unit(C - B)
    w = B - c
    w_perp = w - np.sum(w * u, axis=-1, keepdims=True) * u
    d = np.linalg.norm(w_perp, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        e1 = w_perp / d[..., None]
        e2 = np.cross(u, e1)
        eps = radius_m / d
        s = np.sqrt(1.0 - eps * eps)
    n = np.stack([eps[..., None] * e1 + s[..., None] * e2, eps[..., None] * e1 - s[..., None] * e2], axis=-2)
    return n, d


def contour_generators(c, B, C, radius_m: float) -> np.ndarray:
    """End points of the two contour generators, the lines where the planes touch the rod.

    Returns (..., 2, 2, 3): ``[..., j, 0]`` = B - r n_j and ``[..., j, 1]`` = C - r n_j (m).
    """
    n, _ = tangent_planes(c, B, C, radius_m)
    B, C = np.asarray(B, dtype=float), np.asarray(C, dtype=float)
    return np.stack([B[..., None, :] - radius_m * n, C[..., None, :] - radius_m * n], axis=-2)


def plane_to_line(camera: Camera, n) -> np.ndarray:
    """Image line (..., 3) of the plane through the optical centre with base-frame normal n (..., 3).

    l ~ K^-T R_base_cam^T n, scaled so that |l[:2]| = 1 (l . (p, 1) is then
    the signed distance in px); its sign follows n.
    """
    nc = np.asarray(n, dtype=float) @ camera.R_base_cam
    f, (cu, cv) = camera.intrinsics.f_px, camera.intrinsics.principal_point_px
    l = np.stack([nc[..., 0], nc[..., 1], f * nc[..., 2] - cu * nc[..., 0] - cv * nc[..., 1]], axis=-1)
    return l / np.linalg.norm(l[..., :2], axis=-1, keepdims=True)


def line_to_plane(camera: Camera, l) -> np.ndarray:
    """Unit base-frame normal (..., 3) of the interpretation plane of image line l (..., 3): ~ R K^T l."""
    g, _ = _line_to_plane_raw(camera, l)
    return _unit(g)


def _line_to_plane_raw(camera, l):
    l = np.asarray(l, dtype=float)
    f, (cu, cv) = camera.intrinsics.f_px, camera.intrinsics.principal_point_px
    gc = np.stack([f * l[..., 0], f * l[..., 1], cu * l[..., 0] + cv * l[..., 1] + l[..., 2]], axis=-1)
    return gc @ camera.R_base_cam.T, gc


def line_to_plane_jacobian(camera: Camera, l) -> np.ndarray:
    """d n / d l (..., 3, 3) of :func:`line_to_plane`: (I - n n^T) / |g| R K^T, g = R K^T l."""
    g, _ = _line_to_plane_raw(camera, l)
    norm = np.linalg.norm(g, axis=-1)
    n = g / norm[..., None]
    P = (np.eye(3) - n[..., :, None] * n[..., None, :]) / norm[..., None, None]
    return P @ camera.R_base_cam @ camera.intrinsics.K.T


def direction_from_planes(n1, n2, ray_first, ray_last) -> np.ndarray:
    """The rod direction from its two interpretation planes, oriented from the rod's B end.

    Parameters
    ----------
    n1, n2 : array_like (..., 3)
        The planes' normals (any length, any sign).
    ray_first, ray_last : array_like (..., 3)
        Rays (base frame, any length) through an image point of the rod near
        its B end and one farther along it, e.g. the first and last edge points.

    Returns
    -------
    u : ndarray (..., 3)
        n1 x n2 normalised, with the sign for which
        (ray_first x u) . (ray_first x ray_last) > 0.
    """
    m = np.cross(n1, n2)
    u = _unit(m)
    r0 = np.asarray(ray_first, dtype=float)
    side = np.sum(np.cross(r0, u) * np.cross(r0, np.asarray(ray_last, dtype=float)), axis=-1)
    return np.where(side[..., None] < 0, -u, u)


def direction_jacobians(n1, n2, u):
    """d u / d n1 and d u / d n2 (each (..., 3, 3)) of the normalised, oriented cross product at u.

    u = sigma m / |m| with m = n1 x n2 and sigma = +-1 the orientation, so
    du = (I - u u^T) sigma dm / |m| and dm = -[n2]x dn1 + [n1]x dn2.
    """
    m = np.cross(n1, n2)
    norm = np.linalg.norm(m, axis=-1)
    sigma = np.sign(np.sum(m * u, axis=-1))
    P = (np.eye(3) - u[..., :, None] * u[..., None, :]) * (sigma / norm)[..., None, None]
    return -P @ skew(n2), P @ skew(n1)


def angle_between(u, v) -> np.ndarray:
    """Angle (rad) between directions u and v (..., 3), accurate at small angles."""
    u, v = np.asarray(u, dtype=float), np.asarray(v, dtype=float)
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.sum(u * v, axis=-1))


# -- the line fit --------------------------------------------------------------------------------------
def fit_line(points_px) -> np.ndarray:
    """Total-least-squares line through edge points.

    Parameters
    ----------
    points_px : array_like (..., n, 2), n >= 2
        Edge points in px, in their order along the rod.

    Returns
    -------
    l : ndarray (..., 3)
        (a_u, a_v, -a . m) with a the unit normal, m the centroid; a is the
        tangent t (the principal direction of the scatter, oriented from the
        first point to the last) turned by +90 degrees, (-t_v, t_u).
    """
    t, a, m, _ = _tls(np.asarray(points_px, dtype=float))
    return np.concatenate([a, -np.sum(a * m, axis=-1, keepdims=True)], axis=-1)


def _tls(p):
    """Tangent t, normal a, centroid m (each (..., 2)) and scatter eigenvalues (..., 2), ascending.

    The 2 x 2 scatter matrix [[Sxx, Sxy], [Sxy, Syy]] has its principal axis at
    the angle atan2(2 Sxy, Sxx - Syy) / 2 (closed form, no eigen-solver).
    """
    m = p.mean(axis=-2)
    q = p - m[..., None, :]
    sxx = np.sum(q[..., 0] ** 2, axis=-1)
    syy = np.sum(q[..., 1] ** 2, axis=-1)
    sxy = np.sum(q[..., 0] * q[..., 1], axis=-1)
    phi = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    t = np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    flip = np.sum(t * (p[..., -1, :] - p[..., 0, :]), axis=-1) < 0
    t = np.where(flip[..., None], -t, t)
    a = np.stack([-t[..., 1], t[..., 0]], axis=-1)
    mean, half = 0.5 * (sxx + syy), np.hypot(0.5 * (sxx - syy), sxy)
    return t, a, m, np.stack([mean - half, mean + half], axis=-1)


def fit_line_jacobian(points_px) -> np.ndarray:
    """d l / d p_k (..., n, 3, 2) of :func:`fit_line` at points (..., n, 2), noise-free or not.

    With q_k = p_k - m, eta_k = a . q_k, s_k = t . q_k and the scatter
    matrix's eigenvalues lambda_1 < lambda_2 (first-order perturbation of its
    smallest eigenvector): da = t (eta_k t + s_k a)^T dp_k / (lambda_1 - lambda_2)
    and d(-a . m) = -m . da - a . dp_k / n.
    """
    p = np.asarray(points_px, dtype=float)
    t, a, m, lam = _tls(p)
    q = p - m[..., None, :]
    eta = np.sum(q * a[..., None, :], axis=-1)
    s = np.sum(q * t[..., None, :], axis=-1)
    g = (eta[..., None] * t[..., None, :] + s[..., None] * a[..., None, :]) \
        / (lam[..., 0] - lam[..., 1])[..., None, None]                           # (..., n, 2)
    n = p.shape[-2]
    top = t[..., None, :, None] * g[..., :, None, :]                             # (..., n, 2, 2)
    bottom = -np.sum(m * t, axis=-1)[..., None, None] * g - a[..., None, :] / n   # (..., n, 2)
    return np.concatenate([top, bottom[..., None, :]], axis=-2)


def line_covariance_from_points(points_px, sigma_n_px: float) -> np.ndarray:
    """First-order covariance (..., 3, 3) of the line fitted to points (..., n, 2) for independent
    isotropic point noise of sigma_n_px per coordinate.

    sigma^2 sum_k J_k J_k^T with J_k from :func:`fit_line_jacobian`; summed in
    closed form, because sum_k g_k = 0 and sum_k |g_k|^2 = (lambda_1 + lambda_2)
    / (lambda_2 - lambda_1)^2: sigma^2 (G v v^T + e_3 e_3^T / n), v = (t, -t . m).
    For points on a line lambda_1 = 0 and G = 1 / S2 (:func:`line_covariance_from_moments`).
    """
    p = np.asarray(points_px, dtype=float)
    t, _, m, lam = _tls(p)
    G = (lam[..., 0] + lam[..., 1]) / (lam[..., 1] - lam[..., 0]) ** 2
    return line_covariance_from_moments(t, m, p.shape[-2], 1.0 / G, sigma_n_px)


def line_covariance_from_moments(t, m, N, S2, sigma_n_px) -> np.ndarray:
    """First-order covariance (..., 3, 3) of a line fitted to N points lying on it.

    t (..., 2): unit tangent; m (..., 2): centroid (px); N (...): number of
    points; S2 (...): sum of their squared distances from m (px^2). Equals
    :func:`line_covariance_from_points` for points on the line:
    sigma^2 (v v^T / S2 + e3 e3^T / N) with v = (t, -t . m).
    """
    t, m = np.asarray(t, dtype=float), np.asarray(m, dtype=float)
    v = np.concatenate([t, -np.sum(t * m, axis=-1, keepdims=True)], axis=-1)
    e3 = np.zeros(3)
    e3[2] = 1.0
    s2 = np.asarray(sigma_n_px, dtype=float) ** 2
    return s2[..., None, None] * (v[..., :, None] * v[..., None, :] / np.asarray(S2)[..., None, None]
                                  + e3[:, None] * e3[None, :] / np.asarray(N)[..., None, None])


# -- the edge model -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EdgeModel:
    """How edge points are extracted along a rod's contour lines (px, m, rad).

    Attributes
    ----------
    sigma_px : float
        Standard deviation of the Gaussian noise on each coordinate of each
        edge point (px).
    quantisation_px : float
        Edge coordinates are rounded to multiples of this (px; 0: none, 1:
        pixel centres, 0.1: a detector with a tenth of a pixel resolution).
    spacing_px : float
        Distance between successive edge points along a line (px).
    end_margin_m : float
        Length left out at each end of a rod (the ball joints) (m).
    min_points : int
        Fewest edge points per line for the rod to count as visible.
    min_width_px : float
        Narrowest rod image (distance between its two lines) the edge
        detector resolves (px).
    min_view_angle_rad : float
        A rod whose axis is within this angle of the ray to its midpoint is
        seen end-on (rad).
    near_m : float
        Nearest depth that is imaged (m).
    """

    sigma_px: float = 0.5
    quantisation_px: float = 0.0
    spacing_px: float = 1.0
    end_margin_m: float = 0.025
    min_points: int = 20
    min_width_px: float = 2.0
    min_view_angle_rad: float = math.radians(5.0)
    near_m: float = 0.01

    def __post_init__(self) -> None:
        checks = (("sigma_px", self.sigma_px, True), ("quantisation_px", self.quantisation_px, True),
                  ("spacing_px", self.spacing_px, False), ("end_margin_m", self.end_margin_m, True),
                  ("min_width_px", self.min_width_px, True), ("min_view_angle_rad", self.min_view_angle_rad, True),
                  ("near_m", self.near_m, False))
        for name, value, zero_ok in checks:
            if isinstance(value, bool) or not math.isfinite(value) or value < 0 or (value == 0 and not zero_ok):
                kind = "non-negative" if zero_ok else "positive"
                raise InputError(f"edge model: {name} must be a {kind} number, got {value!r}")
        if not (isinstance(self.min_points, int) and self.min_points >= 2):
            raise InputError(f"edge model: min_points must be a whole number >= 2, got {self.min_points!r}")
        if self.min_view_angle_rad >= math.pi / 2:
            raise InputError("edge model: min_view_angle_rad must be below 90 degrees")

    @property
    def sigma_n_px(self) -> float:
        """Noise per coordinate with the quantisation counted as uniform: sqrt(sigma^2 + q^2/12) (px)."""
        return math.sqrt(self.sigma_px ** 2 + self.quantisation_px ** 2 / 12.0)

    def replace(self, **changes) -> "EdgeModel":
        return dataclasses.replace(self, **changes)


# -- the Quattro's rods and what may hide them ----------------------------------------------------------
def quattro_rods(P, q=None, geometry: Geometry = DEFAULT_GEOMETRY) -> np.ndarray:
    """Axis end points of the eight rods, (..., 4, 2, 2, 3): [leg, rod j, (B_ij, C_ij), xyz] (m).

    Rod j of leg i runs from B_ij = B_i -/+ (w/2) y_i to C_ij = C_i -/+ (w/2) y_i
    (w = geometry.rod_spacing), parallel to u_i. With ``q=None`` the angles
    come from the inverse kinematics of P.
    """
    P = np.asarray(P, dtype=float)
    if q is None:
        q = inverse_kinematics(P, geometry)
    _, B, C = leg_points(P, q, geometry)
    off = np.stack([side * 0.5 * geometry.rod_spacing * geometry.y for side in _SIDES], axis=-2)  # (4, 2, 3)
    return np.stack([B[..., :, None, :] + off, C[..., :, None, :] + off], axis=-2)


@dataclass(frozen=True, eq=False)
class Occluders:
    """Capsules that can hide an edge point: segments (..., n, 2, 3) (m) and radii (n,) (m).

    ``rod_index[k]`` is the flat rod index 2 i + j of capsule k if it is a rod, -1 otherwise
    (a rod never hides its own contour).
    """

    segments: np.ndarray
    radii: np.ndarray
    rod_index: np.ndarray


def quattro_occluders(rods, rod_radius_m: float, arm_radius_m: float | None = None,
                      geometry: Geometry = DEFAULT_GEOMETRY) -> Occluders:
    """The eight rods and, with ``arm_radius_m``, the four proximal arms A_i B_i as capsules.

    rods: (..., 4, 2, 2, 3) from :func:`quattro_rods` (or the plant's rod ends).
    The platform, the motors and the elbow bars are not modelled (docs/camera.md).
    """
    rods = np.asarray(rods, dtype=float)
    batch = rods.shape[:-4]
    seg = rods.reshape(batch + (2 * N_LEGS, 2, 3))
    radii = [rod_radius_m] * (2 * N_LEGS)
    index = list(range(2 * N_LEGS))
    if arm_radius_m is not None:
        B = rods[..., :, :, 0, :].mean(axis=-2)                              # (..., 4, 3)
        A = np.broadcast_to(geometry.A, B.shape)
        seg = np.concatenate([seg, np.stack([A, B], axis=-2)], axis=-3)
        radii += [arm_radius_m] * N_LEGS
        index += [-1] * N_LEGS
    return Occluders(segments=seg, radii=np.asarray(radii, dtype=float), rod_index=np.asarray(index))


def _segment_distance(p1, q1, p2, q2):
    """Distance between segments [p1, q1] and [p2, q2] (broadcast over leading axes), all (..., 3).

    The clamped closest-point construction (e.g. Ericson, Real-Time Collision
    Detection, section 5.1.9); both segments must have positive length.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.sum(d1 * d1, axis=-1)
    e = np.sum(d2 * d2, axis=-1)
    f = np.sum(d2 * r, axis=-1)
    c = np.sum(d1 * r, axis=-1)
    b = np.sum(d1 * d2, axis=-1)
    denom = a * e - b * b
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(denom > 1e-12 * a * e, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / e
        s = np.where(t < 0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1, np.clip((b - c) / a, 0.0, 1.0), s))
        t = np.clip(t, 0.0, 1.0)
    diff = (p1 + s[..., None] * d1) - (p2 + t[..., None] * d2)
    return np.linalg.norm(diff, axis=-1)


def occluded(c, X, occ: Occluders, rod_flat_index) -> np.ndarray:
    """(..., m) bool: the segment from the optical centre c (3,) to each point X (..., m, 3) passes
    within an occluder's radius (other than rod ``rod_flat_index``, (...,) int or int).

    ``occ.segments`` is (..., n, 2, 3) with leading axes that broadcast with X's.
    Every segment starts at c, so in the closest-point construction of
    :func:`_segment_distance` (ray d1 = X - c, occluder from A with d2 = B - A,
    p2 = A - c) only d1 . p2 and d1 . d2 depend on both: two matrix products,
    the rest per ray or per occluder, and the squared distance
    |s d1 - p2 - t d2|^2 expanded in those dot products.
    """
    c = np.asarray(c, dtype=float)
    d1 = np.asarray(X, dtype=float) - c                                     # (..., m, 3)
    A, B = occ.segments[..., 0, :], occ.segments[..., 1, :]                 # (..., n, 3)
    p2, d2 = A - c, B - A
    a = np.sum(d1 * d1, axis=-1)[..., :, None]                              # (..., m, 1)
    e = np.sum(d2 * d2, axis=-1)[..., None, :]                              # (..., 1, n)
    f = np.sum(d2 * p2, axis=-1)[..., None, :]
    pp = np.sum(p2 * p2, axis=-1)[..., None, :]
    cp = d1 @ np.swapaxes(p2, -1, -2)                                       # d1 . p2, (..., m, n)
    b = d1 @ np.swapaxes(d2, -1, -2)                                        # d1 . d2
    denom = a * e - b * b
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(denom > 1e-12 * a * e, np.clip((cp * e - b * f) / denom, 0.0, 1.0), 0.0)
        t = (b * s - f) / e
        s = np.where(t < 0, np.clip(cp / a, 0.0, 1.0), np.where(t > 1, np.clip((b + cp) / a, 0.0, 1.0), s))
        t = np.clip(t, 0.0, 1.0)
    dist2 = s * s * a - 2 * s * t * b + t * t * e - 2 * s * cp + 2 * t * f + pp
    hit = dist2 < occ.radii ** 2
    index = np.asarray(rod_flat_index)[..., None, None]
    own = (occ.rod_index == index) & (index >= 0)          # -1: not a rod, nothing to leave out
    return np.any(hit & ~own, axis=-1)


# -- one rod in one camera: the visible part of its two contour lines -----------------------------------
@dataclass(frozen=True, eq=False)
class RodGeometry:
    """What a camera sees of rods, before edge extraction (arrays over the rods' batch shape ``...``).

    Attributes
    ----------
    status : ndarray (...) int
        VISIBLE or the first reason it is not (before occlusion; see VISIBILITY).
    planes : ndarray (..., 2, 3)
        True interpretation planes' normals (base frame).
    lines : ndarray (..., 2, 3)
        Their image lines (|l[:2]| = 1).
    generators : ndarray (..., 2, 2, 3)
        End points of the imaged part of each contour generator (after the end
        margins and the near-plane clip) (m).
    pa_px, pb_px : ndarray (..., 2, 2)
        Image of those ends (px).
    s_range : ndarray (..., 2, 2)
        Fractions [lo, hi] of the image segment pa -> pb inside the image.
    length_px : ndarray (..., 2)
        Length of the visible part of each image line (px).
    width_px : ndarray (...)
        Distance between the two lines at the middle of the first (px).
    distance_m : ndarray (...)
        Distance from the optical centre to the axis (m).
    """

    status: np.ndarray
    planes: np.ndarray
    lines: np.ndarray
    generators: np.ndarray
    pa_px: np.ndarray
    pb_px: np.ndarray
    s_range: np.ndarray
    length_px: np.ndarray
    width_px: np.ndarray
    distance_m: np.ndarray

    def stations(self, camera: Camera, s):
        """Image points (..., 2, m, 2) and their 3D points on the generators (..., 2, m, 3) at
        image fractions s (..., 2, m) of pa -> pb."""
        s = np.asarray(s, dtype=float)
        pa, pb = self.pa_px[..., None, :], self.pb_px[..., None, :]
        p = pa + s[..., None] * (pb - pa)
        G0, G1 = self.generators[..., 0, :], self.generators[..., 1, :]
        za = camera.to_camera(G0)[..., 2][..., None]
        zb = camera.to_camera(G1)[..., 2][..., None]
        # image fraction s -> fraction tau along the 3D segment: the projection is a
        # Moebius map of the line parameter, s = tau z_b / z(tau) (docs/camera.md)
        tau = s * za / ((1.0 - s) * zb + s * za)
        X = G0[..., None, :] + tau[..., None] * (G1 - G0)[..., None, :]
        return p, X


def _clip_box(pa, pb, w, h):
    """Liang-Barsky: fractions [lo, hi] (..., 2) of segment pa -> pb (..., 2) inside [-0.5, w-0.5] x [-0.5, h-0.5]."""
    d = pb - pa
    lo = np.zeros(pa.shape[:-1])
    hi = np.ones(pa.shape[:-1])
    for k, (vmin, vmax) in enumerate(((-0.5, w - 0.5), (-0.5, h - 0.5))):
        dk, pk = d[..., k], pa[..., k]
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = (vmin - pk) / dk
            t1 = (vmax - pk) / dk
        flat = dk == 0
        enter = np.where(flat, np.where((pk >= vmin) & (pk <= vmax), -np.inf, np.inf), np.minimum(t0, t1))
        leave = np.where(flat, np.where((pk >= vmin) & (pk <= vmax), np.inf, -np.inf), np.maximum(t0, t1))
        lo = np.maximum(lo, enter)
        hi = np.minimum(hi, leave)
    return np.stack([lo, hi], axis=-1)


def rod_geometry(camera: Camera, B, C, radius_m: float, edge: EdgeModel = EdgeModel()) -> RodGeometry:
    """The true contour lines of rods with axes B -> C (..., 3) and what of them is in the image.

    Checks, in this order: the camera inside the rod's (infinite) cylinder;
    seen end-on (axis within ``edge.min_view_angle_rad`` of the ray to its
    midpoint); both generators behind the near plane; outside the image;
    narrower than ``edge.min_width_px``; fewer than ``edge.min_points`` edge
    points would fit on a line. Occlusion is tested on the edge points
    themselves (:func:`observe_rod`, :func:`rod_direction_covariance`).
    """
    if not (math.isfinite(radius_m) and radius_m > 0):
        raise InputError(f"rod radius must be a positive length in m, got {radius_m!r}")
    B, C = np.broadcast_arrays(np.asarray(B, dtype=float), np.asarray(C, dtype=float))
    c = camera.position_m
    axis = C - B
    length = np.linalg.norm(axis, axis=-1)
    u = axis / length[..., None]
    n, d = tangent_planes(c, B, C, radius_m)
    status = np.full(B.shape[:-1], VISIBLE, dtype=int)
    status[~(d > radius_m * (1 + 1e-12))] = INSIDE
    ray_mid = 0.5 * (B + C) - c
    sin_view = np.linalg.norm(np.cross(_unit(ray_mid), u), axis=-1)
    status[(status == VISIBLE) & (sin_view < math.sin(edge.min_view_angle_rad))] = END_ON
    with np.errstate(invalid="ignore", divide="ignore"):
        gen = np.stack([B[..., None, :] - radius_m * n, C[..., None, :] - radius_m * n], axis=-2)  # (..., 2, 2, 3)
        margin = np.minimum(edge.end_margin_m, 0.49 * length)[..., None, None]
        G0 = gen[..., 0, :] + margin * u[..., None, :]
        G1 = gen[..., 1, :] - margin * u[..., None, :]
        # clip each generator to depth >= near (the depth is linear along it)
        za = camera.to_camera(G0)[..., 2]
        zb = camera.to_camera(G1)[..., 2]
        near = edge.near_m
        behind = (za < near) & (zb < near)
        ta = np.where(za < near, (near - za) / (zb - za), 0.0)
        tb = np.where(zb < near, (near - za) / (zb - za), 1.0)
        ta, tb = np.where(behind, 0.0, ta), np.where(behind, 1.0, tb)
        G0, G1 = G0 + ta[..., None] * (G1 - G0), G0 + tb[..., None] * (G1 - G0)
    status[(status == VISIBLE) & np.any(behind, axis=-1)] = BEHIND
    pa, _ = camera.project(G0)
    pb, _ = camera.project(G1)
    w, h = camera.intrinsics.resolution_px
    s_range = _clip_box(pa, pb, w, h)
    full = np.linalg.norm(pb - pa, axis=-1)
    length_px = np.where(s_range[..., 1] > s_range[..., 0], (s_range[..., 1] - s_range[..., 0]) * full, 0.0)
    length_px = np.nan_to_num(length_px)
    status[(status == VISIBLE) & np.any(length_px <= 0, axis=-1)] = OUTSIDE
    lines = plane_to_line(camera, n)
    with np.errstate(invalid="ignore"):
        mid = pa[..., 0, :] + 0.5 * (s_range[..., 0, 0] + s_range[..., 0, 1])[..., None] * (pb - pa)[..., 0, :]
        width = np.abs(np.sum(lines[..., 1, :2] * mid, axis=-1) + lines[..., 1, 2])
    status[(status == VISIBLE) & ~(width >= edge.min_width_px)] = TOO_THIN
    fits = np.floor(length_px / edge.spacing_px + 1e-9) + 1
    status[(status == VISIBLE) & np.any(fits < edge.min_points, axis=-1)] = TOO_FEW
    return RodGeometry(status=status, planes=n, lines=lines, generators=np.stack([G0, G1], axis=-2), pa_px=pa,
                       pb_px=pb, s_range=s_range, length_px=length_px, width_px=width, distance_m=d)


# -- the measurement of one rod (edge points, fit, back-projection) -------------------------------------
@dataclass(eq=False)
class RodView:
    """One rod measured by one camera (:func:`observe_rod`).

    ``status``: VISIBLE or why not. When visible: ``points_px`` the two lines'
    edge points as measured (noisy, quantised), ``points_true_px`` before the
    noise, ``lines`` (2, 3) the fitted image lines, ``planes`` (2, 3) their
    interpretation planes, ``u`` (3,) the measured direction and ``cov``
    (3, 3) its first-order covariance at the measurement (rad^2);
    ``cov_unit`` the same per unit sigma_n^2 (px^-2), and ``plane_cov_unit``
    (2, 3, 3) the planes' normals' covariances per unit sigma_n^2 (they weight
    the fusion, and exist without noise).
    """

    status: int
    points_px: list = field(default_factory=list)
    points_true_px: list = field(default_factory=list)
    lines: np.ndarray | None = None
    planes: np.ndarray | None = None
    u: np.ndarray | None = None
    cov: np.ndarray | None = None
    cov_unit: np.ndarray | None = None
    plane_cov_unit: np.ndarray | None = None

    @property
    def visible(self) -> bool:
        return self.status == VISIBLE

    @property
    def reason(self) -> str:
        return VISIBILITY[self.status]


def edge_points(camera: Camera, geo: RodGeometry, edge: EdgeModel, occ: Occluders | None = None,
                rod_flat_index: int = -1):
    """The noise-free edge points of one rod's two lines (geo of batch shape ()).

    Points every ``edge.spacing_px`` along the visible part of each line,
    centred in it, ordered from the B end; those hidden by an occluder are
    dropped. Returns a list of two (n_j, 2) arrays (px).
    """
    out = []
    for j in range(2):
        lo, hi = geo.s_range[j]
        full = float(np.linalg.norm(geo.pb_px[j] - geo.pa_px[j]))
        length = float(geo.length_px[j])
        if not length > 0:
            out.append(np.empty((0, 2)))
            continue
        n = int(math.floor(length / edge.spacing_px + 1e-9)) + 1
        start = lo + 0.5 * (length - (n - 1) * edge.spacing_px) / full
        s = start + np.arange(n) * edge.spacing_px / full
        s_both = np.zeros((2, n))
        s_both[j] = s
        p, X = geo.stations(camera, s_both)
        p, X = p[j], X[j]
        if occ is not None:
            keep = ~occluded(camera.position_m, X, occ, rod_flat_index)
            p = p[keep]
        out.append(p)
    return out


def observe_rod(camera: Camera, B, C, radius_m: float, edge: EdgeModel = EdgeModel(), rng=None,
                std_normal=None, occ: Occluders | None = None, rod_flat_index: int = -1,
                seen: Camera | None = None) -> RodView:
    """Measure one rod's direction from one camera: edges, noise, quantisation, fits, planes, direction.

    Parameters
    ----------
    B, C : array_like (3,)
        The rod's axis ends, B at the arm (m, base frame).
    radius_m : float
    edge : EdgeModel
        Sampling, noise (``sigma_px``) and quantisation.
    rng : numpy.random.Generator, optional
        Source of the noise: per line, ``rng.standard_normal((n_j, 2))``.
    std_normal : array_like (2, n_max, 2), optional
        Pre-drawn standard normals instead of ``rng``: line j uses the first
        n_j rows of ``std_normal[j]`` (n_max at least the number of points).
    occ : Occluders, optional
        Capsules that may hide edge points (batch shape ()); ``rod_flat_index``
        names this rod among them.
    seen : Camera, optional
        The camera that forms the image, when it differs from ``camera``, the
        one the measurement assumes (a calibration error): edge points come
        from ``seen``, lines are back-projected through ``camera``.

    Returns
    -------
    RodView
    """
    seen = camera if seen is None else seen
    geo = rod_geometry(seen, B, C, radius_m, edge)
    status = int(geo.status)
    if status != VISIBLE:
        return RodView(status=status)
    pts = edge_points(seen, geo, edge, occ, rod_flat_index)
    if any(len(p) < edge.min_points for p in pts):
        return RodView(status=OCCLUDED)
    z = None
    if edge.sigma_px > 0 and std_normal is not None:
        z = np.asarray(std_normal, dtype=float)
        if z.shape[-2] < max(len(p) for p in pts):
            raise InputError(f"std_normal holds {z.shape[-2]} points per line, {max(len(p) for p in pts)} "
                             "are needed")
        z = [z[j, :len(p)] for j, p in enumerate(pts)]
    noisy = add_edge_noise(pts, edge, rng, z)
    u, cov_unit, lines, planes, plane_cov = measure_from_edges(camera, noisy)
    return RodView(status=VISIBLE, points_px=noisy, points_true_px=pts, lines=lines, planes=planes, u=u,
                   cov=edge.sigma_n_px ** 2 * cov_unit, cov_unit=cov_unit, plane_cov_unit=plane_cov)


def add_edge_noise(points, edge: EdgeModel, rng=None, std_normal=None, draws: int | None = None) -> list:
    """Noisy, quantised copies of a rod's two lines of edge points ((n_j, 2) arrays, px).

    The noise is ``edge.sigma_px`` times standard normals, from ``std_normal``
    (a list of two arrays shaped like the result) or ``rng``, one line after
    the other; then rounding to multiples of ``edge.quantisation_px``. With
    ``draws`` = K, each line becomes (K, n_j, 2): K independent measurements.
    """
    out = []
    for j, p in enumerate(points):
        p = np.asarray(p, dtype=float)
        if draws is not None:
            p = np.broadcast_to(p, (draws,) + p.shape)
        if edge.sigma_px > 0:
            if std_normal is not None:
                z = np.asarray(std_normal[j], dtype=float)
            elif rng is not None:
                z = rng.standard_normal(p.shape)
            else:
                raise InputError("pixel noise needs a random generator (rng) or pre-drawn std_normal values")
            p = p + edge.sigma_px * z
        if edge.quantisation_px > 0:
            p = edge.quantisation_px * np.round(p / edge.quantisation_px)
        out.append(p)
    return out


def _fit_rod(camera: Camera, points):
    """Lines (..., 2, 3), their interpretation planes (..., 2, 3) and the direction u (..., 3) from a
    rod's two lines of edge points (two (..., n_j, 2) arrays, px, ordered from the rod's B end)."""
    lines = np.stack([fit_line(p) for p in points], axis=-2)
    planes = line_to_plane(camera, lines)
    rays = camera.rays(np.stack([points[0][..., 0, :], points[0][..., -1, :]], axis=-2))
    u = direction_from_planes(planes[..., 0, :], planes[..., 1, :], rays[..., 0, :], rays[..., 1, :])
    return lines, planes, u


def _chain_jacobians(camera: Camera, lines, planes, u):
    """d n_j / d l_j and d u / d n_j (each (..., 2, 3, 3)) at lines, their planes and the direction u."""
    Jn = line_to_plane_jacobian(camera, lines)
    Ju = np.stack(direction_jacobians(planes[..., 0, :], planes[..., 1, :], u), axis=-3)
    return Jn, Ju


def _direction_covariance(camera: Camera, lines, planes, u, line_cov):
    """First-order covariance (..., 3, 3) of u and the planes' normals' covariances (..., 2, 3, 3)
    from the lines' covariances line_cov (..., 2, 3, 3)."""
    Jn, Ju = _chain_jacobians(camera, lines, planes, u)
    Cn = Jn @ line_cov @ np.swapaxes(Jn, -1, -2)
    cov = (Ju @ Cn @ np.swapaxes(Ju, -1, -2)).sum(axis=-3)
    return cov, Cn


def measure_from_edges(camera: Camera, points):
    """Direction and its first-order covariance from a rod's two lines of edge points.

    points: two arrays (..., n_j, 2) (px), ordered from the rod's B end. Returns
    u (..., 3), cov_unit (..., 3, 3) (the covariance per unit sigma_n^2,
    evaluated at the measurement), lines (..., 2, 3), planes (..., 2, 3) and
    plane_cov_unit (..., 2, 3, 3), the planes' normals' covariances per unit sigma_n^2.
    """
    lines, planes, u = _fit_rod(camera, points)
    Cl = np.stack([line_covariance_from_points(p, 1.0) for p in points], axis=-3)     # (..., 2, 3, 3)
    cov, Cn = _direction_covariance(camera, lines, planes, u, Cl)
    return u, cov, lines, planes, Cn


def direction_from_points(camera: Camera, points) -> np.ndarray:
    """The pipeline from edge points to direction: fit both lines, back-project, cross, orient.

    points: two arrays (..., n_j, 2) (px), ordered from the rod's B end. Returns u (..., 3).
    """
    return _fit_rod(camera, points)[2]


def direction_line_jacobians(camera: Camera, lines, u):
    """d u / d l_j (..., 2, 3, 3) of the direction with respect to each fitted image line (lines (..., 2, 3))."""
    lines = np.asarray(lines, dtype=float)
    Jn, Ju = _chain_jacobians(camera, lines, line_to_plane(camera, lines), u)
    return Ju @ Jn


def direction_point_jacobian(camera: Camera, points, u=None) -> list:
    """d u / d p_k of :func:`direction_from_points`: for each line j an (..., n_j, 3, 2) array."""
    lines, planes, u_fit = _fit_rod(camera, points)
    Jn, Ju = _chain_jacobians(camera, lines, planes, u_fit if u is None else u)
    Jl = Ju @ Jn
    return [np.einsum("...ab,...kbc->...kac", Jl[..., j, :, :], fit_line_jacobian(points[j])) for j in range(2)]


def rod_covariance_at(camera: Camera, points, lines, u, sigma_n_px: float) -> np.ndarray:
    """First-order covariance (..., 3, 3) of a rod's direction from its edge points (two (..., n_j, 2) arrays)."""
    lines = np.asarray(lines, dtype=float)
    Cl = np.stack([line_covariance_from_points(p, sigma_n_px) for p in points], axis=-3)
    return _direction_covariance(camera, lines, line_to_plane(camera, lines), u, Cl)[0]


# -- first order without sampling: many rods at once ----------------------------------------------------
#: stations per line at which the vectorised covariance tests occlusion
STATIONS = 32


def rod_direction_covariance(camera: Camera, B, C, radius_m: float, edge: EdgeModel = EdgeModel(),
                             occ: Occluders | None = None, rod_flat_index=-1, stations: int = STATIONS,
                             sigma_n_px: float | None = None):
    """First-order covariance of the direction measured from rods B -> C (..., 3), without noise draws.

    The edge points of each line are taken as a uniform density of
    1 / spacing_px along its visible part (the continuum limit of
    :func:`edge_points`): ``stations`` bins along the line, each tested for
    occlusion at its centre, give N = sum of visible lengths / spacing and S2
    = (1/spacing) * integral of (s - s_mean)^2 over the visible parts.
    The covariance follows with :func:`line_covariance_from_moments` and the
    true lines' Jacobians (the first-order prediction for the noisy pipeline,
    evaluated at the truth). ``sigma_n_px`` overrides ``edge.sigma_n_px``.

    Returns
    -------
    cov : ndarray (..., 3, 3)
        rad^2; NaN where the rod is not visible.
    status : ndarray (...) int
        VISIBLE, or why not (OCCLUDED when the visible length left is too short).
    """
    geo = rod_geometry(camera, B, C, radius_m, edge)
    shape = geo.status.shape
    lo, hi = geo.s_range[..., 0], geo.s_range[..., 1]                       # (..., 2)
    frac = (np.arange(stations) + 0.5) / stations
    with np.errstate(invalid="ignore"):
        s = lo[..., None] + (hi - lo)[..., None] * frac                     # (..., 2, M)
    s = np.nan_to_num(s)
    p, X = geo.stations(camera, s)
    visible = np.ones(s.shape, dtype=bool)
    if occ is not None:
        flat = np.broadcast_to(np.asarray(rod_flat_index), shape)
        Xf = X.reshape(shape + (2 * stations, 3))
        hidden = occluded(camera.position_m, Xf, occ, flat)
        visible = ~hidden.reshape(s.shape)
    # bin k of a line is centred at x_k = (k + 1/2) L / M along its visible part, L / M long;
    # over the visible bins V: N = |V| (L/M) / spacing and
    # S2 = (1/spacing) sum_V [(L/M) (x_k - x_mean)^2 + (L/M)^3 / 12]
    L = geo.length_px                                                        # (..., 2)
    bin_px = L / stations
    w = visible.astype(float)
    n_bins = w.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        x = frac * L[..., None]
        x_mean = (w * x).sum(axis=-1) / n_bins
        N = n_bins * bin_px / edge.spacing_px
        S2 = ((w * (x - x_mean[..., None]) ** 2).sum(axis=-1) + n_bins * bin_px ** 2 / 12.0) * bin_px / edge.spacing_px
        t = _unit(geo.pb_px - geo.pa_px)                                     # each line's tangent and centroid
        m = (w[..., None] * p).sum(axis=-2) / n_bins[..., None]
    status = geo.status.copy()
    status[(status == VISIBLE) & np.any(~(N >= edge.min_points), axis=-1)] = OCCLUDED
    with np.errstate(invalid="ignore", divide="ignore"):          # unseen lines have N = 0: NaN, masked below
        Cl = line_covariance_from_moments(t, m, N, S2, edge.sigma_n_px if sigma_n_px is None else sigma_n_px)          # (..., 2, 3, 3)
    u = _unit(np.asarray(C, dtype=float) - np.asarray(B, dtype=float))
    u = np.broadcast_to(u, shape + (3,))
    with np.errstate(invalid="ignore", divide="ignore"):
        cov, _ = _direction_covariance(camera, geo.lines, geo.planes, u, Cl)
    cov = np.where((status == VISIBLE)[..., None, None], cov, np.nan)
    return cov, status


# -- fusion -------------------------------------------------------------------------------------------------
def _inv2(M):
    """Inverses (..., 2, 2) of symmetric 2 x 2 matrices M (..., 2, 2), and their determinants (...)
    (inf or NaN where a determinant is 0: callers test det > 0)."""
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 1, 1]
    det = a * c - b * b
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = np.stack([np.stack([c, -b], -1), np.stack([-b, a], -1)], -2) / det[..., None, None]
    return inv, det


def _tangent_information(T, cov, valid):
    """The information (..., k, 2, 2) of k direction measurements with covariances cov (..., k, 3, 3), on
    the plane spanned by T (..., 3, 2): (T^T cov_k T)^-1, 0 where not valid or singular."""
    Tk = T[..., None, :, :]
    inv, det = _inv2(np.swapaxes(Tk, -1, -2) @ np.where(valid[..., None, None], cov, 0.0) @ Tk)
    return np.where((valid & (det > 0))[..., None, None], inv, 0.0)


def fuse_directions(u, cov, valid):
    """Information-weighted mean of k measurements of one direction.

    Each measurement u_k (unit) with first-order covariance cov_k (rank 2,
    tangent to the sphere) is linearised on the plane tangent to a reference
    u_0 (the measurement with the most information): delta_k = T^T u_k,
    C_k = T^T cov_k T; the fused delta is (sum C_k^-1)^-1 sum C_k^-1 delta_k,
    the fused direction u_0 + T delta normalised, its covariance
    T (sum C_k^-1)^-1 T^T. This is the minimum-variance linear combination
    to first order; u_k must already share one orientation.

    Parameters
    ----------
    u : array_like (..., k, 3)
    cov : array_like (..., k, 3, 3)
    valid : array_like (..., k) bool
        Measurements to use (others may hold NaN).

    Returns
    -------
    u : ndarray (..., 3), cov : ndarray (..., 3, 3), ok : ndarray (...) bool
        NaN where no measurement is valid.
    """
    u = np.asarray(u, dtype=float)
    cov = np.asarray(cov, dtype=float)
    valid = np.asarray(valid, dtype=bool)
    u0_all = np.where(valid[..., None], u, 0.0)
    cov_all = np.where(valid[..., None, None], cov, 0.0)
    trace = np.where(valid, np.trace(cov_all, axis1=-2, axis2=-1), np.inf)
    best = np.argmin(trace, axis=-1)
    u0 = np.take_along_axis(u0_all, best[..., None, None], axis=-2)[..., 0, :]
    ok = valid.any(axis=-1)
    u0 = np.where(ok[..., None], u0, np.array([0.0, 0.0, 1.0]))
    T = tangent_basis(u0)                                                   # (..., 3, 2)
    inv = _tangent_information(T, cov_all, valid)                           # (..., k, 2, 2)
    delta = np.einsum("...ji,...kj->...ki", T, u0_all)                       # (..., k, 2)
    rhs = np.einsum("...kij,...kj->...i", inv, delta)
    info_inv, det = _inv2(inv.sum(axis=-3))
    ok = ok & (det > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.einsum("...ij,...j->...i", info_inv, rhs)
        fused = _unit(u0 + np.einsum("...ij,...j->...i", T, d))
        cov_f = T @ info_inv @ np.swapaxes(T, -1, -2)
    fused = np.where(ok[..., None], fused, np.nan)
    cov_f = np.where(ok[..., None, None], cov_f, np.nan)
    return fused, cov_f, ok


def fuse_planes(planes, plane_cov, valid, sign_ref, iterations: int = 3):
    """The direction common to many interpretation planes: weighted least squares on the sphere.

    Every plane of every visible rod of a leg, in every camera, contains the
    leg's direction (the rods are parallel). The estimate minimises
    sum_j w_j (n_j . u)^2 over unit u: the eigenvector of A = sum_j w_j n_j n_j^T
    with the smallest eigenvalue, with w_j = 1 / (u^T Cov(n_j) u) the inverse
    variance of the residual n_j . u (re-weighted ``iterations`` times from the
    unweighted solution). For the two planes of one rod it is their cross
    product; to first order it is the information-weighted mean of the rods'
    directions (their information is T^T A_rod T), but it never linearises
    about a single view's direction, whose depth error can reach a tenth of a
    radian. Its first-order covariance is T (T^T A T)^-1 T^T, T a basis of the
    plane normal to u.

    Parameters
    ----------
    planes : array_like (..., m, 3)
        Unit normals.
    plane_cov : array_like (..., m, 3, 3)
        Their covariances (any common scale: the result's covariance has it).
    valid : array_like (..., m) bool
    sign_ref : array_like (..., 3)
        The result is oriented to u . sign_ref > 0 (e.g. the sum of the rods'
        oriented directions).

    Returns
    -------
    u : ndarray (..., 3), cov : ndarray (..., 3, 3), ok : ndarray (...) bool
        NaN where fewer than two valid planes.
    """
    n = np.where(np.asarray(valid)[..., None], np.nan_to_num(np.asarray(planes, dtype=float)), 0.0)
    Cn = np.where(np.asarray(valid)[..., None, None], np.nan_to_num(np.asarray(plane_cov, dtype=float)), 0.0)
    ok = np.asarray(valid).sum(axis=-1) >= 2
    outer = n[..., :, None] * n[..., None, :]                               # (..., m, 3, 3)
    A = outer.sum(axis=-3)
    u = np.linalg.eigh(A)[1][..., 0]
    for _ in range(iterations):
        var = np.einsum("...i,...mij,...j->...m", u, Cn, u)
        w = np.where(var > 0, 1.0 / np.where(var > 0, var, 1.0), 0.0)
        A = np.einsum("...m,...mij->...ij", w, outer)
        u = np.linalg.eigh(A)[1][..., 0]
    u = np.where((np.sum(u * np.asarray(sign_ref, dtype=float), axis=-1) < 0)[..., None], -u, u)
    T = tangent_basis(u)
    inv, det = _inv2(np.swapaxes(T, -1, -2) @ A @ T)
    ok = ok & (det > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        cov = T @ inv @ np.swapaxes(T, -1, -2)
    return (np.where(ok[..., None], u, np.nan), np.where(ok[..., None, None], cov, np.nan), ok)


# -- legs: every rod, every camera ----------------------------------------------------------------------
@dataclass(eq=False)
class LegMeasurement:
    """The camera rig's measurement of the four legs (:func:`measure_legs`).

    ``u`` (4, 3): fused measured directions (NaN where a leg is not seen);
    ``cov`` (4, 3, 3): their first-order covariances (rad^2); ``visible``
    (4,) bool; ``angle_error_rad`` (4,): angle to the true direction (NaN
    where not seen); ``views[camera][leg][rod]``: the RodView of each rod.
    """

    u: np.ndarray
    cov: np.ndarray
    visible: np.ndarray
    angle_error_rad: np.ndarray
    views: list


def measure_legs(cameras, rods, radius_m: float, edge: EdgeModel = EdgeModel(), rng=None, legs=None,
                 occ: Occluders | None = None, std_normal=None, seen=None) -> LegMeasurement:
    """Measure the leg directions from images of the rods, through every camera of a rig.

    Each visible rod in each camera gives its direction (:func:`observe_rod`,
    the cross product of its two planes); a leg's direction fuses all the
    planes of its visible rods in every camera (:func:`fuse_planes`).

    Parameters
    ----------
    cameras : Camera or sequence of Camera
    rods : array_like (4, 2, 2, 3)
        Rod axis ends [leg, rod j, (B_ij, C_ij), xyz] (m), e.g. :func:`quattro_rods`
        or the plant's B_i +- (w/2) y_i and its rod end sites.
    radius_m : float
        Rod radius (m).
    edge : EdgeModel
    rng : numpy.random.Generator, optional
        Noise source; draws happen camera by camera, leg by leg (1..4), rod by
        rod, line by line, so a seed gives the same draws whatever is observed.
    legs : iterable of int, optional
        1-based legs to measure (default all four); the others are skipped.
    occ : Occluders, optional
        Parts that may hide edges (default none).
    std_normal : array_like (n_cam, 4, 2, 2, n_max, 2), optional
        Pre-drawn standard normals instead of ``rng`` (see :func:`observe_rod`).
    seen : Camera or sequence of Camera, optional
        The cameras that form the images, one per camera of ``cameras`` (the
        ones the measurement assumes), when they differ: calibration errors.

    Returns
    -------
    LegMeasurement
    """
    rig = as_rig(cameras)
    seen_rig = rig if seen is None else as_rig(seen)
    if len(seen_rig) != len(rig):
        raise InputError(f"seen must have one camera per camera of the rig ({len(rig)}), got {len(seen_rig)}")
    rods = np.asarray(rods, dtype=float)
    if rods.shape != (N_LEGS, N_RODS, 2, 3):
        raise InputError(f"rods must be (4 legs, 2 rods, 2 ends, 3) in m, got shape {rods.shape}")
    wanted = set(range(1, N_LEGS + 1) if legs is None else legs)
    views = [[[RodView(status=OUTSIDE) for _ in range(N_RODS)] for _ in range(N_LEGS)] for _ in rig]
    m = len(rig) * N_RODS
    planes = np.full((N_LEGS, 2 * m, 3), np.nan)
    plane_cov = np.full((N_LEGS, 2 * m, 3, 3), np.nan)
    sign_ref = np.zeros((N_LEGS, 3))
    for k, cam in enumerate(rig):
        for i in range(N_LEGS):
            if i + 1 not in wanted:
                continue
            for j in range(N_RODS):
                z = None if std_normal is None else np.asarray(std_normal)[k, i, j]
                view = observe_rod(cam, rods[i, j, 0], rods[i, j, 1], radius_m, edge, rng=rng, std_normal=z,
                                   occ=occ, rod_flat_index=2 * i + j, seen=seen_rig[k])
                views[k][i][j] = view
                if view.visible:
                    at = 2 * (k * N_RODS + j)
                    planes[i, at:at + 2] = view.planes
                    plane_cov[i, at:at + 2] = view.plane_cov_unit
                    sign_ref[i] += view.u
    valid = np.all(np.isfinite(planes), axis=-1)
    # every edge point has the same noise: the weights need the covariances' shape only
    u, cov, ok = fuse_planes(planes, plane_cov, valid, sign_ref)
    cov = edge.sigma_n_px ** 2 * cov
    u_true = _unit(rods[:, 0, 1] - rods[:, 0, 0])
    err = np.where(ok, angle_between(np.nan_to_num(u), u_true), np.nan)
    return LegMeasurement(u=u, cov=cov, visible=ok, angle_error_rad=err, views=views)


def leg_direction_covariance(cameras, rods, radius_m: float, edge: EdgeModel = EdgeModel(),
                             occ: Occluders | None = None, stations: int = STATIONS):
    """First-order covariance of every leg's fused direction, many poses at once, no noise draws.

    Parameters
    ----------
    rods : array_like (..., 4, 2, 2, 3)
        Rod axis ends (m).
    occ : Occluders, optional
        With segments (..., n, 2, 3) for the same poses.

    Returns
    -------
    cov : ndarray (..., 4, 3, 3)
        rad^2; NaN where a leg is not seen.
    visible : ndarray (..., 4) bool
    status : ndarray (..., n_cam, 4, 2) int
        Each rod's visibility code in each camera.
    """
    rig = as_rig(cameras)
    rods = np.asarray(rods, dtype=float)
    batch = rods.shape[:-4]
    flat_rods = rods.reshape((-1,) + rods.shape[-4:])
    flat_occ = None if occ is None else occ.segments.reshape((-1,) + occ.segments.shape[-3:])
    n = len(flat_rods)
    cov = np.full((n, N_LEGS, 3, 3), np.nan)
    ok = np.zeros((n, N_LEGS), dtype=bool)
    status = np.zeros((n, len(rig), N_LEGS, N_RODS), dtype=int)
    # the occlusion test holds (poses, 8 rods, 2 lines, stations, capsules) distances: chunk the poses
    chunk = max(1, int(2e6 // (N_LEGS * N_RODS * 2 * stations * (1 if occ is None else len(occ.radii)))))
    for a in range(0, n, chunk):
        sl = slice(a, min(a + chunk, n))
        part = None if occ is None else Occluders(segments=flat_occ[sl], radii=occ.radii, rod_index=occ.rod_index)
        cov[sl], ok[sl], status[sl] = _leg_covariance_block(rig, flat_rods[sl], radius_m, edge, part, stations)
    return (cov.reshape(batch + (N_LEGS, 3, 3)), ok.reshape(batch + (N_LEGS,)),
            status.reshape(batch + (len(rig), N_LEGS, N_RODS)))


def _leg_covariance_block(rig, rods, radius_m, edge, occ, stations):
    """leg_direction_covariance for rods (n, 4, 2, 2, 3)."""
    B, C = rods[..., 0, :], rods[..., 1, :]                                 # (n, 4, 2, 3)
    if occ is not None:                                                      # broadcast over (leg, rod)
        occ = Occluders(segments=occ.segments[:, None, None], radii=occ.radii, rod_index=occ.rod_index)
    flat = np.arange(2 * N_LEGS).reshape(N_LEGS, N_RODS)
    covs, stats = [], []
    for cam in rig:
        c, s = rod_direction_covariance(cam, B, C, radius_m, edge, occ, flat, stations, sigma_n_px=1.0)
        covs.append(c)
        stats.append(s)
    cov_all = np.concatenate(covs, axis=-3)                                  # (n, 4, n_cam*2, 3, 3)
    valid = np.concatenate([s == VISIBLE for s in stats], axis=-1)          # (n, 4, n_cam*2)
    # every view's covariance is evaluated at the true direction u: fuse_directions' covariance, linearised
    # about u, is T (sum_k (T^T cov_k T)^-1)^-1 T^T (weights from the shapes: unit noise)
    T = tangent_basis(_unit(C[..., 0, :] - B[..., 0, :]))                  # (n, 4, 3, 2)
    info_inv, det = _inv2(_tangent_information(T, cov_all, valid).sum(axis=-3))
    ok = valid.any(axis=-1) & (det > 0)
    with np.errstate(invalid="ignore"):
        cov = np.where(ok[..., None, None], T @ info_inv @ np.swapaxes(T, -1, -2), np.nan)
    return edge.sigma_n_px ** 2 * cov, ok, np.stack(stats, axis=-3)

"""Offscreen rendering of the Quattro from a camera rig, headless (EGL or OSMesa).

MuJoCo picks its OpenGL backend when ``mujoco`` is first imported, from the
environment variable MUJOCO_GL. Importing this module sets MUJOCO_GL=egl if
it is unset and nothing has imported mujoco yet (the plant does); otherwise :class:`RigRenderer` raises a RunError saying to start
Python with MUJOCO_GL=egl (or osmesa). On Debian the EGL backend needs
libegl1, libegl-mesa0 and libgl1-mesa-dri (Mesa's llvmpipe software
rasteriser when there is no GPU); OSMesa needs libosmesa6 (docs/camera.md).

The renderer draws the plant's scene (:func:`cosim.models.quattro_mjcf.scene`:
the frames and the shapes fixed to them, what the plant FMU ships as
resources/scene.json) with each frame at a pose taken from the plant FMU's
``body_pose`` outputs, or at the poses of the robot assembled at a platform
position: every frame is a mocap body of a model made only for drawing, so
the picture is of what the plant reports, not of a second simulation. Each
camera of the rig becomes a fixed MuJoCo camera in it, at the camera's pose:
MuJoCo cameras look along their -z with y up, so their frame is
R_base_cam diag(1, -1, -1); the vertical field of view is
2 atan(H / (2 f_px)). MuJoCo centres the principal point, so cameras must
have a centred one (any other is refused). Behind the robot, as each camera
sees it, stands a backdrop: a large thin box, light grey and emissive (so
unshaded), across the camera's axis beyond the target (the rods are
near-black, as against a backdrop on a real rig; MuJoCo's skybox would do
the same at about 30 ms more a frame on a software rasteriser). Shadows,
reflections and multisampling are off by default (they cost several times
the frame time and do not change where the rods' edges are).
"""
from __future__ import annotations

import math

from cosim.camera import prefer_headless_gl

prefer_headless_gl()

import mujoco  # noqa: E402  (after choosing the GL backend)
import numpy as np  # noqa: E402

from cosim.camera.image_mode import find_edges, outward_normal  # noqa: E402
from cosim.errors import InputError, RunError  # noqa: E402
from cosim.kinematics import DEFAULT_GEOMETRY  # noqa: E402
from cosim.kinematics import camera as cm  # noqa: E402
from cosim.models import quattro_mjcf as Q  # noqa: E402

HEADLESS_BACKENDS = ("egl", "osmesa")
BACKGROUND_RGB = (0.82, 0.83, 0.85)
#: how far beyond the robot's axis each camera's backdrop stands (m)
BACKDROP_BEYOND_M = 2.0
_CV_TO_MJ = np.diag([1.0, -1.0, -1.0])         # OpenCV camera axes (x right, y down, z ahead) -> MuJoCo's


def gl_backend() -> str:
    """The OpenGL backend mujoco was imported with ('egl', 'osmesa', 'glfw', ...)."""
    return mujoco.GLContext.__module__.rsplit(".", 1)[-1]


def mujoco_camera_quat(camera: cm.Camera) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of the MuJoCo camera frame of a rig camera."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(camera.R_base_cam @ _CV_TO_MJ).ravel())
    return quat


class RigRenderer:
    """Renders the Quattro, at any platform position or plant state, through each camera of a rig.

    Parameters
    ----------
    cameras : Camera or sequence of Camera
        Each with a centred principal point.
    start : (3,) m
        Platform position the robot is first drawn assembled at (:meth:`set_position` and
        :meth:`set_body_poses` move it).
    bodies : BodyParams or None
        The plant's bodies (the rods' and arms' radii are drawn from them); the FMU's defaults if None.
    shadows, reflections : bool
        MuJoCo's shadow and reflection passes (off by default).
    multisample : int
        Offscreen multisampling (0: off).
    """

    def __init__(self, cameras, start=(0.0, 0.0, -0.85), bodies=None, geometry=DEFAULT_GEOMETRY, shadows=False,
                 reflections=False, multisample: int = 0):
        if gl_backend() not in HEADLESS_BACKENDS:
            raise RunError(f"MuJoCo was imported with the {gl_backend()!r} OpenGL backend, which needs a display; "
                           "start Python with MUJOCO_GL=egl (or MUJOCO_GL=osmesa) in the environment")
        self.rig = cm.as_rig(cameras)
        self.geometry = geometry
        for cam in self.rig:
            w, h = cam.intrinsics.resolution_px
            if not np.allclose(cam.intrinsics.principal_point_px, ((w - 1) / 2, (h - 1) / 2)):
                raise InputError(f"camera {cam.name}: MuJoCo renders with a centred principal point; got "
                                 f"{cam.intrinsics.principal_point_px} px for a {w}x{h} image")
        self.bodies = Q.BodyParams() if bodies is None else bodies
        spec = scene_spec(Q.scene(Q.build_spec(self.bodies, geometry, rod_model="two_rods").compile()))
        spec.add_material(name="backdrop", rgba=list(BACKGROUND_RGB) + [1.0], emission=1.0, specular=0.0)
        for cam in self.rig:
            # across the optical axis, BACKDROP_BEYOND_M beyond the point the axis passes nearest the base z axis
            z = cam.R_base_cam[:, 2]
            c = cam.position_m
            along = -np.dot(c[:2], z[:2]) / max(np.dot(z[:2], z[:2]), 1e-12)
            dist = max(along, 0.0) + BACKDROP_BEYOND_M
            half = 1.5 * dist * math.tan(0.5 * max(cam.intrinsics.fov_rad))
            spec.worldbody.add_geom(name=f"backdrop_{cam.name}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                    size=[half, half, 0.005], pos=(c + dist * z).tolist(),
                                    quat=mujoco_camera_quat(cam).tolist(), material="backdrop",
                                    contype=0, conaffinity=0)
        width = max(c.intrinsics.width_px for c in self.rig)
        height = max(c.intrinsics.height_px for c in self.rig)
        spec.visual.global_.offwidth = max(width, 640)
        spec.visual.global_.offheight = max(height, 480)
        spec.visual.quality.offsamples = int(multisample)
        for cam in self.rig:
            vfov = 2 * math.atan(0.5 * cam.intrinsics.height_px / cam.intrinsics.f_px)
            spec.worldbody.add_camera(name=f"rig_{cam.name}", pos=cam.position_m.tolist(),
                                      quat=mujoco_camera_quat(cam).tolist(), fovy=math.degrees(vfov))
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._frames = len(Q.MOVING_BODIES)
        self._renderers = {}
        self._options = {"shadows": bool(shadows), "reflections": bool(reflections)}
        self.set_position(start)

    def set_position(self, P) -> None:
        """Draw the robot assembled at platform position P (m) (:func:`cosim.models.quattro_mjcf.assembled_poses`)."""
        self.set_body_poses(Q.assembled_poses(P, self.bodies, self.geometry))

    def set_body_poses(self, body_pose) -> None:
        """Draw each frame at its pose: (13, 7) as the plant FMU's ``body_pose`` outputs (x, y, z in m,
        qw, qx, qy, qz), frames in the order of :data:`cosim.models.quattro_mjcf.MOVING_BODIES`."""
        pose = np.asarray(body_pose, dtype=float)
        if pose.shape != (self._frames, 7) or not np.all(np.isfinite(pose)):
            raise InputError(f"body poses must be {self._frames} finite rows of x, y, z, qw, qx, qy, qz; "
                             f"got an array of shape {pose.shape}")
        self.data.mocap_pos[:] = pose[:, :3]
        self.data.mocap_quat[:] = pose[:, 3:]
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def _renderer(self, cam):
        key = cam.intrinsics.resolution_px
        if key not in self._renderers:
            r = mujoco.Renderer(self.model, key[1], key[0])
            r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self._options["shadows"]
            r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self._options["reflections"]
            self._renderers[key] = r
        return self._renderers[key]

    def render(self, index: int = 0) -> np.ndarray:
        """The image (H, W, 3) uint8 of rig camera ``index`` (0-based), rows from the top."""
        cam = self.rig[index]
        r = self._renderer(cam)
        r.update_scene(self.data, camera=f"rig_{cam.name}")
        return r.render()

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def scene_spec(scene: dict) -> mujoco.MjSpec:
    """A model for drawing only: every frame of a scene (the dict :func:`cosim.models.quattro_mjcf.scene`
    returns) as a mocap body carrying its shapes, the world's shapes fixed; no joints, no physics."""
    spec = mujoco.MjSpec()
    spec.modelname = "quattro_scene"
    spec.compiler.degree = False
    spec.stat.center = [0.0, 0.0, -0.4]
    spec.stat.extent = 1.6
    spec.worldbody.add_light(name="top", pos=[0.0, 0.0, 1.5], dir=[0.0, 0.0, -1.0])
    parents = {"world": spec.worldbody}
    for name in scene["frames"]:
        parents[name] = spec.worldbody.add_body(name=name, mocap=True)
    kinds = {"capsule": mujoco.mjtGeom.mjGEOM_CAPSULE, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
             "box": mujoco.mjtGeom.mjGEOM_BOX, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}
    for shape in scene["shapes"]:
        ext = np.asarray(shape["size"], dtype=float) / 2          # full extents -> MuJoCo's half sizes
        if shape["kind"] == "capsule":
            size = [ext[0], ext[2] - ext[0], 0.0]                  # radius, half-length without the caps
        elif shape["kind"] == "cylinder":
            size = [ext[0], ext[2], 0.0]
        elif shape["kind"] == "sphere":
            size = [ext[0], 0.0, 0.0]
        else:
            size = ext.tolist()
        parents[shape["frame"]].add_geom(name=shape["name"], type=kinds[shape["kind"]], size=size,
                                         pos=shape["position"], quat=shape["orientation"], rgba=shape["rgba"],
                                         contype=0, conaffinity=0)
    return spec


def edge_offsets_px(image: np.ndarray, camera: cm.Camera, B, C, radius_m: float, samples: int = 40,
                    half_width_px: float = 12.0, end_margin_m: float = 0.05):
    """Where the rendered rod's edges are, relative to the model's contour lines (px), along each line.

    At ``samples`` points along the middle part of each predicted contour line
    the grey-level profile across it (bilinear, +-``half_width_px``) is scanned
    for its steepest descent from the background to the rod; the offset of
    that point (sub-pixel, by a parabola through the three largest gradient
    samples) from the predicted line, signed outwards, is returned for both
    lines: (2, samples) px, NaN where no edge was found or the point is
    outside the image. A check of the camera conventions and of the renderer,
    not an edge detector for measurements.
    """
    img = np.asarray(image, dtype=float).mean(axis=-1)
    geo = cm.rod_geometry(camera, B, C, radius_m, cm.EdgeModel(end_margin_m=end_margin_m, min_points=2))
    out = np.full((2, samples), np.nan)
    if int(geo.status) != cm.VISIBLE:
        return out
    lo, hi = geo.s_range[:, 0], geo.s_range[:, 1]
    for j in range(2):
        s = lo[j] + (hi[j] - lo[j]) * (np.arange(samples) + 0.5) / samples
        p = geo.pa_px[j] + s[:, None] * (geo.pb_px[j] - geo.pa_px[j])
        normal = outward_normal(geo.lines[j], geo.lines[1 - j], p)
        edges, ok = find_edges(img, p, normal, half_width_px, 0.25)
        out[j] = np.where(ok, np.einsum("ij,ij->i", edges - p, normal), np.nan)
    return out


def contour_segments_px(camera: cm.Camera, rods, radius_m: float, edge: cm.EdgeModel | None = None):
    """The model's visible contour-line segments of every rod: list of (leg, rod, line, p0 (2,), p1 (2,)) in px."""
    edge = cm.EdgeModel(min_points=2) if edge is None else edge
    out = []
    rods = np.asarray(rods, dtype=float)
    for i in range(rods.shape[0]):
        for j in range(rods.shape[1]):
            geo = cm.rod_geometry(camera, rods[i, j, 0], rods[i, j, 1], radius_m, edge)
            if int(geo.status) != cm.VISIBLE:
                continue
            for k in range(2):
                lo, hi = geo.s_range[k]
                d = geo.pb_px[k] - geo.pa_px[k]
                out.append((i + 1, j + 1, k + 1, geo.pa_px[k] + lo * d, geo.pa_px[k] + hi * d))
    return out


def write_views(out_dir, P=(0.0, -0.3, -0.85), resolution_px=(640, 480)) -> list:
    """Render the default rig at platform position P; write each view (PNG) and one figure with the model's
    contour lines drawn over both views. Returns the files."""
    from pathlib import Path

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rig = cm.default_rig(resolution_px)
    plant = Q.BodyParams()
    rods = cm.quattro_rods(np.asarray(P, dtype=float))
    files = []
    fig = Figure(figsize=(6.5, 2.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(rig))
    with RigRenderer(rig, start=P) as r:
        for k, cam in enumerate(rig):
            img = r.render(k)
            import matplotlib.image
            path = out / f"default_rig_{cam.name}.png"
            matplotlib.image.imsave(path, img)
            files.append(path)
            ax = axes[k]
            ax.imshow(img)
            for leg, rod, line, p0, p1 in contour_segments_px(cam, rods, plant.rod_radius_m):
                ax.plot([p0[0], p1[0]], [p0[1], p1[1]], color="#d62728", lw=0.5)
            ax.set_title(f"{cam.name} at ({', '.join(f'{1e3 * v:.0f}' for v in cam.position_m)}) mm", fontsize=7)
            ax.set_xticks([])
            ax.set_yticks([])          # keep the frame: the backdrop is white
    fig.suptitle(f"The default rig at P = ({', '.join(f'{1e3 * v:.0f}' for v in P)}) mm, {resolution_px[0]}x"
                 f"{resolution_px[1]} px (MuJoCo, EGL); red: the camera model's contour lines", fontsize=8)
    path = out / "default_rig_overlay.png"
    fig.savefig(path, dpi=200)
    return files + [path]


if __name__ == "__main__":       # python -m cosim.camera.render [OUT_DIR]: the images of docs/camera/
    import sys
    for f in write_views(sys.argv[1] if len(sys.argv) > 1 else "docs/camera"):
        print(f)

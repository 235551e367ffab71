"""The cameras' views in the log: MuJoCo renders of the plant's body poses, with the fitted edge lines.

:class:`ImageObserver` is an observer (cosim.master.execution.Observer): it only reads the rows the master
hands observers. At every image frame (a camera frame whose exposure time is a multiple of
``1 / image_rate_hz``) it takes the plant's ``body_pose`` outputs of that instant and, when the
measurement reports that frame (``frame_time``; ``latency_s`` later), its fitted lines and rod statuses;
it then renders each camera's view with :class:`cosim.camera.render.RigRenderer` at ``image_scale`` of the
camera's resolution, and writes through the recorder (:meth:`cosim.recording.recorder.Recorder.add_channel`),
per camera ``cam<k>``:

=================================  ===========================  ============================================
topic                              schema                       content
=================================  ===========================  ============================================
``/camera/cam<k>/image``           foxglove.CompressedImage     the view, JPEG, stamped with the exposure time
``/camera/cam<k>/annotations``     foxglove.ImageAnnotations    the fitted edge lines of every seen rod over
                                                                its visible part, and each leg's number
``/camera/cam<k>/calibration``     foxglove.CameraCalibration   the camera's K at the rendered size
``/camera/tf``                     foxglove.FrameTransforms     world -> cam<k> (the optical frame: x right,
                                                                y down, z ahead), so the 3D view shows them
=================================  ===========================  ============================================

Rendering needs MuJoCo imported with a headless backend (:func:`require_headless`); it is done only when a
scenario asks for images (``camera.image_rate_hz`` > 0), and costs nothing otherwise.
"""
from __future__ import annotations

import io
import math

import numpy as np

from cosim.errors import InputError
from cosim.kinematics import camera as cm
from cosim.master.execution import Observer

#: annotation colours (r, g, b): the fitted lines, and the leg labels
LINE_RGB = (1.0, 0.15, 0.1)
LABEL_RGB = (0.05, 0.3, 0.9)
JPEG_QUALITY = 88


def require_headless() -> None:
    """MuJoCo with a headless OpenGL backend, or InputError (one line) saying how to get it."""
    from cosim.camera import prefer_headless_gl
    prefer_headless_gl()
    from cosim.camera.render import HEADLESS_BACKENDS, gl_backend
    if gl_backend() not in HEADLESS_BACKENDS:
        raise InputError(f"rendering camera images needs MuJoCo's headless OpenGL (MUJOCO_GL=egl or osmesa), but it "
                         f"was loaded with {gl_backend()!r}; start with MUJOCO_GL=egl in the environment "
                         "(docs/camera.md: the Debian packages libegl1, libegl-mesa0, libgl1-mesa-dri)")


def scaled_camera(camera: cm.Camera, scale: float) -> cm.Camera:
    """The same camera rendering an image ``scale`` times the size (same field of view, centred principal point)."""
    k = camera.intrinsics
    w, h = (max(2, int(round(v * scale))) for v in k.resolution_px)
    f_px = k.f_px * w / k.width_px
    intr = cm.Intrinsics(focal_length_m=f_px * k.pixel_size_m, pixel_size_m=k.pixel_size_m, resolution_px=(w, h))
    return camera.replace(intrinsics=intr)


def _stamp(t_ns: int):
    from foxglove.messages import Timestamp
    return Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def calibration_message(camera: cm.Camera, t_ns: int, frame_id: str):
    """foxglove.CameraCalibration of a pinhole camera (no distortion)."""
    from foxglove.messages import CameraCalibration
    k = camera.intrinsics
    f, (cu, cv) = k.f_px, k.principal_point_px
    # Foxglove's K follows ROS and OpenCV: pixel centres at whole numbers, as here
    return CameraCalibration(timestamp=_stamp(t_ns), frame_id=frame_id, width=k.width_px, height=k.height_px,
                             distortion_model="", D=[], K=[f, 0.0, cu, 0.0, f, cv, 0.0, 0.0, 1.0],
                             R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                             P=[f, 0.0, cu, 0.0, 0.0, f, cv, 0.0, 0.0, 0.0, 1.0, 0.0])


def rods_from_poses(body_pose, l2: float) -> np.ndarray:
    """Rod axis ends (4, 2, 2, 3) from the plant's body poses (13, 7): B_ij and B_ij + l2 z of rod ij's body."""
    from cosim.models.camera import quat_rotation
    pose = np.asarray(body_pose, dtype=float).reshape(13, 7)
    rods = np.empty((4, 2, 2, 3))
    for i in range(4):
        for j in range(2):
            p = pose[4 + 2 * i + j]
            rods[i, j, 0] = p[:3]
            rods[i, j, 1] = p[:3] + l2 * quat_rotation(p[3:])[:, 2]
    return rods


def line_segments(camera: cm.Camera, rods, lines, status, end_margin_m: float):
    """The visible part of each fitted line as a segment (px, the camera's own pixels): the projections of the
    rod's axis ends (less the end margins) onto the line. lines (4, 2, 2, 3), status (4, 2); returns a list
    of (leg, rod, edge, p0, p1)."""
    out = []
    for i in range(4):
        for j in range(2):
            if status[i, j] != cm.VISIBLE:
                continue
            B, C = rods[i, j]
            u = (C - B) / np.linalg.norm(C - B)
            ends, depth = camera.project(np.array([B + end_margin_m * u, C - end_margin_m * u]))
            if np.any(depth <= 0):
                continue
            for k in range(2):
                l = np.asarray(lines[i, j, k], dtype=float)
                a = l[:2]
                if not np.linalg.norm(a) > 0.5:
                    continue
                p = ends - (ends @ a + l[2])[:, None] * a[None, :]
                out.append((i + 1, j + 1, k + 1, p[0], p[1]))
    return out


class ImageObserver(Observer):
    """Renders each camera's view at the image frames into the log (module docstring).

    Parameters
    ----------
    setup : cosim.camera.config.CameraSetup
    recorder : cosim.recording.recorder.Recorder
        The log's recorder; the images go out through its channels, in time order with the signals.
    legs : the observed legs (1-based)
    plant, measurement : participant names
    """

    def __init__(self, setup, recorder, legs, plant: str = "plant", measurement: str = "measurement"):
        self.setup = setup
        self.recorder = recorder
        self.legs = tuple(legs)
        self.plant, self.measurement = plant, measurement
        self.period_ns = setup.image_period_ns
        self.latency_ns = setup.latency_ns
        self.sample_every_ns = math.gcd(self.period_ns, self.latency_ns) if self.latency_ns else self.period_ns
        self.images = 0
        self.render_s = 0.0
        self._renderer = None
        from foxglove.messages import CameraCalibration, CompressedImage, FrameTransforms, ImageAnnotations
        self._channels = []
        for cam in setup.rig:
            ch = {}
            for kind, cls in (("image", CompressedImage), ("annotations", ImageAnnotations),
                              ("calibration", CameraCalibration)):
                schema = cls.get_schema()
                ch[kind] = recorder.add_channel(f"/camera/{cam.name}/{kind}", schema.name, schema.encoding,
                                                schema.data, "protobuf")
            self._channels.append(ch)
        schema = FrameTransforms.get_schema()
        self._tf = recorder.add_channel("/camera/tf", schema.name, schema.encoding, schema.data, "protobuf")

    def start(self, system, t_ns: int) -> None:
        from cosim.camera.render import RigRenderer
        from cosim.models.camera import rotation_quat
        from cosim.models.quattro_mjcf import MOVING_BODIES
        self.system = system
        n = len(MOVING_BODIES)
        self._pose_cols = np.array([system.signal(self.plant, f"body_pose[{b},{k}]") for b in range(1, n + 1)
                                    for k in range(1, 8)], dtype=np.intp)
        n_cam = len(self.setup.rig)
        self._frame_col = system.signal(self.measurement, "frame_time")
        self._line_cols = np.array([system.signal(self.measurement, f"line[{c},{i},{j},{k},{a}]")
                                    for c in range(1, n_cam + 1) for i in range(1, 5) for j in (1, 2)
                                    for k in (1, 2) for a in (1, 2, 3)], dtype=np.intp)
        self._status_cols = np.array([system.signal(self.measurement, f"rod_status[{c},{i},{j}]")
                                      for c in range(1, n_cam + 1) for i in range(1, 5) for j in (1, 2)],
                                     dtype=np.intp)
        self._views = tuple(scaled_camera(c, self.setup.image_scale) for c in self.setup.rig)
        self._renderer = RigRenderer(self._views)
        self._quats = tuple(rotation_quat(c.R_base_cam) for c in self.setup.rig)      # the cameras are fixed
        self._pending = {}

    # -- the rows ------------------------------------------------------------------------
    def sample(self, t_ns: int, phase: int) -> None:
        self._take(int(t_ns), self.system.outputs)

    def sample_block(self, t_ns, phases, rows) -> None:
        t = np.asarray(t_ns, dtype=np.int64)
        due = (t % self.period_ns == 0)
        if self.latency_ns:
            due |= (t >= self.latency_ns) & ((t - self.latency_ns) % self.period_ns == 0)
        for k in np.flatnonzero(due):
            self._take(int(t[k]), rows[k])

    def _take(self, t_ns: int, row) -> None:
        if t_ns % self.period_ns == 0:
            self._pending[t_ns] = np.array(row[self._pose_cols], dtype=float)
        exposed = int(round(float(row[self._frame_col]) * 1e9))
        if t_ns == exposed + self.latency_ns and exposed in self._pending:
            poses = self._pending.pop(exposed)
            lines = np.asarray(row[self._line_cols], dtype=float).reshape(-1, 4, 2, 2, 3)
            # rod_status is an Int32 output: its slots hold int64s (cosim.master.types)
            status = np.ascontiguousarray(row[self._status_cols], dtype=np.float64).view(np.int64).reshape(-1, 4, 2)
            self._write(t_ns, exposed, poses, lines, status)
        for old in [k for k in self._pending if k < t_ns - self.latency_ns - self.period_ns]:
            del self._pending[old]

    def _write(self, t_ns: int, exposed_ns: int, poses, lines, status) -> None:
        import time

        from foxglove.messages import (Color, CompressedImage, FrameTransform, FrameTransforms, ImageAnnotations,
                                       Point2, PointsAnnotation, PointsAnnotationType, Quaternion, TextAnnotation,
                                       Vector3)
        from PIL import Image
        t0 = time.perf_counter()
        stamp = _stamp(exposed_ns)
        body = poses.reshape(13, 7)
        self._renderer.set_body_poses(body)
        rods = rods_from_poses(body, _l2())
        tfs = []
        for c, (cam, view, ch) in enumerate(zip(self.setup.rig, self._views, self._channels)):
            frame = cam.name
            img = self._renderer.render(c)
            buf = io.BytesIO()
            Image.fromarray(img).save(buf, format="JPEG", quality=JPEG_QUALITY)
            self.recorder.write(ch["image"], t_ns, CompressedImage(timestamp=stamp, frame_id=frame, data=buf.getvalue(),
                                                                   format="jpeg").encode())
            self.recorder.write(ch["calibration"], t_ns, calibration_message(view, exposed_ns, frame).encode())
            s = view.intrinsics.width_px / cam.intrinsics.width_px
            points, labels = [], []
            segments = line_segments(cam, rods, lines[c], status[c], self.setup.edge.end_margin_m)
            for leg, rod, edge, p0, p1 in segments:
                # the camera's pixels to the rendered image's, and pixel centres at +0.5 (Foxglove's origin is the
                # top-left corner of the top-left pixel)
                q0, q1 = s * (p0 + 0.5), s * (p1 + 0.5)
                points += [Point2(x=float(q0[0]), y=float(q0[1])), Point2(x=float(q1[0]), y=float(q1[1]))]
            legs_seen = sorted({seg[0] for seg in segments})
            for leg in legs_seen:
                ends = [s * (seg[3] + 0.5) for seg in segments if seg[0] == leg]      # the arm ends
                at = np.mean(ends, axis=0)
                labels.append(TextAnnotation(timestamp=stamp, position=Point2(x=float(at[0]) + 6.0, y=float(at[1])),
                                             text=f"leg {leg}", font_size=14.0,
                                             text_color=Color(r=LABEL_RGB[0], g=LABEL_RGB[1], b=LABEL_RGB[2], a=1.0),
                                             background_color=Color(r=1.0, g=1.0, b=1.0, a=0.7)))
            anns = [PointsAnnotation(timestamp=stamp, type=PointsAnnotationType.LineList, points=points,
                                     outline_color=Color(r=LINE_RGB[0], g=LINE_RGB[1], b=LINE_RGB[2], a=1.0),
                                     thickness=1.5)] if points else []
            self.recorder.write(ch["annotations"], t_ns, ImageAnnotations(points=anns, texts=labels).encode())
            q = self._quats[c]
            tfs.append(FrameTransform(timestamp=stamp, parent_frame_id="world", child_frame_id=frame,
                                      translation=Vector3(x=float(cam.position_m[0]), y=float(cam.position_m[1]),
                                                          z=float(cam.position_m[2])),
                                      rotation=Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0]))))
        self.recorder.write(self._tf, t_ns, FrameTransforms(transforms=tfs).encode())
        self.images += 1
        self.render_s += time.perf_counter() - t0

    def stop(self, t_ns: int, reason: str) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def describe(self) -> dict:
        return {"images": self.images, "render_s": self.render_s}


def _l2() -> float:
    from cosim.kinematics import DEFAULT_GEOMETRY
    return DEFAULT_GEOMETRY.l2

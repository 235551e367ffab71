"""The image-based camera: leg directions measured from MuJoCo renders of the cameras' views.

A check of the geometric model (the leg_camera FMU and its numpy reference), not a replacement: at each
frame the participant renders every camera's image of the plant's body poses (cosim.camera.render), and
for each rod of each observed leg looks for its two edges in the image itself. Along each of the rod's
predicted contour lines (the geometric model's, at the true pose: a tracker that knows where the rod is
to within a few pixels) and at the places where the model puts its edge points (every ``edge_spacing_px``,
those hidden by another rod or an arm left out), the grey-level profile across the line is scanned for its
steepest rise from the dark rod to the light backdrop, located to a fraction of a pixel by a parabola
through the three largest gradient samples. The edge points found are fitted (total least squares),
back-projected through the cameras the measurement believes in, and fused per leg, by the numpy
reference's functions (cosim.kinematics.camera). The image is the noise: ``pixel_noise_px`` and
``quantisation_px`` are not added. ``predicted_error`` is the first order at the edge scatter the fits
found (their residuals' RMS).

It is a Python participant (cosim.master.participant), with the FMU's input and output names, so it
takes the FMU's place in a run; the compiled engine cannot run it, and a run with it is on the Python
engine. It costs a render per camera per frame (tens of milliseconds at 2048 x 1536 px on a software
rasteriser) and the edge search.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from cosim.kinematics import camera as cm
from cosim.master.participant import Participant, Port

#: half-width of the profile searched across a predicted line (px), and its sampling step (px)
SEARCH_HALF_WIDTH_PX = 4.0
SEARCH_STEP_PX = 0.25
#: an edge is taken when its gradient is at least this fraction of the line's strongest
MIN_EDGE_FRACTION = 0.25


def find_edges(image_grey: np.ndarray, stations: np.ndarray, outward: np.ndarray,
               half_width_px: float = SEARCH_HALF_WIDTH_PX, step_px: float = SEARCH_STEP_PX):
    """Sub-pixel edge positions near predicted points of one contour line.

    image_grey (H, W) float; stations (n, 2) px (pixel centres at whole numbers); outward (2,) or (n, 2)
    the unit normal of the line pointing away from the rod. Returns the edge points (n, 2) px and a mask
    (n,) of the stations where a clear edge was found (dark inside, light outside, inside the image).
    """
    img = image_grey
    h, w = img.shape
    outward = np.broadcast_to(outward, stations.shape)
    t = np.arange(-half_width_px, half_width_px + 0.5 * step_px, step_px)
    q = stations[:, None, :] + t[None, :, None] * outward[:, None, :]
    x, y = q[..., 0], q[..., 1]
    inside = (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
    x0 = np.clip(np.floor(x).astype(int), 0, w - 2)
    y0 = np.clip(np.floor(y).astype(int), 0, h - 2)
    fx, fy = x - x0, y - y0
    prof = ((1 - fx) * (1 - fy) * img[y0, x0] + fx * (1 - fy) * img[y0, x0 + 1]
            + (1 - fx) * fy * img[y0 + 1, x0] + fx * fy * img[y0 + 1, x0 + 1])
    grad = np.gradient(prof, step_px, axis=1)            # dark rod -> light backdrop outwards: positive
    k = np.argmax(grad, axis=1)
    kk = np.clip(k, 1, len(t) - 2)
    g0, g1, g2 = (np.take_along_axis(grad, (kk + d)[:, None], 1)[:, 0] for d in (-1, 0, 1))
    denom = g0 - 2 * g1 + g2
    frac = np.divide(0.5 * (g0 - g2), denom, out=np.zeros_like(denom), where=np.abs(denom) > 1e-12)
    offset = t[kk] + np.clip(frac, -0.5, 0.5) * step_px
    ok = inside.all(axis=1) & (k > 0) & (k < len(t) - 1) & (g1 > 0)
    if ok.any():
        ok &= g1 >= MIN_EDGE_FRACTION * g1[ok].max()
    return stations + offset[:, None] * outward, ok


def outward_normal(line, other, points) -> np.ndarray:
    """Unit normal of image line ``line`` (3,) pointing away from the rod, i.e. from the rod's other
    contour line ``other`` (3,) towards this one, judged at points (2,) or (n, 2) px on ``line``:
    (2,) or (n, 2), the normal to give :func:`find_edges`."""
    a = line[:2]
    side = np.sign(points @ other[:2] + other[2])          # where this line lies relative to the other
    return a * np.sign(side * (a @ other[:2]))[..., None]


class ImageCamera(Participant):
    """The camera rig measuring from rendered images (module docstring), as a participant.

    Parameters
    ----------
    setup : cosim.camera.config.CameraSetup
    legs : observed legs (1-based)
    name : participant name
    """

    feedthrough = True

    def __init__(self, setup, legs, name: str = "measurement"):
        from cosim.kinematics import DEFAULT_GEOMETRY
        from cosim.models.camera import MAX_CAMERAS, SPEC
        from cosim.models.quattro_mjcf import BodyParams
        self.setup = setup
        self.legs = tuple(legs)
        self.name = name
        self.step_ns = setup.step_ns
        body = BodyParams()
        self.rod_radius_m, self.arm_radius_m = body.rod_radius_m, body.arm_radius_m
        self.l2 = DEFAULT_GEOMETRY.l2
        self.max_cameras = MAX_CAMERAS
        # the FMU's ports, names and units: reals first, then integers, as an FMU participant orders them
        ins, reals, ints = [], [], []
        for v in SPEC.variables(2):
            if v.causality == "input":
                ins.append(Port(v.name, v.unit or "", v.block.element_description(v.element)))
            elif v.causality == "output":
                (reals if v.type == "Float64" else ints).append(Port(v.name, v.unit or "",
                                                                     v.block.element_description(v.element),
                                                                     type=v.type))
        self.inputs = tuple(ins)
        self.outputs = tuple(reals + ints)
        idx = {p.name: k for k, p in enumerate(self.outputs)}
        # where each output goes (the first of a vector's components), looked up once
        self._line_at = np.array([[[[idx[f"line[{c},{i},{j},{e},1]"] for e in (1, 2)] for j in (1, 2)]
                                   for i in range(1, 5)] for c in range(1, MAX_CAMERAS + 1)])
        self._status_at = np.array([idx[f"rod_status[{c},{i},{j}]"] for c in range(1, MAX_CAMERAS + 1)
                                    for i in range(1, 5) for j in (1, 2)])
        self._leg_at = {name: [idx[f"{name}[{i}{rest}]"] for i in range(1, 5)]
                        for name, rest in (("u", ",1"), ("angle_error", ""), ("visible", ""),
                                           ("predicted_error", ""))}
        self._frame_time_at = idx["frame_time"]
        # the image is the noise: none is added
        self._edge = setup.edge.replace(sigma_px=0.0, quantisation_px=0.0)
        self._poses = np.zeros(len(ins))
        self._t_ns = 0
        self._next_frame = 0
        self._queue: deque = deque()
        self._shown = None
        self._last_u = np.zeros((4, 3))
        self._unseen = np.zeros(4, dtype=int)
        self._renderer = None
        self.frames = 0
        self.edge_rms_px: list = []

    def initialize(self, start_ns: int) -> None:
        from cosim.camera.render import RigRenderer
        self._renderer = RigRenderer(self.setup.rig)
        self._t_ns = start_ns

    def set_inputs(self, values: np.ndarray) -> None:
        self._poses[:] = values

    def get_outputs(self, out: np.ndarray) -> None:
        now = self._t_ns
        if self._shown is None:
            self._shown = self._frame(0, 0)                 # the robot rests at its start before t = 0
        frame_ns = self.setup.frame_period_ns
        if self._next_frame * frame_ns <= now:
            self._queue.append((now + self.setup.latency_ns, self._frame(self._next_frame, now)))
            self._next_frame += 1
        while self._queue and self._queue[0][0] <= now:
            self._shown = self._queue.popleft()[1]
        out[:] = self._shown

    def do_step(self, t_ns: int, dt_ns: int) -> None:
        self._t_ns = t_ns + dt_ns

    def terminate(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def describe(self) -> dict:
        return {"kind": "image-based camera (Python participant)", "frames": str(self.frames),
                "cameras": ", ".join(c.name for c in self.setup.rig),
                "edge_rms_px": f"{np.median(self.edge_rms_px):.4g}" if self.edge_rms_px else ""}

    def measure(self, body_pose, frame: int = 0) -> np.ndarray:
        """The outputs (in port order) of one frame of these body poses (13, 7), outside a run."""
        self._poses[:] = np.asarray(body_pose, dtype=float).ravel()
        return self._frame(frame, frame * self.setup.frame_period_ns)

    # -- one frame ---------------------------------------------------------------------
    def _frame(self, frame: int, t_ns: int) -> np.ndarray:
        from cosim.camera.images import rods_from_poses
        from cosim.errors import RunError
        from cosim.kinematics.camera_accuracy import rods_unseen
        cs = self.setup
        out = np.zeros(len(self.outputs))
        ints = out.view(np.int64)           # the Int32 ports' slots hold int64s (cosim.master.types)
        leg_at = self._leg_at
        poses = self._poses.reshape(13, 7)
        rods = rods_from_poses(poses, self.l2)
        occ = cm.quattro_occluders(rods, self.rod_radius_m, self.arm_radius_m)
        self._renderer.set_body_poses(poses)
        edge = self._edge
        n_cam = len(cs.rig)
        m = 2 * n_cam * 2
        planes = np.full((4, m, 3), np.nan)
        plane_cov = np.full((4, m, 3, 3), np.nan)
        sign_ref = np.zeros((4, 3))
        scatter = [[] for _ in range(4)]
        status = np.full((self.max_cameras, 4, 2), -1, dtype=int)
        for k, (seen, assumed) in enumerate(zip(cs.rig, cs.assumed)):
            grey = self._renderer.render(k).astype(float).mean(axis=-1)
            for i in self.legs:
                for j in range(2):
                    B, C = rods[i - 1, j]
                    geo = cm.rod_geometry(seen, B, C, self.rod_radius_m, edge)
                    st = int(geo.status)
                    if st != cm.VISIBLE:
                        status[k, i - 1, j] = st
                        continue
                    stations = cm.edge_points(seen, geo, edge, occ, 2 * (i - 1) + j)
                    found = []
                    for e in range(2):
                        mid = stations[e].mean(axis=0) if len(stations[e]) else np.zeros(2)
                        outward = outward_normal(geo.lines[e], geo.lines[1 - e], mid)
                        pts, ok = find_edges(grey, stations[e], outward) if len(stations[e]) else (np.empty((0, 2)),
                                                                                                  np.zeros(0, bool))
                        found.append(pts[ok])
                    if min(len(p) for p in found) < edge.min_points:
                        status[k, i - 1, j] = cm.OCCLUDED
                        continue
                    u, _, lines, pl, pc = cm.measure_from_edges(assumed, found)
                    status[k, i - 1, j] = cm.VISIBLE
                    for e in range(2):
                        res = found[e] @ lines[e][:2] + lines[e][2]
                        scatter[i - 1].append(float(np.sqrt(np.mean(res ** 2) * len(res) / max(len(res) - 2, 1))))
                        at = self._line_at[k, i - 1, j, e]
                        out[at:at + 3] = lines[e]
                    at = 2 * (k * 2 + j)
                    planes[i - 1, at:at + 2] = pl
                    plane_cov[i - 1, at:at + 2] = pc
                    sign_ref[i - 1] += u
        valid = np.all(np.isfinite(planes), axis=-1)
        u, cov, ok = cm.fuse_planes(planes, plane_cov, valid, sign_ref)
        u_true = rods[:, 0, 1] - rods[:, 0, 0]
        u_true /= np.linalg.norm(u_true, axis=-1, keepdims=True)
        for i in self.legs:
            n = i - 1
            if ok[n]:
                self._last_u[n] = u[n]
                self._unseen[n] = 0
                sigma = float(np.median(scatter[n]))
                self.edge_rms_px.append(sigma)
                ints[leg_at["visible"][n]] = 1
                out[leg_at["predicted_error"][n]] = sigma * math.sqrt(max(float(np.trace(cov[n])), 0.0))
            else:
                self._unseen[n] += 1
                if self._shown is None or self._unseen[n] > cs.max_unseen_frames:
                    why = rods_unseen(status, i, cs.rig)
                    raise RunError(f"{self.name}: observed leg {i} is out of view at t = {t_ns * 1e-9:.6f} s: {why}")
            v = self._last_u[n]
            at = leg_at["u"][n]
            out[at:at + 3] = v
            out[leg_at["angle_error"][n]] = float(cm.angle_between(v, u_true[n]))
        ints[self._status_at] = status.ravel()
        out[self._frame_time_at] = frame * cs.frame_period_ns * 1e-9
        self.frames += 1
        return out

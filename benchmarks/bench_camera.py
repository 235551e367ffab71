"""The camera: MuJoCo's headless rendering per frame, and the geometric camera model's cost.

Rendering (EGL; on this machine Mesa's llvmpipe software rasteriser): the
default rig's first camera, 640 x 480 and 2048 x 1536 px, with shadows,
reflections and multisampling off (the renderer's defaults), and 640 x 480
with MuJoCo's defaults (shadows, reflections, 4x multisampling) for
comparison. The geometric model (numpy reference): one measurement of all
four legs by the default rig (edge points, noise, fits, occlusion, fusion)
at 640 x 480 and 2048 x 1536, and the vectorised first-order covariance per
pose and camera.
"""
from __future__ import annotations

import numpy as np

from benchmarks._timing import repeat, summary


def run(quick: bool = False) -> dict:
    from cosim.kinematics import camera as cm
    from cosim.kinematics.camera_accuracy import camera_leg_covariance
    from cosim.models.quattro_mjcf import BodyParams
    out = {}
    reps = 3 if quick else 7
    frames = 5 if quick else 20
    plant = BodyParams()
    try:
        from cosim.camera.render import HEADLESS_BACKENDS, RigRenderer, gl_backend
        headless = gl_backend() in HEADLESS_BACKENDS
    except Exception:                       # noqa: BLE001 - no GL at all: report it, time the rest
        headless = False
    out["render_backend"] = gl_backend() if headless else "unavailable (set MUJOCO_GL=egl)"
    if headless:
        cases = {"render_640x480_ms": ((640, 480), {}),
                 "render_2048x1536_ms": ((2048, 1536), {}),
                 "render_640x480_mujoco_defaults_ms": ((640, 480), dict(shadows=True, reflections=True,
                                                                        multisample=4))}
        for key, (res, opts) in cases.items():
            if quick and key == "render_2048x1536_ms":
                continue
            with RigRenderer(cm.default_rig(res)[:1], start=(0.0, -0.3, -0.85), **opts) as r:
                r.render(0)
                med, spread = summary(repeat(lambda r=r: [r.render(0) for _ in range(frames)], reps), 1e3 / frames)
            out[key], out[key + "_spread"] = med, spread
    P = np.array([0.0, -0.3, -0.85])
    rods = cm.quattro_rods(P)
    occ = cm.quattro_occluders(rods, plant.rod_radius_m, plant.arm_radius_m)
    rng = np.random.default_rng(0)
    for res in ((640, 480), (2048, 1536)):
        rig = cm.default_rig(res)
        med, spread = summary(repeat(lambda rig=rig: cm.measure_legs(rig, rods, plant.rod_radius_m, cm.EdgeModel(),
                                                                     rng=rng, occ=occ), reps), 1e3)
        key = f"measure_legs_default_rig_{res[0]}x{res[1]}_ms"
        out[key], out[key + "_spread"] = med, spread
    poses = np.stack([np.linspace(-0.3, 0.3, 400), np.zeros(400), np.full(400, -0.85)], axis=-1)
    rig = cm.default_rig()
    med, spread = summary(repeat(lambda: camera_leg_covariance(poses, rig, plant.rod_radius_m, cm.EdgeModel(),
                                                               plant.arm_radius_m), reps), 1e3 / (400 * len(rig)))
    out["first_order_covariance_per_pose_camera_ms"], out["first_order_covariance_per_pose_camera_ms_spread"] = \
        med, spread
    return out

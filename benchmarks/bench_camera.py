"""The camera: the camera FMU against the plant FMU, MuJoCo's headless rendering per frame, and the numpy model's cost.

The camera FMU (leg_camera, the geometric model in C) and the plant FMU are each stepped alone on the
compiled engine for the same simulated time, side by side in one process with interleaved repetitions:
the plant at its 0.5 ms physics step (commands from a table), the camera at its frame rate on body
poses from a table (the robot assembled along Simulation 2's straight path, 100 poses a second), the
default rig, 0.5 px of edge noise. Each is timed as CPU time of the process (a run of T less a run of
one step: the stepping, without a run's fixed start and stop; on a shared machine the other processes'
share is not counted). ``camera_fmu_ratio_<legs>_<rate>`` is the camera's stepping time over the
plant's per simulated second (the issue's target: at most 0.10 at the default 100 Hz), for legs {1,3}
and all four, at 100 Hz and at the controller's 1 kHz, and with per-point sampling at 100 Hz.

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

from benchmarks._timing import interleaved, repeat, summary

_SIM2_START, _SIM2_GOAL = (0.1, 0.04, -0.93), (0.0, -0.3, -0.85)


def _stepping(make_system, sim_ns: int, stats: dict, name: str, step_ns: int):
    """A run of a freshly built system on the compiled engine for sim_ns, less one of a single step: the CPU
    time (process time: on a shared machine the other processes' share is not counted) of its stepping,
    without a run's fixed start and stop; it goes to stats[name]."""
    import time

    from cosim.master import Execution
    pending = {}

    def prepare():
        pending["runs"] = [Execution(make_system(), [], [], engine="compiled") for _ in range(2)]

    def fn():
        tiny, run = pending.pop("runs")
        t0 = time.process_time()
        tiny.run(step_ns)
        t1 = time.process_time()
        run.run(sim_ns)
        t2 = time.process_time()
        stats.setdefault(name, []).append((t2 - t1) - (t1 - t0))
    fn.prepare = prepare
    return fn


def fmu_ratios(quick: bool = False) -> dict:
    """The camera FMU's stepping time over the plant FMU's, per simulated second (module docstring)."""
    from cosim.master import System
    from cosim.master.fmu import FMUParticipant
    from cosim.master.participant import ports
    from cosim.master.sources import TableSource
    from cosim.camera.config import setup
    from cosim.models import ensure_fmu
    from cosim.models import quattro_mjcf as Q
    sim_s = 0.5 if quick else 4.0
    sim_ns = int(sim_s * 1e9)
    n = int(100 * sim_s) + 1
    frac = np.linspace(0.0, 1.0, n)[:, None]
    path = np.asarray(_SIM2_START) + frac * (np.asarray(_SIM2_GOAL) - np.asarray(_SIM2_START))
    poses = np.array([Q.assembled_poses(P).ravel() for P in path])
    pose_times = np.arange(n, dtype=np.int64) * 10_000_000
    plant_fmu, camera_fmu = ensure_fmu("quattro_mujoco", 2, quiet=True), ensure_fmu("leg_camera", 2, quiet=True)

    def plant_system():
        plant = FMUParticipant(plant_fmu, "plant", step_ns=500_000,
                               parameters={f"start[{j + 1}]": v for j, v in enumerate(_SIM2_START)})
        cmd = TableSource("command", ports("qdot_cmd", "rad/s", 4), [0], np.zeros((1, 4)), step_ns=1_000_000)
        return System([plant, cmd], [f"command.qdot_cmd[{i}] -> plant.qdot_cmd[{i}]" for i in range(1, 5)])

    def camera_system(legs, rate_hz, per_point=False):
        cs = setup({"frame_rate_hz": rate_hz, "per_point": per_point}, controller_period_s=0.001,
                   plant_timestep_s=0.0005)

        def make():
            cam = FMUParticipant(camera_fmu, "measurement", step_ns=cs.step_ns, parameters=cs.fmu_parameters(legs))
            table = TableSource("poses", ports("body_pose", "", (13, 7)), pose_times, poses, step_ns=cs.step_ns)
            return System([cam, table], [f"poses.body_pose[{b},{k}] -> measurement.body_pose[{b},{k}]"
                                         for b in range(1, 14) for k in range(1, 8)])
        return make

    stats: dict = {}
    cases = {"plant": plant_system,
             "13_100hz": camera_system((1, 3), 100), "1234_100hz": camera_system((1, 2, 3, 4), 100),
             "13_1000hz": camera_system((1, 3), 1000), "1234_1000hz": camera_system((1, 2, 3, 4), 1000),
             "1234_100hz_per_point": camera_system((1, 2, 3, 4), 100, per_point=True)}
    steps = {name: (500_000 if name == "plant" else (1_000_000 if "1000hz" in name else 10_000_000)) for name in cases}
    fns = {name: _stepping(make, sim_ns, stats, name, steps[name]) for name, make in cases.items()}
    interleaved(fns, 3 if quick else 9)
    out = {}
    plant = np.array(stats["plant"])
    out["plant_fmu_s_per_sim_s"], out["plant_fmu_s_per_sim_s_spread"] = summary(list(plant), 1 / sim_s)
    for name in cases:
        if name == "plant":
            continue
        ratios = list(np.array(stats[name]) / plant)
        out[f"camera_fmu_ratio_{name}"], out[f"camera_fmu_ratio_{name}_spread"] = summary(ratios)
        rate = 100 if "100hz" in name else 1000
        out[f"camera_fmu_us_per_frame_{name}"] = summary(stats[name], 1e6 / (sim_s * rate))[0]
    return out


def run(quick: bool = False) -> dict:
    from cosim.kinematics import camera as cm
    from cosim.kinematics.camera_accuracy import camera_leg_covariance
    from cosim.models.quattro_mjcf import BodyParams
    out = fmu_ratios(quick)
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

"""The camera FMU (sensors/camera/camera_fmu.c on the C core camera_model.c) against the numpy reference
cosim.kinematics.camera: exact directions without noise, the first-order spread with it, calibration
errors, frames and latency, losing a leg from view, and its refusals."""
import math

import numpy as np
import pytest

from cosim.errors import FMUError, FMUSetupError
from cosim.kinematics import camera as cm
from cosim.kinematics import leg_directions
from cosim.master.fmu import FMUParticipant
from cosim.models import ensure_fmu
from cosim.models import quattro_mjcf as Q
from cosim.models.camera import MAX_CAMERAS, camera_parameters
from tests.conftest import sample_workspace

R_ROD, R_ARM = Q.BodyParams().rod_radius_m, Q.BodyParams().arm_radius_m
GOAL = np.array([0.0, -0.3, -0.85])
ALL = {f"observe[{i}]": True for i in range(1, 5)}


class Camera:
    """The FMU as a participant, with its outputs by name."""

    def __init__(self, version=2, step_ns=1_000_000, rig=None, **params):
        parameters = dict(camera_parameters(rig)) if rig is not None else {}
        parameters.update(params)
        self.p = FMUParticipant(ensure_fmu("leg_camera", version, quiet=True), "camera", step_ns=step_ns,
                                parameters=parameters)
        self.p.initialize(0)
        self.names = [o.name for o in self.p.outputs]
        self.index = {n: k for k, n in enumerate(self.names)}
        self.out = np.empty(len(self.names))
        self.t_ns = 0

    def read(self, poses):
        self.p.set_inputs(np.asarray(poses, dtype=float).ravel())
        self.p.get_outputs(self.out)
        return self

    def step(self):
        self.p.do_step(self.t_ns, self.p.step_ns)
        self.t_ns += self.p.step_ns

    def block(self, name, shape):
        k = self.index[f"{name}[{','.join('1' for _ in shape)}]"]
        # integer ports' slots hold int64s (cosim.master.types)
        values = self.out.view(np.int64) if name in ("visible", "rod_status") else self.out
        return values[k:k + int(np.prod(shape))].reshape(shape).copy()

    def value(self, name):
        return float(self.out[self.index[name]])

    def close(self):
        self.p.terminate()


def observed(legs):
    return {f"observe[{i}]": i in legs for i in range(1, 5)}


def random_rig(rng):
    """2 to 4 cameras 1.3-2.5 m from the robot, looking near it, random fields of view and up directions."""
    rig = []
    for k in range(rng.integers(2, MAX_CAMERAS + 1)):
        target = np.array([0.0, 0.0, -0.7]) + rng.uniform(-0.15, 0.15, 3)
        d = rng.normal(size=3)
        d[2] = abs(d[2]) * 0.5
        position = target + rng.uniform(1.3, 2.5) * d / np.linalg.norm(d)
        intr = cm.Intrinsics.from_fov(math.radians(rng.uniform(45, 80)), (1024, 768))
        intr = intr.replace(principal_point_px=(511.5 + rng.uniform(-30, 30), 383.5 + rng.uniform(-30, 30)))
        rig.append(cm.Camera.look_at(position, target, intr, up_base=rng.normal(size=3), name=f"cam{k + 1}"))
    return rig


def reference(rig, P, legs=(1, 2, 3, 4), edge=None, seen=None):
    rods = cm.quattro_rods(P)
    occ = cm.quattro_occluders(rods, R_ROD, R_ARM)
    return cm.measure_legs(rig, rods, R_ROD, edge or cm.EdgeModel(sigma_px=0.0), legs=legs, occ=occ, seen=seen)


def test_without_noise_the_directions_are_the_true_ones_for_every_leg(version):
    """Random workspace poses, random rigs of 2-4 cameras with hiding by the rods and arms: every observed
    leg the reference sees is seen, within 1e-9 rad of the true direction, with the reference's statuses
    and image lines."""
    rng = np.random.default_rng(11)
    worst, seen_legs, compared_lines = 0.0, [0] * 4, 0
    statuses = set()
    for P in sample_workspace(24, seed=12):
        rig = random_rig(rng)
        ref = reference(rig, P)
        legs = [i + 1 for i in range(4) if ref.visible[i]]
        if not legs:
            continue
        cam = Camera(version, rig=rig, pixel_noise=0.0, **observed(legs))
        cam.read(Q.assembled_poses(P))
        u, err = cam.block("u", (4, 3)), cam.block("angle_error", (4,))
        visible, status = cam.block("visible", (4,)), cam.block("rod_status", (MAX_CAMERAS, 4, 2))
        lines = cam.block("line", (MAX_CAMERAS, 4, 2, 2, 3))
        u_true = leg_directions(P)
        for i in range(4):
            if i + 1 not in legs:
                assert visible[i] == 0 and np.all(u[i] == 0) and np.all(status[:, i] == -1)
                continue
            assert visible[i] == 1
            worst = max(worst, float(cm.angle_between(u[i], u_true[i])), err[i])
            seen_legs[i] += 1
            for k, _ in enumerate(rig):
                for j in range(2):
                    view = ref.views[k][i][j]
                    assert status[k, i, j] == view.status, (k, i, j)
                    statuses.add(view.status)
                    if view.visible:
                        np.testing.assert_allclose(lines[k, i, j], view.lines, rtol=0, atol=1e-9)
                        compared_lines += 1
        assert np.all(status[len(rig):] == -1)
        cam.close()
    assert worst < 1e-9, worst
    assert min(seen_legs) >= 8 and compared_lines > 300, (seen_legs, compared_lines)
    assert {cm.VISIBLE, cm.OCCLUDED} <= statuses and len(statuses) >= 3, statuses


def test_calibration_errors_are_the_reference_with_the_assumed_cameras():
    """The image formed by the true cameras, the lines back-projected through the ones the measurement
    believes in: the FMU and the reference's measure_legs(assumed, ..., seen=true) agree without noise."""
    rig = cm.default_rig((1024, 768))
    errors = [dict(position_error_m=(0.002, -0.001, 0.003), rotation_error_rad=(1e-3, -2e-3, 5e-4),
                   focal_length_error_m=2e-5, principal_point_error_px=(1.5, -0.7)),
              dict(position_error_m=(-0.004, 0.0, 0.001), rotation_error_rad=(-5e-4, 1e-3, 2e-3),
                   focal_length_error_m=-1e-5, principal_point_error_px=(-2.0, 1.0))]
    assumed = [cm.miscalibrated(c, **e) for c, e in zip(rig, errors)]
    params = dict(camera_parameters(rig))
    for n, e in enumerate(errors, start=1):
        for a in range(3):
            params[f"calibration_position_error[{n},{a + 1}]"] = e["position_error_m"][a]
            params[f"calibration_rotation_error[{n},{a + 1}]"] = e["rotation_error_rad"][a]
        params[f"calibration_focal_length_error[{n}]"] = e["focal_length_error_m"]
        for a in range(2):
            params[f"calibration_principal_point_error[{n},{a + 1}]"] = e["principal_point_error_px"][a]
    worst_ref, biggest = 0.0, 0.0
    for P in [GOAL, np.array([0.1, 0.04, -0.93]), np.array([-0.15, 0.2, -0.7])]:
        ref = reference(assumed, P, seen=rig)
        cam = Camera(pixel_noise=0.0, **ALL, **params).read(Q.assembled_poses(P))
        u = cam.block("u", (4, 3))
        for i in range(4):
            assert ref.visible[i]
            worst_ref = max(worst_ref, float(cm.angle_between(u[i], ref.u[i])))
            biggest = max(biggest, cam.block("angle_error", (4,))[i])
        np.testing.assert_allclose(cam.block("angle_error", (4,)), ref.angle_error_rad, rtol=1e-6, atol=1e-12)
        cam.close()
    assert worst_ref < 1e-9 and biggest > 1e-4, (worst_ref, biggest)     # the errors matter, and are the model's


def _spread(frames, cam, poses, legs):
    """(frames, legs, 3) measured directions of a fixed pose, a new frame each step."""
    out = np.empty((frames, len(legs), 3))
    pred = None
    for f in range(frames):
        cam.read(poses)
        u = cam.block("u", (4, 3))
        out[f] = u[[i - 1 for i in legs]]
        pred = cam.block("predicted_error", (4,))
        cam.step()
    return out, pred


@pytest.mark.parametrize("per_point, q_px, frames", [(False, 0.0, 3000), (True, 0.0, 600), (True, 1.0, 600)],
                         ids=["moments", "per-point", "quantised"])
def test_the_spread_matches_the_first_order_prediction(per_point, q_px, frames):
    """The measured directions of a fixed pose over many frames, whitened by the reference's first-order
    covariance (edge noise plus quantisation as uniform error), have identity covariance: each entry of a
    2 x 2 sample covariance of n draws has a standard deviation of at most sqrt(2 / n) (0.026 for 3000, 0.058
    for 600); the bound is over 4.5 of them, and a prediction 10 % off in standard deviation fails it."""
    legs = (1, 2, 3, 4)
    rig = cm.default_rig((1280, 960))
    sigma = 0.5
    edge = cm.EdgeModel(sigma_px=sigma, quantisation_px=q_px)
    rods = cm.quattro_rods(GOAL)
    occ = cm.quattro_occluders(rods, R_ROD, R_ARM)
    cov, ok, _ = cm.leg_direction_covariance(rig, rods, R_ROD, edge, occ)
    assert ok.all()
    cam = Camera(rig=rig, pixel_noise=sigma, quantisation=q_px, per_point=per_point, seed=3, **ALL)
    u, pred = _spread(frames, cam, Q.assembled_poses(GOAL), legs)
    cam.close()
    u_true = leg_directions(GOAL)
    bound = 0.12 if frames >= 3000 else 0.27
    for n, i in enumerate(legs):
        T = cm.tangent_basis(u_true[i - 1])
        d = (u[:, n] - u_true[i - 1]) @ T                                  # (frames, 2) tangent errors
        C = T.T @ cov[i - 1] @ T
        L = np.linalg.cholesky(C)
        w = np.linalg.solve(L, (d - d.mean(axis=0)).T).T
        S = w.T @ w / (len(w) - 1)
        assert np.abs(S - np.eye(2)).max() < bound, (i, S)
        # the mean error is within its own 4 sigma of zero (unbiased to first order)
        m = np.linalg.solve(L, d.mean(axis=0)) * math.sqrt(len(w))
        assert np.all(np.abs(m) < 4.5), (i, m)
        # the FMU's own prediction of the RMS angle is the reference's, within the first order's terms
        assert pred[i - 1] == pytest.approx(math.sqrt(np.trace(cov[i - 1])), rel=0.05)


def test_moments_and_per_point_sampling_agree_without_noise_and_in_distribution():
    poses = Q.assembled_poses(GOAL)
    a = Camera(pixel_noise=0.0, **ALL).read(poses)
    b = Camera(pixel_noise=0.0, per_point=True, **ALL).read(poses)
    np.testing.assert_allclose(a.block("line", (MAX_CAMERAS, 4, 2, 2, 3)), b.block("line", (MAX_CAMERAS, 4, 2, 2, 3)),
                               rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a.block("rod_status", (MAX_CAMERAS, 4, 2)), b.block("rod_status", (MAX_CAMERAS, 4, 2)))
    a.close(), b.close()


def test_the_noise_is_a_function_of_seed_and_frame_and_both_fmi_versions_agree():
    poses = Q.assembled_poses(GOAL)
    runs = []
    for version, seed, extra_reads in ((2, 5, 0), (3, 5, 2), (2, 6, 0)):
        cam = Camera(version, pixel_noise=0.5, seed=seed, **ALL)
        rows = []
        for f in range(6):
            for _ in range(extra_reads):            # reading and setting more often changes nothing
                cam.read(poses)
            rows.append(cam.read(poses).out.copy())
            cam.step()
        runs.append(np.array(rows))
        cam.close()
    assert runs[0].tobytes() == runs[1].tobytes()
    assert not np.array_equal(runs[0], runs[2])
    assert not np.array_equal(runs[0][0], runs[0][1])         # a new draw every frame


def test_frames_and_latency():
    """frame_period 10 ms, latency 3 ms, stepped every 1 ms: frame n (exposed at 10 n ms) is output from
    10 n + 3 ms to 10 (n + 1) + 3 ms, equal to what a camera without latency reported at its exposure;
    before the first result the outputs are a frame of the start pose."""
    path = [GOAL + np.array([0.002 * k, -0.001 * k, 0.0015 * k]) for k in range(40)]
    poses = [Q.assembled_poses(P) for P in path]
    slow = Camera(frame_period=0.01, latency=0.003, pixel_noise=0.3, seed=2, **ALL)
    now = Camera(step_ns=10_000_000, frame_period=0.01, latency=0.0, pixel_noise=0.3, seed=2, **ALL)
    at_exposure = []
    for n in range(4):
        at_exposure.append(now.read(poses[10 * n]).out.copy())
        now.step()
    first = None
    for k in range(40):
        slow.read(poses[k])
        t_ms = k
        if first is None:
            first = slow.out.copy()
        frame_time = slow.value("frame_time")
        if t_ms < 3:
            assert frame_time == 0.0
            np.testing.assert_array_equal(slow.out, first)
        else:
            n = (t_ms - 3) // 10
            assert frame_time == pytest.approx(0.01 * n, abs=1e-12)
            np.testing.assert_array_equal(slow.out, at_exposure[n])
        slow.step()
    slow.close(), now.close()


def test_stepping_over_a_frame_is_refused():
    cam = Camera(step_ns=3_000_000, frame_period=0.002, **ALL)
    cam.read(Q.assembled_poses(GOAL))
    with pytest.raises(FMUError, match="passes over the camera's event"):
        cam.step()
    cam.close()


def _end_on_camera(leg: int, P):
    """A camera looking along leg ``leg``'s rods, from beyond their far end."""
    rods = cm.quattro_rods(P)
    B, C = rods[leg - 1].mean(axis=0)
    u = (C - B) / np.linalg.norm(C - B)
    return cm.Camera.look_at(C + 1.2 * u, C, cm.Intrinsics.from_fov(math.radians(60), (640, 480)),
                             up_base=(1.0, 0.0, 0.0))


def test_a_leg_lost_from_view_fails_the_fmu_or_is_held_for_a_while():
    """A pose where no camera sees leg 1 (its only camera sees it end-on) after frames where it did: the FMU
    fails naming the leg, the time and each camera's reason; with max_unseen_frames = 2 it holds the last
    direction twice (visible 0), then fails."""
    far = GOAL + np.array([0.0, 0.0, 0.0])
    cam_end_on = _end_on_camera(1, far)
    ok_pose = GOAL + np.array([0.25, 0.25, 0.15])
    assert reference([cam_end_on], ok_pose, legs=(1,)).visible[0]
    assert not reference([cam_end_on], far, legs=(1,)).visible[0]
    good, bad = Q.assembled_poses(ok_pose), Q.assembled_poses(far)
    cam = Camera(rig=[cam_end_on], **observed((1,)))
    cam.read(good).step()
    cam.read(good).step()
    with pytest.raises(FMUError, match=r"observed leg 1 is out of view at t = 0\.002000 s: camera 1: rod 11 "
                                       r"seen end-on, rod 12 seen end-on"):
        cam.read(bad)
    cam.close()
    held = Camera(rig=[cam_end_on], max_unseen_frames=2, **observed((1,)))
    u0 = held.read(good).block("u", (4, 3))[0]
    held.step()
    for _ in range(2):
        held.read(bad)
        assert held.block("visible", (4,))[0] == 0
        np.testing.assert_array_equal(held.block("u", (4, 3))[0], u0)
        held.step()
    with pytest.raises(FMUError, match="observed leg 1 is out of view"):
        held.read(bad)
    held.close()


@pytest.mark.parametrize("params, words", [
    ({"n_cameras": 0}, "n_cameras = 0 must be 1 to 4"),
    ({"focal_length[1]": 0.0}, "camera 1: focal_length = 0 m must be positive"),
    ({"pixel_size[2]": -1e-6}, "camera 2: pixel_size = -1e-06 m must be positive"),
    ({"resolution[1,1]": 1}, "camera 1: resolution = 1 x 1536 px must be at least 2 x 2"),
    ({"calibration_focal_length_error[1]": -1.0}, "must be positive"),
    ({"camera_orientation[1,1]": 0.0, "camera_orientation[1,2]": 0.0, "camera_orientation[1,3]": 0.0,
      "camera_orientation[1,4]": 0.0}, "is not a rotation quaternion"),
    ({"observe[1]": False, "observe[3]": False}, "no leg observed"),
    ({"min_points": 3}, "min_points = 3 must be at least 4"),
    ({"frame_period": 0.0}, "frame_period = 0 s must be positive"),
    ({"latency": 0.02, "frame_period": 0.001}, "latency = 0.02 s must be below 15 frame periods"),
    ({"pixel_noise": -0.5}, "pixel_noise = -0.5 px must be >= 0"),
])
def test_bad_parameters_are_refused(params, words):
    p = FMUParticipant(ensure_fmu("leg_camera", 2, quiet=True), "c", step_ns=1_000_000, parameters=params)
    with pytest.raises(FMUSetupError) as info:
        p.initialize(0)
    assert words in str(info.value)
    p.terminate()


def test_fmu_states_restore_the_frames_and_the_queue():
    poses = Q.assembled_poses(GOAL)
    cam = Camera(frame_period=0.002, latency=0.003, pixel_noise=0.4, seed=9, **ALL)
    fmu = cam.p._fmu
    for _ in range(5):
        cam.read(poses).step()
    state = fmu.getFMUState()
    t = cam.t_ns
    after = []
    for _ in range(6):
        after.append(cam.read(poses).out.copy())
        cam.step()
    fmu.setFMUState(state)
    cam.t_ns = t
    cam.p._t_ns = t
    again = []
    for _ in range(6):
        again.append(cam.read(poses).out.copy())
        cam.step()
    fmu.freeFMUState(state)
    assert np.array(after).tobytes() == np.array(again).tobytes()
    cam.close()

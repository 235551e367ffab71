"""The camera study: lens fitting, scoring, the recommendation, and (slow) the study recommending the default."""
import math

import numpy as np
import pytest

from cosim.analysis import camera_study as cs
from cosim.kinematics import camera as cm
from cosim.kinematics.camera_accuracy import camera_leg_covariance

R_ROD, R_ARM = 0.008, 0.02


@pytest.fixture(scope="module")
def poses():
    return cs.study_poses(5, 3)


def test_study_poses_hold_both_paths_and_reachable_plane_points():
    P = cs.study_poses(11, 7)
    assert np.allclose(P[0], cs.SIM1_START) and np.allclose(P[10], cs.SIM1_GOAL) and np.allclose(P[21], cs.SIM2_GOAL)
    plane = P[22:]
    assert np.allclose(plane[:, 2], -0.85) and np.all(np.hypot(plane[:, 0], plane[:, 1]) <= 0.3 + 1e-12)


def test_the_fitted_lens_frames_every_rod_with_its_margin(poses):
    cam = cs.fitted_camera([1.5, 0.2, -0.3], poses)
    rods = cm.quattro_rods(poses)
    uv, depth = cam.project(rods.reshape(-1, 3))
    w, h = cam.intrinsics.resolution_px
    assert np.all(depth > 0)
    half = np.abs(uv - np.asarray(cam.intrinsics.principal_point_px))
    # inside the 95 % frame, and touching it on one axis (the longest focal length that fits)
    assert np.all(half[:, 0] <= 0.95 * w / 2 + 1e-6) and np.all(half[:, 1] <= 0.95 * h / 2 + 1e-6)
    assert max(half[:, 0].max() / (0.95 * w / 2), half[:, 1].max() / (0.95 * h / 2)) > 0.999


def test_evaluate_rig_scores_match_the_covariances(poses):
    rig = cs.post_rig((0.0, 180.0), 0.0, 1.5, poses)
    edge = cm.EdgeModel(sigma_px=0.5)
    r = cs.evaluate_rig(rig, poses, edge, R_ROD, R_ARM, sweep="pair", label="x", azimuths_deg=(0, 180), height_m=0.0,
                        radius_m=1.5)
    cov, vis, _ = camera_leg_covariance(poses, rig, R_ROD, edge, R_ARM)
    assert vis.all() and r.visible_all["{1,2,3,4}"] and r.visible_fraction["{1,3}"] == 1.0
    worst = math.degrees(np.sqrt(np.linalg.eigvalsh(cov)[..., -1]).max())
    assert r.worst_std_deg["{1,2,3,4}"] == pytest.approx(worst, rel=1e-12)
    cov_goal, _, _ = camera_leg_covariance(np.asarray(cs.SIM2_GOAL), rig, R_ROD, edge, R_ARM)
    cone = math.degrees(math.sqrt(2 * np.trace(cov_goal[[0, 2]], axis1=-2, axis2=-1).max()))
    assert r.goal_cone_deg["{1,3}"] == pytest.approx(cone, rel=1e-12)
    # a single camera is far worse than the pair (its depth axis)
    one = cs.evaluate_rig(rig[:1], poses, edge, R_ROD, R_ARM, sweep="single", label="y", azimuths_deg=(0,),
                          height_m=0.0, radius_m=1.5)
    assert one.worst_std_deg["{1,2,3,4}"] > 10 * r.worst_std_deg["{1,2,3,4}"]


def test_turning_a_camera_moves_its_image_as_stated():
    cam = cm.default_rig((640, 480))[0]
    target = np.asarray(cm.DEFAULT_RIG_TARGET_M)
    uv0, _ = cam.project(target)
    up, _ = cs.turned(cam, pitch_rad=np.radians(5)).project(target)
    right, _ = cs.turned(cam, pan_rad=np.radians(5)).project(target)
    f = cam.intrinsics.f_px
    assert up[1] - uv0[1] == pytest.approx(f * np.tan(np.radians(5)), rel=1e-9)     # looks up: the target sinks
    assert right[0] - uv0[0] == pytest.approx(-f * np.tan(np.radians(5)), rel=1e-9)  # looks right: it moves left
    assert np.allclose(cs.turned(cam, 0.2, -0.1).R_base_cam.T @ cs.turned(cam, 0.2, -0.1).R_base_cam, np.eye(3))


def _fake(n, width, worst, cone, seen=True, sweep="pair"):
    key = "{1,2,3,4}"
    r = cs.RigResult(sweep=sweep, label=f"{n}@{width}:{worst}", azimuths_deg=tuple(range(n)), height_m=0.0,
                     radius_m=1.5, resolution_px=(width, width * 3 // 4), sigma_px=0.5, fov_deg=(60.0,) * n)
    r.visible_all[key], r.worst_std_deg[key], r.goal_cone_deg[key] = seen, worst, cone
    return r


def test_the_recommendation_takes_fewest_cameras_then_lowest_resolution_then_least_error():
    results = [_fake(1, 4096, 0.02, 0.02), _fake(2, 2048, 0.004, 0.009), _fake(2, 2048, 0.003, 0.0095),
               _fake(2, 4096, 0.001, 0.002), _fake(4, 640, 0.008, 0.009), _fake(2, 1280, 0.001, 0.001, seen=False),
               _fake(2, 640, 0.0001, 0.0001, sweep="noise")]
    best, reason = cs.recommend(results)
    assert best.label == "2@2048:0.003" and "fewest cameras (2)" in reason
    none, why = cs.recommend([_fake(1, 640, 0.5, 0.7), _fake(2, 640, 0.02, 0.03)])
    assert none.label == "2@640:0.02" and "no rig of the sweep reaches" in why


def test_monte_carlo_check_agrees_with_the_first_order():
    rig = cm.default_rig((640, 480))
    mc = cs.monte_carlo_check(rig, cs.SIM2_GOAL, cm.EdgeModel(sigma_px=0.5), R_ROD, R_ARM, 10, 0)
    # the wiring, not the statistics (tests/kinematics/test_camera.py tests those): with 10 draws the RMS of an
    # error dominated by one Gaussian axis has a relative standard deviation of about sqrt(1/20) = 22 %
    ratio = np.array(mc["rms_angle_deg"]) / np.array(mc["predicted_rms_angle_deg"])
    assert mc["draws"] == 10 and np.all((ratio > 0.4) & (ratio < 1.6))


@pytest.mark.slow
def test_the_study_recommends_the_shipped_default(tmp_path):
    study = cs.camera_study(monte_carlo_draws=0)
    r = study.recommended
    assert r.azimuths_deg == cm.DEFAULT_RIG_AZIMUTHS_DEG and r.height_m == cm.DEFAULT_RIG_HEIGHT_M
    assert r.radius_m == cm.DEFAULT_RIG_RADIUS_M and r.resolution_px == cm.DEFAULT_RIG_RESOLUTION_PX
    assert max(r.fov_deg) <= cm.DEFAULT_RIG_FOV_DEG
    # the shipped lens (rounded up) still sees every leg everywhere and reaches 0.01 deg at the goal
    res = cs.evaluate_rig(cm.default_rig(), study.poses, study.edge, R_ROD, R_ARM, sweep="x", label="default",
                          azimuths_deg=r.azimuths_deg, height_m=r.height_m, radius_m=r.radius_m)
    assert res.visible_all["{1,2,3,4}"] and res.goal_cone_deg["{1,2,3,4}"] <= 0.01
    files = cs.write_study(study, tmp_path)
    assert all(f.exists() for f in files) and len(files) == 3

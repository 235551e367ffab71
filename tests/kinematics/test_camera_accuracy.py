"""Eq. 21 with a camera: the ellipsoidal worst case, the platform covariance, visibility."""
import math

import numpy as np
import pytest

from cosim.kinematics import (interaction_matrices, leg_directions, leg_index, max_position_error, stack,
                              worst_direction_gain)
from cosim.kinematics import camera as cm
from cosim.kinematics.camera_accuracy import (camera_leg_covariance, equivalent_cone_rad,
                                              max_position_error_camera, position_error)
from tests.conftest import sample_workspace
from tests.kinematics.test_accuracy import certify

R_ROD, R_ARM = 0.008, 0.02
EDGE = cm.EdgeModel(sigma_px=0.5)


@pytest.fixture(scope="module")
def rig():
    intr = cm.Intrinsics.from_fov(math.radians(75))
    return [cm.Camera.look_at([1.7, 0.4, -0.45], [0.0, 0.0, -0.65], intr, name="a"),
            cm.Camera.look_at([-0.5, 1.7, -0.45], [0.0, 0.0, -0.65], intr, name="b")]


def test_the_cone_is_the_ellipsoid_of_shape_sin2_phi_identity():
    P = sample_workspace(20, seed=40)
    phi = math.radians(0.01)
    for legs in [(1, 2), (1, 3), (1, 2, 3, 4)]:
        MT = stack(interaction_matrices(P), legs)
        S = np.broadcast_to(math.sin(phi) ** 2 * np.eye(3), P.shape[:1] + (len(legs), 3, 3))
        gain, _ = worst_direction_gain(MT, shape=S)
        assert np.allclose(gain, max_position_error(P, legs, phi), rtol=1e-12)


@pytest.mark.parametrize("legs", [(1, 2), (1, 3), (2, 3, 4), (1, 2, 3, 4)])
def test_the_ellipsoid_worst_case_is_certified_and_never_beaten(rig, legs):
    """Branch and bound on sum_i |L_i^T G_i^T d| (L_i L_i^T = Sigma_i): the result is within 1 % of the
    proved maximum; and random admissible perturbations (on the ellipsoids' surfaces) never beat it."""
    rng = np.random.default_rng(41)
    P = sample_workspace(4, seed=42)
    cov, visible, _ = camera_leg_covariance(P, rig, R_ROD, EDGE, R_ARM)
    idx = leg_index(legs)
    for n in range(len(P)):
        if not visible[n, idx].all():
            continue
        S = cov[n, idx]
        MT = stack(interaction_matrices(P[n]), legs)
        gain, _ = worst_direction_gain(MT, shape=S)
        G = np.linalg.pinv(MT)
        L = []                                           # symmetric square roots (Sigma_i has rank 2)
        for Si in S:
            vals, vecs = np.linalg.eigh(Si)
            L.append(vecs * np.sqrt(np.maximum(vals, 0.0)))
        blocks = [G[:, 3 * i:3 * i + 3] @ L[i] for i in range(len(legs))]
        proved, seen = certify(blocks, gain)
        assert proved and seen <= gain * (1 + 1e-9)
        for _ in range(200):
            w = rng.normal(size=(len(legs), 3))
            w /= np.linalg.norm(w, axis=1, keepdims=True)
            du = np.concatenate([L[i] @ w[i] for i in range(len(legs))])
            assert np.linalg.norm(G @ du) <= gain * (1 + 1e-9)


def test_platform_spread_from_pixel_noise_matches_the_prediction(rig):
    """Monte Carlo of the whole chain: edge noise -> both rods of each observed leg in both cameras ->
    fusion -> dp = M^T+ du. Its largest standard deviation matches std_m within 7 % (K = 3000: the
    sample's own error is 1.3 %; occlusion binning and the linearisation add a few per cent)."""
    P = np.array([0.05, -0.25, -0.85])
    legs = (1, 3)
    acc = max_position_error_camera(P, legs, rig, R_ROD, EDGE, arm_radius_m=R_ARM)
    assert acc.visible
    rods = cm.quattro_rods(P)
    occ = cm.quattro_occluders(rods, R_ROD, R_ARM)
    rng = np.random.default_rng(43)
    K = 3000
    u0 = leg_directions(P)
    du = []
    for leg in np.asarray(legs) - 1:
        planes, pcov, ref = [], [], 0.0
        for cam in rig:
            for j in range(2):
                geo = cm.rod_geometry(cam, *rods[leg, j], R_ROD, EDGE)
                if int(geo.status) != cm.VISIBLE:
                    continue
                pts = cm.edge_points(cam, geo, EDGE, occ, 2 * leg + j)
                if min(len(p) for p in pts) < EDGE.min_points:
                    continue
                uj, _, _, nj, cnj = cm.measure_from_edges(cam, cm.add_edge_noise(pts, EDGE, rng, draws=K))
                planes.append(nj)
                pcov.append(cnj)
                ref = ref + uj
        planes, pcov = np.concatenate(planes, axis=1), np.concatenate(pcov, axis=1)
        fused, _, ok = cm.fuse_planes(planes, pcov, np.ones(planes.shape[:2], bool), ref)
        assert ok.all()
        du.append(fused - u0[leg])
    dp = np.concatenate(du, axis=1) @ np.linalg.pinv(stack(interaction_matrices(P), legs)).T
    largest = math.sqrt(np.linalg.eigvalsh(np.cov(dp.T))[-1])
    assert largest == pytest.approx(float(acc.std_m), rel=0.07)
    assert acc.max_error_m > acc.std_m          # the worst case over both 1-sigma ellipsoids adds up


def test_k_sigma_scales_the_worst_case_and_unseen_legs_give_nan(rig):
    P = np.array([[0.0, -0.3, -0.85], [0.1, 0.04, -0.93]])
    a = max_position_error_camera(P, (1, 3), rig, R_ROD, EDGE)
    b = max_position_error_camera(P, (1, 3), rig, R_ROD, EDGE, k_sigma=3.0)
    assert np.allclose(b.max_error_m, 3 * a.max_error_m) and np.allclose(b.std_m, a.std_m)
    # pixel noise scales everything linearly
    c = max_position_error_camera(P, (1, 3), rig, R_ROD, EDGE.replace(sigma_px=0.05))
    assert np.allclose(c.max_error_m, 0.1 * a.max_error_m)
    away = cm.Camera.look_at([2.0, 0.0, -0.6], [4.0, 0.0, -0.6], rig[0].intrinsics)
    none = max_position_error_camera(P, (1, 3), away, R_ROD, EDGE)
    assert not none.visible.any() and np.all(np.isnan(none.max_error_m))
    far = max_position_error_camera(np.array([0.0, 0.0, -3.0]), (1, 3), rig, R_ROD, EDGE, strict=False)
    assert np.isnan(far.max_error_m)


def test_position_error_uses_only_the_observed_legs(rig):
    P = np.array([0.0, -0.3, -0.85])
    cov, visible, _ = camera_leg_covariance(P, rig, R_ROD, EDGE)
    assert visible.all()
    spoiled = cov.copy()
    spoiled[1] = np.nan                                  # leg 2, not observed
    assert np.allclose(position_error(P, (1, 3), cov), position_error(P, (1, 3), spoiled))


def test_equivalent_cone_matches_the_uniform_cap_rms():
    """The measurement model's uniform cap of half-angle phi has RMS angle phi / sqrt(2)."""
    rng = np.random.default_rng(44)
    phi = math.radians(0.01)
    c = 1 - rng.random(200_000) * (1 - math.cos(phi))    # as cosim.master.measurement draws it
    rms = math.sqrt(np.mean(np.arccos(c) ** 2))
    assert rms == pytest.approx(phi / math.sqrt(2), rel=0.01)
    cov = np.diag([rms ** 2 / 2, rms ** 2 / 2, 0.0])      # an isotropic tangent error of that RMS
    assert float(equivalent_cone_rad(cov)) == pytest.approx(phi, rel=0.01)

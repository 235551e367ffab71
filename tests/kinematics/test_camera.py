"""The camera model: projection, apparent contour, line fit, direction, first order, visibility, fusion."""
import math

import numpy as np
import pytest

from cosim.errors import InputError
from cosim.kinematics import DEFAULT_GEOMETRY, inverse_kinematics, leg_directions
from cosim.kinematics import camera as cm
from tests.conftest import sample_workspace

R_ROD = 0.008          # the plant's default rod radius (cosim.models.quattro_mjcf.BodyParams), retyped only in tests
R_ARM = 0.02


def random_rotation(rng):
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def random_camera(rng, fov_deg=(50, 100), resolution=(640, 480)):
    """A camera 1.2-2.5 m from the workspace centre, looking near it, with a random principal point."""
    target = np.array([0.0, 0.0, -0.6]) + rng.uniform(-0.2, 0.2, 3)
    direction = rng.normal(size=3)
    direction[2] = -abs(direction[2]) * 0.5 if rng.random() < 0.5 else abs(direction[2]) * 0.3
    position = target + rng.uniform(1.2, 2.5) * direction / np.linalg.norm(direction)
    w, h = resolution
    intr = cm.Intrinsics.from_fov(math.radians(rng.uniform(*fov_deg)), resolution)
    intr = intr.replace(principal_point_px=(w / 2 + rng.uniform(-20, 20), h / 2 + rng.uniform(-20, 20)))
    up = rng.normal(size=3)
    return cm.Camera.look_at(position, target, intr, up_base=up)


@pytest.fixture(scope="module")
def cam():
    return cm.Camera.look_at([1.6, 0.3, -0.5], [0.0, 0.0, -0.7], cm.Intrinsics.from_fov(math.radians(70)))


# -- projection and frames --------------------------------------------------------------------------------
def test_projection_matches_the_pinhole_formula_and_rays_invert_it(cam):
    rng = np.random.default_rng(0)
    X = rng.uniform([-0.5, -0.5, -1.1], [0.5, 0.5, -0.3], size=(50, 3))
    uv, depth = cam.project(X)
    Xc = (X - cam.position_m) @ cam.R_base_cam
    f, (cu, cv) = cam.intrinsics.f_px, cam.intrinsics.principal_point_px
    assert np.allclose(uv[:, 0], f * Xc[:, 0] / Xc[:, 2] + cu) and np.allclose(uv[:, 1], f * Xc[:, 1] / Xc[:, 2] + cv)
    assert np.allclose(depth, Xc[:, 2]) and np.all(depth > 0)
    rays = cam.rays(uv)
    along = (X - cam.position_m) / np.linalg.norm(X - cam.position_m, axis=1, keepdims=True)
    assert np.allclose(rays, along, atol=1e-12)


def test_look_at_puts_the_target_on_the_principal_point_and_up_at_the_top():
    intr = cm.Intrinsics.from_fov(math.radians(60), (800, 600))
    cam = cm.Camera.look_at([2.0, 0.0, -0.5], [0.0, 0.0, -0.5], intr)
    uv, _ = cam.project([0.0, 0.0, -0.5])
    assert np.allclose(uv, intr.principal_point_px)
    above, _ = cam.project([0.0, 0.0, -0.3])
    assert above[1] < uv[1]                      # base z up is image up (v decreases)
    left_or_right, _ = cam.project([0.0, 0.3, -0.5])
    # looking along -x with z up, +y is to the image's right (x_cam = y_cam x z_cam)
    assert left_or_right[0] > uv[0]
    assert np.isclose(np.linalg.det(cam.R_base_cam), 1.0)


def test_fov_round_trip():
    intr = cm.Intrinsics.from_fov(math.radians(72), (1280, 960))
    assert intr.fov_rad[0] == pytest.approx(math.radians(72))
    assert intr.f_px == pytest.approx(640 / math.tan(math.radians(36)))


# -- the apparent contour ----------------------------------------------------------------------------------
def test_tangent_planes_touch_the_cylinder_and_contain_the_optical_centre(cam):
    rng = np.random.default_rng(1)
    for _ in range(20):
        B = rng.uniform(-0.4, 0.4, 3) + [0, 0, -0.3]
        C = B + 0.825 * cm._unit(rng.normal(size=3))
        n, d = cm.tangent_planes(cam.position_m, B, C, R_ROD)
        u = (C - B) / np.linalg.norm(C - B)
        assert np.allclose(np.linalg.norm(n, axis=-1), 1.0)
        assert np.allclose(n @ u, 0.0, atol=1e-12)                   # planes parallel to the axis
        assert np.allclose(n @ (B - cam.position_m), R_ROD)         # at distance r from it
        assert np.allclose(np.cross(n[0], n[1]), -2 * R_ROD / d * math.sqrt(1 - (R_ROD / d) ** 2) * u)


def test_the_image_lines_bound_the_projected_rod(cam):
    """Independent of the plane algebra: project many points of the rod's surface; every one lies on one
    side of each image line, and the extreme ones touch it."""
    P = np.array([0.05, -0.2, -0.85])
    rods = cm.quattro_rods(P)
    theta = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    for i in range(4):
        B, C = rods[i, 0]
        u = (C - B) / np.linalg.norm(C - B)
        a = cm._unit(np.cross(u, [0.3, 0.1, 1.0]))
        b = np.cross(u, a)
        n, _ = cm.tangent_planes(cam.position_m, B, C, R_ROD)
        lines = cm.plane_to_line(cam, n)
        for t in (0.1, 0.5, 0.9):
            ring = B + t * (C - B) + R_ROD * (np.cos(theta)[:, None] * a + np.sin(theta)[:, None] * b)
            uv, _ = cam.project(ring)
            for line in lines:
                dist = uv @ line[:2] + line[2]
                # all on one side (within the ring's sampling), the extreme on the line
                assert min(dist.max(), -dist.min()) < 1e-6
                assert np.abs(dist).max() > 0.5


def test_generators_lie_on_the_planes_and_on_the_cylinder(cam):
    B, C = np.array([0.2, -0.1, -0.3]), np.array([0.1, -0.3, -1.0])
    gen = cm.contour_generators(cam.position_m, B, C, R_ROD)
    n, _ = cm.tangent_planes(cam.position_m, B, C, R_ROD)
    u = (C - B) / np.linalg.norm(C - B)
    for j in range(2):
        for X in gen[j]:
            assert abs(n[j] @ (X - cam.position_m)) < 1e-12
            w = X - B
            assert np.linalg.norm(w - (w @ u) * u) == pytest.approx(R_ROD, abs=1e-12)


def test_plane_and_line_conversions_invert_each_other(cam):
    rng = np.random.default_rng(2)
    n = cm._unit(rng.normal(size=(30, 3)))
    l = cm.plane_to_line(cam, n)
    assert np.allclose(np.linalg.norm(l[:, :2], axis=1), 1.0)
    back = cm.line_to_plane(cam, l)
    assert np.allclose(np.abs(np.sum(back * n, axis=1)), 1.0)
    # a point of the plane in front of the camera projects onto the line
    X = cam.position_m + 1.3 * cm._unit(np.cross(n, rng.normal(size=(30, 3))))
    uv, depth = cam.project(X)
    front = depth > 0
    assert np.allclose(np.sum(uv * l[:, :2], axis=1)[front] + l[front, 2], 0.0, atol=1e-9)


# -- zero noise: the true direction to 1e-9 rad ------------------------------------------------------------
def test_zero_noise_gives_the_true_direction_on_random_poses_for_every_leg():
    rng = np.random.default_rng(3)
    P = sample_workspace(40, seed=4)
    edge = cm.EdgeModel(sigma_px=0.0, quantisation_px=0.0)
    seen = np.zeros(4, dtype=int)
    worst = 0.0
    for k, p in enumerate(P):
        cam = random_camera(rng)
        rods = cm.quattro_rods(p)
        occ = cm.quattro_occluders(rods, R_ROD, R_ARM)
        meas = cm.measure_legs(cam, rods, R_ROD, edge, occ=occ)
        u_true = leg_directions(p)
        for i in range(4):
            for view in meas.views[0][i]:
                if view.visible:
                    worst = max(worst, float(cm.angle_between(view.u, u_true[i])))
            if meas.visible[i]:
                seen[i] += 1
                worst = max(worst, float(cm.angle_between(meas.u[i], u_true[i])))
                assert meas.angle_error_rad[i] < 1e-9
    assert worst < 1e-9
    assert np.all(seen >= 10), seen


def test_the_sign_points_from_the_arm_end_even_with_noise(cam):
    rng = np.random.default_rng(5)
    P = np.array([0.1, 0.04, -0.93])
    rods = cm.quattro_rods(P)
    meas = cm.measure_legs(cam, rods, R_ROD, cm.EdgeModel(sigma_px=2.0), rng=rng)
    u_true = leg_directions(P)
    assert meas.visible.all()
    assert np.all(np.sum(meas.u * u_true, axis=1) > 0.9)
    # and reversing the rod (C as the arm end) reverses it
    view = cm.observe_rod(cam, rods[0, 0, 1], rods[0, 0, 0], R_ROD, cm.EdgeModel(sigma_px=0.0))
    assert np.allclose(view.u, -u_true[0], atol=1e-9)


# -- Jacobians against finite differences ------------------------------------------------------------------
def central(f, x, h):
    x = np.asarray(x, dtype=float)
    cols = []
    for k in range(x.size):
        e = np.zeros(x.size)
        e[k] = h
        cols.append((f((x.ravel() + e).reshape(x.shape)) - f((x.ravel() - e).reshape(x.shape))) / (2 * h))
    return np.stack(cols, axis=-1)


def noisy_line_points(rng, n=40):
    t = cm._unit(rng.normal(size=2))
    s = np.sort(rng.uniform(-150, 150, n))
    return np.array([300.0, 200.0]) + s[:, None] * t + rng.normal(scale=0.8, size=(n, 2))


def test_line_fit_jacobian_matches_finite_differences():
    rng = np.random.default_rng(6)
    for _ in range(5):
        p = noisy_line_points(rng)
        J = cm.fit_line_jacobian(p)                                   # (n, 3, 2)
        fd = central(cm.fit_line, p, 1e-5)                            # (3, 2n)
        assert np.allclose(J.transpose(1, 0, 2).reshape(3, -1), fd, atol=1e-8, rtol=1e-6)


def test_back_projection_jacobian_matches_finite_differences(cam):
    rng = np.random.default_rng(7)
    for _ in range(5):
        l = cm.plane_to_line(cam, cm._unit(rng.normal(size=3)))
        fd = central(lambda x: cm.line_to_plane(cam, x), l, 1e-6)
        assert np.allclose(cm.line_to_plane_jacobian(cam, l), fd, atol=1e-9)


def test_direction_jacobians_match_finite_differences():
    rng = np.random.default_rng(8)
    r0, r1 = np.array([0.1, 0.0, 1.0]), np.array([0.1, 0.3, 1.0])
    for _ in range(5):
        n1, n2 = rng.normal(size=3), rng.normal(size=3)
        u = cm.direction_from_planes(n1, n2, r0, r1)
        J1, J2 = cm.direction_jacobians(n1, n2, u)
        assert np.allclose(J1, central(lambda x: cm.direction_from_planes(x, n2, r0, r1), n1, 1e-7), atol=1e-7)
        assert np.allclose(J2, central(lambda x: cm.direction_from_planes(n1, x, r0, r1), n2, 1e-7), atol=1e-7)


def test_image_to_direction_jacobian_matches_finite_differences(cam):
    """The whole mapping from edge points to the direction, for a real rod's edge points with noise."""
    rng = np.random.default_rng(9)
    rods = cm.quattro_rods(np.array([0.0, -0.3, -0.85]))
    view = cm.observe_rod(cam, rods[2, 1, 0], rods[2, 1, 1], R_ROD, cm.EdgeModel(sigma_px=0.5, spacing_px=8.0),
                          rng=rng)
    pts = view.points_px
    J = cm.direction_point_jacobian(cam, pts)
    for j in range(2):
        def f(x, j=j):
            q = list(pts)
            q[j] = x
            return cm.direction_from_points(cam, q)
        fd = central(f, pts[j], 1e-4)                                 # (3, 2 n_j)
        scale = np.abs(fd).max()
        assert np.allclose(J[j].transpose(1, 0, 2).reshape(3, -1), fd, atol=1e-6 * scale)


def test_line_covariance_is_the_sum_of_the_point_jacobians_outer_products():
    rng = np.random.default_rng(17)
    for _ in range(5):
        p = noisy_line_points(rng)
        J = cm.fit_line_jacobian(p)
        assert np.allclose(cm.line_covariance_from_points(p, 0.6), 0.36 * np.einsum("kia,kja->ij", J, J),
                           rtol=1e-9, atol=1e-18)


def test_line_covariance_from_moments_equals_the_sum_over_points():
    rng = np.random.default_rng(10)
    t = cm._unit(rng.normal(size=2))
    s = np.linspace(-80, 120, 57)
    p = np.array([250.0, 140.0]) + s[:, None] * t
    m = p.mean(axis=0)
    S2 = np.sum((s - s.mean()) ** 2)
    assert np.allclose(cm.line_covariance_from_moments(t, m, len(p), S2, 0.7),
                       cm.line_covariance_from_points(p, 0.7), rtol=1e-9, atol=1e-15)


# -- first order against Monte Carlo -----------------------------------------------------------------------
def whitened_moments(errors, cov):
    """Sample mean and covariance of tangent-plane errors whitened by the predicted covariance (2D)."""
    vals, vecs = np.linalg.eigh(cov)
    W = np.diag(1 / np.sqrt(vals[1:])) @ vecs[:, 1:].T    # the tangent plane: the two non-null directions
    z = errors @ W.T
    return z.mean(axis=0), np.cov(z.T)


@pytest.mark.parametrize("sigma_px, q_px", [(0.5, 0.0), (0.5, 1.0)])
def test_monte_carlo_spread_matches_the_first_order_prediction(cam, sigma_px, q_px):
    """Errors whitened by the predicted covariance must have identity covariance.

    With K draws, each diagonal entry of a sample covariance of unit normals has a
    standard deviation of sqrt(2/K) (off-diagonal sqrt(1/K)) and the mean sqrt(1/K);
    K = 3000 gives 0.026 and 0.018, so a tolerance of 0.12 is more than 4.5 standard
    deviations, while a prediction off by 15 % in standard deviation (32 % in
    variance) fails. The linearisation's own error is of the order of the angle
    error squared (1e-3 here). With quantisation, sigma >= q/2 makes its error
    nearly uniform and independent of the signal (the Gaussian's characteristic
    function at 2 pi / q is exp(-2 pi^2 sigma^2 / q^2) < 0.01), hence
    sigma_n^2 = sigma^2 + q^2 / 12.
    """
    rods = cm.quattro_rods(np.array([0.0, -0.3, -0.85]))
    B, C = rods[2, 0]
    edge = cm.EdgeModel(sigma_px=sigma_px, quantisation_px=q_px)
    geo = cm.rod_geometry(cam, B, C, R_ROD, edge)
    pts = cm.edge_points(cam, geo, edge)
    u_true = (C - B) / np.linalg.norm(C - B)
    lines = np.stack([cm.fit_line(p) for p in pts])
    cov = cm.rod_covariance_at(cam, pts, lines, u_true, edge.sigma_n_px)
    K = 3000
    noisy = cm.add_edge_noise(pts, edge, np.random.default_rng(11), draws=K)      # K measurements at once
    errors = cm.direction_from_points(cam, noisy) - u_true
    mean, sample = whitened_moments(errors, cov)
    assert np.all(np.abs(mean) < 0.12)
    assert np.allclose(sample, np.eye(2), atol=0.12)
    # the two axes differ by two orders of magnitude (depth against the image plane)
    vals = np.linalg.eigvalsh(cov)
    assert vals[2] > 100 * vals[1]


def test_observe_rod_with_predrawn_normals_is_the_pipeline_on_noisy_points(cam):
    rods = cm.quattro_rods(np.array([0.0, -0.3, -0.85]))
    B, C = rods[1, 1]
    edge = cm.EdgeModel(sigma_px=0.4)
    z = np.random.default_rng(12).standard_normal((2, 2000, 2))
    view = cm.observe_rod(cam, B, C, R_ROD, edge, std_normal=z)
    truth = cm.edge_points(cam, cm.rod_geometry(cam, B, C, R_ROD, edge), edge)
    noisy = [p + 0.4 * z[j, :len(p)] for j, p in enumerate(truth)]
    assert np.allclose(view.u, cm.direction_from_points(cam, noisy), atol=1e-15)


# -- the vectorised first order -----------------------------------------------------------------------------
def test_vectorised_covariance_agrees_with_the_exact_one_per_edge_point():
    """The continuum moments differ from the discrete sums by O(1/N): within 3 % in standard deviation
    for lines of a hundred pixels and more."""
    rng = np.random.default_rng(13)
    edge = cm.EdgeModel(sigma_px=0.5)
    checked = 0
    for p in sample_workspace(12, seed=14):
        cam = random_camera(rng)
        rods = cm.quattro_rods(p)
        cov_v, status = cm.rod_direction_covariance(cam, rods[..., 0, :], rods[..., 1, :], R_ROD, edge)
        for i in range(4):
            for j in range(2):
                geo = cm.rod_geometry(cam, rods[i, j, 0], rods[i, j, 1], R_ROD, edge)
                assert int(geo.status) == status[i, j]
                if status[i, j] != cm.VISIBLE or geo.length_px.min() < 100:
                    continue
                pts = cm.edge_points(cam, geo, edge)
                u = (rods[i, j, 1] - rods[i, j, 0]) / np.linalg.norm(rods[i, j, 1] - rods[i, j, 0])
                cov_e = cm.rod_covariance_at(cam, pts, np.stack([cm.fit_line(q) for q in pts]), u, 0.5)
                ev, vv = np.linalg.eigvalsh(cov_e)[1:], np.linalg.eigvalsh(cov_v[i, j])[1:]
                assert np.allclose(np.sqrt(vv), np.sqrt(ev), rtol=0.03)
                checked += 1
    assert checked >= 20


def test_leg_covariance_with_occlusion_agrees_with_the_pipeline_spread(cam):
    """With parts hiding some edges, the fused first-order covariance (occlusion tested on 64 bins per
    line) predicts the spread of the pipeline (occlusion tested on every edge point, both rods fused)
    within 7 % in standard deviation along both axes, for every leg. K = 4000 draws: the sample
    standard deviation's own error is 1/sqrt(2K) = 1.1 %; binning the occlusion boundaries biases
    the prediction by up to about 2 % (leg 4, half of one line hidden); a 10 % error fails."""
    P = np.array([0.0, -0.3, -0.85])
    rods = cm.quattro_rods(P)
    occ = cm.quattro_occluders(rods, R_ROD, R_ARM)
    edge = cm.EdgeModel(sigma_px=0.5)
    cov, ok, status = cm.leg_direction_covariance(cam, rods, R_ROD, edge, occ=occ, stations=64)
    assert ok.all()
    rng = np.random.default_rng(15)
    K = 4000
    hidden = 0
    for leg in range(4):
        pts = [cm.edge_points(cam, cm.rod_geometry(cam, *rods[leg, j], R_ROD, edge), edge, occ, 2 * leg + j)
               for j in range(2)]
        full = [cm.edge_points(cam, cm.rod_geometry(cam, *rods[leg, j], R_ROD, edge), edge) for j in range(2)]
        hidden += sum(len(f) - len(p) for j in range(2) for p, f in zip(pts[j], full[j]))
        planes, pcov, ref = [], [], 0.0
        for j in range(2):
            uj, _, _, nj, cnj = cm.measure_from_edges(cam, cm.add_edge_noise(pts[j], edge, rng, draws=K))
            planes.append(nj)
            pcov.append(cnj)
            ref = ref + uj
        fused, _, fine = cm.fuse_planes(np.concatenate(planes, axis=1), np.concatenate(pcov, axis=1),
                                        np.ones((K, 4), bool), ref)
        assert fine.all()
        errors = fused - leg_directions(P)[leg]
        vals, vecs = np.linalg.eigh(cov[leg])
        for k in (1, 2):
            assert np.std(errors @ vecs[:, k]) == pytest.approx(math.sqrt(vals[k]), rel=0.07)
    assert hidden > 100                                     # the case does exercise occlusion
    # measure_legs runs the same steps once per call
    m = cm.measure_legs(cam, rods, R_ROD, edge, rng=rng, occ=occ, legs=(4,))
    assert m.visible[3] and not m.visible[:3].any()


# -- visibility ------------------------------------------------------------------------------------------
def test_visibility_reasons():
    intr = cm.Intrinsics.from_fov(math.radians(60))
    rods = cm.quattro_rods(np.array([0.0, 0.0, -0.85]))
    B, C = rods[0, 0]
    edge = cm.EdgeModel(sigma_px=0.0)
    away = cm.Camera.look_at([2.0, 0.0, -0.6], [4.0, 0.0, -0.6], intr)
    assert int(cm.rod_geometry(away, B, C, R_ROD, edge).status) == cm.BEHIND
    aside = cm.Camera.look_at([2.0, 0.0, -0.6], [0.0, 2.5, -0.6], intr)      # in front, out of the frame
    assert int(cm.rod_geometry(aside, B, C, R_ROD, edge).status) == cm.OUTSIDE
    u = (C - B) / np.linalg.norm(C - B)
    end_on = cm.Camera.look_at(C + 0.5 * u, C, intr, up_base=(1, 0, 0))
    assert int(cm.rod_geometry(end_on, B, C, R_ROD, edge).status) == cm.INSIDE
    near_axis = cm.Camera.look_at(C + 0.5 * u + 0.02 * np.cross(u, [0, 0, 1]), C, intr, up_base=(1, 0, 0))
    assert int(cm.rod_geometry(near_axis, B, C, R_ROD, edge).status) == cm.END_ON
    far = cm.Camera.look_at([30.0, 0.0, -0.6], [0.0, 0.0, -0.6], cm.Intrinsics.from_fov(math.radians(60)))
    assert int(cm.rod_geometry(far, B, C, R_ROD, edge).status) == cm.TOO_THIN
    # seen along y_1 the two rods of leg 1 line up: the far one is hidden
    y1 = DEFAULT_GEOMETRY.y[0]
    mid = 0.5 * (rods[0, :, 0] + rods[0, :, 1]).mean(axis=0)
    along = cm.Camera.look_at(mid - 1.5 * y1, mid, intr)
    occ = cm.quattro_occluders(rods, R_ROD)
    views = [cm.observe_rod(along, rods[0, j, 0], rods[0, j, 1], R_ROD, edge, occ=occ, rod_flat_index=j)
             for j in range(2)]
    assert views[0].visible and views[1].status == cm.OCCLUDED
    _, status = cm.rod_direction_covariance(along, rods[0, :, 0], rods[0, :, 1], R_ROD, edge, occ, np.arange(2))
    assert list(status) == [cm.VISIBLE, cm.OCCLUDED]


def test_a_leg_seen_by_no_camera_is_reported_not_visible():
    intr = cm.Intrinsics.from_fov(math.radians(60))
    away = cm.Camera.look_at([2.0, 0.0, -0.6], [4.0, 0.0, -0.6], intr)
    meas = cm.measure_legs(away, cm.quattro_rods(np.array([0.0, 0.0, -0.85])), R_ROD, cm.EdgeModel(sigma_px=0))
    assert not meas.visible.any() and np.all(np.isnan(meas.u)) and np.all(np.isnan(meas.angle_error_rad))


# -- fusion ----------------------------------------------------------------------------------------------
def test_fusion_is_the_information_weighted_mean():
    u0 = np.array([0.0, 0.0, -1.0])
    T = cm.tangent_basis(u0)
    c1 = T @ np.diag([1e-4, 1e-6]) @ T.T
    c2 = T @ np.diag([1e-6, 1e-4]) @ T.T
    d1, d2 = np.array([0.01, 0.001]), np.array([-0.002, 0.02])
    u = cm._unit(np.stack([u0 + T @ d1, u0 + T @ d2]))
    fused, cov, ok = cm.fuse_directions(u, np.stack([c1, c2]), np.array([True, True]))
    # by hand in the tangent plane, with u_1 as the reference (equal information: the first)
    T1 = cm.tangent_basis(u[0])
    C1, C2 = T1.T @ c1 @ T1, T1.T @ c2 @ T1
    I = np.linalg.inv(C1) + np.linalg.inv(C2)
    delta = np.linalg.solve(I, np.linalg.inv(C2) @ (T1.T @ u[1]))
    assert ok
    assert np.allclose(fused, cm._unit(u[0] + T1 @ delta), atol=1e-12)
    assert np.allclose(cov, T1 @ np.linalg.inv(I) @ T1.T, atol=1e-15)
    # one measurement alone passes through
    f1, cv1, _ = cm.fuse_directions(u[:1], c1[None], np.array([True]))
    assert np.allclose(f1, u[0]) and np.allclose(cv1, cm.tangent_basis(u[0]) @ (cm.tangent_basis(u[0]).T @ c1
                                                                          @ cm.tangent_basis(u[0])) @
                                                 cm.tangent_basis(u[0]).T)


def test_two_cameras_remove_the_depth_error():
    """Seen from two directions 90 degrees apart, each camera's poor (depth) axis is the other's good one."""
    P = np.array([0.0, -0.3, -0.85])
    rods = cm.quattro_rods(P)
    intr = cm.Intrinsics.from_fov(math.radians(70))
    a = cm.Camera.look_at([1.8, 0.0, -0.5], [0.0, 0.0, -0.6], intr)
    b = cm.Camera.look_at([0.0, 1.8, -0.5], [0.0, 0.0, -0.6], intr)
    edge = cm.EdgeModel(sigma_px=0.5)
    one, ok1, _ = cm.leg_direction_covariance(a, rods, R_ROD, edge)
    two, ok2, _ = cm.leg_direction_covariance([a, b], rods, R_ROD, edge)
    seen = ok1 & ok2
    assert seen.sum() >= 2
    worst = lambda c: np.sqrt(np.linalg.eigvalsh(c)[..., -1])
    assert np.all(worst(two[seen]) < 0.1 * worst(one[seen]))


# -- bad input -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, message", [
    (dict(focal_length_m=0.0, pixel_size_m=3e-6, resolution_px=(640, 480)), "focal_length_m must be a positive"),
    (dict(focal_length_m=0.004, pixel_size_m=-1e-6, resolution_px=(640, 480)), "pixel_size_m must be a positive"),
    (dict(focal_length_m=0.004, pixel_size_m=3e-6, resolution_px=(640, 0)), "resolution_px must be two whole"),
    (dict(focal_length_m=0.004, pixel_size_m=3e-6, resolution_px=(640.5, 480)), "resolution_px must be two whole"),
    (dict(focal_length_m=0.004, pixel_size_m=3e-6, resolution_px=(640, 480), principal_point_px=(np.nan, 1)),
     "principal_point_px must be finite"),
])
def test_bad_intrinsics_are_input_errors(kwargs, message):
    with pytest.raises(InputError, match=message):
        cm.Intrinsics(**kwargs)


def test_bad_camera_and_edge_inputs_are_input_errors():
    intr = cm.Intrinsics.from_fov(math.radians(60))
    with pytest.raises(InputError, match="rotation matrix"):
        cm.Camera([0, 0, 0], np.diag([1.0, 1.0, -1.0]), intr)
    with pytest.raises(InputError, match="along the optical axis"):
        cm.Camera.look_at([0, 0, 0], [0, 0, -1], intr)
    with pytest.raises(InputError, match="field of view"):
        cm.Intrinsics.from_fov(math.radians(190))
    with pytest.raises(InputError, match="sigma_px must be a non-negative"):
        cm.EdgeModel(sigma_px=-1)
    with pytest.raises(InputError, match="rods must be"):
        cm.measure_legs(cm.Camera.look_at([2, 0, -0.5], [0, 0, -0.5], intr), np.zeros((4, 2, 3)), R_ROD)
    with pytest.raises(InputError, match="rod radius"):
        cm.rod_geometry(cm.Camera.look_at([2, 0, -0.5], [0, 0, -0.5], intr), [0, 0, 0], [0, 0, -1], 0.0)
    with pytest.raises(InputError, match="random generator"):
        cm.observe_rod(cm.Camera.look_at([2, 0, -0.5], [0, 0, -0.5], intr), [0, 0, -0.2], [0.1, 0, -1.0], R_ROD,
                       cm.EdgeModel(sigma_px=1.0))


def test_quattro_rods_are_parallel_and_spaced_as_the_geometry_says():
    P = sample_workspace(10, seed=16)
    rods = cm.quattro_rods(P)
    q = inverse_kinematics(P)
    u = leg_directions(P, q)
    axis = rods[..., 1, :] - rods[..., 0, :]
    assert np.allclose(axis, DEFAULT_GEOMETRY.l2 * u[..., None, :])
    gap = rods[..., 1, 0, :] - rods[..., 0, 0, :]
    assert np.allclose(gap, DEFAULT_GEOMETRY.rod_spacing * DEFAULT_GEOMETRY.y)


def test_the_occlusion_test_agrees_with_the_general_segment_distance():
    rng = np.random.default_rng(18)
    rods = cm.quattro_rods(np.array([0.05, -0.1, -0.8]))
    occ = cm.quattro_occluders(rods, 0.03, 0.05)                  # fat capsules: many hits
    c = np.array([1.5, 0.2, -0.4])
    X = rng.uniform([-0.5, -0.5, -1.0], [0.5, 0.5, -0.2], size=(4000, 3))
    fast = cm.occluded(c, X, occ, 3)
    seg = occ.segments
    dist = cm._segment_distance(np.broadcast_to(c, X.shape)[:, None, :], X[:, None, :], seg[None, :, 0], seg[None, :, 1])
    slow = np.any((dist < occ.radii) & (occ.rod_index != 3), axis=-1)
    assert 0.05 < fast.mean() < 0.95
    margin = np.abs(dist - occ.radii).min(axis=-1) > 1e-9          # not on a boundary to rounding
    assert np.array_equal(fast[margin], slow[margin])
    # and the general distance against brute force on a few pairs
    for k in range(20):
        p1, q1, p2, q2 = rng.normal(size=(4, 3))
        grid = np.linspace(0, 1, 801)
        pts1 = p1 + grid[:, None] * (q1 - p1)
        pts2 = p2 + grid[:, None] * (q2 - p2)
        brute = np.min(np.linalg.norm(pts1[:, None] - pts2[None], axis=-1))
        assert cm._segment_distance(p1, q1, p2, q2) == pytest.approx(brute, abs=5e-3)
        assert cm._segment_distance(p1, q1, p2, q2) <= brute + 1e-12
    # a point that is not on a rod (index -1) is hidden by arms too
    arm = occ.rod_index.tolist().index(-1)
    A, B = occ.segments[arm]
    X = 0.5 * (A + B) + 2 * (0.5 * (A + B) - c)                     # straight behind the arm's middle
    only_arm = cm.Occluders(segments=occ.segments[arm:arm + 1], radii=occ.radii[arm:arm + 1],
                            rod_index=occ.rod_index[arm:arm + 1])
    assert cm.occluded(c, X[None], only_arm, -1)[0] and not cm.occluded(c, 2 * c - X[None], only_arm, -1)[0]


def test_replace_keeps_the_other_fields_and_validates_the_new_ones():
    intr = cm.Intrinsics.from_fov(math.radians(60), (800, 600))
    moved = intr.replace(principal_point_px=(401.0, 300.5))
    assert (moved.focal_length_m, moved.pixel_size_m, moved.resolution_px) == \
        (intr.focal_length_m, intr.pixel_size_m, intr.resolution_px)
    assert moved.principal_point_px == (401.0, 300.5)
    with pytest.raises(InputError, match="resolution_px must be two whole"):
        intr.replace(resolution_px=(800, 1))
    with pytest.raises(InputError, match=r"resolution_px must be \(width, height\)"):
        intr.replace(resolution_px=800)
    with pytest.raises(InputError, match="resolution_px must be two whole"):
        cm.Intrinsics.from_fov(math.radians(60), 800)
    cam = cm.Camera.look_at([1.8, 0.0, -0.5], [0.0, 0.0, -0.6], intr, name="a")
    other = cam.replace(intrinsics=moved)
    assert other.name == "a" and other.intrinsics is moved
    np.testing.assert_array_equal(other.position_m, cam.position_m)
    np.testing.assert_array_equal(other.R_base_cam, cam.R_base_cam)
    with pytest.raises(InputError, match="rotation matrix"):
        cam.replace(R_base_cam=np.diag([1.0, 1.0, -1.0]))

"""The C core of the camera model (sensors/camera) against the numpy reference, through ctypes.

Built here as a shared library with cc -shared -fPIC -O2 -ffp-contract=off (no fused multiply-adds, so
that its arithmetic is numpy's); skipped when there is no C compiler.
"""
import ctypes
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cosim.kinematics import leg_directions
from cosim.kinematics import camera as cm
from tests.conftest import sample_workspace

SRC = Path(__file__).resolve().parents[2] / "sensors" / "camera" / "camera_model.c"
R_ROD, R_ARM = 0.008, 0.02
D3, D2 = ctypes.c_double * 3, ctypes.c_double * 2


class CCamera(ctypes.Structure):
    _fields_ = [("position_m", ctypes.c_double * 3), ("R_base_cam", ctypes.c_double * 9), ("f_px", ctypes.c_double),
                ("cu_px", ctypes.c_double), ("cv_px", ctypes.c_double), ("width_px", ctypes.c_int),
                ("height_px", ctypes.c_int)]


class CEdge(ctypes.Structure):
    _fields_ = [("sigma_px", ctypes.c_double), ("quantisation_px", ctypes.c_double), ("spacing_px", ctypes.c_double),
                ("end_margin_m", ctypes.c_double), ("min_points", ctypes.c_int), ("min_width_px", ctypes.c_double),
                ("min_view_angle_rad", ctypes.c_double), ("near_m", ctypes.c_double)]


class CCapsule(ctypes.Structure):
    _fields_ = [("a", ctypes.c_double * 3), ("b", ctypes.c_double * 3), ("radius_m", ctypes.c_double),
                ("rod_index", ctypes.c_int)]


class CView(ctypes.Structure):
    _fields_ = [("status", ctypes.c_int), ("planes", (ctypes.c_double * 3) * 2), ("lines", (ctypes.c_double * 3) * 2),
                ("g0", (ctypes.c_double * 3) * 2), ("g1", (ctypes.c_double * 3) * 2),
                ("pa", (ctypes.c_double * 2) * 2), ("pb", (ctypes.c_double * 2) * 2), ("s_lo", ctypes.c_double * 2),
                ("s_hi", ctypes.c_double * 2), ("length_px", ctypes.c_double * 2), ("width_px", ctypes.c_double),
                ("distance_m", ctypes.c_double)]


class CResult(ctypes.Structure):
    _fields_ = [("status", ctypes.c_int), ("n_points", ctypes.c_int * 2), ("lines", (ctypes.c_double * 3) * 2),
                ("planes", (ctypes.c_double * 3) * 2), ("u", ctypes.c_double * 3),
                ("plane_cov", (ctypes.c_double * 9) * 2)]


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    out = tmp_path_factory.mktemp("camera_c") / "libcamera_model.so"
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-shared", "-fPIC", "-O2",
                    "-ffp-contract=off", str(SRC), "-o", str(out), "-lm"], check=True, capture_output=True)
    lib = ctypes.CDLL(str(out))
    P = ctypes.POINTER
    d = ctypes.c_double
    lib.cm_project.restype = d
    lib.cm_project.argtypes = [P(CCamera), P(d), P(d)]
    lib.cm_ray.argtypes = [P(CCamera), P(d), P(d)]
    lib.cm_tangent_planes.restype = d
    lib.cm_tangent_planes.argtypes = [P(d), P(d), P(d), d, P(d)]
    lib.cm_plane_to_line.argtypes = [P(CCamera), P(d), P(d)]
    lib.cm_line_to_plane.argtypes = [P(CCamera), P(d), P(d)]
    lib.cm_fit_line.argtypes = [P(d), ctypes.c_int, P(d), P(d), P(d), P(d)]
    lib.cm_line_covariance.argtypes = [P(d), ctypes.c_int, P(d)]
    lib.cm_direction_from_planes.argtypes = [P(d)] * 5
    lib.cm_rod_geometry.restype = ctypes.c_int
    lib.cm_rod_geometry.argtypes = [P(CCamera), P(d), P(d), d, P(CEdge), P(CView)]
    lib.cm_edge_points.restype = ctypes.c_int
    lib.cm_edge_points.argtypes = [P(CCamera), P(CView), P(CEdge), ctypes.c_int, P(CCapsule), ctypes.c_int,
                                   ctypes.c_int, P(d), ctypes.c_int]
    lib.cm_observe_rod.restype = ctypes.c_int
    lib.cm_observe_rod.argtypes = [P(CCamera), P(d), P(d), d, P(CEdge), P(CCapsule), ctypes.c_int, ctypes.c_int,
                                   P(d), ctypes.c_int, P(d), P(CResult)]
    lib.cm_fuse_planes.restype = ctypes.c_int
    lib.cm_fuse_planes.argtypes = [P(d), P(d), ctypes.c_int, P(d), ctypes.c_int, P(d), P(d)]
    return lib


def ptr(a):
    return np.ascontiguousarray(a, dtype=float).ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def c_camera(cam):
    k = cam.intrinsics
    return CCamera(D3(*cam.position_m), (ctypes.c_double * 9)(*cam.R_base_cam.ravel()), k.f_px,
                   k.principal_point_px[0], k.principal_point_px[1], k.width_px, k.height_px)


def c_edge(e):
    return CEdge(e.sigma_px, e.quantisation_px, e.spacing_px, e.end_margin_m, e.min_points, e.min_width_px,
                 e.min_view_angle_rad, e.near_m)


def c_capsules(occ):
    arr = (CCapsule * len(occ.radii))()
    for k in range(len(occ.radii)):
        arr[k] = CCapsule(D3(*occ.segments[k, 0]), D3(*occ.segments[k, 1]), occ.radii[k], int(occ.rod_index[k]))
    return arr


def random_camera(rng):
    target = np.array([0.0, 0.0, -0.6]) + rng.uniform(-0.2, 0.2, 3)
    direction = rng.normal(size=3)
    position = target + rng.uniform(1.2, 2.5) * direction / np.linalg.norm(direction)
    intr = cm.Intrinsics.from_fov(math.radians(rng.uniform(50, 100)), (640, 480))
    intr = intr.replace(principal_point_px=(320 + rng.uniform(-20, 20), 240 + rng.uniform(-20, 20)))
    return cm.Camera.look_at(position, target, intr, up_base=rng.normal(size=3))


def test_the_building_blocks_agree_with_numpy(lib):
    rng = np.random.default_rng(0)
    for _ in range(20):
        cam = random_camera(rng)
        ccam = c_camera(cam)
        X = rng.uniform([-0.5, -0.5, -1.1], [0.5, 0.5, -0.3])
        uv, depth = D2(), None
        depth = lib.cm_project(ccam, ptr(X), uv)
        ref_uv, ref_depth = cam.project(X)
        assert np.allclose(list(uv), ref_uv, rtol=1e-13, atol=1e-10) and depth == pytest.approx(ref_depth, rel=1e-13)
        ray = D3()
        lib.cm_ray(ccam, ptr(ref_uv), ray)
        assert np.allclose(list(ray), cam.rays(ref_uv), atol=1e-14)
        B = rng.uniform(-0.4, 0.4, 3) + [0, 0, -0.3]
        C = B + 0.825 * cm._unit(rng.normal(size=3))
        n = np.zeros((2, 3))
        d = lib.cm_tangent_planes(ptr(cam.position_m), ptr(B), ptr(C), R_ROD, n.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        ref_n, ref_d = cm.tangent_planes(cam.position_m, B, C, R_ROD)
        assert np.allclose(n, ref_n, atol=1e-14) and d == pytest.approx(ref_d, rel=1e-14)
        l, back = D3(), D3()
        lib.cm_plane_to_line(ccam, ptr(ref_n[0]), l)
        assert np.allclose(list(l), cm.plane_to_line(cam, ref_n[0]), rtol=1e-12, atol=1e-12)
        lib.cm_line_to_plane(ccam, l, back)
        assert np.allclose(list(back), cm.line_to_plane(cam, np.array(list(l))), atol=1e-14)
        r0, r1 = rng.normal(size=3), rng.normal(size=3)
        u = D3()
        lib.cm_direction_from_planes(ptr(ref_n[0]), ptr(ref_n[1]), ptr(r0), ptr(r1), u)
        assert np.allclose(list(u), cm.direction_from_planes(ref_n[0], ref_n[1], r0, r1), atol=1e-14)
    for _ in range(10):
        t = cm._unit(rng.normal(size=2))
        pts = np.array([300.0, 200.0]) + np.sort(rng.uniform(-150, 150, 50))[:, None] * t + rng.normal(0, 0.7, (50, 2))
        l, tt, m, lam, cov = D3(), D2(), D2(), D2(), (ctypes.c_double * 9)()
        lib.cm_fit_line(ptr(pts), len(pts), l, tt, m, lam)
        assert np.allclose(list(l), cm.fit_line(pts), rtol=1e-12, atol=1e-10)
        lib.cm_line_covariance(ptr(pts), len(pts), cov)
        assert np.allclose(np.array(list(cov)).reshape(3, 3), cm.line_covariance_from_points(pts, 1.0), rtol=1e-9,
                           atol=1e-15)


def test_rod_geometry_edge_points_and_hiding_agree_with_numpy(lib):
    rng = np.random.default_rng(1)
    edge = cm.EdgeModel(sigma_px=0.5)
    statuses = set()
    compared = 0
    def cameras(P, rods):
        """a random view, a long lens (out of the image), one far away (too thin), one looking away (behind),
        one near leg 1's axis (end-on)"""
        yield random_camera(rng)
        intr = cm.Intrinsics.from_fov(math.radians(12), (640, 480))
        yield cm.Camera.look_at([1.8, 0.3, -0.5], P + rng.uniform(-0.3, 0.3, 3), intr)
        yield cm.Camera.look_at([30.0, 0.0, -0.6], [0.0, 0.0, -0.6], cm.Intrinsics.from_fov(math.radians(60)))
        yield cm.Camera.look_at([1.5, 0.0, -0.6], [3.0, 0.2, -0.6], cm.Intrinsics.from_fov(math.radians(60)))
        B, C = rods[0].mean(axis=0)
        u = (C - B) / np.linalg.norm(C - B)
        yield cm.Camera.look_at(C + 1.2 * u, C, cm.Intrinsics.from_fov(math.radians(60)), up_base=(1, 0, 0))

    for P in sample_workspace(6, seed=2):
        rods = cm.quattro_rods(P)
        occ = cm.quattro_occluders(rods, R_ROD, R_ARM)
        caps = c_capsules(occ)
        for cam in cameras(P, rods):
            ccam = c_camera(cam)
            for i, j in ((i, j) for i in range(4) for j in range(2)):
                B, C = rods[i, j]
                view = CView()
                status = lib.cm_rod_geometry(ccam, ptr(B), ptr(C), R_ROD, c_edge(edge), view)
                geo = cm.rod_geometry(cam, B, C, R_ROD, edge)
                assert status == int(geo.status)
                statuses.add(status)
                if status != cm.VISIBLE:
                    continue
                assert np.allclose(np.array(view.lines), geo.lines, rtol=1e-12, atol=1e-9)
                assert np.allclose(np.array(view.pa), geo.pa_px, atol=1e-9)
                assert np.allclose(np.array(view.s_lo), geo.s_range[:, 0], atol=1e-12)
                assert np.allclose(np.array(view.length_px), geo.length_px, rtol=1e-12)
                ref = cm.edge_points(cam, geo, edge, occ, 2 * i + j)
                for k in range(2):
                    buf = np.zeros((3000, 2))
                    n = lib.cm_edge_points(ccam, view, c_edge(edge), k, caps, len(occ.radii), 2 * i + j,
                                           buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 3000)
                    assert n == len(ref[k])
                    assert np.allclose(buf[:n], ref[k], atol=1e-9)
                compared += 1
    assert compared >= 30 and statuses >= {cm.VISIBLE, cm.OUTSIDE, cm.TOO_THIN, cm.BEHIND, cm.END_ON}, \
        (compared, statuses)


@pytest.mark.parametrize("q_px", [0.0, 0.25])
def test_observe_rod_with_predrawn_normals_agrees_with_numpy(lib, q_px):
    rng = np.random.default_rng(3)
    edge = cm.EdgeModel(sigma_px=0.5, quantisation_px=q_px)
    n_max = 1200
    checked = 0
    for P in sample_workspace(6, seed=4):
        cam = random_camera(rng)
        rods = cm.quattro_rods(P)
        occ = cm.quattro_occluders(rods, R_ROD, R_ARM)
        caps = c_capsules(occ)
        for i in range(4):
            for j in range(2):
                B, C = rods[i, j]
                z = rng.standard_normal((2, n_max, 2))
                res = CResult()
                work = np.zeros(2 * n_max * 2)
                status = lib.cm_observe_rod(c_camera(cam), ptr(B), ptr(C), R_ROD, c_edge(edge), caps, len(occ.radii),
                                            2 * i + j, ptr(z), n_max, work.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                                            res)
                view = cm.observe_rod(cam, B, C, R_ROD, edge, std_normal=z, occ=occ, rod_flat_index=2 * i + j)
                assert status == view.status
                if status != cm.VISIBLE:
                    continue
                assert list(res.n_points) == [len(p) for p in view.points_px]
                assert np.allclose(list(res.u), view.u, atol=1e-12)
                assert np.allclose(np.array(res.lines), view.lines, rtol=1e-10, atol=1e-9)
                assert np.allclose(np.array(res.plane_cov).reshape(2, 3, 3), view.plane_cov_unit, rtol=1e-8,
                                   atol=1e-20)
                checked += 1
    assert checked >= 10


def test_zero_noise_in_c_gives_the_true_direction(lib):
    rng = np.random.default_rng(5)
    edge = cm.EdgeModel(sigma_px=0.0)
    worst, n = 0.0, 0
    for P in sample_workspace(10, seed=6):
        cam = random_camera(rng)
        rods = cm.quattro_rods(P)
        u_true = leg_directions(P)
        for i in range(4):
            for j in range(2):
                res = CResult()
                work = np.zeros(2 * 1200 * 2)
                status = lib.cm_observe_rod(c_camera(cam), ptr(rods[i, j, 0]), ptr(rods[i, j, 1]), R_ROD, c_edge(edge),
                                            None, 0, 2 * i + j, None, 1200,
                                            work.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), res)
                if status == cm.VISIBLE:
                    worst = max(worst, float(cm.angle_between(np.array(list(res.u)), u_true[i])))
                    n += 1
    assert n >= 20 and worst < 1e-9


def test_fuse_planes_agrees_with_numpy(lib):
    rng = np.random.default_rng(7)
    P = np.array([0.05, -0.25, -0.85])
    rods = cm.quattro_rods(P)
    rig = cm.default_rig((640, 480))
    edge = cm.EdgeModel(sigma_px=0.5)
    for leg in range(4):
        planes, cov, ref = [], [], np.zeros(3)
        for cam in rig:
            for j in range(2):
                v = cm.observe_rod(cam, *rods[leg, j], R_ROD, edge, rng=rng)
                if v.visible:
                    planes += list(v.planes)
                    cov += list(v.plane_cov_unit)
                    ref += v.u
        planes, cov = np.array(planes), np.array(cov)
        u, c = D3(), (ctypes.c_double * 9)()
        assert lib.cm_fuse_planes(ptr(planes), ptr(cov), len(planes), ptr(ref), 3, u, c) == 0
        ref_u, ref_c, ok = cm.fuse_planes(planes, cov, np.ones(len(planes), bool), ref)
        assert ok
        assert np.allclose(list(u), ref_u, atol=1e-12)
        assert np.allclose(np.array(list(c)).reshape(3, 3), ref_c, rtol=1e-7, atol=1e-6 * np.abs(ref_c).max())


def test_bad_arguments_and_too_little_space(lib):
    cam = cm.default_rig((640, 480))[0]
    rods = cm.quattro_rods(np.array([0.0, -0.3, -0.85]))
    res = CResult()
    work = np.zeros(2 * 10 * 2)
    wp = work.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    B, C = rods[0, 0]
    # noise without normals, and n_max below the points a line needs
    assert lib.cm_observe_rod(c_camera(cam), ptr(B), ptr(C), R_ROD, c_edge(cm.EdgeModel(sigma_px=0.5)), None, 0, 0,
                              None, 10, wp, res) == -1
    assert lib.cm_observe_rod(c_camera(cam), ptr(B), ptr(C), R_ROD, c_edge(cm.EdgeModel(sigma_px=0.0)), None, 0, 0,
                              None, 10, wp, res) == -2
    u, c = D3(), (ctypes.c_double * 9)()
    assert lib.cm_fuse_planes(ptr(np.eye(3)[:1]), ptr(np.zeros(9)), 1, ptr(np.ones(3)), 3, u, c) == -1


class CEdgeLine(ctypes.Structure):
    _fields_ = [("n_all", ctypes.c_int), ("start", ctypes.c_double), ("step", ctypes.c_double),
                ("n_runs", ctypes.c_int), ("runs", (ctypes.c_int * 2) * 64), ("n", ctypes.c_int),
                ("first", ctypes.c_int), ("last", ctypes.c_int), ("sum_k", ctypes.c_double),
                ("sum_k2", ctypes.c_double)]


def _fast_lib(lib):
    P, d = ctypes.POINTER, ctypes.c_double
    lib.cm_edge_line_points.restype = ctypes.c_int
    lib.cm_edge_line_points.argtypes = [P(CCamera), P(CView), P(CEdge), ctypes.c_int, P(CCapsule), ctypes.c_void_p,
                                        ctypes.c_int, ctypes.c_int, P(CEdgeLine)]
    lib.cm_kept_points.restype = ctypes.c_int
    lib.cm_kept_points.argtypes = [P(CView), P(CEdgeLine), ctypes.c_int, P(d), ctypes.c_int]
    lib.cm_fit_moments.argtypes = [P(CView), P(CEdgeLine), ctypes.c_int, d, P(d), d, d, P(d), P(d), P(d), P(d)]
    return lib


def test_hiding_by_runs_keeps_exactly_the_points_numpy_keeps(lib):
    """Many poses and cameras, the capsules' images bounding where points are tested: the same kept points as
    testing every point against every capsule (numpy), with plenty of hiding, and the runs' moments right."""
    _fast_lib(lib)
    rng = np.random.default_rng(21)
    edge = cm.EdgeModel(sigma_px=0.0, min_points=2)
    hidden_lines = hidden_points = lines = 0
    for P in sample_workspace(14, seed=22):
        rods = cm.quattro_rods(P)
        occ = cm.quattro_occluders(rods, R_ROD, R_ARM)
        caps = c_capsules(occ)
        for cam in (random_camera(rng), *cm.default_rig((1024, 768))):
            ccam = c_camera(cam)
            for i in range(4):
                for j in range(2):
                    geo = cm.rod_geometry(cam, *rods[i, j], R_ROD, edge)
                    if int(geo.status) != cm.VISIBLE:
                        continue
                    view = CView()
                    lib.cm_rod_geometry(ccam, ptr(rods[i, j, 0]), ptr(rods[i, j, 1]), R_ROD, c_edge(edge), view)
                    ref = cm.edge_points(cam, geo, edge, occ, 2 * i + j)
                    every = cm.edge_points(cam, geo, edge, None)
                    for k in range(2):
                        el = CEdgeLine()
                        n = lib.cm_edge_line_points(ccam, view, c_edge(edge), k, caps, None, len(occ.radii), 2 * i + j,
                                                    el)
                        assert n == len(ref[k]) == el.n
                        buf = np.zeros((max(n, 1), 2))
                        assert lib.cm_kept_points(view, el, k, buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                                                  len(buf)) == n
                        np.testing.assert_allclose(buf[:n], ref[k], atol=1e-9)
                        if n:
                            kept = [int(round(float(np.linalg.norm(p - every[k][0])) / 1.0)) for p in (ref[k][0],
                                                                                                      ref[k][-1])]
                            assert (el.first, el.last) == tuple(kept)
                            keep = np.ones(el.n_all, dtype=bool)
                            for a, b in np.ctypeslib.as_array(el.runs)[:el.n_runs]:
                                keep[a:b + 1] = False
                            ks = np.flatnonzero(keep)
                            assert el.sum_k == ks.sum() and el.sum_k2 == (ks ** 2).sum()
                        lines += 1
                        if len(ref[k]) < len(every[k]):
                            hidden_lines += 1
                            hidden_points += len(every[k]) - len(ref[k])
    assert lines > 300 and hidden_lines > 25 and hidden_points > 3000, (lines, hidden_lines, hidden_points)


def test_the_fit_from_moments_is_the_fit_of_the_points(lib):
    """Without noise it is the fit of the kept points; with noise its law is the law of fits of noisy points
    (two-sample Kolmogorov-Smirnov on the line's angle and offset, seeded)."""
    from scipy import stats
    _fast_lib(lib)
    P = np.array([0.05, -0.2, -0.85])
    rods = cm.quattro_rods(P)
    occ = cm.quattro_occluders(rods, R_ROD, R_ARM)
    cam = cm.default_rig((640, 480))[1]
    edge = cm.EdgeModel(sigma_px=0.0)
    view = CView()
    lib.cm_rod_geometry(c_camera(cam), ptr(rods[0, 0, 0]), ptr(rods[0, 0, 1]), R_ROD, c_edge(edge), view)
    el = CEdgeLine()
    n = lib.cm_edge_line_points(c_camera(cam), view, c_edge(edge), 1, c_capsules(occ), None, len(occ.radii), 0, el)
    pts = np.zeros((n, 2))
    lib.cm_kept_points(view, el, 1, pts.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), n)
    l, t, m, lam = D3(), D2(), D2(), D2()
    lib.cm_fit_moments(view, el, 1, 0.0, ptr(np.zeros(5)), 0.0, 0.0, l, t, m, lam)
    np.testing.assert_allclose(list(l), cm.fit_line(pts), rtol=0, atol=1e-9)
    sigma, draws = 2.0, 3000
    rng = np.random.default_rng(23)
    a_m, a_p = np.empty((draws, 3)), np.empty((draws, 3))
    for d in range(draws):
        z = rng.standard_normal(5)
        lib.cm_fit_moments(view, el, 1, sigma, ptr(z), float(rng.chisquare(n - 2)), float(rng.chisquare(n - 3)),
                           l, t, m, lam)
        a_m[d] = list(l)
        a_p[d] = cm.fit_line(pts + sigma * rng.standard_normal(pts.shape))
    for q in (0, 2):
        assert stats.ks_2samp(a_m[:, q], a_p[:, q]).pvalue > 1e-3, q
    np.testing.assert_allclose(a_m.std(axis=0), a_p.std(axis=0), rtol=0.08)

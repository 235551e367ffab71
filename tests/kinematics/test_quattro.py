import warnings

import numpy as np
import pytest

from cosim.errors import InputError, UnreachablePoseError
from cosim.kinematics import (DEFAULT_GEOMETRY as G, check_position, forward_kinematics, inverse_kinematics,
                              leg_directions, leg_points, lowest_reach_z, reachable)
from tests.conftest import sample_workspace


def test_worked_example_of_the_conventions():
    q = inverse_kinematics([0.1, 0.04, -0.93])
    np.testing.assert_allclose(np.degrees(q), [-51.67, -39.57, -34.38, -47.00], atol=0.005)


def test_ik_satisfies_eq3_and_is_the_elbow_out_root_of_eq4(workspace):
    q = inverse_kinematics(workspace)
    _, B, C = leg_points(workspace, q)
    np.testing.assert_allclose(np.linalg.norm(C - B, axis=-1), G.l2, atol=1e-12)
    # eq. (4)-(5) as printed: both tan(q/2) roots; ours is the one with the larger cos q
    AC = C - G.A
    x = np.einsum("nij,ij->ni", AC, G.e)
    z = AC[..., 2]
    alpha, beta = -2 * G.l1 * x, -2 * G.l1 * z
    gamma = np.sum(AC ** 2, axis=-1) + G.l1 ** 2 - G.l2 ** 2
    root = np.sqrt(alpha ** 2 + beta ** 2 - gamma ** 2)
    roots = [2 * np.arctan((-beta + s * root) / (gamma - alpha)) for s in (1, -1)]
    elbow_out = np.where(np.cos(roots[0]) > np.cos(roots[1]), roots[0], roots[1])
    np.testing.assert_allclose(q, elbow_out, atol=1e-10)


def test_ik_then_fk_returns_the_pose():
    P = sample_workspace(5000, seed=2, margin=0.0)
    P_back, residual = forward_kinematics(inverse_kinematics(P), return_residual=True)
    assert np.max(np.abs(P_back - P)) < 1e-10
    assert np.max(residual) < 1e-12


def test_fk_on_the_symmetry_axis_where_the_spheres_are_coplanar():
    # all four D_i at one height: the case the rank-2 solve exists for
    P = np.array([[0.0, 0.0, z] for z in np.linspace(-1.1, -0.45, 14)])
    np.testing.assert_allclose(forward_kinematics(inverse_kinematics(P)), P, atol=1e-12)


def test_vectorised_shapes():
    P = sample_workspace(12, seed=3).reshape(3, 4, 3)
    assert inverse_kinematics(P).shape == (3, 4, 4)
    assert leg_directions(P).shape == (3, 4, 4, 3)
    np.testing.assert_allclose(np.linalg.norm(leg_directions(P), axis=-1), 1.0, atol=1e-12)


def test_unreachable_pose_names_the_leg_and_the_pose():
    with pytest.raises(UnreachablePoseError, match=r"\(0\.0000, 0\.0000, -1\.5000\) m is out of reach of leg 1"):
        inverse_kinematics([0.0, 0.0, -1.5])
    with pytest.raises(UnreachablePoseError, match=r"\(-0\.9000, -0\.9000, -0\.5000\) m is out of reach of leg 2"):
        inverse_kinematics([[0.0, 0.0, -0.9], [-0.9, -0.9, -0.5]])   # legs 2-4 fail; the first is named
    q = inverse_kinematics([[0.0, 0.0, -0.9], [0.0, 0.0, -1.5]], strict=False)
    assert np.all(np.isfinite(q[0])) and np.all(np.isnan(q[1]))
    assert reachable([[0.0, 0.0, -0.9], [0.0, 0.0, -1.5]]).tolist() == [True, False]


def test_fk_of_angles_no_assembly_can_have():
    with pytest.raises(UnreachablePoseError, match="no platform position"):
        forward_kinematics([2.036, 1.135, 2.117, 1.619])   # arms flung up, found by search


def test_the_platform_works_below_the_base_plane():
    # the leg equations are symmetric about z = 0: the mirror pose above the base solves them too
    with pytest.raises(UnreachablePoseError, match=r"\(0.0000, 0.0000, 0.5000\) m is not below the base"):
        inverse_kinematics([0.0, 0.0, 0.5])
    assert reachable([[0.0, 0.0, -0.5], [0.0, 0.0, 0.5], [0.0, 0.0, 0.0]]).tolist() == [True, False, False]
    q = inverse_kinematics([[0.0, 0.0, -0.5], [0.0, 0.0, 0.5]], strict=False)
    assert np.all(np.isfinite(q[0])) and np.all(np.isnan(q[1]))


def test_positions_far_away_are_refused_without_overflow_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(UnreachablePoseError, match=r"^platform position \(1e\+308, 0.0000, -0.7000\) m is out"):
            inverse_kinematics([1e308, 0.0, -0.7])
        assert not reachable([1e308, 1e308, -1e308])
        assert np.all(np.isnan(inverse_kinematics([[1e200, 0.0, -0.7]], strict=False)))


def test_check_position_takes_what_a_user_types():
    np.testing.assert_array_equal(check_position([0.1, 0.04, -0.93]), [0.1, 0.04, -0.93])
    for bad, message in (([0.0, 0.0], "three numbers"), ([0.0, float("nan"), -0.9], "three finite numbers"),
                         ("x", "three numbers"), ([0.0, 0.0, 0.1], "not below the base"),
                         ([0.0, 0.0, -1.5], "out of reach of leg 1")):
        with pytest.raises(InputError, match=message):
            check_position(bad)


def test_the_lowest_reach_is_on_the_axis_with_every_arm_along_its_rod():
    z = lowest_reach_z()
    assert reachable([0.0, 0.0, z + 1e-9]) and not reachable([0.0, 0.0, z - 1e-9])
    np.testing.assert_allclose(inverse_kinematics([0.0, 0.0, z + 1e-12]),
                               np.arctan2(z, G.r_C - G.r_A) * np.ones(4), atol=1e-5)

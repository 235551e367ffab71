import numpy as np
import pytest

from cosim.errors import InputError
from cosim.kinematics import (ALL_LEG_SETS, DEFAULT_GEOMETRY as G, hidden_forward_kinematics,
                              leg_directions, leg_index, mode_indicator)
from tests.conftest import sample_workspace


@pytest.mark.parametrize("legs", ALL_LEG_SETS)
def test_solutions_contain_the_true_pose_and_are_genuine(legs):
    idx = leg_index(legs)
    for P in sample_workspace(60, seed=10 + len(legs)):
        u = leg_directions(P)
        sol = hidden_forward_kinematics(u, legs)
        assert not sol.infinite
        i, dist = sol.nearest(P)
        assert dist < 1e-9
        # every solution reproduces the observed directions with one of the two IK roots
        # of eq. (4) per leg (the hidden leg's arm may take the elbow-in root)
        for X in sol.points:
            for i in idx:
                assert min(np.linalg.norm(w - u[i]) for w in both_root_directions(X, i)) < 1e-7


def both_root_directions(X, i):
    """u_i for both roots of eq. (3)-(5) at platform position X (independent of the circles)."""
    C = X + G.PC[i]
    AC = C - G.A[i]
    x, z = AC @ G.e[i], AC[2]
    alpha, beta = -2 * G.l1 * x, -2 * G.l1 * z
    gamma = AC @ AC + G.l1 ** 2 - G.l2 ** 2
    disc = alpha ** 2 + beta ** 2 - gamma ** 2
    if disc < -1e-12:
        return []
    out = []
    for s in (1, -1):
        q = 2 * np.arctan((-beta + s * np.sqrt(max(disc, 0.0))) / (gamma - alpha))
        B = G.A[i] + G.l1 * (np.cos(q) * G.e[i] + np.sin(q) * np.array([0, 0, 1.0]))
        out.append((C - B) / G.l2)
    return out


def test_paper_simulation1_goal_has_two_modes_for_legs_12():
    u = leg_directions([0.0, -0.25, -0.7])
    sol = hidden_forward_kinematics(u, (1, 2))
    assert len(sol.points) == 2
    np.testing.assert_allclose(sol.points[1], [0.0, -0.25, -0.7], atol=1e-9)
    other = sol.points[0]
    assert abs(other[0]) < 1e-9 and abs(other[1] + 0.25) < 1e-9 and other[2] < -0.7
    # the two modes are (q, q) and (-q, -q): opposite signs of the mode indicator
    assert np.allclose(sol.angles[0], -sol.angles[1], atol=1e-9)
    labels = mode_indicator(np.pad(sol.angles, ((0, 0), (0, 2))), (1, 2))
    assert labels[0, 0] * labels[1, 0] < 0


def test_adjacent_legs_off_the_symmetry_plane_have_one_solution():
    u = leg_directions([0.1, 0.04, -0.93])
    assert len(hidden_forward_kinematics(u, (1, 2)).points) == 1


def test_opposite_legs_are_coplanar_circles_with_two_solutions():
    P = np.array([0.05, -0.1, -0.85])
    sol = hidden_forward_kinematics(leg_directions(P), (1, 3))
    assert len(sol.points) == 2
    # mirror images about the line through the circle centres, in the common plane
    n = G.y[0]
    assert abs((sol.points[0] - sol.points[1]) @ n) < 1e-12


def test_coincident_circles_are_the_infinite_case():
    # S_1 = S_3 needs l2 (u_3 - u_1) = 2 (r_A - r_C) e_1; with u_1 in the plane of e_1 and z
    # and u_1 . e_1 = -c / 2 both directions are unit: the circles coincide, centred on the axis
    c = 2 * (G.r_A - G.r_C) / G.l2
    e1, z = G.e[0], np.array([0.0, 0.0, 1.0])
    u = leg_directions([0.0, 0.0, -0.9])
    u[0] = -0.5 * c * e1 - np.sqrt(1 - 0.25 * c * c) * z
    u[2] = u[0] + c * e1
    sol = hidden_forward_kinematics(u, (1, 3))
    assert sol.infinite and len(sol.points) == 0
    # a third leg picks finitely many points out of the continuum
    assert not hidden_forward_kinematics(u, (1, 2, 3)).infinite


def test_three_and_four_legs_filter_to_the_true_pose():
    P = np.array([0.0, -0.3, -0.85])
    u = leg_directions(P)
    for legs in [(1, 2, 3), (1, 2, 3, 4)]:
        sol = hidden_forward_kinematics(u, legs)
        assert len(sol.points) == 1
        np.testing.assert_allclose(sol.points[0], P, atol=1e-9)


def test_bad_input():
    with pytest.raises(InputError, match="1 leg"):
        hidden_forward_kinematics(np.eye(3)[[0, 1, 2, 0]], "1")
    with pytest.raises(InputError, match=r"\(4, 3\)"):
        hidden_forward_kinematics(np.ones((3, 3)), (1, 2))

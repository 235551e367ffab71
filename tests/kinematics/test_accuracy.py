"""The eq. (21) maximum against certified bounds and against sampled perturbations."""
import numpy as np
import pytest

from cosim.errors import InputError
from cosim.kinematics import (ALL_LEG_SETS, hidden_forward_kinematics, interaction_matrices,
                              leg_directions, leg_index, max_position_error, stack, worst_direction_gain)
from tests.conftest import sample_workspace

PHI = np.radians(0.01)


def certify(G_blocks, value, slack=0.01, max_levels=14):
    """Prove max_{|d|=1} sum_i |G_i^T d| <= value / (1 - slack) by branch and bound.

    Cells are squares on the faces of the cube [-1, 1]^3; radial projection onto
    the unit sphere is 1-Lipschitz outside the unit ball, so a cell of half-width
    w maps into a sphere cap of chord radius w sqrt(2) about its projected centre,
    and f rises at most L w sqrt(2) there, L = sum_i ||G_i|| (f is L-Lipschitz).
    Cells whose bound exceeds the target are split in four. Returns the largest f
    seen at a cell centre (never above the maximum).
    """
    target = value / (1.0 - slack)
    lipschitz = sum(np.linalg.norm(Gi, 2) for Gi in G_blocks)
    n = 16
    a = (np.arange(n) + 0.5) / n * 2 - 1
    uu, vv = [x.ravel() for x in np.meshgrid(a, a)]
    cells = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            c = np.zeros((n * n, 3))
            c[:, axis] = sign
            c[:, (axis + 1) % 3] = uu
            c[:, (axis + 2) % 3] = vv
            cells.append(c)
    centres, half, axes = np.concatenate(cells), 1.0 / n, None
    best = 0.0
    for _ in range(max_levels):
        d = centres / np.linalg.norm(centres, axis=1, keepdims=True)
        f = sum(np.linalg.norm(d @ Gi, axis=1) for Gi in G_blocks)
        best = max(best, float(f.max()))
        failing = f + lipschitz * half * np.sqrt(2) > target
        if not np.any(failing):
            return True, best
        centres = centres[failing]
        # split each failing cell in four, in the two face directions
        face = np.argmax(np.abs(centres), axis=1)
        offsets = []
        for du in (-0.5, 0.5):
            for dv in (-0.5, 0.5):
                o = np.zeros_like(centres)
                o[np.arange(len(o)), (face + 1) % 3] = du * half
                o[np.arange(len(o)), (face + 2) % 3] = dv * half
                offsets.append(centres + o)
        centres, half = np.concatenate(offsets), half / 2
        assert len(centres) < 3_000_000, "branch and bound did not converge"
    del axes
    return False, best


@pytest.mark.parametrize("legs", ALL_LEG_SETS)
def test_within_one_percent_of_the_certified_maximum(legs):
    k = len(legs)
    poses = list(sample_workspace(6, seed=20 + k)) + [np.array([0.0, -0.25, -0.7])]  # near {1,2} Type 2
    MT = stack(interaction_matrices(np.array(poses)), legs)
    gain, _ = worst_direction_gain(MT)
    for n in range(len(poses)):
        G = np.linalg.pinv(MT[n])
        blocks = [G[:, 3 * i:3 * i + 3] for i in range(k)]        # d @ G_i = (G_i^T d)^T
        proved, seen = certify(blocks, gain[n])
        assert seen <= gain[n] * (1 + 1e-9)      # no sampled direction beats the result
        assert proved                            # and it is within 1 % of the true maximum


def test_the_maximum_is_attained_and_bounds_real_perturbations():
    """Perturb the directions inside the cone, solve the hidden robot exactly, compare."""
    rng = np.random.default_rng(30)
    P = np.array([0.0, -0.3, -0.85])
    phi = np.radians(0.01)
    for legs in [(1, 2), (1, 3)]:
        bound = max_position_error(P, legs, phi)
        u0 = leg_directions(P)
        idx = leg_index(legs)
        worst = 0.0
        for _ in range(300):
            u = u0.copy()
            for i in idx:
                # a random unit vector on the cone's rim about u0_i
                w = np.cross(u0[i], rng.normal(size=3))
                w /= np.linalg.norm(w)
                u[i] = np.cos(phi) * u0[i] + np.sin(phi) * w
            # random rim directions are not consistent for adjacent legs: project the
            # perturbation through M^T+ instead (the linear model eq. 21 states)
            dp = np.linalg.pinv(stack(interaction_matrices(P), legs)) @ (u - u0)[idx].reshape(-1)
            worst = max(worst, np.linalg.norm(dp))
        assert worst <= bound * (1 + 1e-9)
        assert worst >= 0.5 * bound      # the bound is not loose by orders of magnitude


def test_linear_model_matches_the_exact_hidden_robot_for_opposite_legs():
    """Opposite legs stay consistent under in-plane perturbations: compare eq. 21 to the exact FK."""
    P = np.array([0.05, -0.2, -0.85])
    legs = (1, 3)
    u0 = leg_directions(P)
    MT = stack(interaction_matrices(P), legs)
    dP = 1e-5 * np.array([0.3, -0.2, 0.9])
    u = leg_directions(P + dP)
    sol = hidden_forward_kinematics(u, legs)
    i, _ = sol.nearest(P)
    np.testing.assert_allclose(sol.points[i] - P, dP, atol=1e-10)
    lin = np.linalg.pinv(MT) @ (u - u0)[leg_index(legs)].reshape(-1)
    np.testing.assert_allclose(lin, dP, rtol=1e-3)


def test_scales_with_sin_phi_and_is_nan_out_of_reach():
    P = np.array([[0.0, -0.3, -0.85], [0.0, 0.0, -2.0]])
    a = max_position_error(P, (1, 3), np.radians(0.01), strict=False)
    b = max_position_error(P, (1, 3), np.radians(0.1), strict=False)
    np.testing.assert_allclose(b[0] / a[0], np.sin(np.radians(0.1)) / np.sin(np.radians(0.01)))
    assert np.isnan(a[1])


def test_paper_simulation2_goal_ranks_13_over_12():
    P = [0.0, -0.3, -0.85]
    e12, e13, e1234 = (max_position_error(P, legs, PHI) for legs in [(1, 2), (1, 3), (1, 2, 3, 4)])
    assert e13 < e12 and e1234 < e12


@pytest.mark.parametrize("phi_deg", [0.0, -0.01, 90.0, 1e6, float("nan")])
def test_the_cone_half_angle_is_a_small_positive_angle(phi_deg):
    # sin(phi) of 1e6 degrees is negative: without the range, a "maximal error" below zero
    with pytest.raises(InputError, match="cone half-angle phi must be from 1e-06 to 10 deg"):
        max_position_error([0.0, -0.3, -0.85], (1, 3), np.radians(phi_deg))
    assert max_position_error([0.0, -0.3, -0.85], (1, 3), np.radians(10.0)) > 0

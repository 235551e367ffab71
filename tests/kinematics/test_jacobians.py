"""Every Jacobian against central finite differences of the function it differentiates."""
import numpy as np

from cosim.kinematics import (arm_vectors, error_matrices, first_order,
                              interaction_matrices, inverse_kinematics, leg_directions, skew)
from tests.conftest import sample_workspace

H = 1e-6


def central_difference(fun, P):
    """d fun / d P at P (3,), fun returning (...) -> (..., 3)."""
    cols = [(fun(P + H * e) - fun(P - H * e)) / (2 * H) for e in np.eye(3)]
    return np.stack(cols, axis=-1)


def test_skew_is_the_cross_product():
    rng = np.random.default_rng(0)
    w, x = rng.normal(size=(2, 3))
    np.testing.assert_allclose(skew(w) @ x, np.cross(w, x))


def test_J_inv_is_the_derivative_of_the_ik():
    for P in sample_workspace(40, seed=4):
        _, _, J_inv = first_order(P)
        np.testing.assert_allclose(J_inv, central_difference(inverse_kinematics, P), atol=1e-7)


def test_paper_sign_of_b_fails_the_finite_difference_test():
    # eq. (8) as printed (b_i = +l1 l2 u.v_perp) gives J_inv of the wrong sign
    P = np.array([0.1, 0.04, -0.93])
    A, b, J_inv = first_order(P)
    J_paper = -A / (-b)[:, None]
    fd = central_difference(inverse_kinematics, P)
    assert np.max(np.abs(J_paper - fd)) > 0.5 * np.max(np.abs(fd))
    np.testing.assert_allclose(J_inv, fd, atol=1e-7)


def test_A_B_satisfy_eq6_along_a_motion():
    P = np.array([0.05, -0.1, -0.8])
    tau = np.array([0.1, -0.2, 0.05])
    A, b, _ = first_order(P)
    qdot = (inverse_kinematics(P + H * tau) - inverse_kinematics(P - H * tau)) / (2 * H)
    np.testing.assert_allclose(A @ tau + b * qdot, 0.0, atol=1e-8)


def test_M_is_the_derivative_of_the_leg_directions():
    for P in sample_workspace(40, seed=5):
        MT = interaction_matrices(P)
        fd = central_difference(lambda X: leg_directions(X), P)      # (4, 3, 3)
        np.testing.assert_allclose(MT, fd, atol=1e-7)


def test_each_M_has_rank_two_with_the_expected_null_spaces():
    for P in sample_workspace(40, seed=6):
        q = inverse_kinematics(P)
        u = leg_directions(P, q)
        _, v_perp = arm_vectors(q)
        MT = interaction_matrices(P)
        for i in range(4):
            s = np.linalg.svd(MT[i], compute_uv=False)
            assert s[1] > 1e-3 and s[2] < 1e-12 * s[0]
            np.testing.assert_allclose(MT[i] @ v_perp[i], 0.0, atol=1e-12)   # moving along v_perp
            np.testing.assert_allclose(u[i] @ MT[i], 0.0, atol=1e-12)        # u stays unit


def test_N_is_the_derivative_of_the_errors():
    goals = sample_workspace(40, seed=8)
    for P, goal in zip(sample_workspace(40, seed=9), goals):
        u_d = leg_directions(goal)
        NT = error_matrices(u_d, interaction_matrices(P))
        fd = central_difference(lambda X, u_d=u_d: np.cross(leg_directions(X), u_d), P)
        np.testing.assert_allclose(NT, fd, atol=1e-7)

"""The Python twin of the control law, checked on its own (the FMU is checked against it)."""
import numpy as np
import pytest

from cosim.control import STATUS_DAMPED, STATUS_OK, control_law
from cosim.errors import InputError
from cosim.kinematics import (error_matrices, first_order, interaction_matrices, inverse_kinematics, leg_directions,
                              stack)
from tests.conftest import sample_workspace

LEGS13 = np.array([True, False, True, False])


def state(P):
    q = inverse_kinematics(P)
    return leg_directions(P, q), q


def test_zero_at_the_goal():
    u, q = state(np.array([0.0, -0.3, -0.85]))
    out = control_law(u, u, q, LEGS13)
    assert np.max(np.abs(out.qdot_cmd)) < 1e-15 and np.max(np.abs(out.tau_p)) < 1e-15
    assert out.status == STATUS_OK


def test_the_command_is_the_least_squares_decay_of_the_errors():
    rng = np.random.default_rng(3)
    for P, goal in zip(sample_workspace(30, seed=31), sample_workspace(30, seed=32)):
        obs = rng.random(4) < 0.6
        if obs.sum() < 2:
            obs[:2] = True
        legs = tuple(np.flatnonzero(obs) + 1)
        u, q = state(P)
        u_d = leg_directions(goal)
        out = control_law(u, u_d, q, obs, lam=5.0)
        NT = stack(error_matrices(u_d, interaction_matrices(P)), legs)
        E = np.cross(u, u_d)[obs].reshape(-1)
        if out.status == STATUS_OK:
            np.testing.assert_allclose(out.tau_p, -5.0 * np.linalg.lstsq(NT, E, rcond=None)[0], atol=1e-12)
        # d/dt |E|^2 = 2 E . N^T tau_p <= 0: the errors never grow to first order
        assert E @ NT @ out.tau_p <= 1e-15
        # the joint command is the platform velocity through eq. (9)
        np.testing.assert_allclose(out.qdot_cmd, first_order(P)[2] @ out.tau_p, atol=1e-12)


def test_unobserved_rows_are_ignored_and_taken_from_the_fk():
    P, goal = np.array([0.05, -0.1, -0.9]), np.array([0.0, -0.3, -0.85])
    u, q = state(P)
    u_d = leg_directions(goal)
    garbage_u, garbage_ud = u.copy(), u_d.copy()
    garbage_u[[1, 3]] = [[0.3, 0.1, 0.2], [9.0, 9.0, 9.0]]
    garbage_ud[[1, 3]] = np.nan
    a = control_law(u, u_d, q, LEGS13)
    b = control_law(garbage_u, garbage_ud, q, LEGS13)
    np.testing.assert_array_equal(a.qdot_cmd, b.qdot_cmd)
    assert np.all(b.e[[1, 3]] == 0) and np.all(b.e_norm[[1, 3]] == 0)


def test_damping_bounds_the_command_near_a_singularity():
    goal = np.array([0.0, -0.25, -0.7])         # sigma_min of N^T about 0.004 1/m for legs {1,2}
    u_d = leg_directions(goal)
    u, q = state(goal + np.array([0.0, 0.0, -0.001]))
    obs = np.array([True, True, False, False])
    plain = control_law(u, u_d, q, obs, sigma_threshold=1e-4)
    for threshold in (0.01, 0.05, 0.2):
        damped = control_law(u, u_d, q, obs, sigma_threshold=threshold)
        assert plain.status == STATUS_OK and damped.status == STATUS_DAMPED
        E = np.linalg.norm(damped.e)
        assert np.linalg.norm(damped.tau_p) <= 5.0 * E / threshold * (1 + 1e-12)
        assert np.linalg.norm(damped.tau_p) < np.linalg.norm(plain.tau_p)


@pytest.mark.parametrize("change, message", [
    (dict(observe=np.array([True, False, False, False])), "1 observed leg"),
    (dict(lam=0.0), "lambda must be positive"),
    (dict(sigma_threshold=0.0), "sigma_threshold must be positive"),
    (dict(u="nan"), "non-finite"),
    (dict(u="long"), "u of leg 1 is not a unit vector"),
])
def test_bad_input(change, message):
    u, q = state(np.array([0.0, -0.3, -0.85]))
    args = dict(u=u.copy(), u_d=u.copy(), q=q, observe=LEGS13)
    if change.get("u") == "nan":
        args["u"][0, 0] = np.nan
        change = {}
    elif change.get("u") == "long":
        args["u"][0] *= 1.001
        change = {}
    args.update(change)
    with pytest.raises(InputError, match=message):
        control_law(**args)

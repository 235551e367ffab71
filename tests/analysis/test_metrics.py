"""Pure functions of cosim.analysis.metrics and rundata.hold."""
import numpy as np
import pytest

from cosim.analysis.metrics import leg_errors, sign_changes, stacked_sigma_min, time_to_converge
from cosim.analysis.rundata import hold
from cosim.kinematics import inverse_kinematics, leg_directions, sigma_min
from tests.conftest import sample_workspace


def test_time_to_converge_is_the_first_sample_after_the_last_excursion():
    t = np.arange(10) * 0.5
    err = np.array([5, 4, 0.5, 0.2, 2.0, 0.5, 0.4, 0.3, 0.2, 0.1])
    assert time_to_converge(t, err, 1.0) == 2.5       # the re-crossing at index 4 counts
    assert time_to_converge(t, err, 10.0) == 0.0      # always below
    assert time_to_converge(t, err, 0.05) is None     # never settles below
    err[-1] = np.nan
    assert time_to_converge(t, err, 1.0) is None      # NaN at the end is not converged
    assert time_to_converge(t[:0], err[:0], 1.0) is None


def test_leg_errors_are_the_sines_of_the_angles():
    rng = np.random.default_rng(3)
    u = rng.normal(size=(50, 4, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    ud = rng.normal(size=(50, 4, 3))
    ud /= np.linalg.norm(ud, axis=-1, keepdims=True)
    angle = np.arccos(np.clip(np.sum(u * ud, -1), -1, 1))
    np.testing.assert_allclose(leg_errors(u, ud), np.sin(angle), atol=1e-12)


@pytest.mark.parametrize("legs", [(1, 2), (1, 3), (2, 3, 4), (1, 2, 3, 4)])
def test_stacked_sigma_min_matches_the_kinematics(legs):
    P = sample_workspace(100, seed=4)
    q = inverse_kinematics(P)
    np.testing.assert_allclose(stacked_sigma_min(q, leg_directions(P, q), legs), sigma_min(P, legs),
                               rtol=1e-7, atol=1e-10)


def test_sign_changes_ignore_zeros_and_report_the_first_new_sample():
    t = np.arange(7.0)
    ind = np.array([[-1, 1, 2], [-0.5, 1, 2], [0, 1, 2], [0.5, 1, 2], [0.2, -1, 2], [-0.1, -1, 2], [-0.2, -1, 2]])
    changes = sign_changes(t, ind, (1, 2, 3))
    assert [(c["pair"], c["t_s"]) for c in changes] == [((1, 2), 3.0), ((1, 3), 4.0), ((1, 2), 5.0)]


def test_hold_is_a_zero_order_hold():
    ts = np.array([0.0, 1.0, 2.0])
    v = np.array([[10.0], [20.0], [30.0]])
    np.testing.assert_array_equal(hold(ts, v, np.array([-1, 0, 0.5, 1, 1.9, 5]))[:, 0], [10, 10, 10, 20, 20, 30])

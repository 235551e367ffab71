"""The step figures on signals with known answers, and the dense prediction curve against predict()."""
import math

import numpy as np
import pytest

from cosim.sweep.metrics import step_figures
from cosim.sweep.model import predict
from cosim.sweep.plots import prediction_curve

GOAL = np.array([0.0, -0.25, -0.7])
D = np.array([0.6, 0.0, -0.8])          # unit direction of the initial error


def response(t, z):
    """Platform positions (n, 3) m whose error along D is z (m)."""
    return GOAL + np.outer(z, D)


def test_first_order_decay_settles_at_ln50_over_lambda():
    t = np.arange(0, 3.0, 0.0005)
    z = 0.03 * np.exp(-5.0 * t)
    f = step_figures(t, response(t, z), np.zeros((len(t), 4)), GOAL)
    assert f.initial_error_m == pytest.approx(0.03)
    assert f.settling_time_s == pytest.approx(math.log(50) / 5.0, abs=0.0005)
    assert f.overshoot_m == 0.0 and f.peak_qdot_rad_s == 0.0


def test_overshoot_is_along_the_initial_error_and_the_last_exit_counts():
    t = np.arange(0, 6.0, 0.001)
    zeta, wn = 0.2, 4.0
    wd = wn * math.sqrt(1 - zeta ** 2)
    z = 0.02 * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))
    P = response(t, z)
    qdot = np.column_stack([np.sin(t), -2 * np.cos(t), np.zeros_like(t), np.zeros_like(t)])
    f = step_figures(t, P, qdot, GOAL)
    assert f.overshoot_m == pytest.approx(0.02 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)), rel=1e-3)
    outside = np.flatnonzero(np.abs(z) > 0.02 * 0.02)
    assert f.settling_time_s == pytest.approx(t[outside[-1] + 1])
    assert f.peak_qdot_rad_s == pytest.approx(2.0)


def test_a_run_that_does_not_settle_has_infinite_settling_time():
    t = np.arange(0, 1.0, 0.001)
    z = 0.03 * np.exp(2.0 * t) * np.cos(20 * t)
    P = response(t, z)
    P[-5:] = np.nan                           # and a blown-up end
    qdot = np.ones((len(t), 4))
    qdot[-5:] = np.inf
    f = step_figures(t, P, qdot, GOAL)
    assert f.settling_time_s == math.inf and f.peak_qdot_rad_s == 1.0 and f.overshoot_m > 0.03


def test_degenerate_inputs():
    f = step_figures(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 4)), GOAL)
    assert math.isnan(f.settling_time_s)
    t = np.arange(3) * 0.1
    f = step_figures(t, np.tile(GOAL, (3, 1)), np.zeros((3, 4)), GOAL)
    assert f.settling_time_s == 0.0 and f.overshoot_m == 0.0


@pytest.mark.parametrize("fraction", [0.0, 0.25, 0.5])
def test_the_dense_curve_is_predict(fraction):
    periods = np.array([0.001, 0.0123, 0.05, 0.1, 0.2, 0.3, 0.35, 0.39, 0.45, 0.8])
    curve = prediction_curve(5.0, periods, fraction, None)
    for i, T in enumerate(periods):
        p = predict(5.0, T, fraction * T)
        assert curve["stable"][i] == p.stable
        assert curve["spectral_radius"][i] == pytest.approx(p.spectral_radius, rel=1e-12)
        assert curve["settling_time_s"][i] == pytest.approx(p.settling_time_s, abs=1e-9)

"""The drives' step response, and the constant the analyses use."""
import numpy as np
import pytest

from cosim.plant import SERVO_TIME_CONSTANT_S
from cosim.plant.drive import step_response


def test_servo_time_constant_matches_the_model():
    r = step_response()
    assert r["t63_s"] == pytest.approx(SERVO_TIME_CONSTANT_S, rel=0.10)
    assert r["overshoot"] < 0.02          # the setpoint weight keeps the PI from overshooting
    assert r["settling_s"] < 0.03
    assert np.all(np.isfinite(r["s"])) and r["s"][0] == 0.0


def test_the_response_is_a_lag_everywhere_in_the_workspace():
    for start, direction in [((0.1, 0.04, -0.93), (0, 0, 1)), ((0.0, -0.25, -0.7), (1, 1, 0))]:
        r = step_response(start=start, direction=direction)
        assert 0.5 * SERVO_TIME_CONSTANT_S < r["t63_s"] < 1.5 * SERVO_TIME_CONSTANT_S
        assert r["overshoot"] < 0.05

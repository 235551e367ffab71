"""The sampled-loop model against closed forms it must reduce to."""
import numpy as np
import pytest

from cosim.errors import InputError
from cosim.sweep.model import predict, stability_limit


def test_ideal_drives_without_latency_is_the_forward_euler_loop():
    # z[k+1] = (1 - lambda T) z[k]: one pole at 1 - lambda T, stable for lambda T < 2
    for T in (0.001, 0.05, 0.3, 0.39):
        p = predict(5.0, T, 0.0, 0.0)
        assert p.spectral_radius == pytest.approx(abs(1 - 5.0 * T), abs=1e-12)
    assert stability_limit(5.0, 0.0, 0.0) == pytest.approx(0.4, rel=1e-6)


def test_a_full_period_of_delay_halves_the_limit():
    # z[k+1] = z[k] - lambda T z[k-1]: stable for lambda T < 1 as L -> T
    assert stability_limit(5.0, 0.999, 0.0) == pytest.approx(0.2, rel=5e-3)
    p = predict(5.0, 0.1, 0.0999, 0.0)
    roots = np.roots([1.0, -1.0, 5.0 * 0.1])
    assert p.spectral_radius == pytest.approx(np.max(np.abs(roots)), rel=2e-3)


def test_short_periods_settle_like_the_continuous_loop():
    p = predict(5.0, 0.0005, 0.0, 0.0)
    assert p.settling_time_s == pytest.approx(np.log(50) / 5.0, rel=2e-3)
    assert p.damping_ratio == 1.0 and p.overshoot == 0.0


def test_latency_and_servo_lag_slow_and_destabilise():
    base = predict(5.0, 0.2, 0.0, 0.005)
    late = predict(5.0, 0.2, 0.15, 0.005)
    assert late.spectral_radius > base.spectral_radius
    assert not predict(5.0, 0.45, 0.0, 0.005).stable
    assert predict(5.0, 0.45, 0.0, 0.005).settling_time_s == np.inf


def test_bad_arguments():
    with pytest.raises(InputError):
        predict(5.0, 0.01, 0.02, 0.0)
    with pytest.raises(InputError):
        predict(-1.0, 0.01, 0.0, 0.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"period_s": 1e300}, r"sample period must be from 1e-06 to 10 s, got 1e\+300 s"),
    ({"band": 2.0}, r"settling band must be above 0 and below 100 %, got 200 %"),
    ({"band": 0.0}, r"settling band must be above 0"),
    ({"lam": 1e9}, r"gain lambda must be from 0.001 to 10000 1/s, got 1e\+09 1/s"),
    ({"lam": float("nan")}, r"gain lambda must be from 0.001 to 10000 1/s, got NaN"),
    ({"latency_s": 0.03}, r"latency must be at least 0 and below 0.02 s, got 0.03 s"),
    ({"servo_time_constant_s": -1.0}, r"servo time constant must be from 1e-06 to 10 s, got -1 s \(or 0 for ideal"),
    ({"servo_time_constant_s": 2.6e-191}, r"from 1e-06 to 10 s, got 2.6e-191 s"),    # found by the fuzz test
])
def test_every_parameter_has_a_range_named_in_the_users_units(kwargs, message):
    args = {"lam": 5.0, "period_s": 0.02, "latency_s": 0.0, "servo_time_constant_s": 0.0, **kwargs}
    with pytest.raises(InputError, match=message):
        predict(**args)


def test_a_slow_loop_sampled_fast_still_settles_like_the_continuous_one():
    # 4e8 periods to the horizon: the response is taken every m-th period, not simulated sample by sample
    p = predict(0.001, 1e-5, 0.0, 0.0)
    assert p.stable and p.settling_time_s == pytest.approx(np.log(50) / 0.001, rel=1e-3)
    assert stability_limit(0.001, 0.0, 0.0) == 10.0      # stable up to the top of the period range

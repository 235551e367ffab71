"""cosim.ranges: every number's valid range, refused in one line in the user's units with plain numbers."""
import math

import numpy as np
import pytest

from cosim import ranges
from cosim.errors import InputError, ScenarioError


def test_plain_numbers_never_show_numpy_types():
    assert ranges.plain(np.float64(999999.9999999999)) == "1e+06"
    assert ranges.plain(np.float32(0.5)) == "0.5"
    assert ranges.plain(float("nan")) == "NaN" and ranges.plain(-math.inf) == "-infinity"


def test_angles_are_refused_in_degrees():
    with pytest.raises(InputError) as caught:
        ranges.NOISE_ANGLE.check(math.radians(1e6), "noise.angle_deg", error=ScenarioError)
    assert type(caught.value) is ScenarioError
    assert str(caught.value) == "noise.angle_deg must be from 0 to 10 deg, got 1e+06 deg"
    assert ranges.CONE_HALF_ANGLE.check(math.radians(10.0)) == pytest.approx(math.radians(10.0))
    for bad in (0.0, math.radians(1e-300), math.radians(90.0), -1e-3):    # 1e-300 deg: found by the fuzz test
        with pytest.raises(InputError, match="cone half-angle phi must be from 1e-06 to 10 deg"):
            ranges.CONE_HALF_ANGLE.check(bad)


@pytest.mark.parametrize("value", [True, "1", None, [1.0], float("inf"), float("nan")])
def test_what_is_not_a_finite_number_is_refused(value):
    with pytest.raises(InputError, match="gain lambda must be"):
        ranges.GAIN.check(value)


def test_open_and_closed_bounds():
    assert ranges.BAND.contains(0.5) and not ranges.BAND.contains(1.0) and not ranges.BAND.contains(0.0)
    assert ranges.PERIOD.contains(10.0) and not ranges.PERIOD.contains(10.000001)
    assert ranges.latency(0.0, 0.001) == 0.0
    with pytest.raises(InputError, match="latency must be at least 0 and below 0.001 s, got 0.001 s"):
        ranges.latency(0.001, 0.001)


def test_the_ranges_of_select_legs_and_predict_are_here():
    """The trajectory time of select-legs, the horizon of predict, the latency fraction of a stability limit."""
    from cosim.analysis.selection import ideal_closed_loop, select_legs
    from cosim.sweep.model import predict, stability_limit
    with pytest.raises(InputError, match="^trajectory time must be above 0 and at most 600 s, got 0 s$"):
        ranges.TRAJECTORY_TIME.check(0.0)
    start, goal = (0.0, -0.3, -0.85), (0.0, -0.25, -0.7)
    for check in (lambda **line: select_legs(start, goal, phi_rad=0.01, trajectory="line", **line),
                  lambda **line: ideal_closed_loop(start, goal, (1, 3), trajectory="line", **line)):
        with pytest.raises(InputError, match="^trajectory time must be above 0 and at most 600 s, got 601 s$"):
            check(trajectory_time=601.0)
        with pytest.raises(InputError, match="^lambda x trajectory time must be above 0 and at most 200, got 250$"):
            check(trajectory_time=50.0)
    with pytest.raises(InputError, match="^trajectory must be 'step' or 'line', got 'arc'$"):
        select_legs(start, goal, phi_rad=0.01, trajectory="arc")
    with pytest.raises(InputError, match="^prediction horizon must be above 0 and at most 1e\\+09 s, got 0 s$"):
        predict(5.0, 0.001, horizon_s=0.0)
    with pytest.raises(InputError, match="^latency fraction must be at least 0 and below 100 % of the period, "
                                         "got 100 % of the period$"):
        stability_limit(5.0, 1.0)
    assert ranges.PREDICTION_HORIZON.check(1.0) == 1.0 and ranges.LATENCY_FRACTION.check(0.0) == 0.0


@pytest.mark.parametrize("value, shown", [(10 ** 400, "infinity"), (-10 ** 400, "-infinity")])
def test_an_integer_beyond_the_floats_is_out_of_range_not_an_overflow(value, shown):
    with pytest.raises(InputError, match=rf"got {shown} 1/s"):
        ranges.GAIN.check(value)

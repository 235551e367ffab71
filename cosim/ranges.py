"""The valid range of every number a user gives the project, in one place.

Each range is in SI units and says how a person reads it (degrees for
angles, percent for fractions), so that a value out of range is refused with
one line in the user's units and with plain numbers::

    >>> PERIOD.check(1e300)
    Traceback (most recent call last):
    InputError: sample period must be from 1e-06 to 10 s, got 1e+300 s

The library functions check their inputs against these ranges (so scripts
get the same messages as the command line), and the command line only
translates. Why each bound is where it is:

=========================  ==================  =================================================================
range                      valid (SI)          why
=========================  ==================  =================================================================
GAIN (lambda)              0.001 to 1e4 1/s    a loop time constant from 0.1 ms to 17 min; the paper uses 5, and
                                               lambda T = 10 at 1 ms is far into instability (divergence tests)
PERIOD                     1e-6 to 10 s        from far below any camera's frame time to far beyond the loop's
                                               stability limit (0.4 s at lambda = 5)
PLANT_TIMESTEP             1e-5 to 0.01 s      MuJoCo's loop closure holds at 0.5 ms; 10 us is 50 times finer
SERVO_TIME_CONSTANT        0, or 1e-6 to 10 s  0 is ideal drives; the plant's is 4.4 ms; below 1 us the matrix
                                               exponential of the discretisation overflows
BAND (settling)            0 to 100 % (open)   a fraction of the initial error: 100 % or more is settled at t = 0
CONE_HALF_ANGLE (phi)      1e-6 to 10 deg      eq. 21 is a first-order bound for small direction errors; 10 deg
                                               (0.17 rad) is beyond any calibrated camera, 90 deg is no cone;
                                               no camera resolves a micro-degree (and a map's log colour
                                               scale underflows at 1e-300 deg)
NOISE_ANGLE                0 to 10 deg         the same cone for the simulated measurement noise (0: none)
DURATION                   0 to 600 s          150 times the paper's 4 s runs (about 0.4 GB of log, 0.7 MB per
                                               simulated second); longer runs need an explicit flag
                                               (``cosim run --long``)
TOLERANCE                  0 to 1 m            the whole workspace is about 1 m across
SIGMA_THRESHOLD            0 to 10 1/m         sigma_min of M^T is at most about 2 1/m (3000 sampled poses, all
                                               11 leg sets): 10 would damp everywhere; the default is 0.001
SCENE_RATE                 0 to 1000 Hz        a viewer needs 30 Hz; the plant runs at 2 kHz
LINE_TIME_CONSTANTS        0 to 200            lambda times a line reference's duration in the ideal loop of
                                               ``select-legs`` (its RK4 takes 10 steps per time constant)
TRAJECTORY_TIME            0 to 600 s          a line reference's duration in ``select-legs``: at most a run's
                                               DURATION
PREDICTION_HORIZON         0 to 1e9 s          how long ``predict`` simulates the sampled loop: any positive time
                                               (the response is thinned to a bounded number of samples)
LATENCY_FRACTION           0 to below 100 %    the computation delay as a fraction of the period in a
                                               stability limit: a latency is below its period (``latency``)
=========================  ==================  =================================================================

Positions have their own rule (cosim.kinematics.check_position): three
finite coordinates below the base plane (z < 0) that every leg reaches.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from cosim.errors import InputError


def plain(value: float) -> str:
    """A number as a person reads it: 6 significant digits, never ``np.float64(...)``."""
    value = float(value)
    if math.isnan(value):
        return "NaN"
    if math.isinf(value):
        return "infinity" if value > 0 else "-infinity"
    return f"{value:.6g}"


@dataclass(frozen=True)
class Range:
    """An interval of valid values for one quantity.

    Attributes
    ----------
    name : str
        What a person calls the quantity ("sample period").
    unit : str
        Its SI unit ("s"; "" for a pure number).
    low, high : float
        Bounds, in SI units.
    low_open, high_open : bool
        Whether the bound itself is excluded.
    shown_scale : float
        Factor from SI to the unit messages use (180/pi for an angle shown in degrees).
    shown_unit : str, optional
        The unit messages use (default ``unit``).
    """

    name: str
    unit: str
    low: float
    high: float
    low_open: bool = False
    high_open: bool = False
    shown_scale: float = 1.0
    shown_unit: str | None = None

    def contains(self, value: float) -> bool:
        v = float(value)
        if not math.isfinite(v):
            return False
        above = v > self.low if self.low_open else v >= self.low
        below = v < self.high if self.high_open else v <= self.high
        return above and below

    def _shown(self, value: float) -> str:
        unit = self.shown_unit if self.shown_unit is not None else self.unit
        return f"{plain(value * self.shown_scale)}{' ' + unit if unit else ''}"

    def describe(self) -> str:
        """The range in words and the shown unit: "from 1e-06 to 10 s", "above 0 and at most 10 deg"."""
        unit = self.shown_unit if self.shown_unit is not None else self.unit
        lo, hi = plain(self.low * self.shown_scale), plain(self.high * self.shown_scale)
        suffix = f" {unit}" if unit else ""
        if not self.low_open and not self.high_open:
            return f"from {lo} to {hi}{suffix}"
        low = f"above {lo}" if self.low_open else f"at least {lo}"
        high = f"below {hi}" if self.high_open else f"at most {hi}"
        return f"{low} and {high}{suffix}"

    def check(self, value, name: str | None = None, error: type[InputError] = InputError) -> float:
        """``value`` as a float if it is a number inside the range, else ``error`` with one line.

        ``name`` replaces the quantity's name in the message (a CLI flag or a scenario key).
        """
        label = name or self.name
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise error(f"{label} must be a number, got {value!r}")
        try:
            v = float(value)
        except OverflowError:          # an integer beyond the floats
            v = math.inf if value > 0 else -math.inf
        if not self.contains(v):
            raise error(f"{label} must be {self.describe()}, got {self._shown(v)}")
        return v


GAIN = Range("gain lambda", "1/s", 1e-3, 1e4)
PERIOD = Range("sample period", "s", 1e-6, 10.0)
PLANT_TIMESTEP = Range("plant timestep", "s", 1e-5, 0.01)
#: a positive servo time constant; 0 (ideal drives) is valid too (cosim.sweep.model.check_loop)
SERVO_TIME_CONSTANT = Range("servo time constant", "s", 1e-6, 10.0)
BAND = Range("settling band", "", 0.0, 1.0, low_open=True, high_open=True, shown_scale=100.0, shown_unit="%")
CONE_HALF_ANGLE = Range("cone half-angle phi", "rad", math.radians(1e-6), math.radians(10.0),
                        shown_scale=180.0 / math.pi, shown_unit="deg")
NOISE_ANGLE = Range("noise half-angle", "rad", 0.0, math.radians(10.0), shown_scale=180.0 / math.pi,
                    shown_unit="deg")
DURATION = Range("duration", "s", 0.0, 600.0, low_open=True)
TOLERANCE = Range("tolerance", "m", 0.0, 1.0, low_open=True)
SIGMA_THRESHOLD = Range("damping threshold sigma_threshold", "1/m", 0.0, 10.0, low_open=True)
SCENE_RATE = Range("scene rate", "Hz", 0.0, 1000.0, low_open=True)
LINE_TIME_CONSTANTS = Range("lambda x trajectory time", "", 0.0, 200.0, low_open=True)
TRAJECTORY_TIME = Range("trajectory time", "s", 0.0, DURATION.high, low_open=True)
PREDICTION_HORIZON = Range("prediction horizon", "s", 0.0, 1e9, low_open=True)
LATENCY_FRACTION = Range("latency fraction", "", 0.0, 1.0, high_open=True, shown_scale=100.0,
                         shown_unit="% of the period")


def latency(value, period_s: float, name: str = "latency", error: type[InputError] = InputError) -> float:
    """A computation delay: from 0 up to (not including) the sample period ``period_s``."""
    return Range(name, "s", 0.0, period_s, high_open=True).check(value, error=error)

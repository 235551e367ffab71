"""Shared settings and strategies of the fuzz tests (hypothesis).

The default run is derandomized (the same examples every time) with a small
budget per test, so that all fuzz tests together stay under a minute; the
``slow`` variants draw many more examples (``python -m pytest -m slow``).
"""
from __future__ import annotations

import math
import re

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

#: every fuzz test in the default run: fixed examples, bounded budget, no per-example deadline (the
#: machine is shared; a hang is caught by the watchdog of the CLI harness, not by timing). The
#: fixtures the tests take through ``request`` are module-scoped: shared by the examples on purpose
QUICK = settings(derandomize=True, deadline=None, database=None, print_blob=False,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                        HealthCheck.data_too_large, HealthCheck.function_scoped_fixture])
#: the long budget of the slow variants (random, so every run explores further)
LONG = settings(deadline=None, database=None, max_examples=1000,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.data_too_large, HealthCheck.function_scoped_fixture])


def budget(quick: int, long: int = 1000):
    """(settings of the default test, settings of its slow variant)."""
    return settings(QUICK, max_examples=quick), settings(LONG, max_examples=long)


#: floats a user or a file could give, the adversarial ones first
EXTREME_FLOATS = [0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e300, -1e300, 1.7976931348623157e308, math.inf, -math.inf,
                  math.nan, 1.0, -1.0, 0.5, 1e-6, 1e6, 1e12]


def numbers(low: float = -1e6, high: float = 1e6):
    """Floats inside [low, high] (where the valid values are) and anywhere else, NaN and infinities included."""
    return st.one_of(st.floats(low, high), st.sampled_from(EXTREME_FLOATS), st.floats(allow_nan=True),
                     st.integers(-10 ** 30, 10 ** 30))


def number_text(low: float = -1e6, high: float = 1e6, typical=()):
    """What a user types for a number: ``typical`` spellings (valid ones: hypothesis tries the first
    branch first, so the simplest examples get past the first check), mostly numbers within
    [low, high], else any number, odd spellings and words."""
    inside = st.floats(low, high).map(repr)
    first = [st.sampled_from(list(typical))] if typical else []
    return st.one_of(*first, inside, inside, inside, numbers(low, high).map(repr),
                     st.sampled_from(["nan", "inf", "-inf", "1e400", "0x10", "", " ", "1,5", "--1", "5 s", "é",
                                      "1e", "∞"]),
                     st.text(max_size=12))


NUMPY_REPR = re.compile(r"np\.(float|int|uint|bool|str_|complex)\w*\(")


def assert_one_plain_line(message: str) -> None:
    """A message a person reads: one line, no numpy reprs (np.float64(...)), no traceback."""
    assert message.strip() and "\n" not in message.rstrip("\n"), message
    assert not NUMPY_REPR.search(message) and "Traceback" not in message, message

"""Wall-clock pacing: simulated (or log) time advancing at a chosen factor of real time.

A run without pacing goes as fast as it can. :class:`Pacer` is an observer
that only waits: at each of its turns it sleeps until the wall clock has
caught up with the simulated time of the exchange it sees, divided by the
factor (1 = real time, 0.5 = half speed, 10 = ten times faster). It reads no
value and changes none, so a paced run computes and records exactly what an
unpaced one does. Its turns come every ``TICK_S`` of wall time (20 ms of
simulated time at factor 1), which also cuts the compiled engine's segments
there, so what a live viewer receives arrives in small steps. When the run
cannot keep up, the pacer does not wait and nothing is dropped: the run is as
fast as it can be, and catches up no faster.

:class:`Clock` is the same rule for anything that goes through times in
order (a replay).
"""
from __future__ import annotations

import math
import time

from cosim.errors import InputError
from cosim.master.execution import Observer

#: wall time between a paced run's turns (s)
TICK_S = 0.02


def check_factor(factor) -> float:
    """The pace factor as a float; InputError unless it is a positive finite number."""
    try:
        value = float(factor)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"pace {factor!r} must be a positive number: 1 = real time, 0.5 = half speed, "
                         "10 = ten times faster")
    return value


class Clock:
    """Waits until ``t_ns`` of simulated or log time is due on the wall clock, at ``factor`` x real time.

    The first call fixes the origin: time ``t_ns`` of that call is due at once. A time due
    less than ``min_sleep_s`` from now does not wait (many messages a millisecond apart would
    otherwise cost a sleep each).
    """

    def __init__(self, factor: float, min_sleep_s: float = 0.0):
        self.factor = check_factor(factor)
        self.min_sleep_s = float(min_sleep_s)
        self._origin = None          # (wall s, t_ns)

    def wait(self, t_ns: int) -> float:
        """Sleep until ``t_ns`` is due; returns how long it slept (s)."""
        now = time.perf_counter()
        if self._origin is None:
            self._origin = (now, int(t_ns))
            return 0.0
        wall0, t0 = self._origin
        late = wall0 + (int(t_ns) - t0) * 1e-9 / self.factor - now
        if late > self.min_sleep_s:
            time.sleep(late)
            return late
        return 0.0


class Pacer(Observer):
    """An observer that makes a run advance at ``factor`` times real time (it only waits).

    Parameters
    ----------
    factor : float
        Simulated seconds per wall-clock second (1 = real time).
    tick_s : float
        Wall time between its turns (s).
    """

    def __init__(self, factor: float, tick_s: float = TICK_S):
        self.factor = check_factor(factor)
        self.clock = Clock(self.factor)
        # turns every tick of wall time, in simulated ns (the master rounds to its steps)
        every = max(1, int(round(self.factor * tick_s * 1e9)))
        self.sample_every_ns = every      # the Python engine: sample() at these times
        self.live_every_ns = every        # the compiled engine: a segment ends there
        self.slept_s = 0.0

    def start(self, system, t_ns: int) -> None:
        self.clock = Clock(self.factor)
        self.slept_s = 0.0

    def sample(self, t_ns: int, phase: int) -> None:
        self.slept_s += self.clock.wait(t_ns)

    def sample_block(self, t_ns, phases, rows) -> None:
        if len(t_ns):
            self.slept_s += self.clock.wait(int(t_ns[-1]))

    def sample_live(self, t_ns: int, phase: int) -> None:
        """Nothing: the segment ends here so that the wait in sample_block comes in small steps."""


def batch_s(factor: float | None, default_s: float) -> float:
    """The recorder's batch interval (simulated s) for a run paced at ``factor`` (None: unpaced).

    Paced, a batch holds one tick of wall time, so a live viewer gets a batch every 20 ms
    (smooth) rather than every ``default_s`` / factor; unpaced runs keep ``default_s``. The
    messages and their order in the log do not depend on it (cosim.recording.recorder).
    """
    if factor is None:
        return default_s
    return min(default_s, check_factor(factor) * TICK_S)

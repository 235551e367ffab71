"""A read-only observer that ends a run when signals leave their valid range.

The master knows nothing of what the signals mean: the caller declares, as
data, which outputs must stay within which bounds (a scenario's ``[limits]``
table: "the platform stays inside the workspace box, the loop-closure residual
below 1 mm"). Every floating-point output of every participant is also
checked for NaN and infinity (an integer's slot holds its bits, not a float:
cosim.master.types); a bound on an integer output compares its value. Checks run every ``every_ns`` of simulated time, which bounds how late
a divergence is caught while keeping the cost off most steps.

One test, in numpy, on rows of exchanged values: the Python engine hands it
the exchange of the moment, the compiled engine a block of exchanges, and
the run stops at the first exchange that fails, the same on both.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.master.execution import Observer, StopRun
from cosim.master.system import System


@dataclass(frozen=True)
class Bound:
    """``participant.output`` must stay within [low, high]; ``what`` names the failure for people."""

    participant: str
    output: str
    low: float = -np.inf
    high: float = np.inf
    what: str = ""


class DivergenceMonitor(Observer):
    """Stops the run on non-finite values or a signal out of bounds.

    Parameters
    ----------
    bounds : iterable of Bound
    every_ns : int
        Simulated time between checks (a multiple of the master step).
    """

    may_stop = True

    def __init__(self, bounds=(), every_ns: int = 10_000_000):
        self.bounds = list(bounds)
        self.every_ns = int(every_ns)
        self.sample_every_ns = self.every_ns      # the Python engine calls sample() only this often

    def start(self, system: System, t_ns: int) -> None:
        self.system = system
        self._dt = system.master_step_ns
        self._stride = max(1, self.every_ns // self._dt)
        self.index = np.array([system.signal(b.participant, b.output) for b in self.bounds], dtype=np.intp)
        self.low = np.array([b.low for b in self.bounds], dtype=float)
        self.high = np.array([b.high for b in self.bounds], dtype=float)
        from cosim.master.types import slot_kind
        kinds = [slot_kind(system.output_types[j]) for j in self.index]
        bad = [b for b, k in zip(self.bounds, kinds) if k == "o"]
        if bad:
            from cosim.errors import WiringError
            raise WiringError(f"a bound on {bad[0].participant}.{bad[0].output}, a "
                              f"{system.output_types[system.signal(bad[0].participant, bad[0].output)]}: "
                              "only numbers have bounds")
        self._ints = np.array([k == "i" for k in kinds], dtype=bool)
        self._uints = np.array([k == "u" for k in kinds], dtype=bool)
        self._floats = system.float_slots

    def sample(self, t_ns: int, phase: int) -> None:
        # the Python engine calls it every sample_every_ns and at the run's last exchange: the
        # checks fall at the same exchanges as in sample_block, the last one only if it is due
        if (t_ns // self._dt) % self._stride == 0:
            self._check(np.array([t_ns]), self.system.outputs[None, :])

    def sample_block(self, t_ns: np.ndarray, phases: np.ndarray, rows: np.ndarray) -> None:
        due = (t_ns // self._dt) % self._stride == 0
        if due.any():
            self._check(t_ns[due], rows[due])

    def _check(self, t_ns: np.ndarray, rows: np.ndarray) -> None:
        """Raise StopRun at the first row (in time) that fails."""
        finite = np.isfinite(rows[:, self._floats]).all(axis=1)
        values = rows[:, self.index]
        if self._ints.any() or self._uints.any():
            raw = values
            values = raw.copy()
            values[:, self._ints] = raw[:, self._ints].view(np.int64)
            values[:, self._uints] = raw[:, self._uints].view(np.uint64)
        inside = ((values >= self.low) & (values <= self.high)).all(axis=1) if len(self.index) else finite
        ok = finite & inside
        if ok.all():
            return
        r = int(np.argmin(ok))
        t = int(t_ns[r])
        row = rows[r]
        if not finite[r]:
            bad = int(self._floats[np.flatnonzero(~np.isfinite(row[self._floats]))[0]])
            raise StopRun(f"diverged: {self._name(bad)} is {float(row[bad])} at t = {t * 1e-9:.4f} s", at_ns=t)
        j = int(np.flatnonzero((values[r] < self.low) | (values[r] > self.high))[0])
        b, v = self.bounds[j], float(values[r, j])
        raise StopRun(f"diverged: {b.what or b.participant + '.' + b.output} "
                      f"({b.participant}.{b.output} = {v:.6g}, valid [{b.low:g}, {b.high:g}]) "
                      f"at t = {t * 1e-9:.4f} s", at_ns=t)

    def _name(self, flat: int) -> str:
        for name, slot in self.system.slots.items():
            if slot.out_offset <= flat < slot.out_offset + slot.n_out:
                return f"{name}.{slot.participant.outputs[flat - slot.out_offset].name}"
        return f"signal {flat}"

"""A read-only observer that ends a run when signals leave their valid range.

The master knows nothing of what the signals mean: the caller names the
signals and their bounds (the scenario builder says "the platform must stay
inside the workspace box, the loop-closure residual below 1 mm"). Every
signal is also checked for NaN and infinity. Checks run every ``every_ns`` of
simulated time, which bounds how late a divergence is caught while keeping the
cost off most steps.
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
    """Stops the run on non-finite values or a signal out of bounds."""

    def __init__(self, bounds=(), every_ns: int = 10_000_000, norm_groups=()):
        """
        Parameters
        ----------
        bounds : iterable of Bound
        every_ns : int
            Simulated time between checks.
        norm_groups : iterable of (participant, [outputs], max_norm, what)
            The Euclidean norm of these signals must stay at most max_norm.
        """
        self.bounds = list(bounds)
        self.norm_groups = list(norm_groups)
        self.every_ns = int(every_ns)
        self.sample_every_ns = self.every_ns       # the master calls sample() only this often

    def start(self, system: System, t_ns: int) -> None:
        self.system = system
        self.index = np.array([system.signal(b.participant, b.output) for b in self.bounds], dtype=np.intp)
        self.low = np.array([b.low for b in self.bounds])
        self.high = np.array([b.high for b in self.bounds])
        self.groups = [(np.array([system.signal(p, o) for o in outs], dtype=np.intp), limit, what)
                       for p, outs, limit, what in self.norm_groups]

    def compiled_check(self):
        """(every_ns, index (int64), low, high) for the compiled engine to check in C, or None.

        The kernel tests the same conditions as :meth:`sample` at the same times
        and, when one fails, stops so that :meth:`sample` runs live and says
        what failed; the norm groups have no compiled form.
        """
        if self.groups:
            return None
        return self.every_ns, self.index.astype(np.int64), self.low, self.high

    def sample(self, t_ns: int, phase: int) -> None:
        out = self.system.outputs
        if not np.all(np.isfinite(out)):
            bad = int(np.flatnonzero(~np.isfinite(out))[0])
            raise StopRun(f"diverged: {self._name(bad)} is {out[bad]} at t = {t_ns * 1e-9:.4f} s")
        if len(self.index):
            values = out[self.index]
            bad = np.flatnonzero((values < self.low) | (values > self.high))
            if len(bad):
                b = self.bounds[int(bad[0])]
                v = values[int(bad[0])]
                raise StopRun(f"diverged: {b.what or b.participant + '.' + b.output} "
                              f"({b.participant}.{b.output} = {v:.6g}, valid [{b.low:g}, {b.high:g}]) "
                              f"at t = {t_ns * 1e-9:.4f} s")
        for index, limit, what in self.groups:
            norm = float(np.linalg.norm(out[index]))
            if norm > limit:
                raise StopRun(f"diverged: {what} (norm {norm:.6g} > {limit:g}) at t = {t_ns * 1e-9:.4f} s")

    def _name(self, flat: int) -> str:
        for name, slot in self.system.slots.items():
            if slot.out_offset <= flat < slot.out_offset + slot.n_out:
                return f"{name}.{slot.participant.outputs[flat - slot.out_offset].name}"
        return f"signal {flat}"

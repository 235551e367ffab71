"""A participant that plays a table of values against time (no inputs).

Rows are held from their time until the next row's (zero-order hold); the
last row holds forever. Used for reference signals computed before the run,
such as a desired trajectory planned before the run.
"""
from __future__ import annotations

import numpy as np

from cosim.errors import InputError
from cosim.master.participant import Participant


class TableSource(Participant):
    """Outputs ``values[j]`` for ``times_ns[j] <= t < times_ns[j+1]``.

    Parameters
    ----------
    outputs : sequence of Port
    times_ns : array of int, shape (m,), increasing, first 0
    values : array, shape (m, len(outputs))
    step_ns : int
    """

    def __init__(self, name: str, outputs, times_ns, values, step_ns: int):
        self.name = name
        self.outputs = tuple(outputs)
        self.times_ns = np.ascontiguousarray(times_ns, dtype=np.int64)
        self.values = np.ascontiguousarray(values, dtype=float)
        if self.values.shape != (len(self.times_ns), len(self.outputs)):
            raise InputError(f"{name}: values must be ({len(self.times_ns)}, {len(self.outputs)}), "
                             f"got {self.values.shape}")
        if len(self.times_ns) == 0 or self.times_ns[0] != 0 or np.any(np.diff(self.times_ns) <= 0):
            raise InputError(f"{name}: times must start at 0 and increase")
        self.step_ns = int(step_ns)
        self._row = 0
        self._t = 0

    def initialize(self, start_ns: int) -> None:
        self._row = 0
        self._t = start_ns

    def set_inputs(self, values: np.ndarray) -> None:
        pass

    def get_outputs(self, out: np.ndarray) -> None:
        times, row = self.times_ns, self._row
        while row + 1 < len(times) and times[row + 1] <= self._t:
            row += 1
        self._row = row
        out[:] = self.values[row]

    def do_step(self, t_ns: int, dt_ns: int) -> None:
        self._t = t_ns + dt_ns

    def compiled(self):
        """The table for the compiled engine (cosim.master.compiled)."""
        from cosim.master.compiled import CompiledForm
        from cosim.native import structs as S
        st = S.Table(times=S.i64ptr(self.times_ns), values=S.dptr(self.values), n_rows=len(self.times_ns),
                     n_out=len(self.outputs), row=self._row, t_ns=self._t)

        def finish():
            self._row, self._t = int(st.row), int(st.t_ns)
        return CompiledForm(S.K_TABLE, st, finish=finish)


def constant_source(name: str, outputs, values, step_ns: int) -> TableSource:
    """A source that outputs the same values at all times."""
    return TableSource(name, outputs, [0], np.asarray(values, dtype=float)[None, :], step_ns)


__all__ = ["TableSource", "constant_source"]

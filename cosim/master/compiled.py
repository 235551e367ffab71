"""The compiled engine: the same exchange as the Python loop, run in C between Python's turns.

Execution runs a system on this engine when every participant has a compiled
form (``participant.compiled()`` returns a :class:`CompiledForm`: FMUs whose
ports are of numeric and Boolean types, tables), no manipulator alters
signals, and every observer can either take the exchanged values in blocks
(``sample_block``) or needs the live system only every so often
(``sample_every_ns``). Otherwise, and when the kernel cannot be built, the
Python engine runs, and the run says why. The kernel knows only FMI and
tables: nothing of what the FMUs model.

What is the same. The kernel (cosim/native/kernel.c) executes the three
passes of cosim.master.system per master step in the same order, on the same
output buffer, calling the same FMU functions as the Python loop (the tests
compare the two engines signal by signal). Observers see every exchange:
block observers get the outputs of each exchange as one row, in time order;
others are called live at their times, with the system in the state of that
exchange, as in the Python loop.

How the run is cut. From a complete exchange at step k the kernel runs n
master steps (the steps, then passes 1-3 of the next exchange, whose outputs
become a row for the observers) and returns after passes 1-2 of the last.
A segment ends wherever Python has work: an observer's live time, the
progress callback, and at most every ``MAX_SEGMENT`` steps so that Ctrl-C is
seen within tens of milliseconds (1000 steps of the Quattro's 0.5 ms plant
take about 40 ms; each return costs numpy calls per channel). At a segment's
end the block observers get its exchanges but the last; then pass 3 of the last exchange; then every
observer sees the last exchange in its turn. A block observer that finds a
reason to stop (the divergence monitor) names the exchange it stops at, and
the observers after it see the rows up to that one only, so a run that fails
or is stopped leaves the same log as on the Python loop.
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from cosim.errors import RunError
from cosim.native import structs as S

#: longest run of master steps without a return to Python
MAX_SEGMENT = 1000


@dataclass
class CompiledForm:
    """A participant as the kernel steps it.

    kind : a cosim.native.structs K_* code
    state : the ctypes structure of that kind (its arrays kept alive by the participant)
    error : (code, t_ns) -> the exception for a kernel error code (S.E_*)
    start : () -> None, run once when the kernel takes the participant over (not when another
        participant's refusal sends the run to the Python engine: forms are made without side effects)
    finish : () -> None, copy the kernel's state back into the Python object
    """

    kind: int
    state: ctypes.Structure
    error: Callable[[int, int], Exception] | None = None
    start: Callable[[], None] | None = None
    finish: Callable[[], None] | None = None
    keep: tuple = field(default=())


def unsupported(system, observers, manipulators) -> str | None:
    """Why this run needs the Python engine, or None (compiled forms are asked for later)."""
    if manipulators:
        return f"manipulators alter signals ({', '.join(type(m).__name__ for m in manipulators)})"
    for obs in observers:
        if not callable(getattr(obs, "sample_block", None)) and not getattr(obs, "sample_every_ns", None):
            return f"observer {type(obs).__name__} needs every step live"
    for p in system.participants:
        if not callable(getattr(p, "compiled", None)):
            return f"participant {p.name} ({type(p).__name__}) has no compiled form"
        # a subclass that overrides a hot method would be bypassed by its parent's compiled form
        owner = next(cls for cls in type(p).__mro__ if "compiled" in vars(cls))
        for name in _HOT:
            if getattr(type(p), name) is not getattr(owner, name):
                return f"participant {p.name} ({type(p).__name__}) overrides {name} of {owner.__name__}"
    return None


_HOT = ("set_inputs", "get_outputs", "do_step", "initialize")


class CompiledLoop:
    """The kernel's engine structure for one initialised system.

    Parameters
    ----------
    lib : the loaded kernel (cosim.native.load)
    system : System, its participants initialised
    forms : the participants' CompiledForms, in participant order (their ``start`` runs here)
    """

    def __init__(self, lib, system, forms):
        self.lib, self.system, self.forms = lib, system, forms
        slots = [system.slots[p.name] for p in system.participants]
        index = {p.name: i for i, p in enumerate(system.participants)}
        parts = (S.Part * len(slots))()
        for i, (slot, form) in enumerate(zip(slots, forms)):
            parts[i].kind = form.kind
            parts[i].state = ctypes.addressof(form.state)
            parts[i].inp = S.dptr(slot.in_buffer)
        pairs, convs, ops, sections = [], [], [], []
        self._conversions = []          # the connection of each triple, for messages

        def gather_set(slot):
            dst = np.flatnonzero(slot.in_mask)
            ops.append((S.OP_GATHER, index[slot.participant.name], len(pairs), len(dst)))
            pairs.extend(zip(dst.tolist(), slot.in_index.tolist()))
            if len(slot.in_convert):
                ops.append((S.OP_CONVERT, index[slot.participant.name], len(convs), len(slot.in_convert)))
                convs.extend(slot.in_convert.tolist())
                self._conversions.extend(slot.convert_connections)
            ops.append((S.OP_SET, index[slot.participant.name], 0, 0))

        for plain, feeds in system.schedule:
            start = len(ops)
            for s in plain:
                ops.append((S.OP_GET, index[s.participant.name], s.out_offset, s.n_out))
            for s in feeds:
                gather_set(s)
                ops.append((S.OP_GET, index[s.participant.name], s.out_offset, s.n_out))
            pass3 = len(ops)
            for s in plain:
                if len(s.participant.inputs):
                    gather_set(s)
            steps = len(ops)
            for s in plain + feeds:
                ops.append((S.OP_STEP, index[s.participant.name], int(s.participant.step_ns), 0))
            sections += [start, pass3, steps, len(ops)]
        self._ops = (S.Op * max(1, len(ops)))(*[S.Op(*op) for op in ops])
        self._pairs = np.array(pairs if pairs else [(0, 0)], dtype=np.int64).reshape(-1)
        self._convs = np.array(convs if convs else [(0, 0, 0)], dtype=np.int64).reshape(-1)
        self._sections = np.array(sections, dtype=np.int64)
        self._parts = parts
        self.engine = S.Engine(parts=parts, n_parts=len(slots), ops=self._ops, sections=S.i64ptr(self._sections),
                               hyperperiod=system.hyperperiod, master_step_ns=system.master_step_ns,
                               outputs=S.dptr(system.outputs), n_outputs=len(system.outputs),
                               pairs=S.i64ptr(self._pairs), convs=S.i64ptr(self._convs))
        self._ref = ctypes.byref(self.engine)
        self.rows = np.empty((MAX_SEGMENT, len(system.outputs)))
        for form in forms:
            if form.start is not None:
                form.start()

    def exchange(self, k: int) -> None:
        """Passes 1-2 of the exchange at master step k; RunError from a participant on failure."""
        if self.lib.cosim_exchange(self._ref, k) != S.E_OK:
            raise self.failure()

    def inputs(self, k: int) -> None:
        """Pass 3 of the exchange at master step k; RunError from a participant on failure."""
        if self.lib.cosim_inputs(self._ref, k) != S.E_OK:
            raise self.failure()

    def run(self, k0: int, n: int) -> int:
        """Up to n steps from the complete exchange at k0 (cosim_run): how many rows were written.

        n (all done): ``self.rows[j]`` is the exchange at k0 + 1 + j for j < n - 1, the
        one at k0 + n is in the system's output buffer, its pass 3 not yet run.
        Fewer: an error stopped it after that many rows (:meth:`failure`).
        """
        self.engine.err_code = S.E_OK
        return int(self.lib.cosim_run(self._ref, k0, n, self.rows.ctypes.data))

    def failed(self) -> bool:
        """Whether the last :meth:`run` stopped on an error (also in a step where a participant asked to
        end the run: the error wins)."""
        return self.engine.err_code != S.E_OK

    def termination(self) -> tuple[str, str]:
        """Who asked to end the simulation (after :meth:`run` set ``engine.terminated``), and how."""
        p = self.system.participants[self.engine.term_part]
        return p.name, getattr(p, "stop_detail", "")

    def failure(self) -> Exception:
        e = self.engine
        t_ns = int(e.err_k) * self.system.master_step_ns
        if e.err_code == S.E_CONVERT:
            from cosim.master.types import ConversionError, convert
            dst, src, code = self._convs[3 * e.err_conv:3 * e.err_conv + 3].tolist()
            try:      # the Python rules say what was wrong with the value
                convert(self.system.outputs[src:src + 1], code)
                why = "the value did not convert"
            except ConversionError as exc:
                why = str(exc)
            return ConversionError(f"connection {self._conversions[e.err_conv]}: {why} at t = {t_ns * 1e-9:.6f} s")
        form = self.forms[e.err_part]
        if form.error is not None:
            return form.error(int(e.err_code), t_ns)
        name = self.system.participants[e.err_part].name
        return RunError(f"{name}: {S.ERRORS.get(e.err_code, 'an error')} failed at t = {t_ns * 1e-9:.6f} s")

    def finish(self) -> None:
        for form in self.forms:
            if form.finish is not None:
                form.finish()

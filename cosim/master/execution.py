"""The fixed-step algorithm: step a System on integer-nanosecond time.

The exchange at each master time follows cosim.master.system (Gauss-Seidel
ordered by feedthrough). It runs on one of two engines with the same
semantics: a loop in Python (``_loop_python``, the reference) or the compiled
engine (``_loop_compiled``, cosim.master.compiled), chosen per run. Around it:

* observers (the recorder, monitors) are called after the exchange at each
  master time with the time and phase; they only read the output buffers. A
  monitor may end the run with :class:`StopRun` (e.g. on divergence); it does
  not alter any value.
* manipulators (measurement faults, fault injection) are the only code that
  alters a value between participants: after a participant's inputs are
  gathered and before they are set, each manipulator targeting it may change
  its input buffer.
* inputs bring outside input into a run between steps (a live viewer's new
  goal): ``poll(t_ns)`` every ``every_ns``, after the exchange at t_ns and its
  observers, before the steps from t_ns, on both engines; what an input
  changes (a source's future values, a tunable parameter) acts from the
  participants' next communication points, and the input records it.
* Ctrl-C (SIGINT) sets a flag that the loop reads at each step boundary, so an
  interrupted run stops between steps, the final values are exchanged, and
  observers close their files normally.
* A participant that fails (any RunError: FMU error status, plant instability)
  ends the run: observers get the error as an event and are stopped, every
  participant is terminated, and the result says why.
* A participant that asks to end the simulation (:class:`StopRequest`, an
  FMU's terminate request) ends it normally: the other participants finish
  the same step, the exchange at its end is the run's last and is observed,
  and the stop reason is "terminated by NAME at t = ... s" (not a fault).
"""
from __future__ import annotations

import signal
import threading
import time
from dataclasses import dataclass

import numpy as np

from cosim.errors import InputError, RunError
from cosim.master import types as T
from cosim.master.compiled import MAX_SEGMENT
from cosim.master.participant import StopRequest
from cosim.master.system import System

#: engine choices: "auto" runs the compiled engine when the system allows it, else Python
ENGINES = ("auto", "compiled", "python")


class StopRun(Exception):
    """Raised by an observer to end the run cleanly.

    From ``sample`` it stops at the current exchange. From ``sample_block``,
    ``at_ns`` names the exchange of the block it stops at (default: the last).
    Observers after it in the list do not see that exchange.
    """

    def __init__(self, reason: str, at_ns: int | None = None):
        super().__init__(reason)
        self.reason = reason
        self.at_ns = at_ns


class Observer:
    """Reads the system as it runs. Every method is optional.

    ``sample_every_ns`` (optional attribute, set before ``start``): call ``sample``
    only every that much simulated time instead of at every master step.

    On the compiled engine (cosim.master.compiled) an observer either takes the
    exchanges in blocks, by defining ``sample_block(t_ns, phases, rows)``
    (``rows`` (n, all outputs), a view valid during the call, in time order;
    optionally ``live_every_ns`` and ``sample_live(t_ns, phase)`` for what needs
    the live system), or is called live with ``sample`` at its
    ``sample_every_ns``. An observer with neither needs every step live and
    keeps the run on the Python engine. Observers that may stop a run
    (``may_stop = True``, the divergence monitor) are called before the others,
    on both engines.
    """

    may_stop: bool = False

    sample_every_ns: int | None = None

    def start(self, system: System, t_ns: int) -> None:
        """Before the first exchange."""

    def sample(self, t_ns: int, phase: int) -> None:
        """After the exchange at ``t_ns``; ``phase`` = master step index mod hyperperiod."""

    def event(self, t_ns: int, level: str, message: str) -> None:
        """Something worth a line in the log: level is "info", "warning" or "error"."""

    def stop(self, t_ns: int, reason: str) -> None:
        """After the last exchange, always (also after a failure)."""


class Manipulator:
    """Alters the inputs of chosen participants (measurement faults, fault injection)."""

    #: names of the participants whose inputs it may alter
    targets: tuple[str, ...] = ()

    def apply(self, t_ns: int, target: str, inputs: np.ndarray) -> None:
        """Change ``inputs`` of ``target`` in place at time ``t_ns``."""


class Input:
    """Outside input taken into a run between steps (cosim.live.input: a viewer's goal, a parameter)."""

    #: simulated time between polls (rounded down to master steps, at least one)
    every_ns: int

    def poll(self, t_ns: int) -> None:
        """Between the exchange at ``t_ns`` (observed) and the steps from it: take input in, record it."""


@dataclass(frozen=True)
class RunResult:
    """How a run ended."""

    t_end_ns: int
    steps: int
    completed: bool           # ran for the whole duration
    stop_reason: str          # "completed", "terminated by ...", "interrupted", "diverged: ...", "fault: ..."
    faulted: bool             # stopped on a fault or divergence (exit status 1)
    wall_s: float
    engine: str = "python"    # which loop ran: "python" or "compiled" (cosim.master.compiled)
    start_s: float = 0.0      # of wall_s: initialising participants and observers, choosing the engine
    stop_s: float = 0.0       # of wall_s: stopping observers (closing the log), terminating participants

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return (self.t_end_ns * 1e-9) / self.wall_s if self.wall_s > 0 else float("inf")


class Execution:
    """Runs a system with observers and manipulators.

    Parameters
    ----------
    system : System
    observers : iterable of Observer
    manipulators : iterable of Manipulator
    progress : callable(t_ns), optional
        Called about every ``progress_every_ns`` of simulated time.
    engine : "auto", "compiled" or "python"
        Which loop runs the exchange (see cosim.master.compiled). "auto" takes
        the compiled one when every participant and observer allows it and the
        kernel builds; "compiled" makes its absence an InputError. After a
        run, ``engine`` says which ran and ``engine_note`` why not compiled.
    inputs : iterable of Input
        Polled between steps (see the module docstring).
    """

    def __init__(self, system: System, observers=(), manipulators=(), progress=None,
                 progress_every_ns: int = 50_000_000, engine: str = "auto", inputs=()):
        if engine not in ENGINES:
            raise InputError(f"engine {engine!r} is not one of {', '.join(ENGINES)}")
        self.engine_request = engine
        self.engine, self.engine_note = "python", ""
        self._interrupted_at = None
        self.system = system
        observers = list(observers)
        # those that may stop the run first, so that no other has seen an exchange the run stops at
        self.observers = ([o for o in observers if getattr(o, "may_stop", False)]
                          + [o for o in observers if not getattr(o, "may_stop", False)])
        self.manipulators = list(manipulators)
        for m in self.manipulators:
            for name in m.targets:
                if name not in system.by_name:
                    raise InputError(f"manipulator targets unknown participant {name!r}; "
                                     f"valid: {sorted(system.by_name)}")
                bind = getattr(m, "bind", None)
                if bind is not None:
                    bind(system.by_name[name])   # resolve port names once, before running
        self.progress = progress
        self.progress_every = max(1, progress_every_ns // system.master_step_ns)
        self.inputs = [(inp, max(1, int(inp.every_ns) // system.master_step_ns)) for inp in inputs]
        self._interrupted = False

    # -- the loop -----------------------------------------------------------------------
    def run(self, duration_ns: int, *, handle_sigint: bool = True) -> RunResult:
        """Run from t = 0 for ``duration_ns``, a whole number of master steps (else InputError)."""
        if duration_ns <= 0:
            raise InputError(f"duration must be positive, got {duration_ns} ns")
        sysm = self.system
        dt = sysm.master_step_ns
        if int(duration_ns) % dt:
            below, above = (int(duration_ns) // dt) * dt, (int(duration_ns) // dt + 1) * dt
            raise InputError(f"duration {duration_ns * 1e-9:.9g} s is not a whole number of master steps of "
                             f"{dt * 1e-9:.9g} s; use {below * 1e-9:.9g} s or {above * 1e-9:.9g} s")
        n_steps = int(duration_ns) // dt
        observers = self.observers
        previous_handler = self._install_sigint() if handle_sigint else None
        wall0 = time.perf_counter()
        self._k, self._t = 0, 0
        self._interrupted_at = None
        self._terminated_by = None
        reason, faulted = "completed", False
        loop = None
        try:
            for p in sysm.participants:
                p.initialize(0)
            for obs in observers:
                obs.start(sysm, 0)
            loop = self._choose_engine()
            self._event(0, "info", f"engine: {self.engine}" + (f" ({self.engine_note})" if self.engine_note else ""))
            wall_started = time.perf_counter()
            try:
                if loop is None:
                    self._loop_python(n_steps)
                else:
                    self._loop_compiled(loop, n_steps)
            except StopRun as stop:
                reason, faulted = stop.reason, True
                self._event(self._t, "error", stop.reason)
            except RunError as exc:
                reason, faulted = f"fault: {exc}", True
                self._event(self._t, "error", str(exc))
            if self._terminated_by is not None and not faulted:
                name, detail = self._terminated_by
                reason = f"terminated by {name} at t = {self._t * 1e-9:.9g} s"
                self._event(self._t, "info", f"{reason} ({detail})")
            elif self._interrupted_at is not None and not faulted:
                reason = "interrupted"
                self._event(self._t, "warning", "interrupted by the user (SIGINT); stopped at a step boundary")
        except BaseException as exc:
            # a bug or an interrupt outside our handler: close files, then re-raise
            self._event(self._t, "error", f"{type(exc).__name__}: {exc}")
            if loop is not None:
                loop.finish()
            self._finish(self._t, f"error: {type(exc).__name__}")
            raise
        finally:
            if previous_handler is not None:
                signal.signal(signal.SIGINT, previous_handler)
        if loop is not None:
            loop.finish()
        t = self._t
        for p in sysm.participants:
            early = getattr(p, "early_returns", 0)
            if early:
                self._event(t, "info", f"{p.name} returned early from {early} step(s); the master completed each "
                                       "one from where it stopped")
        wall_stepped = time.perf_counter()
        self._finish(t, reason)
        if self.progress is not None:
            self.progress(t)
        wall_end = time.perf_counter()
        return RunResult(t_end_ns=t, steps=self._k, completed=reason == "completed", stop_reason=reason,
                         faulted=faulted, wall_s=wall_end - wall0, engine=self.engine,
                         start_s=wall_started - wall0, stop_s=wall_end - wall_stepped)

    def _loop_python(self, n_steps: int) -> None:
        """The loop in Python: one exchange, the observers and the steps per master step."""
        sysm = self.system
        dt = sysm.master_step_ns
        plans = self._plans()
        sampled = [(obs, max(1, int(obs.sample_every_ns or dt) // dt)) for obs in self.observers]
        H = sysm.hyperperiod
        every = self.progress_every
        progress = self.progress
        poll = self._poll if self.inputs else None
        k, t = 0, 0
        while k < n_steps:
            if self._interrupted:
                self._interrupted_at = k
                break
            plan = plans[k % H]
            _exchange(plan, t, take_inputs=True)
            for obs, stride in sampled:
                if k % stride == 0:
                    obs.sample(t, k % H)
            if poll is not None:
                poll(k)
            request = None
            for do_step, step_ns in plan[3]:
                try:
                    do_step(t, step_ns)
                except StopRequest as asked:       # the others finish the step; the first to ask is named
                    request = request or asked
            k += 1
            t += dt
            self._k, self._t = k, t
            if request is not None:
                self._terminated_by = (request.participant, request.detail)
                break
            if progress is not None and k % every == 0:
                progress(t)
        # the final exchange, so the state at the end is observed too (by every observer)
        _exchange(plans[k % H], t, take_inputs=False)
        for obs in self.observers:
            obs.sample(t, k % H)

    def _loop_compiled(self, loop, n_steps: int) -> None:
        """The loop on the compiled engine (cosim.master.compiled): segments of C between Python's turns."""
        sysm = self.system
        dt = sysm.master_step_ns
        H = sysm.hyperperiod
        outputs = sysm.outputs
        blocks = [obs for obs in self.observers if callable(getattr(obs, "sample_block", None))]
        # observers called live: each with its stride, in master steps
        live = []
        for obs in self.observers:
            every = getattr(obs, "live_every_ns", None) if obs in blocks else obs.sample_every_ns
            live.append((obs, max(1, int(every) // dt) if every else 0, obs in blocks))
        # segments end where an observer needs the live system, for the progress callback and the inputs
        strides = ([s for _, s, _ in live if s] + ([self.progress_every] if self.progress is not None else [])
                   + [s for _, s in self.inputs])

        def deliver(k_first, rows):
            """Rows of the exchanges k_first, k_first + 1, ... to every block observer, in their order.

            An observer that stops the run names the exchange; the observers after it get the rows
            before that one (as the Python loop, where it raises before they are called), and the
            system shows that exchange's values.
            """
            if not len(rows):
                return
            ks = np.arange(k_first, k_first + len(rows))
            t, phases = ks * dt, ks % H
            for i, obs in enumerate(blocks):
                try:
                    obs.sample_block(t, phases, rows)
                except StopRun as stop:
                    j = int(np.searchsorted(t, stop.at_ns)) if stop.at_ns is not None else len(rows) - 1
                    j = min(j, len(rows) - 1)
                    for later in blocks[i + 1:]:
                        if j:
                            later.sample_block(t[:j], phases[:j], rows[:j])
                    outputs[:] = rows[j]
                    self._k, self._t = int(ks[j]), int(t[j])
                    raise

        def instant(k, row, seen):
            """The exchange at k to every observer in their order, as the Python loop shows it."""
            t, phase = k * dt, k % H
            for obs, stride, is_block in live:
                if is_block:
                    obs.sample_block(np.array([t]), np.array([phase]), row[None, :])
                if stride and k % stride == 0:
                    (obs.sample_live if is_block else obs.sample)(t, phase)
                    seen.add(id(obs))

        seen: set = set()
        loop.exchange(0)
        if n_steps and not self._interrupted:
            loop.inputs(0)
        instant(0, outputs.copy(), seen)
        k = 0
        if n_steps and not self._interrupted:
            self._poll(k)
        while k < n_steps:
            if self._interrupted:
                self._interrupted_at = k
                break
            end = min(n_steps, k + MAX_SEGMENT)
            for s in strides:
                end = min(end, (k // s + 1) * s)
            done = loop.run(k, end - k)
            if loop.failed():
                # the rows written are complete exchanges; the failure was in the steps at
                # k + done or in the exchange after them (err_k says which). An observer that
                # stops the run in those rows stopped it first.
                deliver(k + 1, loop.rows[:done])
                self._k = int(loop.engine.err_k)
                self._t = self._k * dt
                raise loop.failure()
            deliver(k + 1, loop.rows[:done - 1])
            k += done
            self._k, self._t = k, k * dt
            seen = set()
            if loop.engine.terminated:
                # the exchange after the step that asked is the run's last: no pass 3, no inputs
                self._terminated_by = loop.termination()
                instant(k, outputs.copy(), seen)
                break
            if k < n_steps and not self._interrupted:
                loop.inputs(k)
            instant(k, outputs.copy(), seen)
            if k < n_steps and not self._interrupted:
                self._poll(k)
            if self.progress is not None and k % self.progress_every == 0:
                self.progress(k * dt)
        # the state at the end is exchanged; observers that were not called live at it see it now
        for obs, stride, is_block in live:
            if not is_block and id(obs) not in seen:
                obs.sample(k * dt, k % H)

    def _poll(self, k: int) -> None:
        """The inputs due at master step k (after its exchange and observers, before the steps from k)."""
        t = k * self.system.master_step_ns
        for inp, stride in self.inputs:
            if k % stride == 0:
                inp.poll(t)

    def _choose_engine(self):
        """The CompiledLoop to run, or None for the Python loop; sets ``engine`` and ``engine_note``."""
        self.engine, self.engine_note = "python", ""
        if self.engine_request == "python":
            self.engine_note = "asked for"
            return None
        from cosim.master.compiled import CompiledLoop, unsupported
        from cosim.native import NativeUnavailable, load
        why = unsupported(self.system, self.observers, self.manipulators)
        forms = []
        if why is None:
            try:
                lib = load()
            except NativeUnavailable as exc:
                why = str(exc)
        if why is None:
            for p in self.system.participants:
                form = p.compiled()
                if form is None:
                    why = (getattr(p, "compiled_refusal", None)
                           or f"participant {p.name} has no compiled form in this configuration")
                    break
                forms.append(form)
        if why is not None:
            if self.engine_request == "compiled":
                raise InputError(f"the compiled engine cannot run this system: {why}; use engine 'auto' or 'python'")
            self.engine_note = why
            return None
        self.engine = "compiled"
        return CompiledLoop(lib, self.system, forms)

    # -- helpers ------------------------------------------------------------------------
    def _plans(self):
        """Per phase: bound methods and buffers, so the loop does no lookups."""
        sysm = self.system
        by_target: dict[str, list[Manipulator]] = {}
        for m in self.manipulators:
            for name in m.targets:
                by_target.setdefault(name, []).append(m)
        plans = []
        def getter(s):
            if s.participant.object_out is not None and sysm.objects is not None:
                return _object_getter(s.participant, sysm.objects, s.out_offset)
            return s.participant.get_outputs

        for plain, feeds in sysm.schedule:
            plain_get = [(getter(s), _writable_view(sysm, s)) for s in plain]
            feed_plan = [(self._gatherer(s, by_target.get(s.participant.name, ())), s.participant.set_inputs,
                          getter(s), _writable_view(sysm, s)) for s in feeds]
            # a participant without inputs has nothing to take
            plain_set = [(self._gatherer(s, by_target.get(s.participant.name, ())), s.participant.set_inputs)
                         for s in plain if len(s.participant.inputs)]
            steppers = [(s.participant.do_step, int(s.participant.step_ns)) for s in plain + feeds]
            plans.append((plain_get, feed_plan, plain_set, steppers))
        return plans

    def _gatherer(self, slot, manipulators):
        """A function t -> the slot's input buffer filled from the output buffer."""
        gather = self._copier(slot)
        if len(slot.in_convert):
            gather = _converter(gather, slot, self.system.outputs)
        if slot.in_objects:
            gather = _object_gatherer(gather, slot, self.system.objects)
        name = slot.participant.name
        if not manipulators:
            return gather

        def manipulated(t, gather=gather, manipulators=tuple(manipulators), name=name):
            buf = gather(t)
            for m in manipulators:
                m.apply(t, name, buf)
            return buf
        return manipulated

    def _copier(self, slot):
        """A function t -> the slot's input buffer, its inputs connected by copies filled in."""
        outputs = self.system.outputs
        buf, index, mask = slot.in_buffer, slot.in_index, slot.in_mask
        # the ndarray method: np.take(a, ...) adds a dispatch layer that costs more than the copy
        if mask.all():
            def gather(t, take=outputs.take, index=index, buf=buf):
                take(index, out=buf)
                return buf
        else:
            scratch = np.empty(len(index))

            def gather(t, take=outputs.take, index=index, buf=buf, mask=mask, scratch=scratch):
                take(index, out=scratch)
                buf[mask] = scratch
                return buf
        return gather

    def _install_sigint(self):
        if threading.current_thread() is not threading.main_thread():
            return None

        def handler(signum, frame):
            self._interrupted = True
        return signal.signal(signal.SIGINT, handler)

    def _event(self, t_ns: int, level: str, message: str) -> None:
        for obs in self.observers:
            try:
                obs.event(t_ns, level, message)
            except Exception:  # an observer failing must not hide the original problem
                pass

    def _finish(self, t_ns: int, reason: str) -> None:
        errors = []
        for obs in self.observers:
            try:
                obs.stop(t_ns, reason)
            except Exception as exc:
                errors.append(exc)
        for p in self.system.participants:
            try:
                p.terminate()
            except Exception as exc:
                errors.append(exc)
        if errors:
            raise errors[0]


def _converter(gather, slot, outputs):
    """``gather`` followed by the slot's converted connections (cosim.master.types.convert)."""
    buf = slot.in_buffer
    # one-slot views made once: the conversion reads and writes them in place
    items = [(buf[dst:dst + 1], outputs[src:src + 1], int(code), str(c))
             for (dst, src, code), c in zip(slot.in_convert.tolist(), slot.convert_connections)]
    convert = T.convert

    def converted(t):
        gather(t)
        for into, source, code, where in items:
            try:
                convert(source, code, into)
            except T.ConversionError as exc:
                raise T.ConversionError(f"connection {where}: {exc} at t = {t * 1e-9:.6f} s") from None
        return buf
    return converted


def _object_gatherer(gather, slot, objects):
    """``gather`` followed by the slot's String and Binary connections, into ``object_in``."""
    pairs = list(slot.in_objects)
    target = slot.participant.object_in

    def with_objects(t):
        buf = gather(t)
        for dst, src in pairs:
            target[dst] = objects[src]
        return buf
    return with_objects


def _object_getter(participant, objects, offset: int):
    """get_outputs followed by the copy of the participant's String and Binary outputs into ``objects``
    (the other slots of ``objects`` stay None)."""
    get, source = participant.get_outputs, participant.object_out
    # the runs of consecutive object outputs (an FMU groups them by type: one run)
    runs = []
    for j, port in enumerate(participant.outputs):
        if port.type in T.OBJECTS:
            if runs and runs[-1][1] == j:
                runs[-1][1] = j + 1
            else:
                runs.append([j, j + 1])
    runs = [(offset + a, offset + b, a, b) for a, b in runs]

    def get_with_objects(view):
        get(view)
        for first, end, a, b in runs:
            objects[first:end] = source[a:b]
    return get_with_objects


def _exchange(plan, t: int, take_inputs: bool) -> None:
    """Passes 1-3 of the exchange at t (cosim.master.system): outputs, feedthrough, inputs."""
    plain_get, feeds, plain_set, _ = plan
    for get, view in plain_get:
        get(view)
    for gather, setter, get, view in feeds:
        setter(gather(t))
        get(view)
    if take_inputs:
        for gather, setter in plain_set:
            setter(gather(t))


def _writable_view(sysm: System, slot) -> np.ndarray:
    return sysm.outputs[slot.out_offset:slot.out_offset + slot.n_out]

"""The fixed-step algorithm: step a System on integer-nanosecond time.

The exchange at each master time follows cosim.master.system (Gauss-Seidel
ordered by feedthrough). Around it:

* observers (the recorder, monitors) are called after the exchange at each
  master time with the time and phase; they only read the output buffers. A
  monitor may end the run with :class:`StopRun` (e.g. on divergence); it does
  not alter any value.
* manipulators (measurement faults, fault injection) are the only code that
  alters a value between participants: after a participant's inputs are
  gathered and before they are set, each manipulator targeting it may change
  its input buffer.
* Ctrl-C (SIGINT) sets a flag that the loop reads at each step boundary, so an
  interrupted run stops between steps, the final values are exchanged, and
  observers close their files normally.
* A participant that fails (any RunError: FMU error status, plant instability)
  ends the run: observers get the error as an event and are stopped, every
  participant is terminated, and the result says why.
"""
from __future__ import annotations

import signal
import threading
import time
from dataclasses import dataclass

import numpy as np

from cosim.errors import InputError, RunError
from cosim.master.system import System


class StopRun(Exception):
    """Raised by an observer to end the run cleanly at the current step."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class Observer:
    """Reads the system as it runs. Every method is optional.

    ``sample_every_ns`` (optional attribute, set before ``start``): call ``sample``
    only every that much simulated time instead of at every master step.
    """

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


@dataclass(frozen=True)
class RunResult:
    """How a run ended."""

    t_end_ns: int
    steps: int
    completed: bool           # ran for the whole duration
    stop_reason: str          # "completed", "interrupted", "diverged: ...", "fault: ..."
    faulted: bool             # stopped on a fault or divergence (exit status 1)
    wall_s: float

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
    """

    def __init__(self, system: System, observers=(), manipulators=(), progress=None,
                 progress_every_ns: int = 50_000_000):
        self.system = system
        self.observers = list(observers)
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
        self._interrupted = False

    # -- the loop -----------------------------------------------------------------------
    def run(self, duration_ns: int, *, handle_sigint: bool = True) -> RunResult:
        """Run from t = 0 for ``duration_ns`` (rounded down to whole master steps)."""
        if duration_ns <= 0:
            raise InputError(f"duration must be positive, got {duration_ns} ns")
        sysm = self.system
        dt = sysm.master_step_ns
        n_steps = int(duration_ns) // dt
        plans = self._plans()
        observers = self.observers
        previous_handler = self._install_sigint() if handle_sigint else None
        wall0 = time.perf_counter()
        k, t = 0, 0
        reason, faulted = "completed", False
        try:
            for p in sysm.participants:
                p.initialize(0)
            for obs in observers:
                obs.start(sysm, 0)
            sampled = [(obs, max(1, int(obs.sample_every_ns or dt) // dt)) for obs in observers]
            try:
                H = sysm.hyperperiod
                every = self.progress_every
                progress = self.progress
                while k < n_steps:
                    if self._interrupted:
                        reason = "interrupted"
                        break
                    plan = plans[k % H]
                    _exchange(plan, t, take_inputs=True)
                    for obs, stride in sampled:
                        if k % stride == 0:
                            obs.sample(t, k % H)
                    for do_step, step_ns in plan[3]:
                        do_step(t, step_ns)
                    k += 1
                    t += dt
                    if progress is not None and k % every == 0:
                        progress(t)
                # the final exchange, so the state at the end is observed too (by every observer)
                _exchange(plans[k % H], t, take_inputs=False)
                for obs in observers:
                    obs.sample(t, k % H)
            except StopRun as stop:
                reason, faulted = stop.reason, True
                self._event(t, "error", stop.reason)
            except RunError as exc:
                reason, faulted = f"fault: {exc}", True
                self._event(t, "error", str(exc))
            if reason == "interrupted":
                self._event(t, "warning", "interrupted by the user (SIGINT); stopped at a step boundary")
        except BaseException as exc:
            # a bug or an interrupt outside our handler: close files, then re-raise
            self._event(t, "error", f"{type(exc).__name__}: {exc}")
            self._finish(t, f"error: {type(exc).__name__}")
            raise
        finally:
            if previous_handler is not None:
                signal.signal(signal.SIGINT, previous_handler)
        self._finish(t, reason)
        if progress is not None:
            progress(t)
        return RunResult(t_end_ns=t, steps=k, completed=reason == "completed", stop_reason=reason,
                         faulted=faulted, wall_s=time.perf_counter() - wall0)

    # -- helpers ------------------------------------------------------------------------
    def _plans(self):
        """Per phase: bound methods and buffers, so the loop does no lookups."""
        sysm = self.system
        by_target: dict[str, list[Manipulator]] = {}
        for m in self.manipulators:
            for name in m.targets:
                by_target.setdefault(name, []).append(m)
        plans = []
        for plain, feeds in sysm.schedule:
            plain_get = [(s.participant.get_outputs, _writable_view(sysm, s)) for s in plain]
            feed_plan = [(self._gatherer(s, by_target.get(s.participant.name, ())), s.participant.set_inputs,
                          s.participant.get_outputs, _writable_view(sysm, s)) for s in feeds]
            # a participant without inputs has nothing to take
            plain_set = [(self._gatherer(s, by_target.get(s.participant.name, ())), s.participant.set_inputs)
                         for s in plain if len(s.participant.inputs)]
            steppers = [(s.participant.do_step, int(s.participant.step_ns)) for s in plain + feeds]
            plans.append((plain_get, feed_plan, plain_set, steppers))
        return plans

    def _gatherer(self, slot, manipulators):
        """A function t -> the slot's input buffer filled from the output buffer."""
        outputs = self.system.outputs
        buf, index, mask = slot.in_buffer, slot.in_index, slot.in_mask
        name = slot.participant.name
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
        if not manipulators:
            return gather

        def manipulated(t, gather=gather, manipulators=tuple(manipulators), name=name):
            buf = gather(t)
            for m in manipulators:
                m.apply(t, name, buf)
            return buf
        return manipulated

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

"""Client input to a live run: a new goal for the reference, a tunable parameter.

What a viewer sends reaches the simulating process through the live session's
inbox (cosim.live.server). :class:`ClientInput` takes it in between steps, as
an input of the execution (cosim.master.execution: polled every ``every_ns``
of simulated time, after the exchange at that time and its observers, before
the steps; on both engines). It is not an observer: it changes what the run
does, and records each change in the log.

Goals. A client publishes on ``/goal`` (cosim.live.server.GOAL_TOPIC) a JSON
message ``{"position_m": [x, y, z]}``: the platform position in metres, base
frame. A goal taken in at time t replaces the reference from its next sample
after t: from then on the reference is a step to the goal (it replaces a
trajectory's remaining rows too), its rows computed as the scenario's are
(cosim.simulation.reference_row). The log shows it twice: an info event
"goal (x, y, z) m from client N: the reference steps to it at t = ..." and the
/reference rows, whose P_d is the goal from that sample on. A goal that cannot
be taken (not three finite numbers, out of the robot's reach, outside the
run's limits) is refused with a warning event saying why; the run goes on.

Parameters. The client-settable parameters are the FMUs' tunable Float64
parameters the run offers (for a scenario, ``controller.lambda``). A value
taken in at t is set in the FMU between the steps; the controller uses it from
its next sample after t. An info event records it; a refused value (not a
number, not what the parameter allows) gets a warning event. Either way the
value in force is sent back to the clients.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from cosim.errors import CosimError
from cosim.master.sources import TableSource
from cosim.live.server import GOAL_EXAMPLE, GOAL_TOPIC


class SteerableTable(TableSource):
    """A table source whose future can be replaced between steps (:meth:`steer`).

    Same outputs as a TableSource of the same rows until it is steered, on both engines
    (the compiled engine reads the same arrays: steering rewrites them in place between
    segments, when the kernel does not run).
    """

    def __init__(self, name: str, outputs, times_ns, values, step_ns: int):
        super().__init__(name, outputs, times_ns, values, step_ns)
        m, n = self.values.shape
        # room for [the row in force, the new row]: steering never needs more
        self._times = np.zeros(max(m, 2), dtype=np.int64)
        self._values = np.zeros((max(m, 2), n))
        self._times[:m], self._values[:m] = self.times_ns, self.values
        self.times_ns, self.values = self._times[:m], self._values[:m]
        self._st = None          # the kernel's table while the compiled engine runs it

    def compiled(self):
        form = super().compiled()
        table, finish = form.state, form.finish

        def start():
            self._st = table

        def done():
            finish()
            self._st = None
        form.start, form.finish = start, done
        return form

    def steer(self, t_from_ns: int, row) -> None:
        """From ``t_from_ns`` on, output ``row`` (n_outputs,); before it, what the table held.

        Call it between steps, at a time t < ``t_from_ns`` whose exchange is done.
        """
        st = self._st
        current = int(st.row) if st is not None else self._row
        t_row, v_row = int(self._times[current]), self._values[current].copy()
        if not t_row < t_from_ns:
            raise ValueError(f"steer from {t_from_ns} ns: the row in force began at {t_row} ns")
        self._times[0], self._values[0] = t_row, v_row
        self._times[1], self._values[1] = int(t_from_ns), np.asarray(row, dtype=float)
        self.times_ns, self.values = self._times[:2], self._values[:2]
        if st is not None:
            st.row, st.n_rows = 0, 2
        else:
            self._row = 0


@dataclass(frozen=True)
class Tunable:
    """A client-settable parameter: ``participant``'s FMU parameter ``port``.

    ``check(value) -> str | None``: why a value is not allowed (None: allowed), before the FMU sees it.
    """

    participant: object
    port: str
    initial: float
    unit: str = ""
    check: Callable[[float], str | None] | None = None


class ClientInput:
    """Takes what clients sent into the run (an input of cosim.master.execution.Execution).

    Parameters
    ----------
    session : cosim.live.session.LiveSession (its inbox and outbox)
    recorder : the run's Recorder (events)
    every_ns : int
        Simulated time between polls.
    reference : SteerableTable, optional
        The reference a goal replaces (None: goals are refused, the run has no reference).
    period_ns : int
        The reference's sample period: a goal applies from the next multiple of it.
    goal_row : callable(P (3,)) -> row (n_outputs,)
        The reference row of a goal; raises InputError for a goal out of reach.
    bounds : list of (axis 0..2, low, high, what)
        Where the goal must lie (the run's limits on the platform position), m.
    tunables : dict name -> Tunable
    """

    def __init__(self, session, recorder, *, every_ns: int, reference=None, period_ns: int = 1,
                 goal_row=None, bounds=(), tunables=None):
        self.session = session
        self.recorder = recorder
        self.every_ns = int(every_ns)
        self.reference = reference
        self.period_ns = int(period_ns)
        self.goal_row = goal_row
        self.bounds = list(bounds)
        self.tunables = dict(tunables or {})
        self._values = {name: float(t.initial) for name, t in self.tunables.items()}
        #: what was taken in, in order: (t_ns, kind, name, value) with kind "goal" or "parameter"
        self.applied: list = []

    def poll(self, t_ns: int) -> None:
        items = self.session.receive()
        if not items:
            return
        goals = []
        for item in items:
            if item[0] == "message":
                _, topic, client, payload = item
                goal = self._goal(t_ns, topic, client, payload)
                if goal is not None:
                    goals.append((client, *goal))
            elif item[0] == "parameter":
                _, name, client, value = item
                self._parameter(t_ns, name, client, value)
        if goals:
            # goals taken in at the same time: the last one wins, the others never act
            for client, P, _ in goals[:-1]:
                self._event(t_ns, "warning", f"goal {_position(P)} m from client {client} superseded by a later goal "
                                             "taken in at the same time; it never acted")
            self._steer(t_ns, *goals[-1])

    # -- goals ----------------------------------------------------------------------------
    def _goal(self, t_ns: int, topic: str, client: int, payload: bytes):
        """(goal position (3,) m, its reference row) from a client message, or None after a refusal event."""
        if topic != GOAL_TOPIC:
            return self._refuse(t_ns, "message", topic, client,
                                f"topic {topic} is not one this run takes; publish goals on {GOAL_TOPIC} as {GOAL_EXAMPLE}")
        why = None
        try:
            message = json.loads(bytes(payload).decode("utf-8"))
            P = message["position_m"] if isinstance(message, dict) else None
            if not (isinstance(P, list) and len(P) == 3 and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in P)):
                why = "position_m must be three finite numbers (m)"
        except (ValueError, UnicodeDecodeError):
            why = "not JSON"
        except KeyError:
            why = "no position_m"
        if why is not None:
            text = bytes(payload)[:80].decode("utf-8", "replace")
            return self._refuse(t_ns, "goal", text, client, f"{why}; publish {GOAL_EXAMPLE} (x, y, z in m, base frame)")
        P = np.array([float(v) for v in P])
        if self.reference is None or self.goal_row is None:
            return self._refuse(t_ns, "goal", _position(P) + " m", client, "this run has no reference to steer")
        for axis, low, high, what in self.bounds:
            if not low <= P[axis] <= high:
                return self._refuse(t_ns, "goal", _position(P) + " m", client,
                                    f"{'xyz'[axis]} = {P[axis]:.6f} m is outside the run's limits [{low:g}, {high:g}] m "
                                    f"({what})")
        try:
            row = self.goal_row(P)
        except CosimError as exc:
            return self._refuse(t_ns, "goal", _position(P) + " m", client, f"out of reach: {exc}")
        return P, row

    def _steer(self, t_ns: int, client: int, P, row) -> None:
        t_from = (t_ns // self.period_ns + 1) * self.period_ns
        self.reference.steer(t_from, row)
        self.applied.append((t_ns, "goal", GOAL_TOPIC, P.tolist(), t_from))
        self._event(t_ns, "info", f"goal {_position(P)} m from client {client}: the reference steps to it at "
                                  f"t = {t_from * 1e-9:.6f} s ({t_from} ns)")

    # -- parameters -------------------------------------------------------------------------
    def _parameter(self, t_ns: int, name: str, client: int, value) -> None:
        tunable = self.tunables.get(name)
        if tunable is None:
            valid = ", ".join(sorted(self.tunables)) or "none"
            self._refuse(t_ns, "parameter", name, client, f"not a parameter clients may set (they may set: {valid})")
            return
        why = None
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            why = f"{value!r} is not a finite number"
        elif tunable.check is not None:
            why = tunable.check(float(value))
        if why is None:
            try:
                tunable.participant.tune(tunable.port, float(value))
            except CosimError as exc:
                why = str(exc)
        if why is not None:
            self._refuse(t_ns, "parameter", f"{name} = {value!r}", client, why)
        else:
            unit = f" {tunable.unit}" if tunable.unit else ""
            self._values[name] = float(value)
            self.applied.append((t_ns, "parameter", name, float(value), None))
            self._event(t_ns, "info", f"{name} = {float(value):g}{unit} from client {client}: set in the FMU at "
                                      f"t = {t_ns * 1e-9:.6f} s ({t_ns} ns), for its steps from there on")
        self.session.answer(name, self._values[name])

    # -- the log ----------------------------------------------------------------------------
    def _refuse(self, t_ns: int, kind: str, what: str, client: int, why: str):
        self._event(t_ns, "warning", f"{kind} {what} from client {client} refused: {why}; the run goes on")
        return None

    def _event(self, t_ns: int, level: str, message: str) -> None:
        self.recorder.event(t_ns, level, message)


def _position(P) -> str:
    return "(" + ", ".join(f"{float(v):.6f}" for v in P) + ")"

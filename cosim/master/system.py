"""A system: participants, connections between their ports, and a time base.

Everything that can be checked before running is checked here, once:

* participant names are unique; every connection names an existing output
  and input (an error lists the valid names); an input has at most one source;
* every participant's step is a positive integer multiple of the master step
  (the greatest common divisor of the steps unless given), in nanoseconds;
* feedthrough participants (outputs depend on inputs at the same instant) are
  ordered after their sources; a cycle of them is an algebraic loop and an
  error.

Coupling (what a participant sees at a communication point t): at every
master time t, among the participants whose step divides t,

1. participants without feedthrough report their outputs at t (fixed by
   their previous step, independent of inputs at t);
2. feedthrough participants, sources first, take their inputs at t and then
   report their outputs at t;
3. participants without feedthrough take their inputs at t;
4. observers read the output buffers (values at t);
5. every communicating participant steps from t to t + its step.

So every participant sees, at each of its communication points, each source's
value at that same instant; a source that does not communicate at t delivers
the value it last reported (zero-order hold on the slower rate). This is a
Gauss-Seidel exchange ordered by direct feedthrough: a sampled controller
with zero latency commands the plant over [t_k, t_k+1) with the result of the
sample taken at t_k, as a real sampled loop does.

``algorithm="jacobi"`` treats every participant as one without feedthrough:
all outputs are read first (pass 1), then all inputs set (pass 3), as masters
that transfer values after stepping every participant do (libcosim's
fixed-step algorithm): a feedthrough participant's output then reaches its
target one communication step later. It is there to compare with such
masters, not for the study (docs/cosimulation.md).

Values live in one buffer of 8-byte slots holding every output of every
participant (cosim.master.types: a float64 array whose integer slots are int64
bits); each participant's inputs are gathered from it with a precomputed index
array into a preallocated buffer. Unconnected inputs keep the participant's
initial input values.

Types are checked here too: a connection joins ports of one type (it copies
the slot), or names a conversion to the input's type (``"a.n -> b.x as
Float64"``, cosim.master.types.conversion), or is a WiringError naming both
ends and their types. String and Binary values travel beside the buffer, in
``objects`` (the Python engine carries them).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cosim.errors import WiringError
from cosim.master import types as T
from cosim.master.participant import Participant, _summarise

#: how values cross at a communication point (see the module docstring)
ALGORITHMS = ("gauss-seidel", "jacobi")


@dataclass(frozen=True)
class Connection:
    """Output ``source.output`` feeds input ``target.input`` (names as in the ports), converted to
    the type ``convert`` names when it is not None (cosim.master.types.conversion)."""

    source: str
    output: str
    target: str
    input: str
    convert: str | None = None

    @classmethod
    def parse(cls, text: str) -> "Connection":
        """``"plant.q[1] -> controller.q[1]"``, or ``"a.n -> b.x as Float64"`` for a conversion."""
        body, convert = text, None
        head, sep, tail = text.rpartition(" as ")
        if sep and "->" in head and tail.strip() and " " not in tail.strip():
            body, convert = head, tail.strip()
        try:
            left, right = (part.strip() for part in body.split("->"))
            source, output = left.split(".", 1)
            target, inp = right.split(".", 1)
        except ValueError:
            raise WiringError(f"connection {text!r} is not of the form 'source.output -> target.input' "
                              "(optionally followed by 'as TYPE')") from None
        if convert is not None:
            T.canonical(convert)       # an unknown type name is refused here
        return cls(source.strip(), output.strip(), target.strip(), inp.strip(), convert)

    def __str__(self) -> str:
        return f"{self.source}.{self.output} -> {self.target}.{self.input}" + (
            f" as {self.convert}" if self.convert else "")


def connect_matching(source: Participant, target: Participant, names=None, *, rename=None) -> list[Connection]:
    """Connections for every input of ``target`` that ``source`` outputs under the same name.

    ``names`` restricts to those input names; ``rename`` maps an input name to
    a different output name of the source.
    """
    rename = rename or {}
    outputs = {p.name for p in source.outputs}
    out = []
    for port in target.inputs:
        if names is not None and port.name not in names:
            continue
        src = rename.get(port.name, port.name)
        if src in outputs:
            out.append(Connection(source.name, src, target.name, port.name))
    return out


@dataclass
class _Slot:
    """What the master keeps per participant."""

    participant: Participant
    out_offset: int
    n_out: int
    in_index: np.ndarray          # into the global output buffer, for inputs connected by copies
    in_mask: np.ndarray           # which inputs are connected by copies
    in_buffer: np.ndarray
    stride: int                   # step in master steps
    sources: set = field(default_factory=set)
    #: (input, output slot, conversion code) of converted connections, and the connections
    in_convert: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    convert_connections: list = field(default_factory=list)
    #: (input, output slot) of String and Binary connections
    in_objects: list = field(default_factory=list)


class System:
    """Participants and connections, validated and resolved.

    Parameters
    ----------
    participants : sequence of Participant
    connections : iterable of Connection or str
    master_step_ns : int, optional
        The master's step; default the gcd of the participants' steps.
    algorithm : "gauss-seidel" (default) or "jacobi", see the module docstring
    """

    def __init__(self, participants, connections=(), master_step_ns: int | None = None,
                 algorithm: str = "gauss-seidel"):
        if algorithm not in ALGORITHMS:
            raise WiringError(f"algorithm {algorithm!r} is not one of {', '.join(ALGORITHMS)}")
        self.algorithm = algorithm
        participants = list(participants)
        if not participants:
            raise WiringError("a system needs at least one participant")
        names = [p.name for p in participants]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise WiringError(f"participant names must be unique; repeated: {dupes}")
        self.participants = participants
        self.by_name = {p.name: p for p in participants}
        self.connections = [c if isinstance(c, Connection) else Connection.parse(c) for c in connections]

        steps = []
        for p in participants:
            step = getattr(p, "step_ns", None)
            if not isinstance(step, (int, np.integer)) or step <= 0:
                raise WiringError(f"participant {p.name}: step_ns must be a positive integer of nanoseconds, "
                                  f"got {step!r}")
            steps.append(int(step))
        self.master_step_ns = int(master_step_ns) if master_step_ns is not None else math.gcd(*steps)
        if self.master_step_ns <= 0:
            raise WiringError(f"master step must be a positive number of ns, got {master_step_ns!r}")
        for p, step in zip(participants, steps):
            if step % self.master_step_ns:
                raise WiringError(f"participant {p.name}: step {step} ns is not an integer multiple of the master "
                                  f"step {self.master_step_ns} ns")

        # one output buffer for everyone
        offsets, total = {}, 0
        for p in participants:
            offsets[p.name] = total
            total += len(p.outputs)
        self.outputs = np.zeros(total)
        #: the type of every slot of ``outputs`` (cosim.master.types)
        self.output_types = [port.type for p in participants for port in p.outputs]
        kinds = [T.slot_kind(t) for t in self.output_types]
        #: the slots holding floats (the others are not checked for NaN, their bits are integers)
        self.float_slots = np.array([j for j, k in enumerate(kinds) if k == "f"], dtype=np.intp)
        #: String and Binary outputs, by slot (None when no participant has such ports)
        self.objects = [None] * total if "o" in kinds else None
        self.slots: dict[str, _Slot] = {}
        for p in participants:
            self.slots[p.name] = _Slot(
                participant=p, out_offset=offsets[p.name], n_out=len(p.outputs),
                in_index=np.zeros(0, dtype=np.intp), in_mask=np.zeros(len(p.inputs), dtype=bool),
                in_buffer=np.array(_initial_inputs(p), dtype=float),
                stride=int(p.step_ns) // self.master_step_ns)

        wired: dict[tuple[str, str], Connection] = {}
        index_lists = {p.name: np.full(len(p.inputs), -1, dtype=np.intp) for p in participants}
        converted: dict[str, list] = {p.name: [] for p in participants}
        for c in self.connections:
            src = self._participant(c.source, c)
            dst = self._participant(c.target, c)
            out_i = src.port_index(c.output, output=True)
            in_i = dst.port_index(c.input, output=False)
            key = (c.target, c.input)
            if key in wired:
                raise WiringError(f"input {c.target}.{c.input} has two sources: {wired[key]} and {c}")
            wired[key] = c
            source_type, target_type = src.outputs[out_i].type, dst.inputs[in_i].type
            code = T.conversion(source_type, target_type, c.convert,
                                f"connection {c} ({source_type} -> {target_type})")
            if code >= 0:
                converted[c.target].append((in_i, offsets[c.source] + out_i, code, c))
            elif T.slot_kind(target_type) == "o":
                self.slots[c.target].in_objects.append((in_i, offsets[c.source] + out_i))
            else:
                index_lists[c.target][in_i] = offsets[c.source] + out_i
            self.slots[c.target].sources.add(c.source)
        for name, items in converted.items():
            if items:
                self.slots[name].in_convert = np.array([item[:3] for item in items], dtype=np.int64)
                self.slots[name].convert_connections = [item[3] for item in items]
        for name, idx in index_lists.items():
            slot = self.slots[name]
            slot.in_mask = idx >= 0
            slot.in_index = idx[slot.in_mask]

        jacobi = algorithm == "jacobi"
        self.order = [p.name for p in participants] if jacobi else self._feedthrough_order()
        self.hyperperiod = math.lcm(*(s.stride for s in self.slots.values()))
        # per phase of the hyperperiod: (non-feedthrough slots, feedthrough slots in order)
        self.schedule = []
        for phase in range(self.hyperperiod):
            active = [self.slots[n] for n in self.order if phase % self.slots[n].stride == 0]
            self.schedule.append(([s for s in active if jacobi or not s.participant.feedthrough],
                                  [s for s in active if not jacobi and s.participant.feedthrough]))

    def _participant(self, name: str, connection: Connection) -> Participant:
        if name not in self.by_name:
            raise WiringError(f"connection {connection}: no participant {name!r}; "
                              f"valid: {_summarise(sorted(self.by_name))}")
        return self.by_name[name]

    def _feedthrough_order(self) -> list[str]:
        """Participants in an order where every feedthrough one follows its feedthrough sources.

        Sources without feedthrough report before any input is taken (pass 1 of
        the exchange), so only feedthrough-to-feedthrough edges constrain it.
        """
        feeds = {p.name for p in self.participants if p.feedthrough}
        pending = [p.name for p in self.participants]
        done: list[str] = []
        while pending:
            for name in pending:
                blockers = (self.slots[name].sources & feeds) - set(done) - {name} if name in feeds else set()
                if not blockers:
                    done.append(name)
                    pending.remove(name)
                    break
            else:
                raise WiringError("algebraic loop: feedthrough participants feed each other: "
                                  + ", ".join(sorted(pending)))
        for name in feeds:
            if name in self.slots[name].sources:
                raise WiringError(f"algebraic loop: feedthrough participant {name} feeds itself")
        return done

    def output_view(self, name: str) -> np.ndarray:
        """Read-only view of one participant's outputs in the shared buffer."""
        slot = self.slots[name]
        view = self.outputs[slot.out_offset:slot.out_offset + slot.n_out]
        view.flags.writeable = False
        return view

    def signal(self, name: str, output: str) -> int:
        """Position of ``name.output`` in the shared output buffer."""
        p = self.by_name.get(name)
        if p is None:
            raise WiringError(f"no participant {name!r}; valid: {_summarise(sorted(self.by_name))}")
        return self.slots[name].out_offset + p.port_index(output, output=True)


def _initial_inputs(p: Participant):
    initial = getattr(p, "initial_inputs", None)
    values = initial() if callable(initial) else np.zeros(len(p.inputs))
    values = np.asarray(values, dtype=float)
    if values.shape != (len(p.inputs),):
        raise WiringError(f"participant {p.name}: initial_inputs() has shape {values.shape}, "
                          f"expected ({len(p.inputs)},)")
    return values

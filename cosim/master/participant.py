"""What the master needs of a participant, and nothing of what it models.

A participant has named, typed, unit-carrying input and output ports, a
communication step (integer nanoseconds), and four calls the master makes in
a fixed pattern (see cosim.master.system for the coupling):

    set_inputs(values)      values: (n_inputs,) slots, in port order
    get_outputs(out)        fills out: (n_outputs,) slots, in port order
    do_step(t_ns, dt_ns)    advances from t_ns to t_ns + dt_ns
    terminate()

Slots are 8 bytes, one per port, in a float64 array: a Float64 or Float32
port's slot is its value; an integer, Boolean or Enumeration port's slot holds
an int64 (read it through ``values.view(np.int64)``); cosim.master.types says
how each type is held. String and Binary ports (``object_ports``) travel as
Python objects in ``object_in`` / ``object_out`` (lists as long as the inputs
and outputs), on the Python engine.

A participant that asks to end the simulation (an FMU's terminate request)
raises :class:`StopRequest` from ``do_step``: the run ends normally after that
step, with the final exchange observed.

``feedthrough`` says whether outputs read at a communication point may depend
on inputs set at that same point (an FMU's direct feedthrough, a measurement
model); the master orders the exchange so such participants see their inputs
before their outputs are read, and rejects algebraic loops.

Buffers passed to set_inputs/get_outputs are owned by the master and reused
every step: participants copy what they keep and never hold a reference.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from cosim.errors import WiringError


class StopRequest(Exception):
    """Raised by ``do_step`` when the participant asks to end the simulation (not an error)."""

    def __init__(self, participant: str, t_ns: int, detail: str = ""):
        super().__init__(f"{participant} asked to end the simulation at t = {t_ns * 1e-9:.6f} s"
                         + (f" ({detail})" if detail else ""))
        self.participant, self.t_ns, self.detail = participant, int(t_ns), detail


@dataclass(frozen=True)
class Port:
    """A scalar signal: ``name`` as in an FMU ("q[1]", "u[2,3]"), SI ``unit``, FMI 3 ``type``.

    An element of an FMI 3 array variable keeps the variable's name in ``variable`` and its
    shape in ``shape`` (row-major elements, ``name`` "x[2,1]"); a scalar has ``shape`` ().
    """

    name: str
    unit: str = ""
    description: str = ""
    type: str = "Float64"
    variable: str = ""
    shape: tuple[int, ...] = ()

    @property
    def field(self) -> str:
        """The name as an identifier for log schemas: "u[2,3]" -> "u_2_3"."""
        out = self.name.replace("[", "_").replace("]", "").replace(",", "_").replace(".", "_")
        return out.strip("_") or "value"


def ports(prefix: str, unit: str, count: int | tuple[int, ...], description: str = "") -> tuple[Port, ...]:
    """Indexed ports, 1-based: ports("q", "rad", 4) -> q[1]..q[4]; (4, 3) -> u[1,1]..u[4,3]."""
    shape = (count,) if isinstance(count, int) else count
    out = []
    for flat in range(math.prod(shape)):
        index = np.unravel_index(flat, shape)
        out.append(Port(f"{prefix}[{','.join(str(i + 1) for i in index)}]", unit, description))
    return tuple(out)


class Participant(ABC):
    """Base class of everything the master steps."""

    #: unique name in a system ("plant", "controller", ...)
    name: str
    inputs: tuple[Port, ...] = ()
    outputs: tuple[Port, ...] = ()
    #: communication step in ns; the system checks it is a multiple of the master step
    step_ns: int
    feedthrough: bool = False
    #: String and Binary values (see the module docstring); None when the participant has none
    object_in: list | None = None
    object_out: list | None = None

    def initialize(self, start_ns: int) -> None:
        """Called once before the first exchange, at the start time."""

    @abstractmethod
    def set_inputs(self, values: np.ndarray) -> None:
        """Take the inputs for the current communication point."""

    @abstractmethod
    def get_outputs(self, out: np.ndarray) -> None:
        """Write the outputs at the current communication point into ``out``."""

    @abstractmethod
    def do_step(self, t_ns: int, dt_ns: int) -> None:
        """Advance from ``t_ns`` by ``dt_ns`` (its own step)."""

    def terminate(self) -> None:
        """Release resources; called once, also after a failure."""

    def describe(self) -> dict:
        """Parameters and provenance worth recording in a log's metadata (str -> str)."""
        return {}

    # helpers shared by implementations ---------------------------------------------------
    def port_index(self, name: str, *, output: bool = True) -> int:
        """Position of a port by name; an unknown name lists the valid ones."""
        group = self.outputs if output else self.inputs
        for i, port in enumerate(group):
            if port.name == name:
                return i
        kind = "output" if output else "input"
        raise WiringError(f"{self.name} has no {kind} {name!r}; valid: {_summarise([p.name for p in group])}")


def _summarise(names: list[str], limit: int = 40) -> str:
    if len(names) <= limit:
        return ", ".join(names)
    return ", ".join(names[:limit]) + f", ... ({len(names)} in all)"

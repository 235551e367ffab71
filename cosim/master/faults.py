"""Fault injection: alter one input of one participant from a given time.

With the measurement model, this is the only place where values change
between participants. Faults are for testing how the system (FMUs above all)
and the tools around it behave when a signal goes bad: a NaN reaching the
controller FMU must give an FMI error, a recorded fault event, and a valid log.
"""
from __future__ import annotations

import math

import numpy as np

from cosim.errors import InputError
from cosim.master.execution import Manipulator


class InputFault(Manipulator):
    """From ``at_ns`` on, replace (or offset) ``target.input`` with ``value``.

    Parameters
    ----------
    target, input : str
        Participant and input port names.
    at_ns : int
        Time of the fault (ns).
    value : float
        The bad value (default NaN).
    mode : "set" or "add"
    """

    def __init__(self, target: str, input: str, at_ns: int, value: float = math.nan, mode: str = "set"):
        if mode not in ("set", "add"):
            raise InputError(f"fault mode {mode!r} is not 'set' or 'add'")
        self.targets = (target,)
        self.input = input
        self.at_ns = int(at_ns)
        self.value = float(value)
        self.mode = mode
        self._index = None

    def bind(self, participant) -> None:
        self._index = participant.port_index(self.input, output=False)

    def apply(self, t_ns: int, target: str, inputs: np.ndarray) -> None:
        if t_ns < self.at_ns:
            return
        if self.mode == "set":
            inputs[self._index] = self.value
        else:
            inputs[self._index] += self.value

    def describe(self) -> str:
        return f"{self.mode} {self.targets[0]}.{self.input} = {self.value} from t = {self.at_ns * 1e-9} s"

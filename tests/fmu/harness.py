"""Drive one controller FMU instance through fmpy's FMU2Slave / FMU3Slave, FMI version hidden.

Log messages are captured per instance. fmpy formats FMI 2's printf-style log
messages with a native proxy that keeps one Python logger for the whole
process (the last ``addLoggerProxy`` wins), so FMI 2 messages go through one
callback that routes them by instance name, re-installed for every instance.
"""
from __future__ import annotations

import itertools
from ctypes import byref
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi1 import calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy.fmi3 import FMU3Slave
from fmpy.logging import addLoggerProxy

from cosim.models.controller import SPEC

VARIABLES = SPEC.variables(2)
variable = SPEC.variable


def block(name):
    return [v for v in VARIABLES if v.block.name == name]


INPUT_VRS = [v.value_reference for v in VARIABLES if v.causality == "input"]
OUTPUT_VRS = [v.value_reference for v in VARIABLES if v.causality == "output" and v.type == "Float64"]
STATUS_VR = variable("status").value_reference
OBSERVE_VRS = [v.value_reference for v in block("observe")]

_routes: dict[str, list[tuple[int, str, str]]] = {}
_names = itertools.count()


def _route(instance: str, status: int, category: bytes, message: bytes) -> None:
    _routes.setdefault(instance, []).append((status, category.decode(), message.decode()))


def _fmi2_logger(env, instance, status, category, message):
    _route(instance.decode(), status, category, message)


_FMI2_LOGGER = fmi2CallbackLoggerTYPE(_fmi2_logger)


def _fmi2_callbacks() -> fmi2CallbackFunctions:
    """Callbacks whose logger is the router. Made anew for every instance: the proxy forwards to
    the logger of the last struct it was added to, and other code (cosim.master.fmu) adds its own."""
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _FMI2_LOGGER
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    return callbacks


@dataclass(frozen=True)
class Outputs:
    """The FMU's outputs, shaped like cosim.control.ControlOutput."""

    qdot_cmd: np.ndarray   # (4,) rad/s
    e: np.ndarray          # (4, 3)
    e_norm: np.ndarray     # (4,)
    tau_p: np.ndarray      # (3,) m/s
    sigma_min: float       # 1/m
    status: int

    @classmethod
    def unpack(cls, y, status) -> "Outputs":
        y = np.asarray(y, dtype=float)
        return cls(y[0:4], y[4:16].reshape(4, 3), y[16:20], y[20:23], float(y[23]), int(status))

    def values(self) -> np.ndarray:
        """Every Float64 output, flat (24,)."""
        return np.concatenate([self.qdot_cmd, self.e.ravel(), self.e_norm, self.tau_p, [self.sigma_min]])


class Controller:
    """One FMU instance, initialized and in Step Mode unless ``initialize=False``.

    Parameters are given by name (``lambda``, ``latency``...); ``observe`` takes
    the 1-based observed legs, e.g. ``observe=(1, 2)``.
    """

    def __init__(self, version: int, unzipdir: Path, *, initialize: bool = True, start_time: float = 0.0,
                 **params):
        self.version = version
        self.name = f"ctl{next(_names)}"
        md = read_model_description(str(unzipdir))
        cls = FMU2Slave if version == 2 else FMU3Slave
        self.fmu = cls(guid=md.guid, unzipDirectory=str(unzipdir), modelIdentifier=md.coSimulation.modelIdentifier,
                       instanceName=self.name)
        self._messages = _routes.setdefault(self.name, [])
        if version == 2:
            self._callbacks = _fmi2_callbacks()   # kept alive as long as the instance
            self.fmu.instantiate(callbacks=self._callbacks)
        else:
            self.fmu.instantiate(logMessage=lambda env, status, category, message:
                                 _route(self.name, status, category, message))
        if initialize:
            self.initialize(start_time=start_time, **params)

    # --- life cycle ------------------------------------------------------------------------
    def initialize(self, *, start_time: float = 0.0, **params) -> None:
        if self.version == 2:
            self.fmu.setupExperiment(startTime=start_time)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=start_time)
        self.set_parameters(**params)
        self.fmu.exitInitializationMode()

    def reinitialize(self, **params) -> None:
        self.fmu.reset()
        self.initialize(**params)

    def set_parameters(self, observe=None, **params) -> None:
        if observe is not None:
            flags = [leg in observe for leg in range(1, 5)]
            (self.fmu.setBoolean)(OBSERVE_VRS, flags)
        if params:
            self.set_real([variable(name).value_reference for name in params], list(params.values()))

    def close(self) -> None:
        self.fmu.freeInstance()

    # --- values ------------------------------------------------------------------------------
    def set_real(self, vrs, values) -> None:
        (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)(list(vrs), [float(x) for x in values])

    def get_real(self, vrs) -> list[float]:
        return (self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)(list(vrs))

    def get_status(self) -> int:
        return (self.fmu.getInteger if self.version == 2 else self.fmu.getInt32)([STATUS_VR])[0]

    def set_inputs(self, u, u_d, q) -> None:
        """u, u_d: (4, 3) unit directions; q: (4,) rad."""
        self.set_real(INPUT_VRS, np.concatenate([np.ravel(u), np.ravel(u_d), np.ravel(q)]))

    def outputs(self) -> Outputs:
        y = self.get_real(OUTPUT_VRS)
        return Outputs.unpack(y, self.get_status())

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(t, h)

    def time(self) -> float:
        return self.get_real([variable("time").value_reference])[0]

    @property
    def messages(self) -> list[tuple[int, str, str]]:
        """(status, category, message) of every log message of this instance."""
        return self._messages

    def errors(self) -> list[str]:
        return [m for status, category, m in self._messages if category == "logStatusError"]

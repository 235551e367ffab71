"""Any FMI 2.0 or 3.0 Co-Simulation FMU as a participant, through FMPy.

FMPy provides two layers: its high-level methods (``setReal(vrs, values)``)
build ctypes arrays on every call, and its ``fmi2SetReal(c, vr, nvr, value)``
style methods are the C API one to one, behind a Python wrapper that checks
the status. FMPy loads, instantiates and initialises the FMU here; the hot
path (set inputs, doStep, get outputs) then calls the same C functions of the
library FMPy loaded through ctypes prototypes made once, with every argument
prebuilt and bound to numpy buffers, and checks the status itself: a sample
costs four C calls and no allocation (benchmarks/bench_fmu.py: about half the
time of FMPy's wrapper per call).

Ports: every input and output variable of the FMU, of any FMI type, grouped
by type in the order of cosim.master.types.TYPES and, within a type, in
modelDescription order; an FMI 3 array variable is one port per element
("x[1,2]", row-major), its dimensions fixed by its Dimension elements or by the
structural parameters they name (their start values, or the values given as
parameters). Each group is read or written with its own FMI call
(fmi3GetInt8, fmi2GetInteger, ...) into a buffer of the FMI type, and its
values cross into the master's 8-byte slots as cosim.master.types says.
Parameters are set by name, with their type's call, before initialisation
(structural parameters first); an unknown name or a value the type cannot
hold is an InputError that says what would be valid.

Stops the FMU asks for: FMI 3's terminateSimulation, and FMI 2's fmi2Discard
with fmi2Terminated true, raise :class:`StopRequest` (a normal end of the run).
FMI 3 FMUs are instantiated with early return allowed and event mode not used:
a step that returns early is completed by further doStep calls from where the
FMU stopped, so the master's grid holds (``early_returns`` counts them).

Errors: a status above warning from any call becomes :class:`FMUError` (a
run error) naming the participant, the call, the simulated time and the FMU's
last logged messages. A missing or corrupt file, a model-exchange-only FMU,
and an FMU without a binary for this platform are :class:`BadFMUError` (bad
input) raised by the constructor.
"""
from __future__ import annotations

import collections
import ctypes
import dataclasses
import hashlib
import shutil
import zipfile
from pathlib import Path

import numpy as np

from cosim.errors import BadFMUError, FMUError, FMUSetupError, InputError, WiringError
from cosim.master import types as T
from cosim.master.participant import Participant, Port, StopRequest
from cosim.master.participant import ports as _element_ports

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


def fmu_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_description(path):
    """fmpy's model description of ``path``, with file problems as FMUError."""
    import fmpy
    path = Path(path)
    if not path.is_file():
        raise BadFMUError(f"FMU {path} does not exist")
    if not zipfile.is_zipfile(path):
        raise BadFMUError(f"{path} is not an FMU (not a zip archive)")
    try:
        md = fmpy.read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises bare Exceptions for malformed files
        raise BadFMUError(f"{path} is not a readable FMU: {exc}") from None
    if md.fmiVersion not in ("2.0", "3.0"):
        raise BadFMUError(f"{path}: FMI {md.fmiVersion} is not supported; use an FMI 2.0 or 3.0 FMU")
    if md.coSimulation is None:
        if md.scheduledExecution is not None:
            raise BadFMUError(f"{path} implements FMI 3 Scheduled Execution only, which needs a scheduler that "
                              "activates its model partitions by clocks; this master runs Co-Simulation FMUs: "
                              "export it with the Co-Simulation interface")
        raise BadFMUError(f"{path} has no co-simulation interface (model exchange only); "
                          "export it as a co-simulation FMU")
    # the binary where the standard puts it for this machine (fmpy.supported_platforms names
    # platforms the FMI 2 way for both versions and knows no aarch64, so look for the file itself)
    here = fmpy.platform if md.fmiVersion == "2.0" else fmpy.platform_tuple
    binary = f"binaries/{here}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    if binary not in names:
        present = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
        raise BadFMUError(f"{path} has binaries for {', '.join(present) or 'no platform'}, "
                          f"not for this machine ({here}: no {binary})")
    return md


#: per FMI version: the name of each type's get/set call (fmi3GetInt8, fmi2GetInteger, ...)
_CALLS = {"2.0": {"Float64": "Real", "Int32": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
                  "String": "String"},
          "3.0": {**{t: t for t in T.TYPES}, "Enumeration": "Int64"}}
#: per FMI version: the numpy type of each numeric type's values in the FMI calls
_DTYPES = {"2.0": {"Float64": np.float64, "Int32": np.int32, "Enumeration": np.int32, "Boolean": np.int32},
           "3.0": {"Float64": np.float64, "Float32": np.float32, "Int8": np.int8, "UInt8": np.uint8,
                   "Int16": np.int16, "UInt16": np.uint16, "Int32": np.int32, "UInt32": np.uint32,
                   "Int64": np.int64, "UInt64": np.uint64, "Boolean": np.bool_, "Enumeration": np.int64}}
#: the kernel's element codes of those buffers (cosim/native/kernel.c EL_*)
_ELEMENTS = {np.float64: 0, np.float32: 1, np.int8: 2, np.uint8: 3, np.int16: 4, np.uint16: 5, np.int32: 6,
             np.uint32: 7, np.int64: 8, np.uint64: 9, np.bool_: 10}
_EL_BOOL32 = 11          # an FMI 2 Boolean: an int, any nonzero is true


class _Group:
    """The variables of one causality and one type, read or written with one FMI call.

    ``slot`` and ``n``: where its values sit among the participant's inputs or outputs,
    ``buffer``: the values as the FMI call takes them (n,), ``kind``: the slot kind
    (cosim.master.types.slot_kind).
    """

    __slots__ = ("causality", "type", "variables", "counts", "slot", "n", "kind", "buffer", "vr", "call", "fn",
                 "args", "keep", "sizes", "bool32")

    def __init__(self, causality, type_, variables, counts, slot):
        self.causality, self.type, self.variables, self.counts = causality, type_, variables, counts
        self.slot, self.n = slot, sum(counts)
        self.kind = T.slot_kind(type_)
        self.vr = (ctypes.c_uint32 * len(variables))(*[v.valueReference for v in variables])
        self.buffer = self.keep = self.sizes = self.fn = self.args = self.call = None
        self.bool32 = False      # an FMI 2 Boolean: an int whose nonzero values are all true


class FMUParticipant(Participant):
    """An FMI 2.0/3.0 CS FMU stepped by the master.

    Parameters
    ----------
    path : path-like
        The .fmu file.
    name : str
        Participant name (default: the model name).
    step_ns : int
        Communication step (ns).
    parameters : mapping name -> value, optional
        Start values set before initialisation (parameters, structural parameters or
        inputs): a number, bool or str as the type takes it, bytes or a hex string for a
        Binary, a (nested) list for an array.
    """

    def __init__(self, path, name: str | None = None, *, step_ns: int, parameters=None):
        import fmpy
        from fmpy import fmi2, fmi3
        self.path = Path(path)
        md = read_description(self.path)
        self.model_description = md
        self.fmi_version = md.fmiVersion
        self.name = name or md.modelName
        self.step_ns = int(step_ns)
        self.sha256 = fmu_sha256(self.path)
        self.token = md.guid if md.fmiVersion == "2.0" else md.instantiationToken
        self.messages: collections.deque[str] = collections.deque(maxlen=20)
        self.early_returns = 0

        self._by_name = {v.name: v for v in md.modelVariables}
        self._by_vr = {v.valueReference: v for v in md.modelVariables}
        self.parameters = dict(parameters or {})
        self._check_parameters()
        self._groups = {"input": [], "output": []}
        ports = {"input": [], "output": []}
        for causality in ("input", "output"):
            for type_ in T.TYPES:
                chosen = [v for v in md.modelVariables if v.causality == causality and _type_of(v) == type_]
                if not chosen:
                    continue
                group_ports, counts = [], []
                for v in chosen:
                    shape = self._shape(v)
                    counts.append(int(np.prod(shape)) if shape else 1)
                    group_ports += _ports(v, type_, shape)
                self._groups[causality].append(_Group(causality, type_, chosen, counts, len(ports[causality])))
                ports[causality] += group_ports
        self.inputs, self.outputs = tuple(ports["input"]), tuple(ports["output"])
        for group in (self.inputs, self.outputs):
            names = [p.name for p in group]
            if len(set(names)) != len(names):
                repeated = sorted({n for n in names if names.count(n) > 1})
                raise BadFMUError(f"{self.path}: variables give ports of one name twice: {repeated}")
        self.object_ports = any(p.type in T.OBJECTS for p in self.inputs + self.outputs)
        if self.object_ports:
            self.object_in = [None] * len(self.inputs)
        if any(p.type in T.OBJECTS for p in self.outputs):    # only then has an exchange objects to copy out
            self.object_out = [None] * len(self.outputs)
        self.feedthrough = _has_feedthrough(md)

        self._unzipdir = fmpy.extract(str(self.path))
        # unique in the process: FMI 2 log messages are routed back by it
        self._instance_name = f"{self.name}@{id(self):x}"
        kwargs = dict(guid=self.token, unzipDirectory=self._unzipdir,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=self._instance_name)
        try:
            if self.fmi_version == "2.0":
                self._fmu = fmi2.FMU2Slave(**kwargs)
            else:   # fmpy passes the FMI 3 instantiation token as "guid" too
                self._fmu = fmi3.FMU3Slave(**kwargs)
        except Exception as exc:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            raise BadFMUError(f"{self.path}: cannot load its binary: {exc}") from None
        self._instantiated = False
        self._bind_buffers()

    # -- setup --------------------------------------------------------------------------
    def _check_parameters(self) -> None:
        settable = {v.name: v for v in self.model_description.modelVariables
                    if v.causality in ("parameter", "structuralParameter", "input")
                    and v.variability != "constant" and _type_of(v) is not None}
        unknown = sorted(set(self.parameters) - set(settable))
        if unknown:
            raise InputError(f"{self.name}: unknown parameter(s) {unknown}; valid: {sorted(settable)}")
        # structural parameters first: the shapes of the others may depend on them
        structural = {k for k in self.parameters if settable[k].causality == "structuralParameter"}
        values = {}
        for name in sorted(self.parameters, key=lambda k: k not in structural):
            v = settable[name]
            values[name] = self._values(v, self.parameters[name], f"{self.name}: parameter {name}")
        self._parameter_values = values

    def _shape(self, v) -> tuple[int, ...]:
        """The dimensions of an FMI 3 array variable (() for a scalar), structural parameters resolved."""
        dims = []
        for d in getattr(v, "dimensions", None) or []:
            if d.start not in (None, ""):
                dims.append(int(d.start))
                continue
            sp = self._by_vr.get(d.valueReference)
            if sp is None:
                raise BadFMUError(f"{self.path}: a dimension of {v.name} names value reference {d.valueReference}, "
                                  "which is no variable")
            value = self.parameters.get(sp.name, sp.start)
            try:
                n = int(value)
            except (TypeError, ValueError):
                raise BadFMUError(f"{self.path}: the dimension of {v.name} is structural parameter {sp.name}, "
                                  f"whose value {value!r} is not an integer") from None
            if n < 0:
                raise InputError(f"{self.name}: structural parameter {sp.name} = {n} sizes {v.name}; "
                                 "it must be 0 or more")
            dims.append(n)
        return tuple(dims)

    def _values(self, v, value, what: str) -> list:
        """A value given for variable v as the flat list its FMI call takes; InputError if it cannot be."""
        type_ = _type_of(v)
        shape = self._shape(v)
        n = int(np.prod(shape)) if shape else 1
        if isinstance(value, np.ndarray):
            value = value.tolist()
        items = list(_flatten(value)) if isinstance(value, (list, tuple)) else [value]
        if len(items) != n:
            raise InputError(f"{what} takes {n} value{'s' if n != 1 else ''} (shape {shape or 'scalar'}), "
                             f"got {len(items)}")
        out = []
        for item in items:
            if type_ == "String":
                if not isinstance(item, str):
                    raise InputError(f"{what} is a String; got {item!r}")
                out.append(item)
            elif type_ == "Binary":
                if isinstance(item, str):
                    try:
                        item = bytes.fromhex(item)
                    except ValueError:
                        raise InputError(f"{what} is a Binary: give bytes or a string of hex digits, "
                                         f"got {item!r}") from None
                if not isinstance(item, (bytes, bytearray)):
                    raise InputError(f"{what} is a Binary: give bytes or a string of hex digits, got {item!r}")
                out.append(bytes(item))
            else:
                slot = np.zeros(1)
                try:
                    T.store(slot, 0, type_, _parsed(item, type_))
                except WiringError as exc:
                    raise InputError(f"{what}: {exc}") from None
                out.append(T.slot_values(slot, [type_])[0])
        return out

    def _bind_buffers(self) -> None:
        """Each group's buffer of the FMI type: numeric groups a numpy array, strings and binaries ctypes."""
        dtypes = _DTYPES[self.fmi_version]
        for group in self._groups["input"] + self._groups["output"]:
            if group.kind == "o":
                if group.type == "String":
                    group.buffer = (ctypes.c_char_p * max(1, group.n))()
                else:
                    group.buffer = (ctypes.c_void_p * max(1, group.n))()
                    group.sizes = (ctypes.c_size_t * max(1, group.n))()
                group.keep = []
            else:
                group.buffer = np.zeros(group.n, dtype=dtypes[group.type])
                group.bool32 = group.type == "Boolean" and self.fmi_version == "2.0"
            group.call = ("fmi2" if self.fmi_version == "2.0" else "fmi3") + \
                ("Set" if group.causality == "input" else "Get") + _CALLS[self.fmi_version][group.type]

    def _bind_calls(self) -> None:
        """ctypes prototypes of the hot-path functions, with their arguments prebuilt."""
        c = ctypes
        lib = self._fmu.dll
        handle = c.c_void_p(self._component)
        fmi2 = self.fmi_version == "2.0"
        tail = [] if fmi2 else [c.c_size_t]
        for group in self._groups["input"] + self._groups["output"]:
            vr = c.cast(group.vr, c.c_void_p)
            n = c.c_size_t(len(group.variables))
            if group.type == "Binary":
                proto = c.CFUNCTYPE(c.c_int, c.c_void_p, c.c_void_p, c.c_size_t, c.c_void_p, c.c_void_p, c.c_size_t)
                args = (handle, vr, n, c.cast(group.sizes, c.c_void_p), c.cast(group.buffer, c.c_void_p),
                        c.c_size_t(group.n))
            else:
                proto = c.CFUNCTYPE(c.c_int, c.c_void_p, c.c_void_p, c.c_size_t, c.c_void_p, *tail)
                data = (c.cast(group.buffer, c.c_void_p) if group.kind == "o"
                        else c.c_void_p(group.buffer.ctypes.data))
                args = (handle, vr, n, data) + (() if fmi2 else (c.c_size_t(group.n),))
            group.fn = proto(c.cast(getattr(lib, group.call), c.c_void_p).value)
            group.args = args
        if fmi2:
            self._do_step = c.CFUNCTYPE(c.c_int, c.c_void_p, c.c_double, c.c_double, c.c_int)(
                c.cast(lib.fmi2DoStep, c.c_void_p).value)
            self._boolean_status = c.CFUNCTYPE(c.c_int, c.c_void_p, c.c_int, c.c_void_p)(
                c.cast(lib.fmi2GetBooleanStatus, c.c_void_p).value)
            self._step_args = (handle,)
        else:
            self._flags = [c.c_bool() for _ in range(3)] + [c.c_double()]
            self._do_step = c.CFUNCTYPE(c.c_int, c.c_void_p, c.c_double, c.c_double, c.c_bool, c.c_void_p,
                                        c.c_void_p, c.c_void_p, c.c_void_p)(c.cast(lib.fmi3DoStep, c.c_void_p).value)
            self._step_args = (handle,)
            self._step_tail = (True,) + tuple(c.cast(c.byref(f), c.c_void_p) for f in self._flags)
        ins = self._groups["input"]
        self._only_f64_inputs = len(ins) == 1 and ins[0].type == "Float64"
        if self._only_f64_inputs:
            self._in_f64 = ins[0].buffer
            self._set_f64, self._set_f64_args, self._set_f64_name = ins[0].fn, ins[0].args, ins[0].call

    def _logger(self):
        from fmpy import fmi2
        if self.fmi_version == "2.0":
            # fmpy formats FMI 2's C varargs in one process-wide proxy that calls the last
            # Python logger installed, so one shared callback routes by instance name
            _FMI2_ROUTES[self._instance_name.encode()] = self
            return _fmi2_callbacks(fmi2)

        def log3(env, status, category, message):
            self._record(status, category, message)
        self._log3 = log3
        return log3

    def _record(self, status, category, message) -> None:
        def text(b):
            return b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b)
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        self.messages.append(f"[{label}] {text(category)}: {text(message)}")

    def initialize(self, start_ns: int) -> None:
        """Instantiate, set the parameters, initialise. An FMU that refuses to instantiate is a
        BadFMUError, one that refuses its parameters an FMUSetupError (both bad input, exit 2),
        with what the FMU logged."""
        fmu = self._fmu
        t0 = start_ns / 1e9
        try:
            if self.fmi_version == "2.0":
                fmu.instantiate(callbacks=self._logger(), loggingOn=True)
            else:
                # event mode is declined (the master has none); early return is accepted and completed
                fmu.instantiate(loggingOn=True, logMessage=self._logger(), eventModeUsed=False,
                                earlyReturnAllowed=True)
        except Exception as exc:
            raise BadFMUError(self._message("instantiation", start_ns, exc)) from None
        self._instantiated = True
        try:
            if self.fmi_version == "2.0":
                fmu.setupExperiment(startTime=t0)
                self._set_start_values()
                fmu.enterInitializationMode()
                fmu.exitInitializationMode()
            else:
                self._set_start_values()
                fmu.enterInitializationMode(startTime=t0)
                fmu.exitInitializationMode()
        except Exception as exc:
            raise FMUSetupError(self._message("initialisation", start_ns, exc)) from None
        self._component = fmu.component
        self._bind_calls()
        self._t_ns = start_ns
        self.early_returns = 0

    def _set_start_values(self) -> None:
        fmu = self._fmu
        calls = _CALLS[self.fmi_version]
        for name, values in self._parameter_values.items():   # structural parameters first
            v = self._by_name[name]
            # a parameter is of a type the master carries (_check_parameters), each with its call
            getattr(fmu, "set" + calls[_type_of(v)])([v.valueReference], values)

    def initial_inputs(self) -> np.ndarray:
        """Start values of the inputs as slots (what unconnected inputs keep); String and Binary
        inputs' start values go to ``object_in``."""
        slots = np.zeros(len(self.inputs))
        for group in self._groups["input"]:
            at = group.slot
            for v, n in zip(group.variables, group.counts):
                given = self._parameter_values.get(v.name)
                values = given if given is not None else self._start_values(v, n)
                for j, value in enumerate(values):
                    if group.kind == "o":
                        self.object_in[at + j] = value
                    else:
                        T.store(slots, at + j, group.type, value)
                at += n
        return slots

    def _start_values(self, v, n: int) -> list:
        """A variable's start values from its description (zeros, false, "" or b"" when it has none)."""
        type_ = _type_of(v)
        start = v.start
        default = {"String": "", "Binary": b""}.get(type_, 0)
        if start in (None, ""):
            return [default if type_ != "Boolean" else False] * n
        if isinstance(start, (list, tuple)):
            items = list(start)
        elif type_ in ("String",):
            items = [start]
        else:
            items = str(start).split()
        items = [_parsed(item, type_) for item in items]
        if len(items) == 1 and n != 1:
            items = items * n
        return items

    def tune(self, name: str, value: float) -> None:
        """Set the tunable Float64 parameter ``name`` between steps (FMI allows it in Step Mode).

        InputError if the FMU has no such tunable parameter (the message lists those it has);
        FMUError if the FMU refuses the value.
        """
        tunable = sorted(v.name for v in self.model_description.modelVariables
                         if v.causality == "parameter" and v.variability == "tunable" and _type_of(v) == "Float64")
        if name not in tunable:
            raise InputError(f"{self.name}: {name!r} is not a tunable Float64 parameter; tunable: "
                             f"{', '.join(tunable) or 'none'}")
        vr = [self._by_name[name].valueReference]
        try:
            getattr(self._fmu, "set" + _CALLS[self.fmi_version]["Float64"])(vr, [float(value)])
        except Exception as exc:
            raise self._error(f"setting {name} = {value!r}", self._t_ns, exc) from None

    # -- the hot path -------------------------------------------------------------------
    def set_inputs(self, values: np.ndarray) -> None:
        if self._only_f64_inputs:                 # the common case, kept to one copy and one call
            self._in_f64[:] = values
            if self._set_f64(*self._set_f64_args) > 1:
                raise self._status_error(self._set_f64_name, self._t_ns)
            return
        ints = values.view(np.int64)
        for g in self._groups["input"]:
            a, b = g.slot, g.slot + g.n
            if g.kind == "f":
                g.buffer[:] = values[a:b]
            elif g.kind == "i":
                g.buffer[:] = ints[a:b]
            elif g.kind == "u":
                g.buffer[:] = values[a:b].view(np.uint64)
            else:
                self._objects_to_buffer(g, self.object_in[a:b])
            if g.fn(*g.args) > 1:
                raise self._status_error(g.call, self._t_ns)

    def get_outputs(self, out: np.ndarray) -> None:
        for g in self._groups["output"]:
            if g.fn(*g.args) > 1:
                raise self._status_error(g.call, self._t_ns)
            a, b = g.slot, g.slot + g.n
            if g.kind == "f":
                out[a:b] = g.buffer
            elif g.kind == "i":
                out[a:b].view(np.int64)[:] = (g.buffer != 0) if g.bool32 else g.buffer
            elif g.kind == "u":
                out[a:b].view(np.uint64)[:] = g.buffer
            else:
                self.object_out[a:b] = self._objects_from_buffer(g)

    def _objects_to_buffer(self, g, values) -> None:
        if g.type == "String":
            g.keep = [(v if isinstance(v, str) else "").encode("utf-8") for v in values]
            for j, data in enumerate(g.keep):
                g.buffer[j] = data
        else:
            g.keep = [ctypes.create_string_buffer(bytes(v or b""), max(1, len(v or b""))) for v in values]
            for j, (data, v) in enumerate(zip(g.keep, values)):
                g.buffer[j] = ctypes.cast(data, ctypes.c_void_p).value
                g.sizes[j] = len(v or b"")

    def _objects_from_buffer(self, g) -> list:
        if g.type == "String":
            return [(g.buffer[j] or b"").decode("utf-8", "replace") for j in range(g.n)]
        return [ctypes.string_at(g.buffer[j], g.sizes[j]) if g.buffer[j] else b"" for j in range(g.n)]

    def do_step(self, t_ns: int, dt_ns: int) -> None:
        if self.fmi_version == "2.0":
            status = self._do_step(*self._step_args, t_ns / 1e9, dt_ns / 1e9, 1)
            if status == 2:
                self._discarded(t_ns, dt_ns)
        else:
            status = self._do_step(*self._step_args, t_ns / 1e9, dt_ns / 1e9, *self._step_tail)
            if status <= 1 and self._flags[2].value and not self._flags[1].value:
                status = self._complete_early_return(t_ns, dt_ns)
            if status <= 1 and self._flags[1].value:
                self._t_ns = t_ns + dt_ns
                raise StopRequest(self.name, t_ns + dt_ns, self.stop_detail)
            if status == 2:
                raise self._discard_error(t_ns, " (fmi3Discard)")
        if status > 1:
            raise self._status_error("doStep", t_ns)
        self._t_ns = t_ns + dt_ns

    @property
    def stop_detail(self) -> str:
        """How this FMU asks to end the simulation, for the stop event."""
        return ("its doStep returned terminateSimulation" if self.fmi_version == "3.0"
                else "its doStep returned fmi2Discard with fmi2Terminated")

    def _complete_early_return(self, t_ns: int, dt_ns: int) -> int:
        """Step on from where the FMU returned early until the end of the master's step."""
        t_end = (t_ns + dt_ns) / 1e9
        status, tries = 0, 0
        while self._flags[2].value and not self._flags[1].value and self._flags[3].value < t_end:
            tries += 1
            if tries > _MAX_EARLY_RETURNS:
                raise self._early_error(t_ns, f"t = {t_end:.9g} s")
            self.early_returns += 1
            last = self._flags[3].value
            status = self._do_step(*self._step_args, last, t_end - last, *self._step_tail)
            if status > 1:
                break
        return status

    def _discarded(self, t_ns: int, dt_ns: int) -> None:
        """FMI 2's fmi2Discard: a terminate request when fmi2Terminated says so, else an error."""
        flag = ctypes.c_int(0)
        if self._boolean_status(self._step_args[0], 3, ctypes.byref(flag)) <= 1 and flag.value:   # fmi2Terminated
            self._t_ns = t_ns + dt_ns
            raise StopRequest(self.name, t_ns + dt_ns, self.stop_detail)
        raise self._discard_error(t_ns, " (fmi2Discard)")

    @property
    def compiled_refusal(self) -> str | None:
        """Why the compiled engine cannot run this FMU, or None."""
        if not self.object_ports:
            return None
        names = [p.name for p in self.inputs + self.outputs if p.type in T.OBJECTS]
        return (f"participant {self.name} has String or Binary ports ({', '.join(names[:4])}"
                f"{', ...' if len(names) > 4 else ''}), which the Python engine carries")

    def compiled(self):
        """The FMU for the compiled engine (cosim.master.compiled): its own C functions, every numeric
        and Boolean type. None when the FMU has String or Binary ports (the Python engine runs)."""
        if self.object_ports:
            return None
        from cosim.master.compiled import CompiledForm
        from cosim.native import structs as S
        fmi2 = self.fmi_version == "2.0"
        lib = self._fmu.dll
        tables = {}
        for causality in ("input", "output"):
            groups = self._groups[causality]
            table = (S.Group * max(1, len(groups)))()
            for j, g in enumerate(groups):
                element = _EL_BOOL32 if g.bool32 else _ELEMENTS[g.buffer.dtype.type]
                # 8-byte values (Float64, Int64, UInt64, FMI 3 Enumeration) are their slots: the call reads
                # and writes them in place
                direct = g.buffer.dtype.itemsize == 8
                table[j] = S.Group(element=element, fn=ctypes.cast(getattr(lib, g.call), ctypes.c_void_p).value,
                                   vr=ctypes.addressof(g.vr), nvr=len(g.variables), nvalues=g.n,
                                   buf=0 if direct else g.buffer.ctypes.data, slot=g.slot)
            tables[causality] = table
        step_fn = ctypes.cast(lib.fmi2DoStep if fmi2 else lib.fmi3DoStep, ctypes.c_void_p).value
        status_fn = ctypes.cast(lib.fmi2GetBooleanStatus, ctypes.c_void_p).value if fmi2 else 0
        st = S.Fmu(fmi3=0 if fmi2 else 1, instance=self._component, step_fn=step_fn, status_fn=status_fn,
                   inputs=ctypes.addressof(tables["input"]), n_inputs=len(self._groups["input"]),
                   outputs=ctypes.addressof(tables["output"]), n_outputs=len(self._groups["output"]),
                   max_early=_MAX_EARLY_RETURNS, t_ns=self._t_ns)
        calls = {S.E_SET: [g.call for g in self._groups["input"]], S.E_GET: [g.call for g in self._groups["output"]]}

        def error(code, t_ns):
            if code in calls:
                return self._status_error(calls[code][int(st.err_group)], t_ns)
            if code == S.E_DISCARD:
                return self._discard_error(t_ns)
            if code == S.E_EARLY:
                return self._early_error(t_ns, "the end of the step")
            if code == S.E_STEP:
                return self._status_error("doStep", t_ns)
            return FMUError(f"{self.name}: {S.ERRORS.get(code, 'kernel error')} at t = {t_ns * 1e-9:.6f} s")

        def finish():
            self._t_ns = int(st.t_ns)
            self.early_returns += int(st.early_returns)
            st.early_returns = 0
        return CompiledForm(S.K_FMI3 if not fmi2 else S.K_FMI2, st, error=error, finish=finish,
                            keep=(tables["input"], tables["output"]))

    def _status_error(self, function: str, t_ns: int) -> FMUError:
        return self._error(function, t_ns, "returned an error status")

    def _discard_error(self, t_ns: int, which: str = "") -> FMUError:
        """A discarded step the FMU did not ask to end with (``which``: " (fmi2Discard)" or "")."""
        return FMUError(self._message("doStep", t_ns, f"it discarded the step{which} without asking to terminate; "
                                      "a fixed-step master cannot redo it"))

    def _early_error(self, t_ns: int, end: str) -> FMUError:
        """Too many early returns in a row short of ``end`` (where the step should have reached)."""
        return FMUError(self._message("doStep", t_ns, f"it returned early {_MAX_EARLY_RETURNS} times in a row "
                                      f"without reaching {end}"))

    # -- end ----------------------------------------------------------------------------
    def terminate(self) -> None:
        fmu = getattr(self, "_fmu", None)
        if fmu is not None and self._instantiated:
            try:
                fmu.terminate()
            except Exception:
                pass   # terminating after an error may fail; freeing must still happen
            try:
                fmu.freeInstance()
            except Exception:
                pass
            self._instantiated = False
        _FMI2_ROUTES.pop(getattr(self, "_instance_name", "").encode(), None)
        if getattr(self, "_unzipdir", None):
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None

    def _error(self, what: str, t_ns: int, exc: Exception) -> FMUError:
        return FMUError(self._message(what, t_ns, exc))

    def _message(self, what: str, t_ns: int, exc) -> str:
        log = "; ".join(self.messages) if self.messages else "no message logged"
        return f"{self.name}: {what} failed at t = {t_ns * 1e-9:.6f} s ({exc}); FMU log: {log}"

    def describe(self) -> dict:
        md = self.model_description
        return {"fmu.path": str(self.path), "fmu.sha256": self.sha256, "fmu.fmi_version": md.fmiVersion,
                "fmu.guid": str(self.token), "fmu.model_name": md.modelName or "",
                "fmu.generation_tool": md.generationTool or "",
                **{f"fmu.parameter.{k}": repr(v) for k, v in self.parameters.items()}}

    def model_description_xml(self) -> bytes:
        with zipfile.ZipFile(self.path) as z:
            return z.read("modelDescription.xml")

    def resource(self, name: str) -> bytes:
        """A file of the FMU's resources/ folder; BadFMUError if it has none of that name."""
        try:
            with zipfile.ZipFile(self.path) as z:
                return z.read(f"resources/{name}")
        except KeyError:
            raise BadFMUError(f"{self.path} has no resources/{name}") from None


#: early returns in a row within one master step before the FMU is given up on
_MAX_EARLY_RETURNS = 1000


def _type_of(v) -> str | None:
    """The FMI 3 type name of a variable, or None for one the master does not carry (Clock)."""
    return T.canonical(v.type, None)


def _flatten(value):
    for item in value:
        if isinstance(item, (list, tuple)):
            yield from _flatten(item)
        else:
            yield item


def _parsed(item, type_: str):
    """A start value from a modelDescription (text) or a system file, as the type's Python value."""
    if not isinstance(item, str):
        return item
    text = item.strip()
    if type_ == "Boolean":
        if text.lower() in ("true", "1"):
            return True
        if text.lower() in ("false", "0"):
            return False
        return text
    if type_ == "Binary":
        return bytes.fromhex(text)
    if type_ == "String":
        return item
    try:
        return float(text) if type_ in T.FLOATS else int(text)
    except ValueError:
        return text


def _ports(v, type_: str, shape: tuple[int, ...]) -> list[Port]:
    unit = v.unit or (v.declaredType.unit if getattr(v, "declaredType", None) is not None else None) or ""
    description = v.description or ""
    if not shape:
        return [Port(v.name, unit, description, type_, v.name, ())]
    # the elements "x[1,2]", 1-based and row-major, as cosim.master.participant.ports names them
    return [dataclasses.replace(p, type=type_, variable=v.name, shape=tuple(shape))
            for p in _element_ports(v.name, unit, tuple(shape), description)]


_FMI2_ROUTES: dict[bytes, "FMUParticipant"] = {}
_FMI2_STATE: dict = {}


def _route_fmi2_message(env, instance, status, category, message) -> None:
    target = _FMI2_ROUTES.get(instance if isinstance(instance, bytes) else str(instance).encode())
    if target is not None:
        target._record(status, category, message)


def _fmi2_callbacks(fmi2):
    """The one FMI 2 callback structure of the process, its logger (re)installed.

    fmpy formats FMI 2's C varargs in a native proxy that calls the Python logger
    installed last in the process; any other code that instantiates an FMI 2 FMU
    takes it over. So every instantiation of ours installs the router again.
    """
    if not _FMI2_STATE:
        callbacks = fmi2.fmi2CallbackFunctions()
        callbacks.allocateMemory = fmi2.defaultCallbacks.allocateMemory
        callbacks.freeMemory = fmi2.defaultCallbacks.freeMemory
        _FMI2_STATE["callbacks"] = callbacks
        _FMI2_STATE["logger"] = fmi2.fmi2CallbackLoggerTYPE(_route_fmi2_message)
    callbacks = _FMI2_STATE["callbacks"]
    callbacks.logger = _FMI2_STATE["logger"]
    try:
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(ctypes.byref(callbacks))   # formats the C varargs, then calls the router
    except Exception:
        pass
    return callbacks


def _has_feedthrough(md) -> bool:
    """Whether any output may depend on an input at the same instant (conservative)."""
    inputs = {id(v) for v in md.modelVariables if v.causality == "input"}
    if not inputs:
        return False
    for unknown in md.outputs or []:
        deps = unknown.dependencies
        if deps is None or any(id(d) in inputs for d in deps):
            return True
    return False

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

Ports: the FMU's inputs and outputs of type Real/Float64, then Integer/Int32,
then Boolean, each in modelDescription order; integers and booleans travel as
float64 (rounded / nonzero on the way in). Parameters are set by name before
initialisation; an unknown name lists the valid ones.

Errors: a status above warning from any call becomes :class:`FMUError` (a
run error) naming the participant, the call, the simulated time and the FMU's
last logged messages. A missing or corrupt file, a model-exchange-only FMU,
and an FMU without a binary for this platform are :class:`BadFMUError` (bad
input) raised by the constructor.
"""
from __future__ import annotations

import collections
import ctypes
import hashlib
import shutil
import zipfile
from pathlib import Path

import numpy as np

from cosim.errors import BadFMUError, FMUError, FMUSetupError, InputError
from cosim.master.participant import Participant, Port

_REAL = {"Real", "Float64", "Float32"}
_INT = {"Integer", "Int32", "Int64", "Int16", "Int8", "UInt32", "UInt64", "UInt16", "UInt8", "Enumeration"}
_BOOL = {"Boolean"}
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
        Start values set before initialisation (parameters or inputs).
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

        variables = md.modelVariables
        self._by_name = {v.name: v for v in variables}
        groups = {}
        for causality in ("input", "output"):
            for kind, types in (("real", _REAL), ("int", _INT), ("bool", _BOOL)):
                groups[causality, kind] = [v for v in variables if v.causality == causality and v.type in types]
        self._groups = groups
        self.inputs = tuple(_port(v, md) for k in ("real", "int", "bool") for v in groups["input", k])
        self.outputs = tuple(_port(v, md) for k in ("real", "int", "bool") for v in groups["output", k])
        self.feedthrough = _has_feedthrough(md)
        self.parameters = dict(parameters or {})
        self._check_parameters()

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
        settable = {v.name for v in self.model_description.modelVariables
                    if v.causality in ("parameter", "input") and v.variability != "constant"}
        unknown = sorted(set(self.parameters) - settable)
        if unknown:
            raise InputError(f"{self.name}: unknown parameter(s) {unknown}; valid: {sorted(settable)}")

    def _bind_buffers(self) -> None:
        g = self._groups
        self._in = {k: np.zeros(len(g["input", k])) for k in ("real", "int", "bool")}
        self._out = {k: np.zeros(len(g["output", k])) for k in ("real", "int", "bool")}
        self._vr = {key: (ctypes.c_uint32 * len(vs))(*[v.valueReference for v in vs]) for key, vs in g.items()}
        n_in_real = len(g["input", "real"])
        n_out_real = len(g["output", "real"])
        self._split_in = (n_in_real, n_in_real + len(g["input", "int"]))
        self._split_out = (n_out_real, n_out_real + len(g["output", "int"]))
        # integers travel in numpy int32 buffers; FMI 2 booleans are ints, FMI 3's are bytes
        self._in["int"] = np.zeros(len(g["input", "int"]), dtype=np.int32)
        self._out["int"] = np.zeros(len(g["output", "int"]), dtype=np.int32)
        bool_dtype = np.int32 if self.fmi_version == "2.0" else np.bool_
        self._in["bool"] = np.zeros(len(g["input", "bool"]), dtype=bool_dtype)
        self._out["bool"] = np.zeros(len(g["output", "bool"]), dtype=bool_dtype)

    def _bind_calls(self) -> None:
        """ctypes prototypes of the hot-path functions, with their arguments prebuilt."""
        c = ctypes
        lib = self._fmu.dll
        handle = c.c_void_p(self._component)
        fmi2 = self.fmi_version == "2.0"
        prefix = "fmi2" if fmi2 else "fmi3"
        names = {"real": ("SetReal", "GetReal") if fmi2 else ("SetFloat64", "GetFloat64"),
                 "int": ("SetInteger", "GetInteger") if fmi2 else ("SetInt32", "GetInt32"),
                 "bool": ("SetBoolean", "GetBoolean")}
        args = [c.c_void_p, c.c_void_p, c.c_size_t, c.c_void_p] + ([] if fmi2 else [c.c_size_t])
        proto = c.CFUNCTYPE(c.c_int, *args)
        self._calls = {"in": [], "out": []}
        for direction, causality, which in (("in", "input", 0), ("out", "output", 1)):
            buffers = self._in if direction == "in" else self._out
            for kind in ("real", "int", "bool"):
                n = len(self._groups[causality, kind])
                if not n:
                    continue
                name = prefix + names[kind][which]
                fn = proto(c.cast(getattr(lib, name), c.c_void_p).value)
                vr = c.cast(self._vr[causality, kind], c.c_void_p)
                call_args = (handle, vr, c.c_size_t(n), c.c_void_p(buffers[kind].ctypes.data))
                if not fmi2:
                    call_args += (c.c_size_t(n),)
                self._calls[direction].append((kind, fn, call_args, name))
        if fmi2:
            self._do_step = c.CFUNCTYPE(c.c_int, c.c_void_p, c.c_double, c.c_double, c.c_int)(
                c.cast(lib.fmi2DoStep, c.c_void_p).value)
            self._step_args = (handle,)
        else:
            self._flags = [c.c_bool() for _ in range(3)] + [c.c_double()]
            self._do_step = c.CFUNCTYPE(c.c_int, c.c_void_p, c.c_double, c.c_double, c.c_bool, c.c_void_p,
                                        c.c_void_p, c.c_void_p, c.c_void_p)(c.cast(lib.fmi3DoStep, c.c_void_p).value)
            self._step_args = (handle,)
            self._step_tail = (True,) + tuple(c.cast(c.byref(f), c.c_void_p) for f in self._flags)
        self._in_real = self._in["real"]
        self._only_real_inputs = (len(self._calls["in"]) == 1 and self._calls["in"][0][0] == "real")
        if self._only_real_inputs:
            _, self._set_real, self._set_real_args, self._set_real_name = self._calls["in"][0]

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
                fmu.instantiate(loggingOn=True, logMessage=self._logger())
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

    def _set_start_values(self) -> None:
        fmu = self._fmu
        for name, value in self.parameters.items():
            v = self._by_name[name]
            vr = [v.valueReference]
            if v.type in _REAL:
                fmu.setReal(vr, [float(value)]) if self.fmi_version == "2.0" else fmu.setFloat64(vr, [float(value)])
            elif v.type in _BOOL:
                fmu.setBoolean(vr, [bool(value)])
            else:
                fmu.setInteger(vr, [int(value)]) if self.fmi_version == "2.0" else fmu.setInt32(vr, [int(value)])

    def initial_inputs(self) -> np.ndarray:
        """Start values of the inputs (what unconnected inputs keep)."""
        out = []
        for k in ("real", "int", "bool"):
            for v in self._groups["input", k]:
                start = self.parameters.get(v.name, v.start)
                if start in (None, ""):
                    out.append(0.0)
                elif isinstance(start, str) and start.lower() in ("true", "false"):
                    out.append(1.0 if start.lower() == "true" else 0.0)
                else:
                    out.append(float(start))
        return np.array(out)

    # -- the hot path -------------------------------------------------------------------
    def set_inputs(self, values: np.ndarray) -> None:
        if self._only_real_inputs:                 # the common case, kept to one copy and one call
            self._in_real[:] = values
            if self._set_real(*self._set_real_args) > 1:
                raise self._status_error(self._set_real_name, self._t_ns)
            return
        a, b = self._split_in
        self._in["real"][:] = values[:a]
        if b > a:
            self._in["int"][:] = np.rint(values[a:b])
        if len(values) > b:
            self._in["bool"][:] = values[b:] != 0
        for _, fn, args, name in self._calls["in"]:
            if fn(*args) > 1:
                raise self._status_error(name, self._t_ns)

    def get_outputs(self, out: np.ndarray) -> None:
        for _, fn, args, name in self._calls["out"]:
            if fn(*args) > 1:
                raise self._status_error(name, self._t_ns)
        a, b = self._split_out
        out[:a] = self._out["real"]
        if b > a:
            out[a:b] = self._out["int"]
        if len(out) > b:
            out[b:] = self._out["bool"]

    def do_step(self, t_ns: int, dt_ns: int) -> None:
        if self.fmi_version == "2.0":
            status = self._do_step(*self._step_args, t_ns / 1e9, dt_ns / 1e9, 1)
        else:
            status = self._do_step(*self._step_args, t_ns / 1e9, dt_ns / 1e9, *self._step_tail)
            if status <= 1 and self._flags[1].value:
                raise FMUError(f"{self.name} asked to terminate the simulation at t = {t_ns * 1e-9:.6f} s")
        if status > 1:
            raise self._status_error("doStep", t_ns)
        self._t_ns = t_ns + dt_ns

    def compiled(self):
        """The FMU for the compiled engine (cosim.master.compiled): its own C functions, reals only.

        None when the FMU has integer or boolean ports (the Python engine runs).
        """
        from cosim.master.compiled import CompiledForm
        from cosim.native import structs as S
        g = self._groups
        if g["input", "int"] or g["input", "bool"] or g["output", "bool"]:
            return None
        fmi2 = self.fmi_version == "2.0"
        lib = self._fmu.dll
        names = ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep") if fmi2 else ("fmi3SetFloat64", "fmi3GetFloat64",
                                                                            "fmi3DoStep")
        set_fn, get_fn, step_fn = (ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in names)
        vr_in, vr_out = self._vr["input", "real"], self._vr["output", "real"]
        st = S.Fmu(fmi3=0 if fmi2 else 1, instance=self._component, set_fn=set_fn, get_fn=get_fn, step_fn=step_fn,
                   vr_in=ctypes.addressof(vr_in), n_in=len(vr_in), vr_out=ctypes.addressof(vr_out),
                   n_out=len(vr_out), out=S.dptr(self._out["real"]), t_ns=self._t_ns)
        if g["output", "int"]:
            vr_int = self._vr["output", "int"]
            get_int = getattr(lib, "fmi2GetInteger" if fmi2 else "fmi3GetInt32")
            st.get_int_fn = ctypes.cast(get_int, ctypes.c_void_p).value
            st.vr_out_int, st.n_out_int = ctypes.addressof(vr_int), len(vr_int)
            st.out_int = self._out["int"].ctypes.data

        def error(code, t_ns):
            if code == S.E_TERMINATE:
                return FMUError(f"{self.name} asked to terminate the simulation at t = {t_ns * 1e-9:.6f} s")
            call = {S.E_SET: names[0], S.E_GET: names[1], S.E_STEP: "doStep",
                    S.E_GET_INT: "fmi2GetInteger" if fmi2 else "fmi3GetInt32"}.get(code, S.ERRORS.get(code, "?"))
            return self._status_error(call, t_ns)

        def finish():
            self._t_ns = int(st.t_ns)
        return CompiledForm(S.K_FMI3 if not fmi2 else S.K_FMI2, st, error=error, finish=finish)

    def _status_error(self, function: str, t_ns: int) -> FMUError:
        return self._error(function, t_ns, "returned an error status")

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

    def _message(self, what: str, t_ns: int, exc: Exception) -> str:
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


def _port(v, md) -> Port:
    unit = v.unit or (v.declaredType.unit if getattr(v, "declaredType", None) is not None else None) or ""
    return Port(v.name, unit or "", v.description or "")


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

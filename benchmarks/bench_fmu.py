"""The controller FMU: wall time of one sample (set inputs, doStep, get outputs), in microseconds.

One sample is what the master does once per controller period: set the 28
inputs, doStep(t_k, T), read the 24 Float64 outputs and the Int32 status.
Measured three ways, for FMI 2.0 and FMI 3.0, side by side in one process:

``highlevel``
    fmpy's convenience methods (``setReal(vrs, values)``, ``doStep(t, h)``,
    ``getReal(vrs)``), which build ctypes arrays on every call;
``raw``
    fmpy's one-to-one C-API methods (``fmi2SetReal(c, vr, n, value)``) with
    ctypes arrays made once, as cosim.master.fmu drives an FMU (target < 5 us);
``ctypes``
    the same C functions called without fmpy's Python wrapper around each call
    (``slave._functions[...]``), to show what that wrapper costs;
``floor``
    four raw calls that do no work (reading the status between samples): the
    price of crossing from Python into C four times, which bounds ``raw`` from
    below whatever the C code does;
``participant``
    what the co-simulation runs: cosim.master.fmu.FMUParticipant's
    set_inputs, do_step and get_outputs, which call the C functions of the
    library fmpy loaded through ctypes prototypes made once, arguments
    prebuilt (``fmu_sample_participant_us``), on the Python engine;
``compiled``
    the same FMU stepped by the compiled engine (cosim.master.compiled), fed
    by a table of the same inputs: the kernel calls the FMU's C functions
    itself, so a sample costs the C code and three indirect calls, no
    crossing from Python (``fmu_sample_compiled_us``).

Every sample recomputes the law (new inputs were set), legs {1,3}: the forward
kinematics runs too. Figures are medians over repetitions; spread = (max - min) / 2.
"""
from __future__ import annotations

import ctypes
import shutil

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from benchmarks._timing import interleaved, summary
from cosim.models import ensure_fmu
from cosim.models.controller import SPEC

VARIABLES = SPEC.variables(2)
variable = SPEC.variable
from cosim.kinematics import inverse_kinematics, leg_directions

_T = 1e-3
_INPUT_VRS = [v.value_reference for v in VARIABLES if v.causality == "input"]
_OUTPUT_VRS = [v.value_reference for v in VARIABLES if v.causality == "output" and v.type == "Float64"]
_STATUS_VR = variable("status").value_reference


def _inputs() -> list[float]:
    P, goal = np.array([0.1, 0.04, -0.93]), np.array([0.0, -0.25, -0.7])
    q = inverse_kinematics(P)
    return [float(x) for x in np.concatenate([leg_directions(P, q).ravel(), leg_directions(goal).ravel(), q])]


def _slave(version: int, unzipdir: str):
    md = read_model_description(unzipdir)
    cls = FMU2Slave if version == 2 else FMU3Slave
    s = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=f"bench{version}")
    s.instantiate()
    if version == 2:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    else:
        s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    return s


def _samplers(version: int, unzipdir: str, n: int) -> tuple[dict, list]:
    """Callables running n samples each, one per way of calling; and the slaves to free."""
    values = _inputs()
    slaves = [_slave(version, unzipdir) for _ in range(4)]
    clock = [0, 0, 0]   # samples done by each instance: every instance steps on its own time line

    hl = slaves[0]
    if version == 2:
        set_hl, get_hl, status_hl = hl.setReal, hl.getReal, hl.getInteger
    else:
        set_hl, get_hl, status_hl = hl.setFloat64, hl.getFloat64, hl.getInt32

    def highlevel():
        k0 = clock[0]
        for k in range(k0, k0 + n):
            set_hl(_INPUT_VRS, values)
            hl.doStep(k * _T, _T)
            get_hl(_OUTPUT_VRS)
            status_hl([_STATUS_VR])
        clock[0] = k0 + n

    vr_in = (ctypes.c_uint32 * len(_INPUT_VRS))(*_INPUT_VRS)
    x_in = (ctypes.c_double * len(values))(*values)
    vr_out = (ctypes.c_uint32 * len(_OUTPUT_VRS))(*_OUTPUT_VRS)
    y_out = (ctypes.c_double * len(_OUTPUT_VRS))()
    vr_st = (ctypes.c_uint32 * 1)(_STATUS_VR)
    st = (ctypes.c_int32 * 1)()
    n_in, n_out = len(_INPUT_VRS), len(_OUTPUT_VRS)
    flags = [ctypes.c_bool() for _ in range(3)] + [ctypes.c_double()]
    flag_refs = [ctypes.pointer(f) for f in flags]

    def loop(slave, index, calls):
        set_real, do_step, get_real, get_int = calls
        comp = slave.component

        def run():
            k0 = clock[index]
            if version == 2:
                for k in range(k0, k0 + n):
                    set_real(comp, vr_in, n_in, x_in)
                    do_step(comp, k * _T, _T, 1)
                    get_real(comp, vr_out, n_out, y_out)
                    get_int(comp, vr_st, 1, st)
            else:
                f0, f1, f2, f3 = flag_refs
                for k in range(k0, k0 + n):
                    set_real(comp, vr_in, n_in, x_in, n_in)
                    do_step(comp, k * _T, _T, True, f0, f1, f2, f3)
                    get_real(comp, vr_out, n_out, y_out, n_out)
                    get_int(comp, vr_st, 1, st, 1)
            clock[index] = k0 + n
        return run

    p = f"fmi{version}"
    names = (f"{p}SetReal", f"{p}DoStep", f"{p}GetReal", f"{p}GetInteger") if version == 2 else \
        (f"{p}SetFloat64", f"{p}DoStep", f"{p}GetFloat64", f"{p}GetInt32")
    raw = loop(slaves[1], 1, [getattr(slaves[1], name) for name in names])
    bare = loop(slaves[2], 2, [slaves[2]._functions[name] for name in names])
    get_status, comp3 = getattr(slaves[3], names[3]), slaves[3].component
    extra = () if version == 2 else (1,)

    def floor():
        for _ in range(n):
            get_status(comp3, vr_st, 1, st, *extra)
            get_status(comp3, vr_st, 1, st, *extra)
            get_status(comp3, vr_st, 1, st, *extra)
            get_status(comp3, vr_st, 1, st, *extra)
    return {"highlevel": highlevel, "raw": raw, "ctypes": bare, "floor": floor}, slaves


def run(quick: bool = False) -> dict:
    reps = 3 if quick else 9
    n = 2000 if quick else 20000
    out = {}
    for version in (2, 3):
        unzipdir = extract(str(ensure_fmu("quattro_vs", version, quiet=True)))
        try:
            fns, slaves = _samplers(version, unzipdir, n)
            times = interleaved(fns, reps)
            prefix = "fmu" if version == 2 else "fmu3"
            for way, t in times.items():
                median, spread = summary(t, 1e6 / n)
                out[f"{prefix}_sample_{way}_us"] = median
                out[f"{prefix}_sample_{way}_us_spread"] = spread
            for s in slaves:
                s.terminate()
                s.freeInstance()
        finally:
            shutil.rmtree(unzipdir, ignore_errors=True)
        median, spread = summary(interleaved({"p": _participant_sampler(version, n)}, reps)["p"], 1e6 / n)
        prefix = "fmu" if version == 2 else "fmu3"
        out[f"{prefix}_sample_participant_us"] = median
        out[f"{prefix}_sample_participant_us_spread"] = spread
        runs = [_compiled_sample_us(version, n) for _ in range(reps)]
        out[f"{prefix}_sample_compiled_us"] = float(np.median(runs))
        out[f"{prefix}_sample_compiled_us_spread"] = (max(runs) - min(runs)) / 2
    return out


def _compiled_sample_us(version: int, n: int) -> float:
    """Wall time per sample (us) of n samples on the compiled engine, start and stop excluded."""
    from cosim.master import Connection, Execution, System
    from cosim.master.fmu import FMUParticipant
    from cosim.master.sources import TableSource
    p = FMUParticipant(ensure_fmu("quattro_vs", version, quiet=True), "controller", step_ns=1_000_000)
    table = TableSource("inputs", p.inputs, [0], [_inputs()], step_ns=1_000_000)
    system = System([table, p], [Connection("inputs", port.name, "controller", port.name) for port in p.inputs])
    execution = Execution(system, engine="compiled")
    r = execution.run(n * 1_000_000, handle_sigint=False)
    return (r.wall_s - r.start_s - r.stop_s) / n * 1e6


def _participant_sampler(version: int, n: int):
    """n samples through FMUParticipant, as the master makes them."""
    from cosim.master.fmu import FMUParticipant
    p = FMUParticipant(ensure_fmu("quattro_vs", version, quiet=True), "controller", step_ns=1_000_000)
    p.initialize(0)
    values = np.array(_inputs())
    outputs = np.empty(len(p.outputs))
    state = {"t": 0}

    def fn():
        t = state["t"]
        for _ in range(n):
            p.set_inputs(values)
            p.get_outputs(outputs)
            p.do_step(t, 1_000_000)
            t += 1_000_000
        state["t"] = t
    return fn


if __name__ == "__main__":
    for key, value in run(quick=False).items():
        print(f"{key:40s} {value:.4g}")

"""The test FMU "probe": every FMI type as inputs and outputs, arrays, a stop request, an early return.

Its outputs are functions of the step count k = round(t / 1 ms), so a test can
compute them independently (:func:`expected`); its ``e_*`` outputs echo its
``x_*`` inputs at the same instant (direct feedthrough), so a chain of two
probes shows what crossed each connection. Parameters: ``stop_at`` (s, 0:
never) asks to end the simulation in the first step that reaches it;
``early_at`` (s, 0: never; FMI 3 only) makes the step that crosses it return
early there; ``fail_at`` (s, 0: never) makes the first step that reaches it
fail; ``n`` (FMI 3, a structural parameter) is the size of ``y_arr`` and
``x_arr`` (3: the only size this FMU's storage has; another is refused when it
initialises). The C is tests/master/probe/probe.c, built by the project's
FMU build (cosim.models.build) like the project's own FMUs.
"""
from __future__ import annotations

import numpy as np

from cosim.models import Model
from cosim.models.variables import Block, ModelSpec

#: (suffix, FMI 3 type) of every type the probe carries
KINDS = (("f64", "Float64"), ("f32", "Float32"), ("i8", "Int8"), ("u8", "UInt8"), ("i16", "Int16"),
         ("u16", "UInt16"), ("i32", "Int32"), ("u32", "UInt32"), ("i64", "Int64"), ("u64", "UInt64"),
         ("bool", "Boolean"), ("enum", "Enumeration"), ("str", "String"), ("bin", "Binary"))
FMI2_KINDS = {"Float64", "Int32", "Boolean", "Enumeration", "String"}
N_ARR = 3


def _blocks(objects: bool = True):
    kinds = [(k, t) for k, t in KINDS if objects or t not in ("String", "Binary")]
    out = [Block("time", "Float64", "independent", "continuous", "simulation time", unit="s"),
           Block("stop_at", "Float64", "parameter", "fixed",
                 "ask to end the simulation in the step that reaches this time (0: never)", 0.0, unit="s"),
           Block("early_at", "Float64", "parameter", "fixed",
                 "return early at this time from the step that crosses it (FMI 3; 0: never)", 0.0, unit="s"),
           Block("fail_at", "Float64", "parameter", "fixed",
                 "return an error from the first step that reaches this time (0: never)", 0.0, unit="s"),
           Block("n", "UInt64", "structuralParameter", "fixed", "size of y_arr and x_arr", N_ARR, fmi2=False)]
    for key, t in kinds:
        enum = "Mode" if t == "Enumeration" else None
        start = {"String": "", "Binary": b"", "Boolean": False, "Enumeration": 1}.get(t, 0)
        out.append(Block(f"x_{key}", t, "input", "discrete", f"an input of type {t}", start,
                         fmi2=t in FMI2_KINDS, declared_type=enum))
    out.append(Block("x_arr", "Float64", "input", "discrete", "an input array", 0.0, (N_ARR,), fmi3_array=True,
                     dimension="n"))
    for key, t in kinds:
        enum = "Mode" if t == "Enumeration" else None
        out.append(Block(f"y_{key}", t, "output", "discrete", f"a function of the step count ({t})",
                         initial="calculated", depends=(), fmi2=t in FMI2_KINDS, declared_type=enum))
    out.append(Block("y_arr", "Float64", "output", "discrete", "(j k) for j = 1..n", shape=(N_ARR,),
                     fmi3_array=True, dimension="n", initial="calculated", depends=()))
    out.append(Block("y_mat", "Int32", "output", "discrete", "10 k + 2 a + b (a, b 0-based)", shape=(2, 2),
                     fmi3_array=True, initial="calculated", depends=()))
    for key, t in kinds:
        enum = "Mode" if t == "Enumeration" else None
        out.append(Block(f"e_{key}", t, "output", "discrete", f"x_{key} as set", initial="calculated",
                         depends=(f"x_{key}",), fmi2=t in FMI2_KINDS, declared_type=enum))
    out.append(Block("e_arr", "Float64", "output", "discrete", "x_arr as set", shape=(N_ARR,), fmi3_array=True,
                     dimension="n", initial="calculated", depends=("x_arr",)))
    return tuple(out)


def make_spec(objects: bool = True) -> ModelSpec:
    """The probe's table; without ``objects``, no String or Binary variables (the compiled engine's case)."""
    return ModelSpec(
        identifier="probe", prefix="PRB", name="probe",
        description="a test FMU of every FMI type, arrays, stop requests and early returns (quattro-cosim tests)",
        blocks=_blocks(objects), sources=("probe.c",), source_dir="tests/master/probe", can_get_set_state=False,
        step_size=0.001, stop_time=0.05, enumerations={"Mode": [("a", 1, "first"), ("b", 2, "second"),
                                                                ("c", 3, "third")]})


SPEC = make_spec()


class _Probe(Model):
    def __init__(self, objects: bool):
        super().__init__("probe", __name__)
        self.objects = objects

    @property
    def spec(self):
        return make_spec(self.objects)


def expected(k: int) -> dict:
    """The probe's y_* outputs at step count k, computed here from the definitions in probe.c's comment."""
    k = int(k)
    return {
        "y_f64": 0.5 * k + 0.125,
        "y_f32": float(np.float32(0.1 * k)),
        "y_i8": k % 256 - 128,
        "y_u8": (k * 53) % 256,
        "y_i16": -30000 + (k * 1001) % 60000,
        "y_u16": 65535 - k % 65536,
        "y_i32": -2_000_000_000 + k * 123_457,
        "y_u32": 4_000_000_000 + k,
        "y_i64": -9_000_000_000_000_000_000 + k * 1_000_000_007,
        "y_u64": 18_000_000_000_000_000_000 + k,
        "y_bool": k % 3 == 0,
        "y_enum": 1 + k % 3,
        "y_str": f"step {k}",
        "y_bin": bytes([k & 0xFF, 0x00, 0xFF, (k >> 8) & 0xFF]),
        **{f"y_arr[{j + 1}]": float((j + 1) * k) for j in range(N_ARR)},
        **{f"y_mat[{a + 1},{b + 1}]": 10 * k + 2 * a + b for a in range(2) for b in range(2)},
    }


def build(tmp_dir, fmi_version: int, objects: bool = True):
    """Build the probe FMU for a version into tmp_dir (without String and Binary variables unless
    ``objects``); returns its path."""
    from pathlib import Path

    from cosim.models import build as B
    tmp_dir = Path(tmp_dir)
    tag = "" if objects else "_numeric"
    return B.build(_Probe(objects), fmi_version, out=tmp_dir / f"probe{tag}_fmi{fmi_version}.fmu",
                   work=tmp_dir / f"probe{tag}_build{fmi_version}")

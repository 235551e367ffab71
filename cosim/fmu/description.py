"""The controller FMU's variables: one table, rendered three ways.

The table below is the only place where the FMU's interface is written down.
From it come

* ``modelDescription.xml`` for FMI 2.0 and for FMI 3.0 (:func:`model_description`),
* ``sources/buildDescription.xml`` for FMI 3.0 (:func:`build_description`),
* ``quattro_vs_model.h`` (:func:`c_header`), the header the C sources compile
  against: value references, start values, the law's tolerances and the leg
  angles. The C code therefore never repeats a number of this table.

Start values are not typed here either: the geometry comes from
:data:`cosim.kinematics.DEFAULT_GEOMETRY`, the gain, the damping threshold and
the tolerances from :mod:`cosim.control.law`, the input start values from the
kinematics of :data:`START_POSE`, so that an FMU nobody connects is a valid,
resting controller (zero error, zero command).

Value references are unique across types in both FMI versions and grouped in
blocks (inputs, Float64 outputs, status, Float64 parameters, Boolean
parameters), each block in row-major order of its indices (leg, then x, y, z);
the C code dispatches on these contiguous ranges.
"""
from __future__ import annotations

import hashlib
import inspect
import uuid
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from itertools import product

import numpy as np

from cosim import __version__
from cosim.control import law
from cosim.kinematics import DEFAULT_GEOMETRY, N_LEGS, inverse_kinematics, leg_directions

MODEL_IDENTIFIER = "quattro_vs"
MODEL_NAME = "quattro_vs"
HEADER_NAME = "quattro_vs_model.h"

#: platform position (m) whose kinematics gives the inputs' start values: the conventions'
#: worked example, also the start of the paper's Simulation 1
START_POSE = (0.1, 0.04, -0.93)
#: legs observed by default (1-based): the pair with which the paper's Simulation 1 converges
DEFAULT_OBSERVED_LEGS = (1, 3)
#: default sample period T (s) and latency L (s) of the controller
DEFAULT_SAMPLE_PERIOD = 0.001
DEFAULT_LATENCY = 0.0

#: SI units used by the variables, as exponents of the FMI base units
UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "1/s": {"s": -1},
    "m": {"m": 1},
    "1/m": {"m": -1},
    "m/s": {"m": 1, "s": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
}

LOG_CATEGORIES = {
    "logStatusError": "invalid input or parameter, call out of sequence, step off the controller's time grid",
}

_AXES = "xyz"
#: FMI 3 spelling of the FMI 2 type names used in the table
_FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


@dataclass(frozen=True)
class Variable:
    """One scalar variable of the FMU.

    ``block`` names the array the scalar belongs to (``"u_d"`` for ``u_d[2,3]``)
    and ``index`` is its 0-based position in it (``(1, 2)``); ``depends_on``
    lists, for outputs, the value references of the inputs the output is a
    function of at a sample instant (ModelStructure).
    """

    name: str
    value_reference: int
    causality: str          # independent, input, output, parameter
    variability: str        # continuous, discrete, fixed
    type: str               # Real, Integer, Boolean (FMI 2 names)
    start: float | int | bool | None
    unit: str | None
    description: str
    block: str
    index: tuple[int, ...] = ()
    depends_on: tuple[int, ...] = ()

    @property
    def initial(self) -> str | None:
        """FMI ``initial``: outputs and parameters start from their start value.

        Outputs are exact, not calculated, because the first sample is taken
        in Step Mode (see docs/controller-fmu.md): in Initialization Mode the
        outputs are the zeros of "no result yet".
        """
        return "exact" if self.causality in ("output", "parameter") else None


def _default_gain() -> float:
    # the paper's lambda, as the twin's signature defaults it
    return float(inspect.signature(law.control_law).parameters["lam"].default)


def _build_table() -> tuple[Variable, ...]:
    g = DEFAULT_GEOMETRY
    P0 = np.asarray(START_POSE)
    q0 = inverse_kinematics(P0, g)
    u0 = leg_directions(P0, q0, g)
    rows: list[Variable] = []

    def add(block, causality, variability, type_, unit, description, starts, shape=(), depends=None):
        """Append the scalars of one block; ``description`` may use {i} (first index, 1-based)
        and {axis} (x, y or z, when the last dimension is 3)."""
        for index in product(*(range(n) for n in shape)):
            name = block + ("[" + ",".join(str(k + 1) for k in index) + "]" if shape else "")
            words = {"i": index[0] + 1 if index else "",
                     "axis": _AXES[index[-1]] if shape and shape[-1] == 3 else ""}
            start = np.broadcast_to(np.asarray(starts), shape)[index] if starts is not None else None
            start = None if start is None else {"Real": float, "Integer": int, "Boolean": bool}[type_](start)
            rows.append(Variable(name, len(rows), causality, variability, type_, start, unit,
                                 description.format(**words), block, index,
                                 tuple(v.value_reference for v in depends(index)) if depends else ()))

    add("time", "independent", "continuous", "Real", "s", "simulation time", None)
    add("u", "input", "continuous", "Real", None,
        "measured direction of leg {i}, {axis} component (unit vector, base frame)", u0, (N_LEGS, 3))
    add("u_d", "input", "continuous", "Real", None,
        "desired direction of leg {i}, {axis} component (unit vector, base frame)", u0, (N_LEGS, 3))
    add("q", "input", "continuous", "Real", "rad", "measured actuator angle of leg {i}", q0, (N_LEGS,))

    inputs = [v for v in rows if v.causality == "input"]

    def all_inputs(index):
        # q enters through v_perp and the forward kinematics; u of every observed leg through N^T
        return inputs

    def own_leg(index):
        # e_i = u_i x u_di involves leg i only
        return [v for v in inputs if v.block in ("u", "u_d") and v.index[0] == index[0]]

    add("qdot_cmd", "output", "discrete", "Real", "rad/s", "commanded velocity of actuator {i} (eq. 18)",
        0.0, (N_LEGS,), all_inputs)
    add("e", "output", "discrete", "Real", None,
        "error u x u_d of leg {i}, {axis} component (eq. 15); zero for an unobserved leg",
        0.0, (N_LEGS, 3), own_leg)
    add("e_norm", "output", "discrete", "Real", None, "norm of the error of leg {i}", 0.0, (N_LEGS,), own_leg)
    add("tau_p", "output", "discrete", "Real", "m/s",
        "commanded platform velocity, {axis} component (eq. 17, damped least squares)", 0.0, (3,), all_inputs)
    add("sigma_min", "output", "discrete", "Real", "1/m", "smallest singular value of the stacked N^T",
        0.0, (), all_inputs)
    add("status", "output", "discrete", "Integer", None,
        f"{law.STATUS_OK}: ok, {law.STATUS_DAMPED}: damped near a singularity, "
        f"{law.STATUS_INVALID}: invalid input (the other outputs hold their last valid values)",
        law.STATUS_OK, (), all_inputs)

    add("lambda", "parameter", "fixed", "Real", "1/s", "gain lambda of eq. 17", _default_gain())
    add("l1", "parameter", "fixed", "Real", "m", "proximal arm length |A_i B_i|", g.l1)
    add("l2", "parameter", "fixed", "Real", "m", "parallelogram rod length |B_i C_i|", g.l2)
    add("r_A", "parameter", "fixed", "Real", "m", "radius of the motor points A_i", g.r_A)
    add("r_C", "parameter", "fixed", "Real", "m", "radius of the platform points C_i about P", g.r_C)
    add("sample_period", "parameter", "fixed", "Real", "s", "sample period T; samples at t_k = k T",
        DEFAULT_SAMPLE_PERIOD)
    add("latency", "parameter", "fixed", "Real", "s",
        "latency L in [0, T): a result sampled at t_k is output from t_k + L", DEFAULT_LATENCY)
    add("sigma_threshold", "parameter", "fixed", "Real", "1/m",
        "damping threshold on sigma_min (damped least squares below it); > 0", law.SIGMA_THRESHOLD)
    observed = [leg in DEFAULT_OBSERVED_LEGS for leg in range(1, N_LEGS + 1)]
    add("observe", "parameter", "fixed", "Boolean", None, "leg {i} is observed (2 to 4 legs)", observed, (N_LEGS,))
    return tuple(rows)


VARIABLES: tuple[Variable, ...] = _build_table()
_BY_NAME = {v.name: v for v in VARIABLES}


def variable(name: str) -> Variable:
    """The variable called ``name`` ("u[2,3]", "lambda"); KeyError if there is none."""
    return _BY_NAME[name]


def block(name: str) -> tuple[Variable, ...]:
    """Every scalar of an array, in value-reference order: block("q") -> q[1]..q[4]."""
    return tuple(v for v in VARIABLES if v.block == name)


def _digest() -> str:
    text = repr(VARIABLES) + repr(UNITS)
    return hashlib.sha256(text.encode()).hexdigest()


#: identifies this interface; the binaries refuse an instantiation with any other token
INSTANTIATION_TOKEN = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "quattro-cosim/quattro_vs/" + _digest())) + "}"


# ---------------------------------------------------------------------------------------------
# rendering
# ---------------------------------------------------------------------------------------------

def _text(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _xml(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _unit_definitions(parent: ET.Element) -> None:
    units = ET.SubElement(parent, "UnitDefinitions")
    for name, exponents in UNITS.items():
        unit = ET.SubElement(units, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in exponents.items()})


def _common_head(parent: ET.Element) -> None:
    _unit_definitions(parent)
    cats = ET.SubElement(parent, "LogCategories")
    for name, text in LOG_CATEGORIES.items():
        ET.SubElement(cats, "Category", name=name, description=text)
    ET.SubElement(parent, "DefaultExperiment", startTime="0.0", stopTime="1.0",
                  stepSize=_text(variable("sample_period").start))


_DESCRIPTION = ("Leg-observation visual servo of the Adept Quattro with rigid platform "
                "(Rosenzveig, Briot, Martinet; eq. 18), sampled every sample_period with zero-order hold "
                "and a latency; a quattro-cosim controller")


def model_description(fmi_version: int, source_files: list[str]) -> str:
    """modelDescription.xml for FMI 2.0 or 3.0.

    Parameters
    ----------
    fmi_version : 2 or 3
    source_files : list of str
        C files of the source FMU, relative to ``sources/`` (FMI 2 lists them here;
        FMI 3 in :func:`build_description`).
    """
    if fmi_version == 2:
        return _model_description_2(source_files)
    if fmi_version == 3:
        return _model_description_3()
    raise ValueError(f"FMI version must be 2 or 3, got {fmi_version!r}")


def _model_description_2(source_files: list[str]) -> str:
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": MODEL_NAME, "guid": INSTANTIATION_TOKEN,
        "description": _DESCRIPTION, "generationTool": f"quattro-cosim {__version__}",
        "variableNamingConvention": "structured"})
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL_IDENTIFIER,
        "canHandleVariableCommunicationStepSize": "true",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true"})
    files = ET.SubElement(cs, "SourceFiles")
    for name in source_files:
        ET.SubElement(files, "File", name=name)
    _common_head(root)
    mv = ET.SubElement(root, "ModelVariables")
    index = {}
    for n, v in enumerate(VARIABLES, start=1):
        index[v.value_reference] = n
        attrs = {"name": v.name, "valueReference": str(v.value_reference), "description": v.description,
                 "causality": v.causality, "variability": v.variability}
        if v.initial:
            attrs["initial"] = v.initial
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        typed = {}
        if v.unit:
            typed["unit"] = v.unit
        if v.start is not None:
            typed["start"] = _text(v.start)
        ET.SubElement(sv, v.type, typed)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(ms, "Outputs")
    for v in VARIABLES:
        if v.causality == "output":
            # no dependenciesKind: the default, "dependent", is the honest one (e = u x u_d is
            # not linear in the inputs); the dependency holds at sample instants (discrete outputs)
            ET.SubElement(outputs, "Unknown", index=str(index[v.value_reference]),
                          dependencies=" ".join(str(index[r]) for r in v.depends_on))
    return _xml(root)


def _model_description_3() -> str:
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": MODEL_NAME, "instantiationToken": INSTANTIATION_TOKEN,
        "description": _DESCRIPTION, "generationTool": f"quattro-cosim {__version__}",
        "variableNamingConvention": "structured"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL_IDENTIFIER,
        "canHandleVariableCommunicationStepSize": "true",
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "hasEventMode": "false"})
    _common_head(root)
    mv = ET.SubElement(root, "ModelVariables")
    for v in VARIABLES:
        attrs = {"name": v.name, "valueReference": str(v.value_reference), "description": v.description,
                 "causality": v.causality, "variability": v.variability}
        if v.initial:
            attrs["initial"] = v.initial
        if v.unit:
            attrs["unit"] = v.unit
        if v.start is not None:
            attrs["start"] = _text(v.start)
        ET.SubElement(mv, _FMI3_TYPE[v.type], attrs)
    ms = ET.SubElement(root, "ModelStructure")
    for v in VARIABLES:
        if v.causality == "output":
            ET.SubElement(ms, "Output", valueReference=str(v.value_reference),
                          dependencies=" ".join(str(r) for r in v.depends_on))
    return _xml(root)


def build_description(source_files: list[str]) -> str:
    """sources/buildDescription.xml of the FMI 3.0 source FMU."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    bc = ET.SubElement(root, "BuildConfiguration", modelIdentifier=MODEL_IDENTIFIER)
    fs = ET.SubElement(bc, "SourceFileSet", language="C99")
    for name in source_files:
        ET.SubElement(fs, "SourceFile", name=name)
    return _xml(root)


def _c_array(values) -> str:
    return "{ " + ", ".join(values) + " }"


def _c_double(x: float) -> str:
    # repr is the shortest string that reads back as the same double; C's strtod rounds correctly
    text = repr(float(x))
    return text if any(c in text for c in ".en") else text + ".0"


def c_header() -> str:
    """quattro_vs_model.h: everything the C sources need from the table, as macros."""
    groups = {
        "INPUT": [v for v in VARIABLES if v.causality == "input"],
        "OUTPUT": [v for v in VARIABLES if v.causality == "output" and v.type == "Real"],
        "PARAM": [v for v in VARIABLES if v.causality == "parameter" and v.type == "Real"],
        "OBSERVE": list(block("observe")),
    }
    for name, members in groups.items():
        refs = [v.value_reference for v in members]
        if refs != list(range(refs[0], refs[0] + len(refs))):
            raise AssertionError(f"the {name} value references must be contiguous, got {refs}")
    g = DEFAULT_GEOMETRY
    lines = [
        f"/* {HEADER_NAME}: generated by cosim/fmu/description.py from the FMU's variable table.",
        "   Do not edit: change the table and rebuild (cosim fmu build). */",
        "#ifndef QUATTRO_VS_MODEL_H",
        "#define QUATTRO_VS_MODEL_H",
        "",
        f'#define QVS_MODEL_IDENTIFIER "{MODEL_IDENTIFIER}"',
        f'#define QVS_INSTANTIATION_TOKEN "{INSTANTIATION_TOKEN}"',
        "",
        "/* value references of the first scalar of each block (row-major: leg, then x, y, z) */",
    ]
    for name in dict.fromkeys(v.block for v in VARIABLES):
        lines.append(f"#define QVS_VR_{name.upper()} {block(name)[0].value_reference}")
    lines += ["", "/* contiguous ranges the accessors dispatch on */"]
    for name, members in groups.items():
        lines.append(f"#define QVS_{name}_FIRST {members[0].value_reference}")
        lines.append(f"#define QVS_N_{name} {len(members)}")
    lines.append(f"#define QVS_N_VARIABLES {len(VARIABLES)}")
    lines += [
        "",
        "/* start values, in value-reference order */",
        f"#define QVS_INPUT_START {_c_array(_c_double(v.start) for v in groups['INPUT'])}",
        f"#define QVS_PARAM_START {_c_array(_c_double(v.start) for v in groups['PARAM'])}",
        f"#define QVS_OBSERVE_START {_c_array('true' if v.start else 'false' for v in groups['OBSERVE'])}",
        "",
        "/* variable names by value reference, for messages */",
        f"#define QVS_VARIABLE_NAMES {_c_array(chr(34) + v.name + chr(34) for v in VARIABLES)}",
        "",
        "/* the law's constants (cosim/control/law.py) */",
        f"#define QVS_UNIT_TOL {_c_double(law.UNIT_TOL)}",
        f"#define QVS_TYPE1_TOL {_c_double(law.TYPE1_TOL)}",
        f"#define QVS_STATUS_OK {law.STATUS_OK}",
        f"#define QVS_STATUS_DAMPED {law.STATUS_DAMPED}",
        f"#define QVS_STATUS_INVALID {law.STATUS_INVALID}",
        "",
        "/* radial unit vectors (cos theta_i, sin theta_i) of the legs (cosim.kinematics.DEFAULT_GEOMETRY.e) */",
        f"#define QVS_LEG_COS {_c_array(_c_double(c) for c in g.e[:, 0])}",
        f"#define QVS_LEG_SIN {_c_array(_c_double(s) for s in g.e[:, 1])}",
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)

"""An FMU's variables: one table, rendered as modelDescription.xml (FMI 2.0 and 3.0) and a C header.

Every FMU of the project (cosim.models: the controller, the MuJoCo plant, the
measurement) writes its interface down once, as a :class:`ModelSpec` holding
:class:`Block` rows. From it come

* ``modelDescription.xml`` for FMI 2.0 and 3.0 (:func:`model_description`);
* ``sources/buildDescription.xml`` for FMI 3.0 (:func:`build_description`);
* ``<identifier>_variables.h`` (:func:`c_header`): the values struct the model's
  C code reads and writes, value-reference macros, the start values and the
  variable table of fmucore/fmucore.h. The C code never repeats a number or a
  name of the table.

A block is a scalar or an array (shape ``(4, 3)`` for ``u[1,1]`` .. ``u[4,3]``).
FMI 2 has no arrays: a block is rendered as scalars named with 1-based indices,
one value reference each. FMI 3 renders a block the same way unless
``fmi3_array`` asks for one array variable with ``Dimension`` elements (whose
size a structural parameter may hold: ``dimension``). A block of a type FMI 2
lacks must be marked ``fmi2=False``, which leaves it out of the FMI 2 FMU: its
C storage stays, its variable does not exist there. Value references are dense,
in table order, per version, so that the C core can index its table by them.
"""
from __future__ import annotations

import hashlib
import math
import uuid
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import cached_property
from itertools import product
from typing import Callable

import numpy as np

from cosim.master import types as _types

#: the C storage type of each FMI 3 type (fmucore.h)
_C_TYPES = {"Float64": "double", "Float32": "float", "Int8": "int8_t", "UInt8": "uint8_t", "Int16": "int16_t",
            "UInt16": "uint16_t", "Int32": "int32_t", "UInt32": "uint32_t", "Int64": "int64_t",
            "UInt64": "uint64_t", "Boolean": "bool", "String": "char *", "Binary": "fc_binary",
            "Enumeration": "int64_t"}
#: FMI 3 type names the table uses, with their C storage type and fmucore.h fc_type, in fc_type's
#: order (the master's codes of the types, cosim.master.types.CODES)
TYPES = {name: (_C_TYPES[name], f"FC_{name.upper()}") for name in sorted(_types.CODES, key=_types.CODES.get)}
#: what FMI 2.0 calls the types it has (the inverse of cosim.master.types.FMI2_NAMES)
FMI2_TYPES = {fmi3: fmi2 for fmi2, fmi3 in _types.FMI2_NAMES.items()}
_CAUSALITY = {"independent": "FC_INDEPENDENT", "parameter": "FC_PARAMETER",
              "calculatedParameter": "FC_CALCULATED_PARAMETER", "input": "FC_INPUT", "output": "FC_OUTPUT",
              "local": "FC_LOCAL", "structuralParameter": "FC_STRUCTURAL_PARAMETER"}
_VARIABILITY = {"constant": "FC_CONSTANT", "fixed": "FC_FIXED", "tunable": "FC_TUNABLE",
                "discrete": "FC_DISCRETE", "continuous": "FC_CONTINUOUS"}

#: SI units the project's FMUs use, as exponents of the FMI base units
UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1}, "1/s": {"s": -1}, "m": {"m": 1}, "1/m": {"m": -1}, "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2}, "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2}, "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1}, "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "px": {},
}

_AXES = "xyz"


@dataclass(frozen=True)
class Block:
    """A scalar or an array of the FMU.

    ``description`` may use ``{i}`` (first index, 1-based), ``{j}`` (second),
    ``{axis}`` (x, y or z when the last dimension is 3). ``start`` is a scalar
    (broadcast) or an array of the block's shape. ``depends`` (outputs) names
    the blocks the output is a function of at a communication point, or is a
    callable from the 0-based element index to the element names
    ("u[2,1]") it depends on. ``c_name`` is the field of the C values struct
    (default: the name, made an identifier). ``dimension`` names the UInt64
    structural parameter whose value is a one-dimensional FMI 3 array's size
    (its start value must equal the shape). ``fmi2`` False leaves the block out
    of FMI 2.0.
    """

    name: str
    type: str
    causality: str
    variability: str
    description: str | Callable
    start: object = None
    shape: tuple[int, ...] = ()
    unit: str | None = None
    initial: str | None = None
    depends: tuple[str, ...] | Callable | None = None
    fmi3_array: bool = False
    declared_type: str | None = None      # an Enumeration's type name
    c_name: str | None = None
    min: float | None = None
    max: float | None = None
    dimension: str | None = None
    fmi2: bool = True

    def __post_init__(self):
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: unknown type {self.type!r}")
        if self.causality not in _CAUSALITY or self.variability not in _VARIABILITY:
            raise ValueError(f"{self.name}: bad causality/variability {self.causality}/{self.variability}")

    @property
    def count(self) -> int:
        return math.prod(self.shape) if self.shape else 1

    @property
    def field(self) -> str:
        return self.c_name or self.name.replace(".", "_").replace("[", "_").replace("]", "")

    def element_names(self) -> list[str]:
        """Names of the scalars, in row-major order: u[1,1], u[1,2], ..."""
        if not self.shape:
            return [self.name]
        return [f"{self.name}[{','.join(str(k + 1) for k in idx)}]" for idx in _indices(self.shape)]

    def element_description(self, idx: tuple[int, ...]) -> str:
        if callable(self.description):
            return self.description(idx)
        words = {"i": idx[0] + 1 if idx else "", "j": idx[1] + 1 if len(idx) > 1 else "",
                 "axis": _AXES[idx[-1]] if self.shape and self.shape[-1] == 3 else ""}
        return self.description.format(**words)

    def starts(self) -> list | None:
        """The start value of every element (row-major), typed; None if the block has none."""
        return None if self._starts is None else list(self._starts)

    @cached_property
    def _starts(self) -> tuple | None:
        # worked out once: a description asks for every element's
        if self.start is None:
            return None
        if self.type in ("String", "Binary"):
            values = [self.start] * self.count if not isinstance(self.start, (list, tuple)) else list(self.start)
        else:
            arr = np.broadcast_to(np.asarray(self.start), self.shape or ())
            values = [arr[idx] if self.shape else arr[()] for idx in _indices(self.shape)]
        return tuple(_typed(self.type, v) for v in values)

    def flat_index(self, element: tuple[int, ...]) -> int:
        """The row-major position of an element (0 for a scalar's ())."""
        return int(np.ravel_multi_index(element, self.shape)) if self.shape else 0

    def initial_attribute(self) -> str | None:
        """FMI ``initial``: given, or "exact" for outputs and parameters that have a start value."""
        if self.initial:
            return self.initial
        if self.causality in ("output", "parameter", "structuralParameter") and self.start is not None:
            return "exact"
        if self.causality == "calculatedParameter":
            return "calculated"
        return None


def _indices(shape):
    return list(product(*(range(n) for n in shape))) if shape else [()]


def _typed(type_: str, value):
    if type_ in ("Float64", "Float32"):
        return float(value)
    if type_ == "Boolean":
        return bool(value)
    if type_ in ("String",):
        return str(value)
    if type_ == "Binary":
        return bytes(value)
    return int(value)


@dataclass(frozen=True)
class ScalarOrArray:
    """One FMI variable as rendered for a version: a block's element, or (FMI 3) a whole block."""

    block: Block
    name: str
    value_reference: int
    element: tuple[int, ...] | None      # the element of the block, or None for the whole array

    @property
    def causality(self) -> str:
        return self.block.causality

    @property
    def variability(self) -> str:
        return self.block.variability

    @property
    def type(self) -> str:
        """The FMI 3 type name (FMI2_TYPES gives FMI 2's)."""
        return self.block.type

    @property
    def unit(self) -> str | None:
        return self.block.unit

    @property
    def start(self):
        """This scalar's start value (a list for a whole array), or None."""
        if self.element is None:
            return self.block.starts()
        starts = self.block._starts
        return None if starts is None else starts[self.block.flat_index(self.element)]


@dataclass(frozen=True)
class ModelSpec:
    """Everything an FMU's build and its description need to know about the model.

    Attributes
    ----------
    identifier : the modelIdentifier (binary name, C header name)
    prefix : C macro prefix ("QVS")
    name, description : modelName and description
    blocks : the variable table, in value-reference order
    sources : C files of the model, relative to ``source_dir``
    source_dir : where they are (a directory of the repository)
    log_categories : (name, description) pairs; the first is the error category
    can_get_set_state : whether the model saves FMU states (the C header's <prefix>_CAN_SAVE_STATE)
    step_size : default experiment step (s)
    enumerations : Enumeration type name -> [(item name, value, description)]
    constants : (macro name, C text, comment) rendered into the C header, for numbers the model's
        C code needs from elsewhere in the project (the geometry, tolerances)
    checks_own_steps : the model checks doStep's time and step size itself (fmucore.h; the C header's
        <prefix>_CHECKS_OWN_STEPS)
    """

    identifier: str
    prefix: str
    name: str
    description: str
    blocks: tuple[Block, ...]
    sources: tuple[str, ...]
    source_dir: str
    log_categories: tuple[tuple[str, str], ...] = (
        ("logStatusError", "invalid input or parameter, call out of sequence, a failed step"),
        ("logStatusWarning", "something the importer should know, the step went on"))
    can_get_set_state: bool = True
    step_size: float = 0.001
    stop_time: float = 1.0
    enumerations: dict = field(default_factory=dict)
    constants: tuple[tuple[str, str, str], ...] = ()
    checks_own_steps: bool = False
    c_standard: str = "C99"

    # -- resolved per FMI version ----------------------------------------------------------
    def variables(self, fmi_version: int) -> list[ScalarOrArray]:
        """The FMI variables of a version, value references dense from 0, in table order."""
        out = []
        for b in self.blocks:
            if fmi_version == 2 and not b.fmi2:
                continue
            if b.shape and fmi_version == 3 and b.fmi3_array:
                out.append(ScalarOrArray(b, b.name, len(out), None))
                continue
            for idx, name in zip(_indices(b.shape), b.element_names()):
                out.append(ScalarOrArray(b, name, len(out), idx if b.shape else ()))
        return out

    def block(self, name: str) -> Block:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)

    def variable(self, name: str, fmi_version: int = 2) -> ScalarOrArray:
        """The FMI variable called ``name`` ("u[2,3]", "lambda"); KeyError if there is none."""
        for v in self.variables(fmi_version):
            if v.name == name:
                return v
        raise KeyError(name)

    def value_references(self, name: str, fmi_version: int = 2) -> list[int]:
        """Value references of every scalar of a block (FMI 2 numbering, or FMI 3's if not an array there)."""
        return [v.value_reference for v in self.variables(fmi_version) if v.block.name == name]

    @property
    def token(self) -> str:
        """The instantiation token: changes with any change of the interface."""
        def stable(b: Block):
            # a callable's repr holds its address: its dependency lists, element by element, do not
            deps = ([sorted(b.depends(idx)) for idx in _indices(b.shape)] if callable(b.depends) else b.depends)
            text = [b.element_description(idx) for idx in _indices(b.shape)]
            return (b.name, b.type, b.causality, b.variability, text, repr(b.start), b.shape, b.unit,
                    b.initial, deps, b.fmi3_array, b.declared_type, b.field, b.min, b.max, b.dimension,
                    b.fmi2)
        text = (repr([stable(b) for b in self.blocks]) + repr(UNITS) + repr(self.enumerations) + self.identifier
                + repr(self.constants))
        digest = hashlib.sha256(text.encode()).hexdigest()
        return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"quattro-cosim/{self.identifier}/{digest}")) + "}"

    @property
    def header_name(self) -> str:
        return f"{self.identifier}_variables.h"


# ---------------------------------------------------------------------------------------------
# modelDescription.xml
# ---------------------------------------------------------------------------------------------

def _text(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, bytes):
        return value.hex()
    return str(value)


def _xml(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _units_used(spec: ModelSpec) -> list[str]:
    used = []
    for b in spec.blocks:
        if b.unit and b.unit not in used:
            if b.unit not in UNITS:
                raise ValueError(f"{spec.identifier}: unit {b.unit!r} of {b.name} is not in UNITS")
            used.append(b.unit)
    return used


def _head(spec: ModelSpec, root: ET.Element, fmi_version: int) -> None:
    units = _units_used(spec)
    if units:
        ud = ET.SubElement(root, "UnitDefinitions")
        for name in units:
            unit = ET.SubElement(ud, "Unit", name=name)
            ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
    if spec.enumerations:
        td = ET.SubElement(root, "TypeDefinitions")
        for tname, items in spec.enumerations.items():
            if fmi_version == 2:
                st = ET.SubElement(td, "SimpleType", name=tname)
                en = ET.SubElement(st, "Enumeration")
            else:
                en = ET.SubElement(td, "EnumerationType", name=tname)
            for item, value, text in items:
                ET.SubElement(en, "Item", name=item, value=str(value), description=text)
    cats = ET.SubElement(root, "LogCategories")
    for name, text in spec.log_categories:
        ET.SubElement(cats, "Category", name=name, description=text)
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime=_text(float(spec.stop_time)),
                  stepSize=_text(float(spec.step_size)))


def _attributes(v: ScalarOrArray) -> dict:
    b = v.block
    if v.element is not None:
        desc = b.element_description(v.element)
    else:
        desc = b.description("") if callable(b.description) else b.description.format(i="", j="", axis="")
    attrs = {"name": v.name, "valueReference": str(v.value_reference), "description": desc,
             "causality": b.causality, "variability": b.variability}
    initial = b.initial_attribute()
    if initial:
        attrs["initial"] = initial
    return attrs


def _start_text(v: ScalarOrArray) -> str | None:
    start = v.start
    if start is None or v.block.causality in ("independent",):
        return None
    if v.element is None:
        return " ".join(_text(s) for s in start)
    return _text(start)


def _type_attributes(b: Block) -> dict:
    """The attributes of a variable's type: declaredType, unit, min, max (those it has)."""
    attrs = {}
    if b.declared_type:
        attrs["declaredType"] = b.declared_type
    if b.unit:
        attrs["unit"] = b.unit
    if b.min is not None:
        attrs["min"] = _text(b.min)
    if b.max is not None:
        attrs["max"] = _text(b.max)
    return attrs


def _has_start(v: ScalarOrArray) -> bool:
    b = v.block
    if b.causality in ("independent", "calculatedParameter"):
        return False
    if b.causality == "output" and b.initial_attribute() != "exact":
        return False
    return b.start is not None


def _dependencies(spec: ModelSpec, v: ScalarOrArray, fmi_version: int, number) -> str | None:
    """The ModelStructure dependency list of an output, as numbers given by ``number(ScalarOrArray)``."""
    b = v.block
    if b.depends is None:
        return ""
    all_vars = [w for w in spec.variables(fmi_version) if not (fmi_version == 2 and w.causality == "independent")]
    if callable(b.depends):
        names = set(b.depends(v.element if v.element is not None else ()))
        chosen = [w for w in all_vars if w.name in names or (w.element is None and w.block.name in
                                                             {n.split("[")[0] for n in names})]
    else:
        chosen = [w for w in all_vars if w.block.name in b.depends]
    return " ".join(str(number(w)) for w in chosen)


def model_description(spec: ModelSpec, fmi_version: int) -> str:
    """modelDescription.xml of ``spec`` for FMI 2.0 or 3.0."""
    if fmi_version == 2:
        return _model_description_2(spec)
    if fmi_version == 3:
        return _model_description_3(spec)
    raise ValueError(f"FMI version must be 2 or 3, got {fmi_version!r}")


def _generation_tool() -> str:
    from cosim import __version__
    return f"quattro-cosim {__version__}"


def _model_description_2(spec: ModelSpec) -> str:
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": spec.name, "guid": spec.token, "description": spec.description,
        "generationTool": _generation_tool(), "variableNamingConvention": "structured"})
    cs = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.identifier,
        "canHandleVariableCommunicationStepSize": "true",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": _text(spec.can_get_set_state),
        "canSerializeFMUstate": _text(spec.can_get_set_state)})
    files = ET.SubElement(cs, "SourceFiles")
    for name in source_files(spec, 2):
        ET.SubElement(files, "File", name=name)
    _head(spec, root, 2)
    mv = ET.SubElement(root, "ModelVariables")
    # FMI 2 makes the independent variable optional and forbids it a start value, while FMI Library
    # (inside libcosim and others) reports one without a start value as an error: leave it out
    variables = [v for v in spec.variables(2) if v.block.causality != "independent"]
    index = {v.value_reference: n for n, v in enumerate(variables, start=1)}
    for v in variables:
        b = v.block
        if b.type not in FMI2_TYPES:
            raise ValueError(f"{spec.identifier}: {b.name} has type {b.type}, which FMI 2.0 does not have")
        sv = ET.SubElement(mv, "ScalarVariable", _attributes(v))
        typed = _type_attributes(b)
        if _has_start(v):
            typed["start"] = _start_text(v)
        ET.SubElement(sv, FMI2_TYPES[b.type], typed)
    ms = ET.SubElement(root, "ModelStructure")
    outs = [v for v in variables if v.block.causality == "output"]
    if outs:
        outputs = ET.SubElement(ms, "Outputs")
        for v in outs:
            deps = _dependencies(spec, v, 2, lambda w: index[w.value_reference])
            ET.SubElement(outputs, "Unknown", index=str(index[v.value_reference]), dependencies=deps)
    initial = [v for v in variables if v.block.causality in ("output", "calculatedParameter")
               and v.block.initial_attribute() in ("calculated", "approx")]
    if initial:
        iu = ET.SubElement(ms, "InitialUnknowns")
        for v in initial:
            ET.SubElement(iu, "Unknown", index=str(index[v.value_reference]))
    return _xml(root)


def _model_description_3(spec: ModelSpec) -> str:
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": spec.name, "instantiationToken": spec.token,
        "description": spec.description, "generationTool": _generation_tool(),
        "variableNamingConvention": "structured"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": spec.identifier,
        "canHandleVariableCommunicationStepSize": "true",
        "canGetAndSetFMUState": _text(spec.can_get_set_state),
        "canSerializeFMUState": _text(spec.can_get_set_state),
        "canReturnEarlyAfterIntermediateUpdate": "false",
        "hasEventMode": "false"})
    _head(spec, root, 3)
    mv = ET.SubElement(root, "ModelVariables")
    variables = spec.variables(3)
    for v in variables:
        b = v.block
        attrs = {**_attributes(v), **_type_attributes(b)}
        start = _start_text(v) if _has_start(v) else None
        if start is not None and b.type not in ("String", "Binary"):
            attrs["start"] = start
        el = ET.SubElement(mv, b.type, attrs)
        if start is not None and b.type in ("String", "Binary"):
            for s in (v.start if v.element is None else [v.start]):
                ET.SubElement(el, "Start", value=_text(s))
        if v.element is None:
            if b.dimension is not None:
                ET.SubElement(el, "Dimension", valueReference=str(spec.variable(b.dimension, 3).value_reference))
            else:
                for n in b.shape:
                    ET.SubElement(el, "Dimension", start=str(n))
    ms = ET.SubElement(root, "ModelStructure")
    for v in variables:
        if v.block.causality == "output":
            ET.SubElement(ms, "Output", valueReference=str(v.value_reference),
                          dependencies=_dependencies(spec, v, 3, lambda w: w.value_reference))
    for v in variables:
        if (v.block.causality in ("output", "calculatedParameter")
                and v.block.initial_attribute() in ("calculated", "approx")):
            ET.SubElement(ms, "InitialUnknown", valueReference=str(v.value_reference))
    return _xml(root)


def source_files(spec: ModelSpec, fmi_version: int) -> list[str]:
    """The C files of a source FMU, relative to its ``sources/``: the core, its wrapper, the model."""
    return ["fmucore.c", f"fmi{fmi_version}.c", *spec.sources]


def build_description(spec: ModelSpec) -> str:
    """sources/buildDescription.xml of the FMI 3.0 source FMU."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    bc = ET.SubElement(root, "BuildConfiguration", modelIdentifier=spec.identifier)
    fs = ET.SubElement(bc, "SourceFileSet", language=spec.c_standard)
    for name in source_files(spec, 3):
        ET.SubElement(fs, "SourceFile", name=name)
    return _xml(root)


# ---------------------------------------------------------------------------------------------
# the C header
# ---------------------------------------------------------------------------------------------

def _c_double(x: float) -> str:
    # repr is the shortest string that reads back as the same double; C's strtod rounds correctly
    if math.isinf(x):
        return "HUGE_VAL" if x > 0 else "-HUGE_VAL"
    text = repr(float(x))
    return text if any(c in text for c in ".en") else text + ".0"


def _c_array(values) -> str:
    """A C initializer of doubles: { 1.0, 2.5 }."""
    return "{ " + ", ".join(_c_double(v) for v in values) + " }"


def _c_literal(type_: str, value) -> str:
    if type_ in ("Float64",):
        return _c_double(value)
    if type_ == "Float32":
        return _c_double(value) + "f"
    if type_ == "Boolean":
        return "true" if value else "false"
    if type_ == "String":
        escaped = str(value).replace("\\", "\\\\").replace('"', '\\"')
        return f'(char *)"{escaped}"'
    if type_ == "Binary":
        data = bytes(value)
        body = "".join(f"\\x{c:02x}" for c in data)
        return f'{{(unsigned char *)"{body}", {len(data)}}}'
    if type_ in ("UInt64",):
        return f"UINT64_C({int(value)})"
    if type_ in ("Int64", "Enumeration"):
        return f"INT64_C({int(value)})"
    return str(int(value))


def _c_initializer(b: Block) -> str:
    starts = b.starts()
    if starts is None:
        starts = [_typed(b.type, 0) if b.type not in ("String", "Binary") else ("" if b.type == "String" else b"")
                  for _ in range(b.count)]
    literals = [_c_literal(b.type, s) for s in starts]
    if not b.shape:
        return literals[0]

    def nest(level, offset):
        n = b.shape[level]
        stride = math.prod(b.shape[level + 1:])
        if level == len(b.shape) - 1:
            return "{" + ", ".join(literals[offset:offset + n]) + "}"
        return "{" + ", ".join(nest(level + 1, offset + k * stride) for k in range(n)) + "}"
    return nest(0, 0)


def c_header(spec: ModelSpec, fmi_version: int) -> str:
    """``<identifier>_variables.h`` for one FMI version: values struct, macros, start values, table."""
    P = spec.prefix
    guard = f"{spec.identifier.upper()}_VARIABLES_H"
    variables = spec.variables(fmi_version)
    lines = [
        f"/* {spec.header_name}: generated by cosim/models from the FMU's variable table (FMI {fmi_version}.0).",
        "   Do not edit: change the table and rebuild (cosim fmu build). */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#include <math.h>",
        "#include <stddef.h>",
        "#include <stdint.h>",
        "",
        '#include "fmucore.h"',
        "",
        f'#define {P}_IDENTIFIER "{spec.identifier}"',
        f'#define {P}_TOKEN "{spec.token}"',
        f"#define {P}_FMI_VERSION {fmi_version}",
        "/* the model's flags of fmucore.h's fc_model, as the description declares them */",
        f"#define {P}_CAN_SAVE_STATE {_c_literal('Boolean', spec.can_get_set_state)}   /* canGetAndSetFMUState */",
        f"#define {P}_CHECKS_OWN_STEPS {_c_literal('Boolean', spec.checks_own_steps)}",
        "",
        "/* every variable's storage; arrays are row-major (leg, then x, y, z) */",
        "typedef struct {",
    ]
    for b in spec.blocks:
        ctype = TYPES[b.type][0]
        dims = "".join(f"[{n}]" for n in b.shape)
        lines.append(f"    {ctype} {b.field}{dims};")
    lines += [f"}} {spec.identifier}_values;", "", "/* value reference of each block's first scalar */"]
    first = {}
    for v in variables:
        first.setdefault(v.block.name, v.value_reference)
    for b in spec.blocks:
        if b.name not in first:          # not a variable of this version (its storage stays)
            continue
        lines.append(f"#define {P}_VR_{b.field.upper()} {first[b.name]}")
        if b.shape:
            lines.append(f"#define {P}_N_{b.field.upper()} {b.count}")
    lines.append(f"#define {P}_N_VARIABLES {len(variables)}")
    lines += ["", f"static const {spec.identifier}_values {P}_START = {{"]
    for b in spec.blocks:
        lines.append(f"    .{b.field} = {_c_initializer(b)},")
    lines += ["};", "", f"static const fc_variable {P}_VARIABLES[{P}_N_VARIABLES] = {{"]
    for v in variables:
        b = v.block
        ctype = TYPES[b.type][0]
        if v.element is None:
            offset = f"offsetof({spec.identifier}_values, {b.field})"
            count = b.count
        else:
            offset = f"offsetof({spec.identifier}_values, {b.field}) + {b.flat_index(v.element)} * sizeof({ctype})"
            count = 1
        lines.append(f'    {{"{v.name}", {TYPES[b.type][1]}, {_CAUSALITY[b.causality]}, '
                     f"{_VARIABILITY[b.variability]}, {offset}, {count}}},")
    lines += ["};", ""]
    cats = ", ".join(f'"{name}"' for name, _ in spec.log_categories)
    lines += [f"static const char *const {P}_LOG_CATEGORIES[] = {{{cats}, NULL}};", ""]
    if spec.constants:
        lines.append("/* numbers the model needs from elsewhere in the project */")
        for name, text, comment in spec.constants:
            lines.append(f"#define {name} {text}" + (f"   /* {comment} */" if comment else ""))
        lines.append("")
    lines += ["#endif", ""]
    return "\n".join(lines)


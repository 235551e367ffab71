"""SSP (System Structure and Parameterization, 1.0 and 2.0): run an SSP, write a scenario as one.

An SSP describes a system of FMUs in XML: ``SystemStructure.ssd`` (components,
their connectors, connections, parameter bindings, the default experiment),
``.ssv`` parameter sets and ``.ssm`` parameter mappings, usually zipped with
the FMUs into a ``.ssp`` archive. :func:`run` runs one (an archive, a folder, or
an ``.ssd`` file) through the same path as a TOML system file
(:func:`cosim.systemfile.execute`); :func:`export` writes a scenario's whole
system, its FMUs inside, so that other tools (libcosim, OMSimulator, FMPy)
run it. docs/cosimulation.md, "SSP files", says what maps to what.

Every file read is validated against the SSP schema of its version (the XSDs
PyPI ``pyssp-standard`` ships, through lxml) before anything else is looked at,
and everything the master cannot do as the file says (nested systems, unit
conversions, transformations on connections, a start time other than 0) is
refused with one line that says why, rather than run differently.

Steps. SSP 1.0/2.0 have no communication step; libcosim reads two OSP
annotations (``com.opensimulationplatform``): ``osp:FixedStepAlgorithm
baseStepSize`` in the DefaultExperiment (its master step) and
``osp:StepSizeHint value`` per component. A component's step is its hint, else
the base step, else the FMU's own default step (modelDescription's
DefaultExperiment stepSize); with none of these it is bad input. The master
step is the base step when given, else the steps' greatest common divisor.
SSP has no coupling algorithm either: runs use the project's Gauss-Seidel
exchange unless ``--set algorithm=jacobi``.
"""
from __future__ import annotations

import contextlib
import math
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from urllib.parse import unquote, urlparse

from lxml import etree

from cosim import ranges
from cosim.errors import BadFMUError, InputError, ScenarioError, WiringError

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
#: libcosim's annotations (its ssp_parser reads these element names literally, prefixes included)
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_TYPE = "com.opensimulationplatform"
NS = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "ssm": SSM, "osp": OSP}

FMU_TYPE = "application/x-fmu-sharedlibrary"
#: SSP type elements (connectors, parameter values) by the kind of value they hold; SSP 1.0 has the
#: FMI 2 names, SSP 2.0 adds the FMI 3 ones
_REAL = {"Real", "Float64", "Float32"}
_INTEGER = {"Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64"}
_BOOLEAN = {"Boolean"}
#: the same kinds on the FMU side (fmpy's variable.type)
_FMU_KIND = {**{t: "real" for t in _REAL}, **{t: "integer" for t in _INTEGER}, "Boolean": "boolean",
             "String": "string", "Enumeration": "enumeration"}
#: keys ``cosim run X.ssp --set KEY=VALUE`` takes besides COMPONENT.PARAMETER
OVERRIDES = ("duration", "engine", "algorithm", "output")


# -- schemas ----------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def schema(kind: str, version: str = "1.0") -> etree.XMLSchema:
    """The SSP schema of a file kind ("ssd", "ssv", "ssm") and SSP version ("1.0" or "2.0"),
    from the XSDs pyssp-standard ships (XML Schema 1.0, which lxml validates)."""
    from importlib.resources import files
    names = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd",
             "ssm": "SystemStructureParameterMapping.xsd"}
    folder = files("pyssp_standard") / "resources"
    if version.startswith("2"):
        folder = folder / "ssp2"
    return etree.XMLSchema(etree.parse(str(folder / names[kind])))


def validate(root, kind: str, version: str, where: str) -> None:
    """Raise a one-line ScenarioError naming the first violation of the schema in ``root``
    (a tree, or an element, also one inside a document: lxml validates it as the root, in place)."""
    s = schema(kind, version)
    if not s.validate(root):
        e = s.error_log.filter_from_errors()[0]
        message = " ".join(e.message.split())
        for prefix, uri in NS.items():          # {http://ssp-standard.org/...}Connector -> ssd:Connector
            message = message.replace(f"{{{uri}}}", f"{prefix}:")
        raise ScenarioError(f"{where} is not a valid SSP {version} {kind.upper()} file: line {e.line}: {message}")


def _version(root, where: str, kinds=("1.0", "2.0")) -> str:
    v = root.get("version", "")
    if v.startswith("1."):
        return "1.0"
    if v == "2.0":
        return v
    raise ScenarioError(f"{where}: SSP version {v!r} is not supported; valid: {', '.join(kinds)}")


def _parse(path: Path, where: str):
    try:
        return etree.parse(str(path))
    except etree.XMLSyntaxError as exc:
        raise ScenarioError(f"{where} is not well-formed XML: {exc}") from None
    except OSError as exc:
        raise ScenarioError(f"cannot read {where}: {exc}") from None


# -- reading ----------------------------------------------------------------------------------
@dataclass
class Component:
    """One FMU of an SSP: where it is, its step, its connectors and the start values bound to it."""

    name: str
    fmu: Path
    step_ns: int
    connectors: dict = field(default_factory=dict)      # name -> (kind, type element or None, unit or None)
    parameters: dict = field(default_factory=dict)      # variable name -> value (float, int or bool)
    variables: dict = field(default_factory=dict)       # variable name -> fmpy ScalarVariable


@dataclass
class Description:
    """What an SSD says, checked against its FMUs (SI units, integer ns)."""

    name: str
    version: str
    components: dict                                   # name -> Component, in file order
    connections: list                                  # cosim.master.Connection
    duration_ns: int | None
    master_step_ns: int | None
    files: list                                        # (name, media type, bytes) to attach to a log


@contextlib.contextmanager
def opened(path):
    """The SSD of an SSP archive (extracted to a temporary folder for the duration), a folder
    holding SystemStructure.ssd, or an .ssd file: yields its path."""
    path = Path(path)
    if path.is_dir():
        ssd = path / "SystemStructure.ssd"
        if not ssd.is_file():
            raise ScenarioError(f"{path} has no SystemStructure.ssd; an SSP folder holds one at its top")
        yield ssd
        return
    if not path.exists():
        raise ScenarioError(f"SSP {path} does not exist")
    if path.suffix.lower() == ".ssd":
        yield path
        return
    if not zipfile.is_zipfile(path):
        raise ScenarioError(f"{path} is not an SSP archive (not a zip file); give a .ssp, a folder or an .ssd")
    with tempfile.TemporaryDirectory(prefix="cosim-ssp-") as tmp:
        try:
            with zipfile.ZipFile(path) as z:
                if "SystemStructure.ssd" not in z.namelist():
                    raise ScenarioError(f"{path} has no SystemStructure.ssd at the top of the archive")
                z.extractall(tmp)      # zipfile drops absolute paths and '..' from member names
        except (zipfile.BadZipFile, OSError) as exc:
            raise ScenarioError(f"cannot unpack the SSP {path}: {exc}") from None
        yield Path(tmp) / "SystemStructure.ssd"


def read(ssd_path, *, label: str | None = None) -> Description:
    """Parse, validate and check an SSD and the files it refers to (no FMU is loaded)."""
    ssd_path = Path(ssd_path)
    base = ssd_path.parent
    label = label or str(ssd_path)
    tree = _parse(ssd_path, label)
    root = tree.getroot()
    if root.tag != f"{{{SSD}}}SystemStructureDescription":
        raise ScenarioError(f"{label}: the root element is {etree.QName(root).localname}, not an SSP "
                            "SystemStructureDescription")
    version = _version(root, label)
    validate(tree, "ssd", version, label)
    files = [("SystemStructure.ssd", "application/xml", ssd_path.read_bytes())]
    system = root.find("ssd:System", NS)
    where = f"{label}: system {system.get('name')}"

    for tag in ("ssd:Elements/ssd:System", "ssd:Elements/ssd:SignalDictionaryReference", "ssd:SignalDictionaries"):
        if system.find(tag, NS) is not None:
            raise ScenarioError(f"{where}: {tag.split(':')[-1]} elements are not supported; the master runs one "
                                "flat system of FMU components")

    base_step = _osp_base_step(root.find("ssd:DefaultExperiment", NS), label)
    components = {}
    for el in system.findall("ssd:Elements/ssd:Component", NS):
        c = _component(el, base, label, version, base_step)
        components[c.name] = c
    if not components:
        raise ScenarioError(f"{where} has no components; an SSP to run needs at least one FMU")

    def bind(binding, target: str | None, owner: str):
        for name, value, vtype, unit in _binding(binding, base, version, f"{label}: {owner}", files):
            comp_name, var = (target, name) if target else _split(name, components, f"{label}: {owner}")
            _assign(components[comp_name], var, value, vtype, unit, f"{label}: {owner}")
    # system-level bindings first, so that a component's own bindings, which are closer to it, win
    for b in system.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        bind(b, None, f"system {system.get('name')}")
    for el in system.findall("ssd:Elements/ssd:Component", NS):
        for b in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            bind(b, el.get("name"), f"component {el.get('name')}")

    connections = [_connection(c, components, label) for c in system.findall("ssd:Connections/ssd:Connection", NS)]
    duration_ns = None
    experiment = root.find("ssd:DefaultExperiment", NS)
    if experiment is not None:
        start = float(experiment.get("startTime", "0"))
        if start != 0.0:
            raise ScenarioError(f"{label}: DefaultExperiment startTime = {start:g} s; the master starts every run "
                                "at 0 (valid: 0 or no startTime)")
        if experiment.get("stopTime") is not None:
            duration_ns = _ns(float(experiment.get("stopTime")), f"{label}: DefaultExperiment stopTime")
    return Description(name=root.get("name"), version=version, components=components, connections=connections,
                       duration_ns=duration_ns, master_step_ns=base_step, files=files)


def _ns(seconds: float, key: str) -> int:
    from cosim.systemfile import _seconds_ns
    return _seconds_ns(seconds, key)


def _osp(el, tag: str):
    """The first ``tag`` element inside the OSP annotations of ``el`` (or None)."""
    if el is None:
        return None
    for a in el.findall("ssd:Annotations/ssc:Annotation", NS):
        if a.get("type") == OSP_TYPE:
            found = a.find(tag, NS)
            if found is not None:
                return found
    return None


def _osp_base_step(experiment, label: str) -> int | None:
    algorithm = _osp(experiment, "osp:Algorithm")
    if algorithm is None:
        return None
    fixed = algorithm.find("osp:FixedStepAlgorithm", NS)
    if fixed is None or fixed.get("baseStepSize") is None:
        raise ScenarioError(f"{label}: the OSP algorithm annotation needs osp:FixedStepAlgorithm baseStepSize (s); "
                            "no other algorithm is supported")
    return _ns(_float(fixed.get("baseStepSize"), f"{label}: baseStepSize"), f"{label}: baseStepSize")


def _float(text, where: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise ScenarioError(f"{where} = {text!r} is not a number") from None


def _component(el, base: Path, label: str, version: str, base_step: int | None) -> Component:
    from cosim.master.fmu import read_description
    name = el.get("name")
    where = f"{label}: component {name}"
    kind = el.get("type", FMU_TYPE)
    if kind != FMU_TYPE:
        raise ScenarioError(f"{where} is of type {kind}; only FMUs ({FMU_TYPE}) are supported")
    if el.get("implementation", "any") == "ModelExchange":
        raise ScenarioError(f"{where} asks for the FMU's model exchange interface; the master runs "
                            "co-simulation FMUs (valid implementation: any or CoSimulation)")
    path = _source(el.get("source"), base, where)
    md = read_description(path)
    variables = {v.name: v for v in md.modelVariables}
    hint = _osp(el, "osp:StepSizeHint")
    if hint is not None:
        step = _ns(_float(hint.get("value"), f"{where}: StepSizeHint"), f"{where}: StepSizeHint")
    elif base_step is not None:
        step = base_step
    elif md.defaultExperiment is not None and md.defaultExperiment.stepSize:
        step = _ns(float(md.defaultExperiment.stepSize), f"{where}: the FMU's default step")
    else:
        raise ScenarioError(f"{where} has no step: give it an osp:StepSizeHint annotation, or the system an "
                            "osp:FixedStepAlgorithm baseStepSize (docs/cosimulation.md, SSP files)")
    connectors = {}
    for c in el.findall("ssd:Connectors/ssd:Connector", NS):
        cname = c.get("name")
        if cname not in variables:
            raise WiringError(f"{where}: connector {cname!r} names no variable of {path.name}; valid: "
                              f"{_names(variables)}")
        type_el = next((t for t in c if etree.QName(t).namespace == SSC), None)
        ctype = etree.QName(type_el).localname if type_el is not None else None
        vtype = variables[cname].type
        if ctype is not None and ctype in _FMU_KIND and _FMU_KIND.get(ctype) != _FMU_KIND.get(vtype):
            raise WiringError(f"{where}: connector {cname!r} is declared {ctype}, the FMU's variable is {vtype}")
        connectors[cname] = (c.get("kind"), ctype, type_el.get("unit") if type_el is not None else None)
    return Component(name=name, fmu=path, step_ns=step, connectors=connectors, variables=variables)


def _names(variables) -> str:
    from cosim.master.participant import _summarise
    return _summarise(list(variables))


def _source(uri: str, base: Path, where: str) -> Path:
    """A component's FMU: a URI relative to the SSD (resources/x.fmu), a file: URI, or a project FMU by name."""
    parsed = urlparse(uri)
    if parsed.scheme == "file":
        path = Path(unquote(parsed.path))
    elif parsed.scheme and len(parsed.scheme) > 1:       # one letter: a Windows drive, not a scheme
        raise ScenarioError(f"{where}: source {uri!r}: only files are supported (a path relative to the SSD, "
                            "or a file: URI)")
    else:
        path = base / unquote(uri)
    if path.is_file():
        return path
    from cosim.fmu.archive import project_fmu, project_names
    named = project_fmu(uri)
    if named is not None:
        from cosim.models import ensure_fmu
        return ensure_fmu(*named, quiet=True)
    present = sorted(p.relative_to(base).as_posix() for p in base.rglob("*.fmu")) if base.is_dir() else []
    raise BadFMUError(f"{where}: its FMU {uri} is not in the SSP; FMUs present: {', '.join(present) or 'none'} "
                      f"(or name a project FMU: {', '.join(project_names())})")


def _split(name: str, components: dict, where: str) -> tuple[str, str]:
    """A system-level parameter name "component.variable" as (component, variable)."""
    head, dot, rest = name.partition(".")
    if not dot or head not in components:
        raise ScenarioError(f"{where}: parameter {name!r} names no component; a system's parameters are named "
                            f"COMPONENT.VARIABLE with a component of {', '.join(components)}")
    return head, rest


def _binding(binding, base: Path, version: str, where: str, files: list):
    """(name, value, SSP type, unit) of each parameter a ParameterBinding provides, its prefix and
    mapping applied."""
    kind = binding.get("type", "application/x-ssp-parameter-set")
    if kind != "application/x-ssp-parameter-set":
        raise ScenarioError(f"{where}: parameter binding of type {kind}; only SSV parameter sets are supported")
    if binding.get("sourceBase", "SSD") != "SSD":
        raise ScenarioError(f"{where}: parameter binding relative to the component (sourceBase=component) is not "
                            "supported; put the .ssv in the SSP and name it relative to the SSD")
    source = binding.get("source")
    if source:
        set_el, src = _external(source, base, "ssv", where, files), source
    else:
        set_el, src = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS), "inline parameter values"
        if set_el is None:
            raise ScenarioError(f"{where}: a parameter binding needs a source .ssv or inline ssv:ParameterSet")
        validate(set_el, "ssv", _version(set_el, f"{where}: {src}"), f"{where}: {src}")
    where = f"{where}, {src}"
    mapping = _mapping(binding, base, where, files)
    prefix = binding.get("prefix", "")
    out = []
    for p in set_el.findall("ssv:Parameters/ssv:Parameter", NS):
        name = prefix + p.get("name")
        value_el = next((t for t in p if etree.QName(t).namespace == SSV), None)
        vtype = etree.QName(value_el).localname
        if vtype not in _REAL | _INTEGER | _BOOLEAN | {"String", "Enumeration"}:
            raise ScenarioError(f"{where}: parameter {name!r} is of type {vtype}; supported: real, integer, "
                                "boolean, string and enumeration values")
        if value_el.get("value") is None or len(value_el):
            raise ScenarioError(f"{where}: parameter {name!r} has an array value; only scalars are supported")
        value = _value(vtype, value_el.get("value"), f"{where}: parameter {name!r}")
        unit = value_el.get("unit")
        entry = mapping.get(name)
        if entry is not None:
            name, value, suppress = entry[0], entry[1](value, vtype), entry[2]
            if suppress:
                unit = None
        out.append((name, value, vtype, unit))
    return out


def _external(source: str, base: Path, kind: str, where: str, files: list):
    """The root element of an .ssv or .ssm file named relative to the SSD, validated."""
    path = base / unquote(source)
    if not path.is_file():
        raise ScenarioError(f"{where}: its {kind.upper()} file {source} is not in the SSP")
    root = _parse(path, f"{where}: {source}").getroot()
    validate(root, kind, _version(root, f"{where}: {source}"), f"{where}: {source}")
    files.append((source, "application/xml", path.read_bytes()))
    return root


def _value(vtype: str, text: str, where: str):
    if vtype in _REAL:
        return _float(text, where)
    if vtype in _BOOLEAN:
        return text.strip() in ("true", "1")
    if vtype in ("String", "Enumeration"):      # an enumeration's item name, resolved against the FMU's type
        return text
    try:
        return int(text)
    except ValueError:
        raise ScenarioError(f"{where}: {text!r} is not an integer") from None


def _mapping(binding, base: Path, where: str, files: list) -> dict:
    """A ParameterMapping as {source name: (target name, value transformation, suppressUnitConversion)}."""
    m = binding.find("ssd:ParameterMapping", NS)
    if m is None:
        return {}
    kind = m.get("type", "application/x-ssp-parameter-mapping")
    if kind != "application/x-ssp-parameter-mapping" or m.get("sourceBase", "SSD") != "SSD":
        raise ScenarioError(f"{where}: only SSM parameter mappings relative to the SSD are supported")
    if m.get("source"):
        root = _external(m.get("source"), base, "ssm", where, files)
    else:
        root = m.find("ssm:ParameterMapping", NS)
        if root is None:
            raise ScenarioError(f"{where}: a parameter mapping needs a source .ssm or inline ssm:ParameterMapping")
        validate(root, "ssm", _version(root, where), f"{where}: inline parameter mapping")
    out = {}
    for e in root.findall("ssm:MappingEntry", NS):
        out[e.get("source")] = (e.get("target"), _transformation(e, f"{where}: mapping of {e.get('source')!r}"),
                                e.get("suppressUnitConversion", "false") in ("true", "1"))
    return out


def _transformation(entry, where: str):
    """The value transformation of a mapping entry: none, linear (reals), or a boolean/integer map."""
    t = next((c for c in entry if etree.QName(c).namespace == SSC and etree.QName(c).localname != "Annotations"),
             None)
    if t is None:
        return lambda value, vtype: value
    kind = etree.QName(t).localname
    if kind == "LinearTransformation":
        factor, offset = float(t.get("factor", "1")), float(t.get("offset", "0"))

        def linear(value, vtype):
            if vtype not in _REAL:
                raise ScenarioError(f"{where}: a linear transformation applies to real values, not {vtype}")
            return value * factor + offset
        return linear
    if kind in ("BooleanMappingTransformation", "IntegerMappingTransformation"):
        parse = (lambda s: s.strip() in ("true", "1")) if kind.startswith("Boolean") else int
        table = {parse(e.get("source")): parse(e.get("target")) for e in t.findall("ssc:MapEntry", NS)}

        def mapped(value, vtype):
            if value not in table:
                raise ScenarioError(f"{where}: {value!r} is not in its {kind}")
            return table[value]
        return mapped
    raise ScenarioError(f"{where}: {kind} is not supported; valid: LinearTransformation, "
                        "BooleanMappingTransformation, IntegerMappingTransformation")


def _assign(c: Component, name: str, value, vtype: str, unit: str | None, where: str) -> None:
    v = c.variables.get(name)
    settable = {n: x for n, x in c.variables.items()
                if x.causality in ("parameter", "input") and x.variability != "constant"}
    if name not in settable:
        what = "no variable" if v is None else f"a variable of causality {v.causality} ({v.variability}), not"
        raise ScenarioError(f"{where}: {c.name} has {what} parameter or input {name!r}; valid: {_names(settable)}")
    if _FMU_KIND.get(vtype) != _FMU_KIND.get(v.type):
        raise ScenarioError(f"{where}: {c.name}.{name} is of type {v.type}, the binding gives a {vtype}")
    if vtype == "Enumeration":
        items = {i.name: int(i.value) for i in getattr(v.declaredType, "items", None) or []}
        if value not in items:
            raise ScenarioError(f"{where}: {c.name}.{name} has no item {value!r}; valid: {', '.join(items) or 'none'}")
        value = items[value]
    declared = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
    if unit and declared and unit != declared:
        raise ScenarioError(f"{where}: {c.name}.{name} is in {declared}, the binding in {unit}; unit conversion is "
                            "not supported (give the value in the FMU's unit, or suppressUnitConversion)")
    c.parameters[name] = value


def _connection(el, components: dict, label: str):
    from cosim.master import Connection
    a, x, b, y = (el.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector"))
    text = f"{a or '(system)'}.{x} -> {b or '(system)'}.{y}"
    where = f"{label}: connection {text}"
    if a is None or b is None:
        raise ScenarioError(f"{where}: connections to the system's own connectors are not supported; connect "
                            "components to components")
    for comp, conn, side in ((a, x, "start"), (b, y, "end")):
        if comp not in components:
            raise WiringError(f"{where}: no component {comp!r}; valid: {', '.join(components)}")
        if conn not in components[comp].connectors:
            raise WiringError(f"{where}: {comp} has no connector {conn!r}; valid: "
                              f"{_names(components[comp].connectors)}")
    t = next((c for c in el if etree.QName(c).namespace == SSC), None)
    if t is not None and etree.QName(t).localname != "Annotations":
        raise ScenarioError(f"{where}: {etree.QName(t).localname} is not supported; the master passes values "
                            "unchanged")
    units = components[a].connectors[x][2], components[b].connectors[y][2]
    if all(units) and units[0] != units[1] and el.get("suppressUnitConversion", "false") not in ("true", "1"):
        raise ScenarioError(f"{where}: {units[0]} to {units[1]} needs a unit conversion, which is not supported")
    return Connection(a, x, b, y)


def build(desc: Description, overrides=(), *, source: str = "", name: str | None = None):
    """(System, settings) of a read SSP, with ``--set`` style overrides applied."""
    from cosim.master import System
    from cosim.master.execution import ENGINES
    from cosim.master.fmu import FMUParticipant
    from cosim.master.system import ALGORITHMS
    from cosim.scenario import parse_overrides
    settings = {"engine": "auto", "algorithm": "gauss-seidel", "output": None}
    duration_ns = desc.duration_ns
    for key, value in parse_overrides(overrides).items():
        comp, dot, var = key.partition(".")
        if dot:
            if comp not in desc.components:
                raise ScenarioError(f"--set {key}: no component {comp!r}; valid: {', '.join(desc.components)}")
            c = desc.components[comp]
            v = c.variables.get(var)
            vtype = {"real": "Real", "integer": "Integer", "boolean": "Boolean", "string": "String"}.get(
                _FMU_KIND.get(v.type)) if v else None
            _assign(c, var, value, vtype or "Real", None, f"--set {key}")
        elif key == "duration":
            duration_ns = _ns(value, "--set duration")
        elif key in OVERRIDES:
            settings[key] = value
        else:
            raise ScenarioError(f"--set {key}: not a key of an SSP run; valid: {', '.join(OVERRIDES)}, "
                                "COMPONENT.PARAMETER")
    if settings["engine"] not in ENGINES:
        raise ScenarioError(f"engine must be one of {', '.join(ENGINES)}, got {settings['engine']!r}")
    if settings["algorithm"] not in ALGORITHMS:
        raise ScenarioError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {settings['algorithm']!r}")
    if duration_ns is None:
        raise ScenarioError(f"{source}: no DefaultExperiment stopTime; give one, or --set duration=SECONDS")
    if settings["engine"] != "python":
        from cosim.native import available
        available()       # build the kernel before the run, so its wall time is the run's
    name = name or desc.name
    built = []
    try:
        for c in desc.components.values():
            built.append(FMUParticipant(c.fmu, c.name, step_ns=c.step_ns, parameters=c.parameters))
        system = System(built, desc.connections, master_step_ns=desc.master_step_ns,
                        algorithm=settings["algorithm"])
    except BaseException:
        for p in built:
            p.terminate()
        raise
    output = Path(settings["output"]) if settings["output"] else Path("logs") / f"{name}.mcap"
    return system, {"duration_ns": duration_ns, "engine": settings["engine"], "limits": {}, "output": output,
                    "name": name, "duration_key": "DefaultExperiment stopTime"}


def run(path, *, overrides=(), record: bool = True, output=None, progress=None, live=None, pace=None,
        max_duration_s: float | None = ranges.DURATION.high):
    """Run an SSP (archive, folder or .ssd) recorded like any system; returns a SystemSummary.

    ``live``, ``pace``, ``max_duration_s`` (cosim.ranges.DURATION's 600 s; None for a long run): as
    for a system file (cosim.systemfile.run)."""
    from cosim.systemfile import execute
    path = Path(path)
    with opened(path) as ssd:
        desc = read(ssd, label=str(path))
        system, settings = build(desc, overrides, source=str(path), name=path.stem if path.suffix else path.name)
        return execute(system, settings, source=path, files=desc.files, record=record, output=output,
                       progress=progress, live=live, pace=pace, max_duration_s=max_duration_s)


def is_ssp(path) -> bool:
    """Whether ``cosim run`` should read ``path`` as an SSP (an .ssp/.ssd file or a folder)."""
    path = Path(path)
    return path.is_dir() or path.suffix.lower() in (".ssp", ".ssd")



# -- writing ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class ExportSummary:
    """What :func:`export` wrote."""

    path: str
    ssp_version: str
    fmi_version: int
    components: dict          # name -> {"fmu": path in the archive, "step_s": s, "parameters": count}
    connections: int
    duration_s: float
    master_step_s: float
    notes: list               # what the SSP does not carry, and how the reference went in

    def as_json(self) -> dict:
        from dataclasses import asdict
        return asdict(self)


def export(path, out, *, fmi_version: int = 2, overrides=()) -> ExportSummary:
    """Write a scenario (or a TOML system file) as an SSP 1.0 archive with its FMUs inside.

    The system written is the one ``cosim run`` builds from the file, participant for
    participant, so the two cannot drift apart. A scenario's FMUs are the FMI
    ``fmi_version`` builds (the scenario's ``fmi_version`` key is replaced); a system file's are
    the ones it names.
    """
    from cosim import scenario, simulation, systemfile
    path = Path(path)
    if fmi_version not in (2, 3):
        raise ScenarioError(f"--fmi must be 2 or 3, got {fmi_version!r}")
    notes = []
    if systemfile.is_system_file(scenario.read_toml(path)[1]):
        system, settings, _ = systemfile.load(path, overrides)
        name, duration_ns = settings["name"], settings["duration_ns"]
        if settings["limits"]:
            notes.append("[limits] are not exported: SSP has no signal bounds")
    else:
        s = scenario.load(path, overrides).with_values(fmi_version=fmi_version)
        if s.fault:
            raise ScenarioError(f"{path}: fault.* keys cannot be exported; SSP has no fault injection "
                                "(remove them, or --set them away)")
        system, _, _, _ = simulation.build(s, record=False, quiet=True)
        name, duration_ns = s.name, s.duration_ns
        notes.append("the scenario's limits are not exported: SSP has no signal bounds; an SSP run checks "
                     "every signal for NaN and infinity only")
    if system.algorithm != "gauss-seidel":
        notes.append(f"SSP has no coupling algorithm: run it with --set algorithm={system.algorithm}")
    try:
        return write(system, out, name=name, duration_ns=duration_ns, notes=notes)
    finally:
        for p in system.participants:
            p.terminate()


def write(system, out, *, name: str, duration_ns: int, notes=()) -> ExportSummary:
    """Write a built System of FMUs and tables as an SSP 1.0 archive at ``out``.

    SSP 1.0 with its FMI 2 type names, because libcosim (and other SSP 1.0 importers) read no
    other; FMI 3 FMUs are described with the same names (Real for Float64, Integer for Int32).
    A table source with one row (a step reference, a system file's ``constant``) becomes start
    values of the inputs it feeds, bound as parameter values. A table that changes over time (a
    line reference) becomes the project's reference FMU (cosim.models.reference) with the table
    in its resources, when it has that FMU's outputs; any other is refused.
    """
    from cosim.master.fmu import FMUParticipant
    from cosim.master.sources import TableSource
    notes = list(notes)
    fmus = [p for p in system.participants if isinstance(p, FMUParticipant)]
    version = int(fmus[0].fmi_version[0]) if fmus else 2
    # component name -> (model description, FMU path or bytes, step ns)
    components = {p.name: (p.model_description, p.path, p.step_ns) for p in fmus}
    bound = {p.name: dict(p.parameters) for p in fmus}
    for p in system.participants:
        if isinstance(p, FMUParticipant):
            continue
        if not isinstance(p, TableSource):
            raise ScenarioError(f"participant {p.name} ({type(p).__name__}) is not an FMU; SSP holds FMUs only")
        if len(p.times_ns) > 1:
            md, data = _table_fmu(p, version)
            components[p.name] = (md, data, p.step_ns)
            bound[p.name] = {}
            notes.append(f"{p.name}: a table that changes over time, shipped in the project's reference FMU "
                         f"(resources/{p.name}.fmu, its rows in resources/reference.txt inside it)")
            continue
        fed = set()
        for c in system.connections:
            if c.source == p.name:
                if c.target not in bound:
                    raise ScenarioError(f"connection {c}: a constant feeds {c.target}, which is not an FMU")
                bound[c.target][c.input] = float(p.values[0][p.port_index(c.output)])
                fed.add(c.output)
        unused = [port.name for port in p.outputs if port.name not in fed]
        notes.append(f"{p.name}: its values are bound as start values of the inputs it fed"
                     + (f"; its unconnected outputs ({_names(unused)}) are not exported" if unused else ""))

    connections = [c for c in system.connections if c.source in components and c.target in components]
    converted = [c for c in connections if c.convert]
    if converted:
        raise ScenarioError(f"connection {converted[0]}: SSP has no type conversion on a connection (its "
                            "transformations map values, not types); connect ports of one type to export")
    root = etree.Element(f"{{{SSD}}}SystemStructureDescription", nsmap={"ssd": SSD, "ssc": SSC, "osp": OSP},
                         version="1.0", name=name, generationTool=_tool())
    sys_el = etree.SubElement(root, f"{{{SSD}}}System", name=name)
    elements = etree.SubElement(sys_el, f"{{{SSD}}}Elements")
    parameter_sets = {}
    summary = {}
    for cname, (md, _, step_ns) in components.items():
        comp = etree.SubElement(elements, f"{{{SSD}}}Component", name=cname, type=FMU_TYPE,
                                source=f"resources/{cname}.fmu", implementation="CoSimulation")
        connectors = etree.SubElement(comp, f"{{{SSD}}}Connectors")
        params = bound[cname]
        for v in md.modelVariables:
            if v.causality in ("input", "output") or v.name in params:
                kind = v.causality if v.causality in ("input", "output", "calculatedParameter") else "parameter"
                c = etree.SubElement(connectors, f"{{{SSD}}}Connector", name=v.name, kind=kind)
                etree.SubElement(c, f"{{{SSC}}}{_ssp1_type(v, cname)}")
        if params:
            etree.SubElement(etree.SubElement(comp, f"{{{SSD}}}ParameterBindings"), f"{{{SSD}}}ParameterBinding",
                             source=f"resources/{cname}.ssv")
            parameter_sets[cname] = _parameter_set(cname, {n: (_variable(md, n), v) for n, v in params.items()})
        _osp_annotation(comp, "StepSizeHint", value=_seconds_text(step_ns))
        summary[cname] = {"fmu": f"resources/{cname}.fmu", "step_s": step_ns * 1e-9, "parameters": len(params)}
    if connections:
        conns = etree.SubElement(sys_el, f"{{{SSD}}}Connections")
        for c in connections:
            etree.SubElement(conns, f"{{{SSD}}}Connection", startElement=c.source, startConnector=c.output,
                             endElement=c.target, endConnector=c.input)
    experiment = etree.SubElement(root, f"{{{SSD}}}DefaultExperiment", startTime="0.0",
                                  stopTime=_seconds_text(duration_ns))
    algorithm = _osp_annotation(experiment, "Algorithm")
    etree.SubElement(algorithm, f"{{{OSP}}}FixedStepAlgorithm", baseStepSize=_seconds_text(system.master_step_ns))
    validate(root, "ssd", "1.0", "the SSD written")     # a writer bug is caught here, not by the next tool
    for comp_name, ps in parameter_sets.items():
        validate(ps, "ssv", "1.0", f"the parameter set of {comp_name} written")

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", _xml_bytes(root))
            for cname, (_, fmu, _) in components.items():
                # an FMU is already compressed: store it as it is
                if isinstance(fmu, bytes):
                    z.writestr(f"resources/{cname}.fmu", fmu, compress_type=zipfile.ZIP_STORED)
                else:
                    z.write(fmu, f"resources/{cname}.fmu", compress_type=zipfile.ZIP_STORED)
            for comp_name, ps in parameter_sets.items():
                z.writestr(f"resources/{comp_name}.ssv", _xml_bytes(ps))
        os.replace(tmp, out)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write {out}: {exc.strerror or exc}") from None
    return ExportSummary(path=str(out), ssp_version="1.0", fmi_version=version,
                         components=summary, connections=len(connections), duration_s=duration_ns * 1e-9,
                         master_step_s=system.master_step_ns * 1e-9, notes=notes)


def _table_fmu(table, fmi_version: int):
    """(model description, bytes) of the project's reference FMU holding ``table``'s rows."""
    import io
    from cosim.master.fmu import read_description
    from cosim.models import ensure_fmu
    from cosim.models.reference import TABLE_FILE, table_text
    built = ensure_fmu("quattro_reference", fmi_version, quiet=True)
    md = read_description(built)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    if [port.name for port in table.outputs] != outputs:
        raise ScenarioError(f"participant {table.name} is a table that changes over time, and SSP has no tables; "
                            f"the project's reference FMU plays one with the outputs {_names(outputs)} only")
    out = io.BytesIO()
    with zipfile.ZipFile(built) as src, zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            if item.filename != f"resources/{TABLE_FILE}":
                dst.writestr(item, src.read(item))
        dst.writestr(f"resources/{TABLE_FILE}", table_text(table.times_ns, table.values))
    return md, out.getvalue()


def _variable(md, name: str):
    return next(v for v in md.modelVariables if v.name == name)


def _ssp1_type(v, owner: str) -> str:
    kind = _FMU_KIND.get(v.type)
    if kind is None:
        raise ScenarioError(f"{owner}.{v.name} is of type {v.type}, which SSP 1.0 cannot describe")
    return {"real": "Real", "integer": "Integer", "boolean": "Boolean"}[kind]


def _parameter_set(name: str, values: dict):
    ps = etree.Element(f"{{{SSV}}}ParameterSet", nsmap={"ssv": SSV, "ssc": SSC}, version="1.0", name=name)
    params = etree.SubElement(ps, f"{{{SSV}}}Parameters")
    for pname, (var, value) in values.items():
        p = etree.SubElement(params, f"{{{SSV}}}Parameter", name=pname)
        kind = _ssp1_type(var, name)
        text = ("true" if value else "false") if kind == "Boolean" else (
            str(int(value)) if kind == "Integer" else repr(float(value)))    # repr: the shortest exact decimal
        etree.SubElement(p, f"{{{SSV}}}{kind}", value=text)
    return ps


def _osp_annotation(parent, tag: str, **attrib):
    """An OSP annotation element (libcosim's step information), in the element's ssd:Annotations."""
    annotations = parent.find("ssd:Annotations", NS)
    if annotations is None:
        annotations = etree.SubElement(parent, f"{{{SSD}}}Annotations")
    a = etree.SubElement(annotations, f"{{{SSC}}}Annotation", type=OSP_TYPE)
    return etree.SubElement(a, f"{{{OSP}}}{tag}", **attrib)


def _seconds_text(ns: int) -> str:
    return repr(ns / 1e9)     # the double nearest to the whole ns count, written exactly


def _xml_bytes(root) -> bytes:
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def _tool() -> str:
    from cosim import __version__
    return f"quattro-cosim {__version__}"

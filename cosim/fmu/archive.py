"""Reading FMU files: find one, list its variables, validate it.

Works on any FMI 2.0 / 3.0 FMU (a .fmu archive or an extracted directory),
not only the project's own; a model name (``quattro_vs``, ``quattro_mujoco``,
``leg_directions``), optionally with ``_fmi2`` or ``_fmi3``, names one of the
project's FMUs, built on demand (FMI 2.0 unless the name says 3).
"""
from __future__ import annotations

import zipfile
from pathlib import Path

from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.errors import InputError


def project_fmu(spec: str) -> tuple[str, int] | None:
    """(model, FMI version) if ``spec`` names one of the project's FMUs ("quattro_mujoco_fmi3"), else None."""
    from cosim.models import MODELS
    name, version = str(spec), 2
    for v in (2, 3):
        if name.endswith(f"_fmi{v}"):
            name, version = name[:-5], v
    return (name, version) if name in MODELS else None


def project_names() -> list[str]:
    from cosim.models import MODELS
    return [f"{name}_fmi{v}" for name in MODELS for v in (2, 3)]


def resolve(spec: str | Path) -> Path:
    """The FMU a user names: a path to a .fmu (or an extracted FMU directory), or a project model's name.

    Raises InputError for a missing file or one that is not an FMU.
    """
    named = project_fmu(str(spec))
    if named is not None and not Path(spec).exists():
        from cosim.models import ensure_fmu
        return ensure_fmu(*named)
    path = Path(spec)
    hint = f"give a .fmu file, or one of the project's: {', '.join(project_names())}"
    if path.is_dir():
        if not (path / "modelDescription.xml").is_file():
            raise InputError(f"{spec}: a directory without modelDescription.xml is not an extracted FMU; {hint}")
        return path
    if not path.is_file():
        raise InputError(f"{spec}: no such file; {hint}")
    if not zipfile.is_zipfile(path):
        raise InputError(f"{spec}: not an FMU (not a zip archive); {hint}")
    with zipfile.ZipFile(path) as zf:
        if "modelDescription.xml" not in zf.namelist():
            raise InputError(f"{spec}: not an FMU (the archive has no modelDescription.xml); {hint}")
    return path


def _platforms(path: Path) -> list[str]:
    if path.is_dir():
        names = [p.relative_to(path).as_posix() for p in path.rglob("*") if p.is_file()]
    else:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
    return sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})


def _typed(type_: str, text: str | None):
    """A start value as written in the XML, as the Python value of its FMI type."""
    if text is None:
        return None
    try:
        if type_ in ("Real", "Float32", "Float64"):
            return float(text)
        if type_ == "Boolean":
            return text.strip() in ("true", "1")
        if type_ == "Integer" or type_.startswith(("Int", "UInt", "Enumeration")):
            return int(text)
    except ValueError:
        pass
    return text   # strings, binaries, arrays of start values: as written


def info(path: Path) -> dict:
    """What an FMU declares: version, identifiers, platforms and every variable.

    Returns a dict with ``fmi_version``, ``model_name``, ``model_identifier``,
    ``instantiation_token``, ``platforms`` (binaries present), ``default_step``
    (s, or None) and ``variables``: one dict per variable with ``name``,
    ``value_reference``, ``causality``, ``variability``, ``type``, ``unit``,
    ``start`` (float, int, bool or str by type; None if absent) and ``description``.
    """
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:   # fmpy raises bare Exceptions for unreadable descriptions
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{path}: cannot read its modelDescription.xml: {first}") from None
    interface = md.coSimulation or md.modelExchange
    variables = [{
        "name": v.name,
        "value_reference": v.valueReference,
        "causality": v.causality,
        "variability": v.variability,
        "type": v.type,
        "unit": v.unit or (v.declaredType.unit if v.declaredType is not None else None),
        "start": _typed(v.type, v.start),
        "description": v.description,
    } for v in md.modelVariables]
    return {
        "path": str(path),
        "fmi_version": md.fmiVersion,
        "model_name": md.modelName,
        "model_identifier": interface.modelIdentifier if interface else None,
        "instantiation_token": md.guid,
        "platforms": _platforms(path),
        "default_step": md.defaultExperiment.stepSize if md.defaultExperiment else None,
        "variables": variables,
    }


def validate(path: Path) -> list[str]:
    """The problems fmpy finds in an FMU's description (XML schema, names, structure, units); [] if none."""
    return list(validate_fmu(str(path)))

"""The FMUs as files: what their descriptions declare, how they are built, and build failures."""
import inspect
import os
import zipfile

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.control import law
from cosim.errors import FMUError, InputError
from cosim.kinematics import DEFAULT_GEOMETRY, inverse_kinematics, leg_directions
from cosim.models import MODELS, build, ensure_fmu
from cosim.models.controller import SPEC, START_POSE
from cosim.models.variables import FMI2_TYPES, source_files
from tests.fmu.harness import VARIABLES, variable

CONTROLLER = MODELS["quattro_vs"]


def test_both_fmus_validate(fmus):
    for path in fmus.values():
        assert validate_fmu(str(path)) == []


def test_description_declares_the_table(fmus, version):
    md = read_model_description(str(fmus[version]))
    assert md.fmiVersion == f"{version}.0" and md.variableNamingConvention == "structured"
    assert md.guid == SPEC.token
    # FMI 2 leaves the independent variable out (FMI Library wants a start value FMI 2 forbids it)
    declared = [v for v in VARIABLES if version == 3 or v.causality != "independent"]
    assert [v.name for v in md.modelVariables] == [v.name for v in declared]
    units = {u.name for u in md.unitDefinitions}
    for got, want in zip(md.modelVariables, declared):
        assert got.valueReference == want.value_reference
        assert got.type == (want.type if version == 3 else FMI2_TYPES[want.type])
        assert (got.causality, got.variability, got.unit) == (want.causality, want.variability, want.unit)
        assert got.unit is None or got.unit in units


def test_defaults_come_from_geometry_law_and_start_pose(fmus):
    md = read_model_description(str(fmus[3]))
    start = {v.name: v.start for v in md.modelVariables}
    g = DEFAULT_GEOMETRY
    for name in ("l1", "l2", "r_A", "r_C"):
        assert float(start[name]) == getattr(g, name)
    assert float(start["lambda"]) == inspect.signature(law.control_law).parameters["lam"].default
    assert float(start["sigma_threshold"]) == law.SIGMA_THRESHOLD
    assert [start[f"observe[{i}]"] for i in range(1, 5)] == ["true", "false", "true", "false"]
    q0 = inverse_kinematics(START_POSE)
    u0 = leg_directions(START_POSE, q0)
    assert [float(start[f"q[{i}]"]) for i in range(1, 5)] == list(q0)
    assert np.array_equal([[float(start[f"u[{i},{k}]"]) for k in range(1, 4)] for i in range(1, 5)], u0)
    assert np.array_equal([[float(start[f"u_d[{i},{k}]"]) for k in range(1, 4)] for i in range(1, 5)], u0)


def test_outputs_depend_on_the_inputs_they_use(fmus, version):
    md = read_model_description(str(fmus[version]))
    deps = {o.variable.name: {d.name for d in o.dependencies} for o in md.outputs}
    inputs = {v.name for v in VARIABLES if v.causality == "input"}
    assert set(deps) == {v.name for v in VARIABLES if v.causality == "output"}
    for name in ("qdot_cmd[1]", "tau_p[3]", "sigma_min", "status"):
        assert deps[name] == inputs
    assert deps["e[2,1]"] == deps["e_norm[2]"] == {f"{b}[2,{k}]" for b in ("u", "u_d") for k in (1, 2, 3)}


def test_header_carries_the_table(unzipped):
    header = (unzipped[2] / "sources" / SPEC.header_name).read_text()
    assert SPEC.token in header
    assert f"#define QVS_VR_STATUS {variable('status').value_reference}" in header
    assert f"#define QVS_UNIT_TOL {law.UNIT_TOL!r}" in header


def test_archive_layout(fmus):
    for version, path in fmus.items():
        platform = fmpy.platform if version == 2 else fmpy.platform_tuple
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
        assert f"binaries/{platform}/quattro_vs{fmpy.sharedLibraryExtension}" in names
        assert {f"sources/{f}" for f in source_files(SPEC, version)} <= names
        other = 3 if version == 2 else 2
        assert f"sources/fmi{other}.c" not in names
        assert ("sources/buildDescription.xml" in names) == (version == 3)


def test_ensure_fmu_leaves_an_up_to_date_fmu_alone(fmus, capsys):
    before = fmus[2].stat().st_mtime_ns
    assert ensure_fmu("quattro_vs", 2) == fmus[2]
    assert fmus[2].stat().st_mtime_ns == before
    assert capsys.readouterr().err == ""


def test_stale_reason(fmus, tmp_path):
    assert build.stale_reason(CONTROLLER, 2, tmp_path / "none.fmu") == "missing"
    assert build.stale_reason(CONTROLLER, 2, fmus[2]) is None
    stat = fmus[2].stat()
    oldest = min(p.stat().st_mtime for p in build.build_inputs(CONTROLLER))
    try:
        os.utime(fmus[2], (oldest - 10, oldest - 10))
        assert build.stale_reason(CONTROLLER, 2, fmus[2]) == "sources changed"
    finally:
        os.utime(fmus[2], ns=(stat.st_atime_ns, stat.st_mtime_ns))


def test_a_missing_compiler_is_one_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(FMUError) as info:
        build.build(CONTROLLER, 2, out=tmp_path / "x.fmu", work=tmp_path / "work")
    message = str(info.value)
    assert "\n" not in message
    assert "Could not find the compiler" in message and "no-such-cc" in message and "fmi2.log" in message
    assert not (tmp_path / "x.fmu").exists()


def test_unknown_version_and_model_are_refused():
    with pytest.raises(InputError, match="FMI version must be 2 or 3"):
        ensure_fmu("quattro_vs", 1)
    with pytest.raises(InputError, match="no FMU model 'nope'; the project's are quattro_vs"):
        ensure_fmu("nope")

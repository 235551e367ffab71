"""SSP in and out: a scenario exported and run by libcosim and by `cosim run`, an SSP written by hand
as another tool would, and every kind of bad SSP refused in one line with exit 2.

The written files are checked against the SSP XSDs directly (lxml over pyssp-standard's copies), not
through cosim.ssp's own validation.
"""
import shutil
import subprocess
import sys
import zipfile
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from lxml import etree

from cosim import scenario, simulation, ssp
from cosim.cli import main
from cosim.kinematics import inverse_kinematics, leg_directions
from cosim.models import ensure_fmu
from cosim.models.controller import START_POSE
from cosim.recording.reader import read_log

ROOT = Path(__file__).resolve().parents[1]
SIM1 = ROOT / "scenarios" / "sim1_legs13.toml"
XSD = Path(str(files("pyssp_standard") / "resources"))
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}


def _xsd(name, version="1.0"):
    return etree.XMLSchema(etree.parse(str((XSD / "ssp2" if version == "2.0" else XSD) / name)))


@pytest.fixture(scope="module")
def sim1(tmp_path_factory):
    """`cosim ssp export scenarios/sim1_legs13.toml -o sim1.ssp`, as a user runs it."""
    out = tmp_path_factory.mktemp("ssp") / "sim1.ssp"
    done = subprocess.run([sys.executable, "-m", "cosim.cli", "ssp", "export", str(SIM1), "-o", str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "wrote" in done.stdout and out.is_file()
    return out


def test_the_export_holds_the_fmus_and_conforms_to_the_ssp_schemas(sim1):
    with zipfile.ZipFile(sim1) as z:
        names = set(z.namelist())
        ssd = etree.fromstring(z.read("SystemStructure.ssd"))
        ssvs = {n: etree.fromstring(z.read(n)) for n in names if n.endswith(".ssv")}
        fmus = {n: z.read(n) for n in names if n.endswith(".fmu")}
    schema = _xsd("SystemStructureDescription.xsd")
    assert schema.validate(etree.ElementTree(ssd)), schema.error_log
    ssv_schema = _xsd("SystemStructureParameterValues.xsd")
    assert len(ssvs) == 3
    for name, root in ssvs.items():
        assert ssv_schema.validate(etree.ElementTree(root)), (name, ssv_schema.error_log)
    # the FMI 2.0 builds, byte for byte
    for component, model in (("plant", "quattro_mujoco"), ("measurement", "leg_directions"),
                             ("controller", "quattro_vs")):
        assert fmus[f"resources/{component}.fmu"] == ensure_fmu(model, 2, quiet=True).read_bytes()
    # libcosim reads these prefixes literally (ssd:, ssc:, ssv:, osp:)
    assert ssd.prefix == "ssd" and all(r.prefix == "ssv" for r in ssvs.values())
    hints = {c.get("name"): c.find(".//{*}StepSizeHint").get("value") for c in ssd.iterfind(".//ssd:Component", NS)}
    assert hints == {"plant": "0.0005", "measurement": "0.001", "controller": "0.001"}
    assert ssd.find(".//{*}FixedStepAlgorithm").get("baseStepSize") == "0.0005"
    assert ssd.find("ssd:DefaultExperiment", NS).get("stopTime") == "4.0"


def test_what_ssp_cannot_hold_is_refused(tmp_path, capsys):
    table = tmp_path / "table.toml"
    table.write_text("duration = 0.01\n[participants.path]\ntable = {time = [0.0, 0.005], x = [1.0, 2.0]}\n"
                     "step = 0.001\n")
    for source, extra, fragment in (
            (SIM1, ["--set", "fault.target='plant'", "--set", "fault.input='qdot_cmd[1]'", "--set", "fault.time=0.1"],
             "SSP has no fault injection"),
            (table, [], "the project's reference FMU plays one with the outputs u_d[1,1]")):
        status = main(["ssp", "export", str(source), "-o", str(tmp_path / "x.ssp"), *extra])
        err = capsys.readouterr().err.strip()
        assert status == 2 and fragment in err and len(err.splitlines()) == 1, err
        assert not (tmp_path / "x.ssp").exists()


def _libcosim_final_position(path, step_size, duration_ns=4_000_000_000):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    ex = CosimExecution.from_ssp_file(str(path), step_size=step_size)
    index = {info.name.decode(): info.index for info in ex.slave_infos()}
    with zipfile.ZipFile(path) as z:
        z.extract("resources/plant.fmu", path.parent / "unpacked")     # its value references, as any tool reads them
    vr = {v.name: v.valueReference
          for v in read_model_description(str(path.parent / "unpacked" / "resources" / "plant.fmu")).modelVariables}
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    assert ex.simulate_until(target_time=duration_ns)
    return np.array(observer.last_real_values(index["plant"], [vr[f"P[{j}]"] for j in (1, 2, 3)]))


@pytest.mark.parametrize("step_size", [None, 1_000_000])
def test_libcosim_runs_the_exported_simulation_1_and_ends_where_cosim_run_ends(sim1, step_size):
    """None: libcosim's step from the SSP's OSP annotations (base 0.5 ms, a hint per component);
    1 ms: the step given, as tests/models/test_libcosim.py wires it by hand."""
    pytest.importorskip("libcosimpy.CosimExecution")
    theirs = _libcosim_final_position(sim1, step_size)
    s = scenario.load(SIM1)
    jacobi = np.array(simulation.run(s.with_values(algorithm="jacobi"), record=False, quiet=True).final_position)
    ours = np.array(simulation.run(s, record=False, quiet=True).final_position)
    assert np.linalg.norm(theirs - jacobi) < 1e-9, (theirs, jacobi)
    assert np.linalg.norm(theirs - ours) < 1e-9, (theirs, ours)
    assert np.linalg.norm(theirs - np.array(s.goal)) < s.tolerance     # the bindings reached the FMUs
    # the same file in both masters with the same coupling: the same numbers, to rounding (the 2e-12 m
    # to the scenario's own Jacobi run come from the SSP's u_d, start values set before initialisation
    # where the scenario connects a table after it)
    same = ssp.run(sim1, record=False, overrides=["algorithm='jacobi'"]).final_outputs["plant"]
    assert np.linalg.norm(theirs - [same[f"P[{j}]"] for j in (1, 2, 3)]) < 1e-14


def test_cosim_run_of_the_export_records_the_scenarios_signals(sim1, tmp_path):
    s = scenario.load(SIM1, ["duration=1.0"])
    simulation.run(s, output=tmp_path / "scenario.mcap", quiet=True)
    done = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(sim1), "--set", "duration=1.0",
                           "-o", str(tmp_path / "ssp.mcap")], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    a, b = read_log(tmp_path / "scenario.mcap"), read_log(tmp_path / "ssp.mcap")
    for name in ("plant", "measurement", "controller"):
        assert a[name].ports == b[name].ports
        assert np.array_equal(a[name].t_ns, b[name].t_ns)
        assert np.array_equal(a[name].values, b[name].values), name      # the same FMUs, the same bits
    # the reference: a table in the scenario, start values bound in the SSP's controller.ssv
    assert "reference" not in b.signals
    with zipfile.ZipFile(sim1) as z:
        ssv = etree.fromstring(z.read("resources/controller.ssv"))
    bound = {p.get("name"): float(p[0].get("value")) for p in ssv.iterfind(".//ssv:Parameter", NS)
             if p.get("name").startswith("u_d[")}
    u_d = a["reference"].group("u_d")
    assert len(bound) == 12 and np.all(u_d == u_d[0])                   # a step: constant
    for k, port in enumerate(p for p in a["reference"].ports if p.startswith("u_d[")):
        assert bound[port] == u_d[0, k]
    assert "SystemStructure.ssd" in b.attachments and "controller/modelDescription.xml" in b.attachments


def test_a_line_reference_travels_in_the_reference_fmu(tmp_path):
    """A reference that changes over time: the table in the project's reference FMU, whose rows the
    export writes and whose C plays them as the scenario's table participant does."""
    line = ["--set", "trajectory='line'", "--set", "duration=1.0"]
    assert main(["ssp", "export", str(SIM1), "-o", str(tmp_path / "line.ssp"), *line]) == 0
    s = scenario.load(SIM1, [x for x in line if x != "--set"])
    simulation.run(s, output=tmp_path / "scenario.mcap", quiet=True)
    assert main(["run", str(tmp_path / "line.ssp"), "-o", str(tmp_path / "ssp.mcap")]) == 0
    a, b = read_log(tmp_path / "scenario.mcap"), read_log(tmp_path / "ssp.mcap")
    for name in ("plant", "measurement", "controller", "reference"):
        assert a[name].ports == b[name].ports and np.array_equal(a[name].t_ns, b[name].t_ns), name
        assert np.array_equal(a[name].values, b[name].values), name
    times, rows = simulation.reference_table(s)
    assert len(times) == 501 and not np.all(rows == rows[0])        # it moves: 0.5 s at 1 ms
    pytest.importorskip("libcosimpy.CosimExecution")
    theirs = _libcosim_final_position(tmp_path / "line.ssp", None, duration_ns=1_000_000_000)
    jacobi = simulation.run(s.with_values(algorithm="jacobi"), record=False, quiet=True).final_position
    assert np.linalg.norm(theirs - jacobi) < 1e-9, (theirs, jacobi)


def test_a_system_file_exports_and_runs_the_same(tmp_path):
    system = ROOT / "scenarios" / "systems" / "fmi2_vs_fmi3.toml"
    assert main(["ssp", "export", str(system), "-o", str(tmp_path / "two.ssp")]) == 0
    from cosim import systemfile
    systemfile.run(system, output=tmp_path / "toml.mcap")
    ssp.run(tmp_path / "two.ssp", output=tmp_path / "ssp.mcap")
    a, b = read_log(tmp_path / "toml.mcap"), read_log(tmp_path / "ssp.mcap")
    assert sorted(b.signals) == ["fmi2", "fmi3"]          # the constant inputs are bound start values
    for name in ("fmi2", "fmi3"):
        assert np.array_equal(a[name].t_ns, b[name].t_ns) and np.array_equal(a[name].values, b[name].values)


# -- an SSP written by hand, as another tool writes one --------------------------------------------
# SSP 2.0 type names, other prefixes than ours, no OSP step annotations (the FMUs' default step then),
# one .ssv file and one inline binding
_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<SystemStructureDescription xmlns="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:c="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:v="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="2.0" name="handmade" generationTool="another tool">
  <System name="camera_and_law">
    <Elements>
      <Component name="camera" source="resources/leg_directions.fmu">
        <Connectors>
          <Connector name="u[1,1]" kind="output"><c:Float64/></Connector>
          <Connector name="u[1,2]" kind="output"><c:Float64/></Connector>
          <Connector name="u[1,3]" kind="output"><c:Float64/></Connector>
          <Connector name="u_true[1,1]" kind="input"><c:Float64/></Connector>
          <Connector name="u_true[1,2]" kind="input"><c:Float64/></Connector>
          <Connector name="u_true[1,3]" kind="input"><c:Float64/></Connector>
        </Connectors>
        <ParameterBindings>
          <ParameterBinding>
            <ParameterValues>
              <v:ParameterSet version="2.0" name="directions">
                <v:Parameters>
                  <v:Parameter name="u_true[1,1]"><v:Float64 value="{x}"/></v:Parameter>
                  <v:Parameter name="u_true[1,2]"><v:Float64 value="0"/></v:Parameter>
                  <v:Parameter name="u_true[1,3]"><v:Float64 value="0"/></v:Parameter>
                </v:Parameters>
              </v:ParameterSet>
            </ParameterValues>
          </ParameterBinding>
        </ParameterBindings>
      </Component>
      <Component name="law" source="resources/quattro_vs.fmu" implementation="CoSimulation">
        <Connectors>
          <Connector name="{input}" kind="input"><c:Float64/></Connector>
          <Connector name="u[1,2]" kind="input"><c:Float64/></Connector>
          <Connector name="u[1,3]" kind="input"><c:Float64/></Connector>
          <Connector name="lambda" kind="parameter"><c:Float64 unit="1/s"/></Connector>
        </Connectors>
        <ParameterBindings>
          <ParameterBinding source="resources/law.ssv"/>
        </ParameterBindings>
      </Component>
    </Elements>
    <Connections>
      <Connection startElement="camera" startConnector="u[1,1]" endElement="law" endConnector="{input}"/>
      <Connection startElement="camera" startConnector="u[1,2]" endElement="law" endConnector="u[1,2]"/>
      <Connection startElement="camera" startConnector="u[1,3]" endElement="law" endConnector="u[1,3]"/>
    </Connections>
  </System>
  <DefaultExperiment startTime="0" stopTime="{stop}"/>
</SystemStructureDescription>
"""
_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="2.0" name="law">
  <ssv:Parameters>
    <ssv:Parameter name="{parameter}"><ssv:Float64 value="2.5" unit="1/s"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def _handmade(folder: Path, **changes) -> Path:
    values = {"x": "2.0", "input": "u[1,1]", "stop": "0.01", "parameter": "lambda", **changes}
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    shutil.copy(ensure_fmu("leg_directions", 2, quiet=True), folder / "resources" / "leg_directions.fmu")
    shutil.copy(ensure_fmu("quattro_vs", 2, quiet=True), folder / "resources" / "quattro_vs.fmu")
    (folder / "SystemStructure.ssd").write_text(_SSD.format(**values))
    (folder / "resources" / "law.ssv").write_text(_SSV.format(**values))
    return folder


def _zip(folder: Path, out: Path) -> Path:
    with zipfile.ZipFile(out, "w") as z:
        for f in folder.rglob("*"):
            if f.is_file():
                z.write(f, f.relative_to(folder).as_posix())
    return out


def test_an_ssp_written_by_another_tool_runs(tmp_path):
    archive = _zip(_handmade(tmp_path / "handmade"), tmp_path / "handmade.ssp")
    assert _xsd("SystemStructureDescription.xsd", "2.0").validate(etree.parse(str(tmp_path / "handmade" /
                                                                                   "SystemStructure.ssd")))
    summary = ssp.run(archive, output=tmp_path / "h.mcap")
    assert summary.stop_reason == "completed" and summary.participants == ["camera", "law"]
    log = read_log(tmp_path / "h.mcap")
    # the FMUs' own default step (1 ms), as no annotation gives one: 0..10 ms
    assert np.array_equal(log["camera"].t_ns, np.arange(11) * 1_000_000)
    # the inline binding: u_true of leg 1 = (2, 0, 0), which the camera normalises
    assert np.all(log["camera"].column("u[1,1]") == 1.0) and np.all(log["camera"].column("u[1,2]") == 0.0)
    # the connections: the law's u of leg 1 is the camera's (1, 0, 0), its desired direction the start
    # value (the direction at START_POSE), so leg 1's error is (1, 0, 0) x u0 (legs {1,3} observed by default)
    u0 = leg_directions(np.array(START_POSE), inverse_kinematics(np.array(START_POSE)))
    e = log["law"].group("e", (4, 3))
    assert np.allclose(e[-1, 0], np.cross([1.0, 0.0, 0.0], u0[0]), rtol=0, atol=1e-12)
    assert np.abs(e[-1, 0]).max() > 0.1
    # the .ssv binding reached the FMU
    assert log.metadata["participant.law"]["fmu.parameter.lambda"] == "2.5"
    # a folder and the .ssd itself are SSPs too
    assert ssp.run(tmp_path / "handmade", record=False).stop_reason == "completed"
    assert ssp.run(tmp_path / "handmade" / "SystemStructure.ssd", record=False).stop_reason == "completed"


@pytest.mark.parametrize("change, fragment", [
    ({"input": "u[9,9]"}, "connector 'u[9,9]' names no variable of quattro_vs.fmu"),
    ({"parameter": "lamda"}, "law has no variable parameter or input 'lamda'; valid:"),
    ({"stop": "0.0105"}, "DefaultExperiment stopTime = 0.0105 s is not a whole number of master steps of 0.001 s; use 0.01 or 0.011"),
    ({"x": '"'}, "is not well-formed XML"),
])
def test_bad_handmade_ssps_are_one_line_and_exit_2(tmp_path, capsys, change, fragment):
    folder = _handmade(tmp_path / "bad", **change)
    status = main(["run", str(_zip(folder, tmp_path / "bad.ssp")), "--no-record"])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1 and fragment in err, err


def _edit(folder: Path, old: str, new: str, file="SystemStructure.ssd") -> None:
    path = folder / file
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


@pytest.mark.parametrize("old, new, fragment", [
    # a connection to a connector the component does not declare
    ('endElement="law" endConnector="u[1,1]"', 'endElement="law" endConnector="q[1]"',
     "connection camera.u[1,1] -> law.q[1]: law has no connector 'q[1]'; valid: u[1,1], u[1,2], u[1,3], "
     "lambda"),
    # fails its schema: a connector needs a kind
    ('<Connector name="lambda" kind="parameter">', '<Connector name="lambda">',
     "is not a valid SSP 2.0 SSD file: line 36: Element 'ssd:Connector': The attribute 'kind' is required"),
    ('<System name="camera_and_law">', '<System name="camera_and_law"><Colour/>', "is not a valid SSP 2.0 SSD"),
    ('version="2.0" name="handmade"', 'version="3.0" name="handmade"', "SSP version '3.0' is not supported"),
    ('<DefaultExperiment startTime="0"', '<DefaultExperiment startTime="1"', "the master starts every run at 0"),
    ('endConnector="u[1,1]"/>', 'endConnector="u[1,1]"><c:LinearTransformation factor="2"/></Connection>',
     "LinearTransformation is not supported"),
    ('<c:Float64 unit="1/s"/>', '<c:Float64 unit="1/min"/>', ""),     # a connector's unit is informative
    ('<ssv:Float64 value="2.5" unit="1/s"/>', '<ssv:Float64 value="2.5" unit="1/min"/>',
     "law.lambda is in 1/s, the binding in 1/min; unit conversion is not supported"),
    ('<ssv:Float64 value="2.5" unit="1/s"/>', '<ssv:Boolean value="true"/>',
     "law.lambda is of type Real, the binding gives a Boolean"),
])
def test_bad_ssps_name_the_problem(tmp_path, capsys, old, new, fragment):
    folder = _handmade(tmp_path / "bad")
    _edit(folder, old, new, "resources/law.ssv" if "ssv:" in old else "SystemStructure.ssd")
    status = main(["run", str(folder), "--no-record"])
    err = capsys.readouterr().err.strip()
    if not fragment:
        assert status == 0, err
        return
    assert status == 2 and len(err.splitlines()) == 1 and fragment in err, err


def test_a_missing_fmu_in_the_archive_is_bad_input(tmp_path, capsys):
    folder = _handmade(tmp_path / "bad")
    (folder / "resources" / "quattro_vs.fmu").unlink()
    status = main(["run", str(_zip(folder, tmp_path / "bad.ssp")), "--no-record"])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1, err
    assert "component law: its FMU resources/quattro_vs.fmu is not in the SSP; FMUs present: " \
           "resources/leg_directions.fmu" in err


def test_parameter_mappings_prefixes_and_system_bindings(tmp_path):
    """An SSM renames and scales, a prefix and a system-level binding address a component: the values
    the FMU gets are worked out here by hand."""
    folder = _handmade(tmp_path / "m")
    mapping = """<ParameterBinding source="resources/gains.ssv" prefix="k_">
            <ParameterMapping>
              <m:ParameterMapping xmlns:m="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
                  version="1.0">
                <m:MappingEntry source="k_gain" target="lambda">
                  <c:LinearTransformation factor="2" offset="0.5"/>
                </m:MappingEntry>
                <m:MappingEntry source="k_period" target="sample_period"/>
              </m:ParameterMapping>
            </ParameterMapping>
          </ParameterBinding>"""
    _edit(folder, '<ParameterBinding source="resources/law.ssv"/>', mapping)
    (folder / "resources" / "gains.ssv").write_text(
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" '
        'name="g"><ssv:Parameters><ssv:Parameter name="gain"><ssv:Real value="1.5"/></ssv:Parameter>'
        '<ssv:Parameter name="period"><ssv:Real value="0.002"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')
    _edit(folder, "    <Elements>", """    <ParameterBindings><ParameterBinding><ParameterValues>
      <v:ParameterSet version="2.0" name="top"><v:Parameters>
        <v:Parameter name="camera.seed"><v:Int32 value="7"/></v:Parameter>
        <v:Parameter name="law.observe[2]"><v:Boolean value="true"/></v:Parameter>
      </v:Parameters></v:ParameterSet></ParameterValues></ParameterBinding></ParameterBindings>
    <Elements>""")
    d = ssp.read(folder / "SystemStructure.ssd")
    assert d.components["law"].parameters == {"observe[2]": True, "lambda": 1.5 * 2 + 0.5, "sample_period": 0.002}
    assert d.components["camera"].parameters == {"seed": 7, "u_true[1,1]": 2.0, "u_true[1,2]": 0.0,
                                                 "u_true[1,3]": 0.0}
    # and --set on top of the file
    system, settings = ssp.build(d, ["law.lambda=4", "duration=0.002"])
    try:
        assert system.by_name["law"].parameters["lambda"] == 4.0 and settings["duration_ns"] == 2_000_000
    finally:
        for p in system.participants:
            p.terminate()


def test_string_and_enumeration_bindings_reach_a_typed_fmu(tmp_path):
    """The test FMU of every type (tests/master/probe_fmu.py): an SSV binds a String by value and an
    Enumeration by its item's name, and the FMU echoes what it was given."""
    from tests.master import probe_fmu
    folder = tmp_path / "typed"
    (folder / "resources").mkdir(parents=True)
    probe_fmu.build(tmp_path / "build", 2)
    shutil.copy(tmp_path / "build" / "probe_fmi2.fmu", folder / "resources" / "probe.fmu")
    (folder / "SystemStructure.ssd").write_text("""<?xml version="1.0" encoding="UTF-8"?>
<SystemStructureDescription xmlns="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:c="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:v="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="2.0" name="typed">
  <System name="one">
    <Elements>
      <Component name="probe" source="resources/probe.fmu">
        <Connectors>
          <Connector name="x_str" kind="input"><c:String/></Connector>
          <Connector name="x_enum" kind="input"><c:Enumeration name="Mode"/></Connector>
        </Connectors>
        <ParameterBindings><ParameterBinding><ParameterValues>
          <v:ParameterSet version="2.0" name="p"><v:Parameters>
            <v:Parameter name="x_str"><v:String value="hello"/></v:Parameter>
            <v:Parameter name="x_enum"><v:Enumeration value="b"/></v:Parameter>
          </v:Parameters></v:ParameterSet>
        </ParameterValues></ParameterBinding></ParameterBindings>
      </Component>
    </Elements>
  </System>
  <DefaultExperiment startTime="0" stopTime="0.003"/>
</SystemStructureDescription>
""")
    d = ssp.read(folder / "SystemStructure.ssd")
    assert d.components["probe"].parameters == {"x_str": "hello", "x_enum": 2}      # item "b" is 2
    summary = ssp.run(folder, record=False)
    assert summary.stop_reason == "completed"
    final = summary.final_outputs["probe"]
    assert final["e_str"] == "hello" and final["e_enum"] == 2 and final["y_str"] == "step 3"
    _edit(folder, '<v:Enumeration value="b"/>', '<v:Enumeration value="z"/>')
    with pytest.raises(Exception, match=r"probe.x_enum has no item 'z'; valid: a, b, c"):
        ssp.read(folder / "SystemStructure.ssd")


@pytest.mark.parametrize("old, new, fragment", [
    ('<v:Float64 value="2.0"/>', '<v:Float64/>',
     "component camera: inline parameter values is not a valid SSP 2.0 SSV file: line 22: Element 'ssv:Float64': "
     "The attribute 'value' is required but missing."),
    ('<v:ParameterSet version="2.0" name="directions">', '<v:ParameterSet version="2.0" name="directions" colour="red">',
     "inline parameter values is not a valid SSP 2.0 SSV file: line 20: Element 'ssv:ParameterSet', attribute "
     "'colour': The attribute 'colour' is not allowed."),
])
def test_an_inline_parameter_set_is_validated_against_its_schema_with_the_line(tmp_path, capsys, old, new, fragment):
    """An inline set is checked in place, inside the SSD: the line is the SSD's."""
    folder = _handmade(tmp_path / "bad")
    _edit(folder, old, new)
    status = main(["run", str(folder), "--no-record"])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1 and fragment in err, err
    # validated in place, the element is left in its document as it was
    tree = etree.parse(str(_handmade(tmp_path / "good") / "SystemStructure.ssd"))
    before = etree.tostring(tree)
    inline = tree.find(".//{http://ssp-standard.org/SSP1/SystemStructureParameterValues}ParameterSet")
    ssp.validate(inline, "ssv", "2.0", "inline")
    assert etree.tostring(tree) == before and inline.getparent() is not None

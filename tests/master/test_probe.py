"""Every FMI type end to end, on both engines: the probe FMU (tests/master/probe_fmu.py) built from C.

A probe's outputs are functions of the step count that the test computes
itself (probe_fmu.expected); a second probe echoes what it receives, so the
values that crossed each connection are in the log too. Logs are decoded
with mcap-ros2-support (not the project's reader) and with the reader.
"""
import zipfile

import numpy as np
import pytest

from cosim.errors import BadFMUError, InputError, WiringError
from cosim.master import Execution, System
from cosim.master.execution import Observer
from cosim.master.fmu import FMUParticipant
from cosim.master.sources import TableSource
from cosim.master.participant import Port
from cosim.master.types import ConversionError
from cosim.recording.reader import read_log
from cosim.recording.recorder import Recorder
from cosim.systemfile import final_values
from tests.master import probe_fmu as P

MS = 1_000_000


@pytest.fixture(scope="session")
def probes(tmp_path_factory):
    """{(fmi version, with strings): path} of the four builds."""
    d = tmp_path_factory.mktemp("probe")
    return {(v, objects): P.build(d, v, objects) for v in (2, 3) for objects in (True, False)}


def _pair(path, a_params=None, b_params=None):
    a = FMUParticipant(path, "a", step_ns=MS, parameters=a_params)
    b = FMUParticipant(path, "b", step_ns=MS, parameters=b_params)
    inputs = {p.name for p in b.inputs}
    connections = [f"a.y_{k} -> b.x_{k}" for k, _ in P.KINDS if f"x_{k}" in inputs]
    connections += [f"a.y_arr[{j}] -> b.x_arr[{j}]" for j in (1, 2, 3)]
    return System([a, b], connections)


def _ros2_messages(path, topic):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(m.log_time, d) for _, _, m, d in reader.iter_decoded_messages(topics=[topic])]


def _field(decoded, name):
    """A port's value from a decoded message: an FMI 3 array is one field (row-major), FMI 2's
    scalars "y_arr[1]" are fields of their own ("y_arr_1")."""
    from cosim.recording.schemas import field_name
    if hasattr(decoded, field_name(name)):
        return getattr(decoded, field_name(name))
    base, index = name[:-1].split("[")
    array = getattr(decoded, base, None)
    if array is None:
        return None
    idx = [int(i) - 1 for i in index.split(",")]
    return array[idx[0] if len(idx) == 1 else idx[0] * 2 + idx[1]]


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("objects", [True, False], ids=["with-strings", "numeric"])
def test_every_type_is_recorded_as_the_c_code_computes_it_and_crosses_connections_exactly(
        probes, tmp_path, version, objects):
    log = tmp_path / "probe.mcap"
    system = _pair(probes[version, objects])
    execution = Execution(system, [Recorder(log)])
    result = execution.run(20 * MS)
    assert result.stop_reason == "completed" and not result.faulted
    # strings and binaries travel on the Python engine, and the run says why
    assert execution.engine == ("python" if objects else "compiled")
    if objects:
        assert "String or Binary ports" in execution.engine_note
    a_ports = {p.name: p.type for p in system.by_name["a"].outputs}
    expected_names = [n for n in P.expected(0) if n in a_ports]
    if version == 3:
        assert {a_ports[n] for n in expected_names} == {t for _, t in P.KINDS if objects or t not in
                                                        ("String", "Binary")}
    messages = {"a": _ros2_messages(log, "/a"), "b": _ros2_messages(log, "/b")}
    assert [t for t, _ in messages["a"]] == [k * MS for k in range(21)]
    for (t, a), (_, b) in zip(messages["a"], messages["b"]):
        want = P.expected(t // MS)
        for name in expected_names:
            got = _field(a, name)
            got = bytes(got) if isinstance(want[name], bytes) else got
            assert got == want[name], (t, name, got, want[name])
            if name.startswith("y_") and "[" not in name:            # what b received, echoed
                echo = _field(b, "e_" + name[2:])
                assert (bytes(echo) if isinstance(want[name], bytes) else echo) == want[name], (t, name)
        assert [_field(b, f"e_arr[{j}]") for j in (1, 2, 3)] == [want[f"y_arr[{j}]"] for j in (1, 2, 3)]
    # the project's reader gives the same values, each column in its port's type
    signals = read_log(log)["a"]
    for name in expected_names:
        column = signals.column(name)
        want = [P.expected(k)[name] for k in range(21)]
        assert [v.item() if isinstance(v, np.generic) else v for v in column] == want, name
    assert signals.column("y_i64").dtype == np.int64 and signals.column("y_u64").dtype == np.uint64 \
        if version == 3 else signals.column("y_i32").dtype == np.int32


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_a_stop_the_fmu_asks_for_ends_the_run_normally_with_its_last_sample(probes, tmp_path, version, engine):
    log = tmp_path / "stop.mcap"
    system = _pair(probes[version, False], a_params={"stop_at": 0.0105})
    execution = Execution(system, [Recorder(log)], engine=engine)
    result = execution.run(50 * MS)
    assert not result.faulted and result.t_end_ns == 11 * MS
    assert result.stop_reason == "terminated by a at t = 0.011 s"
    times = [t for t, _ in _ros2_messages(log, "/a")]
    assert times[-1] == 11 * MS and len(times) == 12         # the final sample, at the end of that step
    events = [e.message for e in read_log(log).events]
    assert any(m.startswith("terminated by a at t = 0.011 s") for m in events)


def test_a_failure_in_the_step_another_fmu_asks_to_stop_in_is_a_fault_on_both_engines(probes, tmp_path):
    """a asks to end the run in the step from 10 ms, b fails in the same step: the failure wins, and the
    log holds the exchanges up to 10 ms on both engines (the compiled engine once took the stop's path
    and handed the observers rows that were never written)."""
    results = {}
    for engine in ("python", "compiled"):
        log = tmp_path / f"{engine}.mcap"
        system = _pair(probes[3, False], a_params={"stop_at": 0.0105}, b_params={"fail_at": 0.0105})
        result = Execution(system, [Recorder(log)], engine=engine).run(50 * MS)
        assert result.faulted and "failing as asked" in result.stop_reason, (engine, result.stop_reason)
        assert "terminated" not in result.stop_reason
        results[engine] = (result.t_end_ns, [t for t, _ in _ros2_messages(log, "/a")])
    assert results["python"] == results["compiled"]
    assert results["compiled"][1][-1] <= 10 * MS


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_an_early_return_is_completed_and_changes_nothing_on_the_grid(probes, engine):
    plain = _pair(probes[3, False])
    Execution(plain, [], engine=engine).run(10 * MS)
    early = _pair(probes[3, False], a_params={"early_at": 0.0035}, b_params={"early_at": 0.0071})
    result = Execution(early, [], engine=engine).run(10 * MS)
    assert result.stop_reason == "completed"
    assert early.by_name["a"].early_returns == 1 and early.by_name["b"].early_returns == 1
    assert np.array_equal(early.outputs.view(np.uint64), plain.outputs.view(np.uint64))


def test_both_engines_carry_every_numeric_type_to_the_same_bits(probes):
    outs = {}
    for engine in ("python", "compiled"):
        system = _pair(probes[3, False])
        rows = []

        class Keep(Observer):
            def sample_block(self, t_ns, phases, block):
                rows.extend(block.copy())

            def sample(self, t_ns, phase):
                rows.append(system.outputs.copy())
        Execution(system, [Keep()], engine=engine).run(15 * MS)
        outs[engine] = np.array(rows).view(np.uint64)
    assert np.array_equal(outs["python"], outs["compiled"])


def test_an_array_takes_its_size_from_its_structural_parameter(probes):
    fmu = FMUParticipant(probes[3, False], "p", step_ns=MS)
    assert [p.name for p in fmu.outputs if p.variable == "y_arr"] == ["y_arr[1]", "y_arr[2]", "y_arr[3]"]
    assert {p.shape for p in fmu.outputs if p.variable == "y_mat"} == {(2, 2)}
    mat = [p for p in fmu.outputs if p.variable == "y_mat"]
    assert [p.name for p in mat] == ["y_mat[1,1]", "y_mat[1,2]", "y_mat[2,1]", "y_mat[2,2]"]
    assert len({(p.type, p.unit, p.description) for p in mat}) == 1 and mat[0].type != ""
    bigger = FMUParticipant(probes[3, False], "p", step_ns=MS, parameters={"n": 4})
    assert len([p for p in bigger.outputs if p.variable == "y_arr"]) == 4
    # this probe's storage has 3 elements: it refuses n = 4 when it initialises (bad input, with its reason)
    from cosim.errors import FMUSetupError
    with pytest.raises(FMUSetupError, match="n = 4: this probe's arrays have 3 elements only"):
        bigger.initialize(0)
    bigger.terminate()
    fmu.terminate()


def test_typed_parameters_are_checked_before_the_fmu_is_loaded(probes):
    path = probes[3, True]
    for params, words in [({"x_i8": 200}, r"x_i8: 200 does not fit Int8"), ({"x_bool": 3}, "true or false"),
                          ({"x_str": 5}, "is a String"), ({"x_bin": "zz"}, "hex digits"),
                          ({"x_arr": [1.0, 2.0]}, r"takes 3 values \(shape \(3,\)\), got 2"),
                          ({"stop_at": "soon"}, "must be a number")]:
        with pytest.raises(InputError, match=words):
            FMUParticipant(path, "p", step_ns=MS, parameters=params)
    ok = FMUParticipant(path, "p", step_ns=MS, parameters={"x_i8": -7, "x_bin": "00ff", "x_str": "hello",
                                                           "x_arr": [1, 2, 3], "x_bool": True})
    slots = ok.initial_inputs()
    types = [p.type for p in ok.inputs]
    from cosim.master.types import slot_values
    values = dict(zip([p.name for p in ok.inputs], slot_values(slots, types)))
    assert values["x_i8"] == -7 and values["x_bool"] is True and values["x_arr[3]"] == 3.0
    objects = dict(zip([p.name for p in ok.inputs], ok.object_in))
    assert objects["x_str"] == "hello" and objects["x_bin"] == b"\x00\xff"
    ok.terminate()


def test_connections_are_type_checked_and_named_conversions_run_alike_on_both_engines(probes):
    path = probes[3, False]

    def make(values, conversion="as Int8"):
        ref = TableSource("ref", [Port("v")], [0, 3 * MS], np.array(values, dtype=float)[:, None], step_ns=MS)
        probe = FMUParticipant(path, "p", step_ns=MS)
        return System([ref, probe], [f"ref.v -> p.x_i8 {conversion}".strip()])

    with pytest.raises(WiringError, match=r"ref.v -> p.x_i8 \(Float64 -> Int8\): connects Float64 to Int8"):
        make([1.0, 2.0], conversion="")
    for engine in ("python", "compiled"):
        system = make([2.5, -7.0])
        Execution(system, [], engine=engine).run(2 * MS)
        assert final_values(system, system.by_name["p"])[[p.name for p in system.by_name["p"].outputs].index(
            "e_i8")] == 2                                        # 2.5 rounds to even
        system = make([1.0, 300.0])
        result = Execution(system, [], engine=engine).run(5 * MS)
        assert result.faulted and result.t_end_ns == 3 * MS
        assert "connection ref.v -> p.x_i8 as Int8: 300 is outside Int8's range -128 .. 127 at t = 0.003000 s" \
            in result.stop_reason


def test_a_duration_off_the_master_grid_is_bad_input(probes):
    system = System([FMUParticipant(probes[2, False], "p", step_ns=3 * MS)])
    with pytest.raises(InputError, match=r"duration 0.01 s is not a whole number of master steps of 0.003 s; "
                                         r"use 0.009 s or 0.012 s"):
        Execution(system).run(10 * MS)
    system.participants[0].terminate()


def test_fmus_the_master_cannot_run_are_refused_with_the_reason(probes, tmp_path):
    with zipfile.ZipFile(probes[3, False]) as z:
        files = {n: z.read(n) for n in z.namelist()}
    xml = files["modelDescription.xml"].decode()
    start = xml.index("<CoSimulation")
    end = xml.index("/>", start) + 2
    scheduled = xml[:start] + '<ScheduledExecution modelIdentifier="probe" />' + xml[end:]
    target = tmp_path / "scheduled.fmu"
    with zipfile.ZipFile(target, "w") as z:
        for name, data in files.items():
            z.writestr(name, scheduled.encode() if name == "modelDescription.xml" else data)
    with pytest.raises(BadFMUError, match="Scheduled Execution only.*runs Co-Simulation FMUs"):
        FMUParticipant(target, "p", step_ns=MS)

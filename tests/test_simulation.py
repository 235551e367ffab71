"""The co-simulation end to end: the real plant, the real built FMU, real MCAP files."""
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim import scenario, simulation
from cosim.errors import BadFMUError
from cosim.kinematics import hidden_forward_kinematics, leg_directions
from cosim.recording.reader import read_log

ROOT = Path(__file__).resolve().parents[1]
SIM1 = {legs: ROOT / "scenarios" / f"sim1_legs{legs}.toml" for legs in ("12", "13")}
COSIM = [sys.executable, "-m", "cosim.cli"]


@pytest.fixture(scope="module")
def sim1_logs(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim1")
    summaries = {}
    for legs, path in SIM1.items():
        summaries[legs] = simulation.run(scenario.load(path), output=out / f"sim1_legs{legs}.mcap", quiet=True)
    return summaries


def test_sim1_legs13_reaches_the_goal(sim1_logs):
    s = sim1_logs["13"]
    assert s.stop_reason == "completed" and s.converged
    assert s.final_error_m < 1e-4


def test_sim1_legs12_zeroes_its_errors_but_ends_in_the_other_mode(sim1_logs):
    s = sim1_logs["12"]
    assert s.stop_reason == "completed" and not s.converged
    log = read_log(s.log)
    e = log["controller"].group("e_norm")
    assert np.max(e[-1, :2]) < 1e-6                      # the observed legs' errors went to zero
    goal = np.array(s.goal)
    modes = hidden_forward_kinematics(leg_directions(goal), (1, 2)).points
    final = np.array(s.final_position)
    i = int(np.argmin(np.linalg.norm(modes - final, axis=1)))
    assert np.linalg.norm(modes[i] - goal) > 1e-3        # the nearest mode is not the goal
    assert np.linalg.norm(modes[i] - final) < 1e-5       # and the platform sits on it


def test_every_message_decodes_and_every_schema_is_known(sim1_logs):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory as Protobuf
    from mcap_ros2.decoder import DecoderFactory as Ros2
    with open(sim1_logs["13"].log, "rb") as f:
        reader = make_reader(f, decoder_factories=[Ros2(), Protobuf()])
        summary = reader.get_summary()
        names = {s.name for s in summary.schemas.values()}
        assert names == {"quattro_cosim/msg/Plant", "quattro_cosim/msg/Measurement", "quattro_cosim/msg/Reference",
                         "quattro_cosim/msg/Controller", "foxglove.Log", "foxglove.SceneUpdate",
                         "foxglove.FrameTransforms"}
        counts = {}
        for _, channel, _, _decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
        assert counts == {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
        attachments = {a.name for a in reader.iter_attachments()}
        assert attachments == {"scenario.toml"} | {f"{p}/modelDescription.xml"
                                                   for p in ("plant", "measurement", "controller")}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    for p in ("plant", "measurement", "controller"):
        assert len(meta[f"participant.{p}"]["fmu.sha256"]) == 64
        assert meta[f"participant.{p}"]["fmu.guid"]
    assert json.loads(meta["scenario"]["legs"]) == [1, 3]
    assert "numpy" in meta["versions"] and "git_revision" in meta["quattro_cosim"]


def test_same_scenario_and_seed_give_the_same_bits(tmp_path):
    s = scenario.load(ROOT / "scenarios" / "sim2_legs13.toml", ["duration=0.3"])
    logs = [read_log(simulation.run(s, output=tmp_path / f"{k}.mcap", quiet=True).log) for k in range(2)]
    for name in ("plant", "measurement", "controller", "reference"):
        assert logs[0][name].values.tobytes() == logs[1][name].values.tobytes()
        np.testing.assert_array_equal(logs[0][name].t_ns, logs[1][name].t_ns)
    other = read_log(simulation.run(s.with_values(**{"noise.seed": 7}), output=tmp_path / "c.mcap", quiet=True).log)
    assert other["measurement"].values.tobytes() != logs[0]["measurement"].values.tobytes()


def test_an_fmu_error_mid_run_stops_with_a_valid_log_and_the_fault_recorded(tmp_path):
    s = scenario.load(SIM1["13"], ["duration=1.0", 'fault.target="controller"', 'fault.input="u[1,1]"',
                                   "fault.time=0.25"])
    summary = simulation.run(s, output=tmp_path / "fault.mcap", quiet=True)
    assert summary.faulted and summary.exit_status == 1
    assert "controller" in summary.stop_reason and "u[1,1] = nan is not finite" in summary.stop_reason
    log = read_log(summary.log)
    assert not log.truncated
    assert abs(log["plant"].t_ns[-1] - 250_000_000) <= 1_000_000
    errors = [e for e in log.events if e.level == "error"]
    assert errors and errors[0].t_ns == 250_000_000


def test_a_bad_log_path_or_a_live_run_without_a_log_is_bad_input_before_any_fmu(tmp_path):
    """simulation.build checks the log path (and --live without recording) before it builds an FMU: a
    missing FMU is not reached, a file in the way stays as it was."""
    from cosim.errors import InputError
    blocker = tmp_path / "taken"
    blocker.write_text("keep me\n")
    missing = scenario.load(SIM1["13"], [f'plant_fmu="{tmp_path / "nope.fmu"}"'])
    with pytest.raises(InputError, match="cannot write the log .*taken is a file, not a directory"):
        simulation.build(missing, output=blocker / "run.mcap")
    with pytest.raises(InputError, match="is a directory; give a file name"):
        simulation.build(missing, output=tmp_path)
    with pytest.raises(InputError, match="--live serves what the run's log records: drop --no-record"):
        simulation.build(missing, record=False, live=object())
    assert blocker.read_text() == "keep me\n"
    with pytest.raises(BadFMUError, match="does not exist"):      # a good path: on to the FMUs
        simulation.build(missing, output=tmp_path / "run.mcap")


@pytest.mark.parametrize("key, model", [("controller_fmu", "quattro_vs"), ("plant_fmu", "quattro_mujoco"),
                                        ("measurement_fmu", "leg_directions")])
def test_bad_fmus_are_bad_input(tmp_path, key, model):
    from cosim.models import ensure_fmu
    fmu = ensure_fmu(model, 2, quiet=True)
    missing = scenario.load(SIM1["13"], [f'{key}="{tmp_path / "nope.fmu"}"'])
    with pytest.raises(BadFMUError, match="does not exist"):
        simulation.build(missing, record=False)
    corrupt = tmp_path / "corrupt.fmu"
    corrupt.write_bytes(os.urandom(2000))
    with pytest.raises(BadFMUError, match="not an FMU"):
        simulation.build(scenario.load(SIM1["13"], [f'{key}="{corrupt}"']), record=False)
    foreign = tmp_path / "foreign.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(foreign, "w") as dst:
        for item in src.infolist():
            name = item.filename.replace("binaries/linux64", "binaries/win64").replace(".so", ".dll")
            dst.writestr(name, src.read(item))
    with pytest.raises(BadFMUError, match="binaries for win64, not for this machine"):
        simulation.build(scenario.load(SIM1["13"], [f'{key}="{foreign}"']), record=False)
    # and through the CLI: one line, exit 2
    out = subprocess.run(COSIM + ["run", str(SIM1["13"]), "--set", f'{key}="{corrupt}"'], capture_output=True,
                         text=True)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1 and "not an FMU" in out.stderr


def test_cli_run_json_and_exit_statuses(tmp_path):
    out = tmp_path / "run.mcap"
    r = subprocess.run(COSIM + ["run", str(SIM1["13"]), "--set", "duration=0.5", "-o", str(out), "--json"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert set(summary) >= {"final_position", "final_error_m", "converged", "stop_reason", "log", "real_time_factor"}
    assert summary["log"] == str(out) and out.is_file()
    bad = subprocess.run(COSIM + ["run", str(SIM1["13"]), "--set", "legs=[1]"], capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "Traceback" not in bad.stderr
    blocked = tmp_path / "file"
    blocked.write_text("")
    unwritable = subprocess.run(COSIM + ["run", str(SIM1["13"]), "-o", str(blocked / "x.mcap")],
                                capture_output=True, text=True)
    assert unwritable.returncode == 2 and "cannot write the log" in unwritable.stderr
    fault = subprocess.run(COSIM + ["run", str(SIM1["13"]), "--set", "duration=0.5", "--set", 'fault.target="controller"',
                                    "--set", 'fault.input="q[2]"', "--set", "fault.time=0.1", "-o",
                                    str(tmp_path / "f.mcap")], capture_output=True, text=True)
    assert fault.returncode == 1 and "fault" in fault.stdout


def _start_long_run(tmp_path):
    log = tmp_path / "long.mcap"
    proc = subprocess.Popen(COSIM + ["run", str(SIM1["13"]), "--set", "duration=120", "-o", str(log)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and (not log.exists() or log.stat().st_size < 200_000):
        time.sleep(0.2)           # wait until a few flushed chunks are on disk
    return proc, log


def test_ctrl_c_stops_at_a_step_boundary_with_a_valid_log(tmp_path):
    proc, log = _start_long_run(tmp_path)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    result = read_log(log)
    assert not result.truncated
    assert result.metadata["result"]["stop_reason"] == "interrupted"
    assert any("interrupted" in e.message for e in result.events)


def test_after_a_hard_kill_everything_sent_is_readable(tmp_path):
    proc, log = _start_long_run(tmp_path)
    time.sleep(0.5)
    proc.kill()                   # SIGKILL: no handler runs in the simulating process
    proc.wait(timeout=30)
    deadline = time.time() + 30
    while time.time() < deadline:
        result = read_log(log)    # the writer process finishes the file when its pipe closes
        if "killed" in result.metadata.get("result", {}).get("stop_reason", ""):
            break
        time.sleep(0.1)
    assert result.truncated and any("killed" in p for p in result.problems)
    assert len(result["plant"]) > 2000 and result["plant"].t_ns[-1] >= 1_000_000_000
    np.testing.assert_array_equal(np.diff(result["controller"].t_ns), 1_000_000)
    np.testing.assert_array_equal(np.diff(result["plant"].t_ns), 500_000)


def test_generic_system_of_fmi2_and_fmi3_fmus_without_the_plant(tmp_path):
    """Any CS FMUs: both builds side by side, fed the same inputs, recorded."""
    from cosim.models import ensure_fmu
    from cosim.master import Connection, Execution, System
    from cosim.master.fmu import FMUParticipant
    from cosim.master.sources import TableSource
    from cosim.master.participant import ports
    from cosim.kinematics import inverse_kinematics
    from cosim.recording.recorder import Recorder
    P, goal = np.array([0.05, -0.1, -0.9]), np.array([0.0, -0.3, -0.85])
    row = np.concatenate([leg_directions(P).ravel(), leg_directions(goal).ravel(), inverse_kinematics(P)])
    source = TableSource("source", ports("u", "", (4, 3)) + ports("u_d", "", (4, 3)) + ports("q", "rad", 4),
                         [0], row[None, :], 1_000_000)
    fmus = [FMUParticipant(ensure_fmu("quattro_vs", v, quiet=True), f"fmi{v}", step_ns=1_000_000) for v in (2, 3)]
    conns = [Connection("source", p.name, f.name, p.name) for f in fmus for p in source.outputs]
    system = System([source] + fmus, conns)
    Execution(system, [Recorder(tmp_path / "fmus.mcap")]).run(10_000_000)
    log = read_log(tmp_path / "fmus.mcap")
    a, b = log["fmi2"], log["fmi3"]
    assert a.ports == b.ports and "qdot_cmd[1]" in a.ports
    np.testing.assert_array_equal(a.values, b.values)
    assert np.linalg.norm(a.group("qdot_cmd")[-1]) > 0


def test_fmu_messages_reach_the_run_even_after_another_fmi2_user_took_the_logger():
    # fmpy's FMI 2 logger proxy is process-wide: the last instantiation installs its logger
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from cosim.models import ensure_fmu
    path = ensure_fmu("quattro_vs", 2, quiet=True)
    md = read_model_description(str(path))
    other = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="someone else")
    other.instantiate(loggingOn=True)
    try:
        s = scenario.load(SIM1["13"], ["duration=0.5", 'fault.target="controller"', 'fault.input="u[1,1]"',
                                       "fault.time=0.1"])
        assert "u[1,1] = nan is not finite" in simulation.run(s, record=False, quiet=True).stop_reason
    finally:
        other.freeInstance()


def test_the_log_holds_exactly_the_values_the_participants_exchanged(tmp_path):
    from cosim.master import Execution, Observer

    class Capture(Observer):
        def start(self, system, t_ns):
            self.view, self.rows, self.times = system.output_view("plant"), [], []

        def sample(self, t_ns, phase):
            self.rows.append(self.view.copy())
            self.times.append(t_ns)

    s = scenario.load(SIM1["12"], ["duration=0.4"])
    system, observers, manipulators, path = simulation.build(s, output=tmp_path / "x.mcap", quiet=True)
    capture = Capture()
    Execution(system, observers[:1] + [capture] + observers[1:], manipulators).run(s.duration_ns)
    plant = read_log(path)["plant"]
    index = np.searchsorted(plant.t_ns, capture.times)
    assert np.array_equal(plant.t_ns[index], capture.times)
    # the channel holds every output but the body poses, which draw the scene (/tf)
    names = [p.name for p in system.by_name["plant"].outputs]
    kept = [i for i, n in enumerate(names) if not n.startswith("body_pose[")]
    assert plant.ports == [names[i] for i in kept]
    assert plant.values[index].tobytes() == np.array(capture.rows)[:, kept].tobytes()   # bit for bit

"""System files: any FMUs and the project's participants wired by name; the real FMUs and plant."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim import scenario, simulation, systemfile
from cosim.errors import BadFMUError, InputError, ScenarioError, WiringError
from cosim.models import ensure_fmu
from cosim.recording.reader import read_log

ROOT = Path(__file__).resolve().parents[1]
SYSTEMS = ROOT / "scenarios" / "systems"


@pytest.fixture(scope="module", autouse=True)
def fmus():
    return {v: ensure_fmu("quattro_vs", v, quiet=True) for v in (2, 3)}


def test_two_fmus_without_the_plant_run_and_are_recorded(tmp_path):
    summary = systemfile.run(SYSTEMS / "fmi2_vs_fmi3.toml", output=tmp_path / "two.mcap")
    assert summary.stop_reason == "completed" and not summary.faulted and summary.engine == "compiled"
    log = read_log(tmp_path / "two.mcap")
    assert sorted(log.signals) == ["fmi2", "fmi3", "inputs"]
    a, b = log.signals["fmi2"], log.signals["fmi3"]
    assert len(a) == 51 and np.array_equal(a.t_ns, b.t_ns)
    assert np.array_equal(a.values, b.values)           # the two builds of one C source agree to the bit
    # legs {1,3} observed, the goal differs from the start: the law commands a motion
    assert np.abs(a.group("qdot_cmd")).max() > 0.1
    assert summary.final_outputs["fmi2"]["qdot_cmd[1]"] == a.column("qdot_cmd[1]")[-1]


def test_the_quattro_loop_as_a_system_file_matches_the_scenario(tmp_path):
    summary = systemfile.run(SYSTEMS / "quattro_sim1.toml", overrides=["duration=0.5"], record=False)
    s = scenario.load(ROOT / "scenarios" / "sim1_legs13.toml", ["duration=0.5"])
    reference = simulation.run(s, record=False, quiet=True)
    P = [summary.final_outputs["plant"][f"P[{j}]"] for j in (1, 2, 3)]
    assert np.allclose(P, reference.final_position, rtol=0, atol=1e-12)
    # and a parameter reached through --set style overrides changes the run
    slower = systemfile.run(SYSTEMS / "quattro_sim1.toml", record=False,
                            overrides=["duration=0.5", "participants.controller.parameters.lambda=2.0"])
    P2 = [slower.final_outputs["plant"][f"P[{j}]"] for j in (1, 2, 3)]
    goal = np.array(s.goal)
    assert np.linalg.norm(np.array(P2) - goal) > np.linalg.norm(np.array(P) - goal)


_FMU = "fmu = '{fmu}'\nstep = 0.001\n"


@pytest.mark.parametrize("text, error, fragment", [
    ("duration = 1.0\n", ScenarioError, "no [participants.NAME] tables"),
    ("duration = 1.0\ncolour = 'red'\n[participants.a]\nconstant = {x = 1.0}\nstep = 0.001\n", ScenarioError,
     "unknown key(s) colour"),
    ("[participants.a]\nconstant = {x = 1.0}\nstep = 0.001\n", ScenarioError, "lacks the duration"),
    ("duration = 1.0\n[participants.a]\nconstant = {x = 1.0}\ntable = {time = [0.0], x = [1.0]}\nstep = 0.001\n",
     ScenarioError, "exactly one of"),
    ("duration = 1.0\n[participants.a]\nconstant = {x = 1.0}\n", ScenarioError, "lacks its step"),
    ("duration = 1.0\n[participants.a]\nconstant = {x = 1.0}\nstep = 0.001\ngain = 2\n", ScenarioError,
     "unknown key(s) gain"),
    ("duration = 1.0\n[participants.c]\nfmu = 'missing.fmu'\nstep = 0.001\n", BadFMUError, "does not exist"),
    ("duration = 1.0\nconnections = ['a.x -> c.nothing']\n[participants.a]\nconstant = {x = 1.0}\nstep = 0.001\n"
     "[participants.c]\n" + _FMU, WiringError, "valid:"),
    ("duration = 1.0\nconnections = ['a -> d']\n[participants.a]\nconstant = {x = 1.0}\nstep = 0.001\n",
     WiringError, "no participant 'd'"),
    ("duration = 1.0\nmaster_step = 0.001\n[participants.a]\nconstant = {x = 1.0}\nstep = 0.0015\n",
     WiringError, "not an integer multiple"),
    # the plant FMU refuses a start out of reach when it is set up
    ("duration = 1.0\n[participants.p]\nfmu = 'quattro_mujoco'\nstep = 0.001\nparameters = {'start[3]' = -3.0}\n",
     InputError, "out of reach of leg 1"),
    ("duration = 1.0\nconnections = ['a.x -> b.u_true']\n[participants.a]\nconstant = {x = 1.0}\nstep = 0.001\n"
     "[participants.b]\nfmu = 'leg_directions'\nstep = 0.001\n", WiringError, "do not have the same elements"),
    ("duration = 1.0\n[limits]\n'a.y' = [0, 1]\n[participants.a]\nconstant = {x = 1.0}\nstep = 0.001\n",
     WiringError, "a has no output 'y'; valid: x"),
    ("duration = 1.0\nengine = 'fast'\n[participants.a]\nconstant = {x = 1.0}\nstep = 0.001\n", ScenarioError,
     "engine must be one of"),
    # types: a constant is Float64, the controller's observe[i] a Boolean parameter, status an Int32 output
    ("duration = 1.0\n[participants.c]\n" + _FMU + "parameters = {lambda = 'x'}\n", InputError,
     "c: parameter lambda: a Float64 value must be a number, got 'x'"),
    ("duration = 1.0\n[participants.c]\n" + _FMU + "parameters = {'observe[1]' = 2}\n", InputError,
     "must be true or false, got 2"),
    ("duration = 1.0\nconnections = ['c.status -> d.x']\n[participants.c]\n" + _FMU +
     "[participants.d]\ntable = {time = [0.0], x = [1.0]}\nstep = 0.001\n", WiringError, "d has no input 'x'"),
    ("duration = 1.0\nconnections = ['c.status -> e.u[1,1]']\n[participants.c]\n" + _FMU +
     "[participants.e]\n" + _FMU, WiringError,
     "connection c.status -> e.u[1,1] (Int32 -> Float64): connects Int32 to Float64; connect ports of one type, "
     "or name the conversion: '... as Float64'"),
    ("duration = 1.0\nconnections = ['a.x -> c.u[1,1] as Int32']\n[participants.a]\nconstant = {x = 1.0}\n"
     "step = 0.001\n[participants.c]\n" + _FMU, WiringError, "names Int32, but the input is Float64"),
    ("duration = 1.0\nconnections = ['a.x -> c.u[1,1] as Double']\n[participants.a]\nconstant = {x = 1.0}\n"
     "step = 0.001\n[participants.c]\n" + _FMU, WiringError, "unknown variable type 'Double'"),
    ("duration = 1.0\n[participants.a]\nconstant = {x = nan}\nstep = 0.001\n", ScenarioError,
     "participants.a.constant: values must be finite numbers; not x"),
    ("duration = 1.0\n[participants.a]\ntable = {time = [0.0, 0.5], x = [1.0, inf]}\nstep = 0.001\n",
     ScenarioError, "participants.a.table: column x holds a value that is not a finite number"),
    ("duration = 1e300\n[participants.a]\nconstant = {x = 1.0}\nstep = 0.001\n", ScenarioError,
     "duration = 1e+300 s is beyond the 1e+09 s that integer nanoseconds hold"),
    ("duration = 700.0\n[participants.a]\nconstant = {x = 1.0}\nstep = 0.001\n", ScenarioError,
     "duration = 700 s is more than 600 s: a longer run needs cosim run --long"),
    ("duration = 0.0105\n[participants.a]\nconstant = {x = 1.0}\nstep = 0.001\n", ScenarioError,
     "duration = 0.0105 s is not a whole number of master steps of 0.001 s; use 0.01 or 0.011"),
])
def test_bad_system_files_are_bad_input(tmp_path, fmus, text, error, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("{fmu}", fmus[2].as_posix()))
    with pytest.raises(error) as info:
        systemfile.run(path, record=False)
    assert fragment in str(info.value) and "\n" not in str(info.value)
    assert isinstance(info.value, InputError)


def test_a_bad_log_path_or_a_live_run_without_a_log_is_bad_input_before_the_run(tmp_path):
    """systemfile.execute (system files and SSPs) checks the log path as a scenario run does."""
    blocker = tmp_path / "taken"
    blocker.write_text("keep me\n")
    with pytest.raises(InputError, match="cannot write the log .*taken is a file, not a directory"):
        systemfile.run(SYSTEMS / "fmi2_vs_fmi3.toml", output=blocker / "two.mcap")
    with pytest.raises(InputError, match="--live serves what the run's log records: drop --no-record"):
        systemfile.run(SYSTEMS / "fmi2_vs_fmi3.toml", record=False, live=object())
    assert blocker.read_text() == "keep me\n"


def test_a_plant_step_that_is_not_whole_physics_steps_fails_at_once(tmp_path):
    """A system file may give the plant FMU any step: the FMU refuses the first one that does not
    fit its timestep, at t = 0, with its reason (a scenario checks it before the run, exit 2)."""
    path = tmp_path / "p.toml"
    path.write_text("duration = 1.0\n[participants.p]\nfmu = 'quattro_mujoco'\nstep = 0.001\n"
                    "parameters = {timestep = 0.0003}\n")
    summary = systemfile.run(path, record=False)
    assert summary.faulted and summary.sim_time_s == 0.0
    assert "not a whole number of physics steps (timestep 0.0003 s)" in summary.stop_reason


def test_a_signal_outside_its_limits_stops_a_system_run_as_diverged_with_exit_1(tmp_path):
    path = tmp_path / "limit.toml"
    path.write_text("duration = 0.1\n[limits]\n'path.x' = [0.0, 1.5]\n[participants.path]\n"
                    "table = {time = [0.0, 0.03], x = [1.0, 2.0]}\nstep = 0.001\n")
    out = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(path), "-o", str(tmp_path / "n.mcap")],
                         capture_output=True, text=True)
    assert out.returncode == 1, out.stderr
    assert "diverged: path.x (path.x = 2, valid [0, 1.5]) at t = 0.0300 s" in out.stdout
    log = read_log(tmp_path / "n.mcap")
    # the monitor runs before the recorder: the last row recorded is the one before the NaN
    assert log.signals["path"].t_ns[-1] == 29_000_000 and log.metadata["result"]["stop_reason"].startswith("diverged")
    bad = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(path), "--set", "engine='fast'"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1

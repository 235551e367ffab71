from pathlib import Path

import pytest

from cosim import scenario
from cosim.errors import ScenarioError

SCENARIOS = sorted(Path(__file__).resolve().parents[1].joinpath("scenarios").glob("sim*.toml"))
BASE = {"start": [0.1, 0.04, -0.93], "goal": [0.0, -0.25, -0.7], "legs": [1, 3], "duration": 1.0}


def test_the_papers_runs_ship_and_validate():
    names = {p.stem for p in SCENARIOS}
    assert {"sim1_legs12", "sim1_legs13", "sim2_legs12", "sim2_legs13", "sim2_legs1234",
            "sim2_legs1234_noise10"} <= names
    for path in SCENARIOS:
        s = scenario.load(path)
        assert s.lam == 5.0 and s.start == (0.1, 0.04, -0.93)
    s = scenario.load(SCENARIOS[0])
    assert s.period_ns == 1_000_000 and s.plant_step_ns == 500_000 and s.controller_step_ns == 1_000_000


def test_defaults_overrides_and_integer_time(tmp_path):
    s = scenario.from_mapping(BASE, name="x")
    assert s.lam == 5.0 and s.trajectory == "step" and s.noise_kind == "none"
    assert s.output_path == Path("logs/x.mcap")
    path = tmp_path / "a.toml"
    path.write_text('start = [0.1, 0.04, -0.93]\ngoal = [0, -0.25, -0.7]\nlegs = [1, 3]\nduration = 1.0\n')
    s = scenario.load(path, ["latency=0.0005", "noise.kind=white", "noise.seed=4", "legs=[1,2,3]"])
    assert s.latency_ns == 500_000 and s.controller_step_ns == 500_000
    assert s.noise_kind == "white" and s.noise_seed == 4 and s.legs == (1, 2, 3)
    assert s.with_values(**{"noise.seed": 9}).noise_seed == 9


@pytest.mark.parametrize("change, message", [
    ({"speed": 2}, "unknown scenario key.*speed.*valid: start"),
    ({"noise.colour": "pink"}, "unknown scenario key.*noise.colour"),
    ({"legs": [1]}, "1 leg"),
    ({"legs": [1, 7]}, "unknown leg 7"),
    ({"goal": [0.0, 0.0, -2.0]}, "goal: platform position .* out of reach of leg 1"),
    ({"start": [1.0, 1.0, -0.5]}, "start: .* out of reach"),
    ({"controller_period": 0.0012}, "not an integer multiple of plant_timestep"),
    ({"latency": 0.001}, "latency 0.001 s must be at least 0 and below controller_period"),
    ({"latency": 0.00025}, "latency .* not an integer multiple of plant_timestep"),
    ({"lambda": -1}, r"lambda must be from 0.001 to 10000 1/s, got -1 1/s"),
    ({"noise.kind": "pink"}, "noise.kind must be one of none, white, constant"),
    ({"trajectory": "spline"}, "trajectory must be 'step' or 'line'"),
    ({"duration": "long"}, "duration must be a number"),
    ({"start": [0.1, 0.04]}, "three finite numbers"),
    ({"fmi_version": 1}, "fmi_version must be 2 or 3"),
])
def test_bad_scenarios_name_the_key(change, message):
    data = {**BASE, **change}
    nested = scenario._nest(data)
    with pytest.raises(ScenarioError, match=message):
        scenario.from_mapping(nested)


def test_missing_keys_and_files(tmp_path):
    with pytest.raises(ScenarioError, match="lacks required key.*goal"):
        scenario.from_mapping({k: v for k, v in BASE.items() if k != "goal"})
    with pytest.raises(ScenarioError, match="does not exist"):
        scenario.load(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("start = [0.1,\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        scenario.load(bad)
    with pytest.raises(ScenarioError, match="expected key=value"):
        scenario.parse_overrides(["lambda"])


def test_files_that_are_not_utf8_text_are_refused_in_one_line(tmp_path):
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes("# the café's scenario\nlegs = [1, 3]\n".encode("latin-1"))
    with pytest.raises(ScenarioError, match=r"latin1.toml is not a UTF-8 text file \(byte 0xe9 at offset 9\)"):
        scenario.load(latin1)
    binary = tmp_path / "scenario.toml"
    binary.write_bytes(bytes(range(128, 256)))
    with pytest.raises(ScenarioError, match="is not a UTF-8 text file"):
        scenario.read_toml(binary, "sweep file")
    with pytest.raises(ScenarioError, match="is a directory, not a TOML file"):
        scenario.load(tmp_path)
    with pytest.raises(ScenarioError, match="larger than 10 MB"):
        scenario.read_toml("/dev/zero")
    bom = tmp_path / "bom.toml"       # a byte-order mark, as some editors write, is UTF-8 too
    bom.write_bytes(b"\xef\xbb\xbf" + b"start = [0.1, 0.04, -0.93]\ngoal = [0, -0.25, -0.7]\nlegs = [1, 3]\n"
                    b"duration = 1.0\n")
    assert scenario.load(bom).legs == (1, 3)


@pytest.mark.parametrize("change, message", [
    ({"noise.angle_deg": 1e6}, r"^noise.angle_deg must be from 0 to 10 deg, got 1e\+06 deg$"),
    ({"lambda": 1e300}, r"^lambda must be from 0.001 to 10000 1/s, got 1e\+300 1/s$"),
    ({"controller_period": 1e3}, r"^controller_period must be from 1e-06 to 10 s, got 1000 s$"),
    ({"plant_timestep": 1e-9}, r"^plant_timestep must be from 1e-05 to 0.01 s"),
    ({"tolerance": 5.0}, r"^tolerance must be above 0 and at most 1 m, got 5 m$"),
    ({"sigma_threshold": 1e9}, r"^sigma_threshold must be above 0 and at most 10 1/m"),
    ({"scene_rate": 1e7}, r"^scene_rate must be above 0 and at most 1000 Hz"),
    ({"latency": -0.001}, r"^latency must be from 0 to 10 s, got -0.001 s$"),
    ({"noise.seed": -1}, r"^noise.seed must be a whole number from 0 to 2\^63 - 1, got -1$"),
    ({"duration": 10 ** 400}, r"^duration must be a finite number of seconds"),
    ({"goal": [0.0, 0.0, 0.5]}, r"^goal: platform position \(0.0000, 0.0000, 0.5000\) m is not below the base"),
    ({"start": [1e308, 0.0, -0.7]}, r"^start: platform position \(1e\+308, 0.0000, -0.7000\) m is out of reach"),
    ({"fault.target": "controller", "fault.input": "u[1,1]", "fault.time": "x"},
     r"^fault.time must be a number, got 'x'$"),
    ({"fault.target": "controller", "fault.input": "u[1,1]", "fault.time": -5.0},
     r"^fault.time must be from 0 to 1e\+09 s, got -5 s$"),
    ({"fault.target": "controller", "fault.input": "u[1,1]", "fault.time": 0.5, "fault.value": "big"},
     r"^fault.value must be a number"),
    ({"fault.target": 3, "fault.input": "u[1,1]", "fault.time": 0.5}, r"^fault.target must be a name"),
    ({"engine": ["auto"]}, r"^engine must be one of auto, compiled, python"),
    ({"trajectory": "line", "trajectory_time": 5.0}, r"^trajectory_time 5 s must be at most the duration 1 s$"),
    ({"a\nb": 1}, r"^unknown scenario key\(s\) 'a\\nb'; valid: start"),       # a quoted TOML key, found by fuzzing
])
def test_every_number_has_a_range_and_messages_show_plain_numbers(change, message):
    with pytest.raises(ScenarioError, match=message) as caught:
        scenario.from_mapping(scenario._nest({**BASE, **change}))
    assert "np." not in str(caught.value) and "\n" not in str(caught.value)


def test_a_long_duration_needs_an_explicit_request(tmp_path):
    with pytest.raises(ScenarioError, match=r"duration 1e\+12 s is longer than 600 s.*cosim run --long"):
        scenario.from_mapping({**BASE, "duration": 1e12})
    assert scenario.from_mapping({**BASE, "duration": 600.0}).duration == 600.0
    s = scenario.from_mapping({**BASE, "duration": 1e5, "trajectory_time": 5e4}, max_duration_s=None)
    assert s.duration_ns == 10 ** 14
    with pytest.raises(ScenarioError, match=r"duration must be above 0 and at most 1e\+09 s"):
        scenario.from_mapping({**BASE, "duration": 1e12}, max_duration_s=None)   # beyond the ns time base
    path = tmp_path / "long.toml"
    path.write_text('start = [0.1, 0.04, -0.93]\ngoal = [0, -0.25, -0.7]\nlegs = [1, 3]\nduration = 7200\n')
    assert scenario.load(path, max_duration_s=None).duration == 7200.0
    with pytest.raises(ScenarioError, match="longer than 600 s"):
        scenario.load(path)


def test_a_key_given_as_a_value_and_as_a_table_is_refused(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('start = [0.1, 0.04, -0.93]\ngoal = [0, -0.25, -0.7]\nlegs = [1, 3]\nduration = 1.0\n'
                    'noise = 3\n')
    with pytest.raises(ScenarioError, match="'noise' is given both as a value and as a table"):
        scenario.load(path, ["noise.kind=white"])
    with pytest.raises(ScenarioError, match="a scenario is a table of keys, got list"):
        scenario.from_mapping([1, 2])

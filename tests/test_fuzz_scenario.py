"""Fuzzing the scenario reader: any file, any key, any value is a Scenario in range or one ScenarioError line."""
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cosim import ranges, scenario
from cosim.errors import ScenarioError
from cosim.kinematics import check_position
from tests.fuzz import assert_one_plain_line, budget, numbers

BASE = {"start": [0.1, 0.04, -0.93], "goal": [0.0, -0.25, -0.7], "legs": [1, 3], "duration": 1.0}
KEYS = list(scenario.SCENARIO_KEYS[:-1]) + ["speed", "noise", "fault", "plant", "", "noise.kind.x", "start.x"]

scalars = st.one_of(numbers(-2.0, 2.0), st.booleans(), st.text(max_size=8),
                    st.sampled_from(["step", "line", "white", "constant", "none", "auto", "python", "compiled",
                                     "controller", "u[1,1]", "set", "add"]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=5),
                                                         st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=8)
# mostly a valid base with a few keys changed, so that validation goes past the first check
mappings = st.one_of(st.dictionaries(st.sampled_from(KEYS), values, max_size=6).map(lambda d: {**BASE, **d}),
                     st.dictionaries(st.sampled_from(KEYS), values, max_size=8))


def in_range(s: scenario.Scenario) -> None:
    """Everything a validated scenario holds is inside its documented range."""
    for P in (s.start, s.goal):
        check_position(P)
    assert 2 <= len(s.legs) <= 4 and set(s.legs) <= {1, 2, 3, 4}
    assert ranges.DURATION.contains(s.duration)
    for value, valid in ((s.lam, ranges.GAIN), (s.controller_period, ranges.PERIOD),
                         (s.plant_timestep, ranges.PLANT_TIMESTEP), (s.tolerance, ranges.TOLERANCE),
                         (s.scene_rate, ranges.SCENE_RATE), (math.radians(s.noise_angle_deg), ranges.NOISE_ANGLE)):
        assert valid.contains(value), (value, valid)
    assert 0 <= s.latency_ns < s.period_ns and s.period_ns % s.plant_step_ns == 0
    assert s.latency_ns % s.plant_step_ns == 0 and s.duration_ns >= s.period_ns
    assert s.sigma_threshold is None or ranges.SIGMA_THRESHOLD.contains(s.sigma_threshold)
    assert 0 < s.trajectory_seconds <= s.duration or s.trajectory_time is None
    assert s.trajectory in ("step", "line") and s.fmi_version in (2, 3) and 0 <= s.noise_seed < 2 ** 63
    if s.fault:
        assert 0 <= float(s.fault["time"]) <= scenario.LONGEST_S


def check_mapping(data) -> None:
    try:
        s = scenario.from_mapping(scenario._nest(data) if all(isinstance(k, str) for k in data) else data)
    except ScenarioError as exc:
        assert_one_plain_line(str(exc))
        return
    in_range(s)


def check_file(content: bytes, overrides) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.toml"
        path.write_bytes(content)
        try:
            s = scenario.load(path, overrides)
        except ScenarioError as exc:
            assert_one_plain_line(str(exc))
            return
    in_range(s)


toml_texts = st.one_of(
    st.binary(max_size=200),
    st.text(max_size=200).map(str.encode),
    st.dictionaries(st.sampled_from(KEYS[:14]), st.sampled_from(["1", "-1", "1e308", "nan", "inf", "[1, 3]",
                                                                  "[0.1, 0.04, -0.93]", "'x'", "true", "{a = 1}",
                                                                  "1979-05-27", "[[1]]", "0.001", "-0.7"]),
                    max_size=8).map(lambda d: ("".join(f"{k} = {v}\n" for k, v in d.items())).encode()),
)
overrides = st.lists(st.one_of(st.text(max_size=20), st.builds(lambda k, v: f"{k}={v}", st.sampled_from(KEYS),
                                                              st.text(max_size=10))), max_size=3)
VALID_FILE = ("start = [0.1, 0.04, -0.93]\ngoal = [0, -0.25, -0.7]\nlegs = [1, 3]\nduration = 1.0\n").encode()

QUICK, LONG = budget(200, 5000)
QUICK_FILES, LONG_FILES = budget(150, 3000)


@QUICK
@given(mappings)
def test_fuzz_scenario_mappings(data):
    check_mapping(data)


@QUICK_FILES
@given(st.one_of(toml_texts, st.just(VALID_FILE)), overrides)
def test_fuzz_scenario_files_and_overrides(content, extra):
    check_file(content, extra)


@pytest.mark.slow
@LONG
@given(mappings)
def test_fuzz_scenario_mappings_long(data):
    check_mapping(data)


@pytest.mark.slow
@LONG_FILES
@given(st.one_of(toml_texts, st.just(VALID_FILE)), overrides)
def test_fuzz_scenario_files_and_overrides_long(content, extra):
    check_file(content, extra)

"""Sweep files: expansion into points, derived keys, and every invalid input named before anything runs."""
import math
from pathlib import Path

import pytest

from cosim.errors import ScenarioError
from cosim.sweep import spec

ROOT = Path(__file__).resolve().parents[2]
BASE = ROOT / "scenarios" / "sim1_legs13.toml"


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(f'base = "{BASE}"\n' + text)
    return path


def test_grid_is_the_cartesian_product_last_key_fastest(tmp_path):
    sw = spec.load(write(tmp_path, "[grid]\ncontroller_period = [0.01, 0.1]\nlegs = [[1, 3], [1, 2, 3, 4]]\n"
                                   "noise.seed = [1, 2, 3]\n"))
    assert len(sw) == 12 and sw.keys == ("controller_period", "legs", "noise.seed")
    assert [p.index for p in sw.points] == list(range(12))
    first, last = sw.points[0], sw.points[-1]
    assert first.values == {"controller_period": 0.01, "legs": [1, 3], "noise.seed": 1}
    assert sw.points[1].values["noise.seed"] == 2 and sw.points[3].values["legs"] == [1, 2, 3, 4]
    assert last.scenario.controller_period == 0.1 and last.scenario.legs == (1, 2, 3, 4)
    assert last.scenario.noise_seed == 3 and last.scenario.name == "s-0011"
    assert sw.base.goal == (0.0, -0.25, -0.7)       # the base read relative paths fine


def test_points_cross_the_grid_and_set_applies_to_all(tmp_path):
    sw = spec.load(write(tmp_path, "[set]\ntolerance = 2e-4\n[grid]\nlambda = [2.0, 5.0]\n"
                                   "[[points]]\ncontroller_period = 0.01\nduration = 1.0\n"
                                   "[[points]]\ncontroller_period = 0.2\nduration = 6.0\n"))
    assert sw.keys == ("controller_period", "duration", "lambda")
    got = [(p.scenario.controller_period, p.scenario.duration, p.scenario.lam) for p in sw.points]
    assert got == [(0.01, 1.0, 2.0), (0.01, 1.0, 5.0), (0.2, 6.0, 2.0), (0.2, 6.0, 5.0)]
    assert all(p.scenario.tolerance == 2e-4 for p in sw.points)


def test_nested_tables_become_dotted_keys(tmp_path):
    sw = spec.load(write(tmp_path, '[set.noise]\nkind = "white"\nangle_deg = 0.01\n[grid.noise]\nseed = [4, 5]\n'))
    assert sw.keys == ("noise.seed",)
    assert [p.scenario.noise_seed for p in sw.points] == [4, 5]
    assert all(p.scenario.noise_kind == "white" for p in sw.points)


def test_base_is_relative_to_the_sweep_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "base.toml").write_text(BASE.read_text())
    path = tmp_path / "sw.toml"
    path.write_text('base = "sub/base.toml"\nname = "named"\n[grid]\nduration = [1.0, 2.0]\n')
    sw = spec.load(path)
    assert sw.name == "named" and sw.base_path == tmp_path / "sub" / "base.toml" and len(sw) == 2


def test_latency_fraction_rounds_to_the_plant_step(tmp_path):
    sw = spec.load(write(tmp_path, "[grid]\ncontroller_period = [0.001, 0.01, 0.35]\n"
                                   "latency_fraction = [0.0, 0.25, 0.5]\n"))
    latency = {(p.values["controller_period"], p.values["latency_fraction"]): p.scenario.latency for p in sw.points}
    assert latency[(0.001, 0.25)] == 0.0            # 0.25 ms: a tie between 0 and 0.5 ms goes to the shorter
    assert latency[(0.001, 0.5)] == 0.0005
    assert latency[(0.01, 0.25)] == 0.0025 and latency[(0.35, 0.5)] == 0.175
    assert all(p.scenario.latency_ns % p.scenario.plant_step_ns == 0 for p in sw.points)


@pytest.mark.parametrize("text, message", [
    ("[grid]\nlamda = [1.0]\n", r"\[grid\]: unknown key 'lamda'; valid: start, goal"),
    ("[set]\nspeed = 2\n", r"\[set\]: unknown key 'speed'"),
    ("[[points]]\nnoise.colour = 1\n", r"\[\[points\]\] entry 0: unknown key 'noise.colour'"),
    ("periods = [1]\n", "unknown key.*periods; valid: base, name, set, grid, points"),
    ("[grid]\noutput = ['a.mcap']\n", "output is set by the sweep"),
    ("[grid]\nlegs = [1, 3]\n", r"takes a list of legs values, e.g. legs = \[\[1, 3\], \[1, 2, 3, 4\]\]"),
    ("[grid]\nlambda = 5.0\n", "lambda must be a non-empty list"),
    ("[grid]\nlambda = []\n", "lambda must be a non-empty list"),
    ("[grid]\nlambda = [5.0]\n[[points]]\nlambda = 2.0\n", "lambda is both in .* and in \\[grid\\]"),
    ("[set]\nlatency = 0.0\n[grid]\nlatency_fraction = [0.5]\n", "latency or latency_fraction, not both"),
])
def test_bad_sweep_files_name_the_key(tmp_path, text, message):
    with pytest.raises(ScenarioError, match=message):
        spec.load(write(tmp_path, text))


def test_an_invalid_point_is_named_with_its_values(tmp_path):
    # latency 0.05 s is fine at 0.1 s, not at 0.05 s: the second point fails, before anything runs
    with pytest.raises(ScenarioError, match=r"point 1 \(controller_period=0.05\): latency 0.05 s must be .* "
                                            r"below controller_period 0.05 s"):
        spec.load(write(tmp_path, "[set]\nlatency = 0.05\n[grid]\ncontroller_period = [0.1, 0.05]\n"))
    with pytest.raises(ScenarioError, match=r"point 2 \(legs=\[1\]\):.*1 leg"):
        spec.load(write(tmp_path, "[grid]\nlegs = [[1, 3], [2, 4], [1]]\n"))
    with pytest.raises(ScenarioError, match=r"point 0 .*latency_fraction 0.9 of controller_period 0.001 s "
                                            r"rounds to 0.001 s, not below the period"):
        spec.load(write(tmp_path, "[grid]\ncontroller_period = [0.001]\nlatency_fraction = [0.9]\n"))
    with pytest.raises(ScenarioError, match=r"point 0 \(latency_fraction=1\).*0 <= f < 1"):
        spec.load(write(tmp_path, "[grid]\nlatency_fraction = [1.0]\n"))
    with pytest.raises(ScenarioError, match="point 1 .*controller_period 0.0012 s is not an integer multiple"):
        spec.load(write(tmp_path, "[grid]\ncontroller_period = [0.001, 0.0012]\n"))


def test_missing_or_broken_files(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        spec.load(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        spec.load(bad)
    nobase = tmp_path / "nobase.toml"
    nobase.write_text("[grid]\nlambda = [1.0]\n")
    with pytest.raises(ScenarioError, match="needs base"):
        spec.load(nobase)
    gone = tmp_path / "gone.toml"
    gone.write_text('base = "missing.toml"\n')
    with pytest.raises(ScenarioError, match="scenario .*missing.toml does not exist"):
        spec.load(gone)


def test_a_relative_controller_fmu_is_made_absolute(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sw = spec.load(write(tmp_path, '[set]\ncontroller_fmu = "other.fmu"\n[grid]\nlambda = [5.0]\n'))
    assert Path(sw.points[0].scenario.controller_fmu) == tmp_path / "other.fmu"
    assert math.isclose(sw.points[0].scenario.lam, 5.0)


def test_a_sweep_of_too_many_points_is_refused_before_it_is_expanded(tmp_path):
    values = ", ".join(str(2.0 + k / 100) for k in range(100))
    path = write(tmp_path, f"[grid]\nlambda = [{values}]\nnoise.seed = [{', '.join(map(str, range(101)))}]\n")
    with pytest.raises(ScenarioError, match="10100 points .*; a sweep runs at most 10000"):
        spec.load(path)

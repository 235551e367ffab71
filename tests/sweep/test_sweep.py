"""Sweep tests: co-simulation on Dask against the sampled-loop model.

One small sweep (8 points, about 3 s of runs) is run twice: through the
library on a 1-worker LocalCluster and through ``cosim sweep --workers 2``.
Its configuration is where the linear model applies: legs {1,3}, a 3 cm step
to the paper's goal, no noise, lambda = 5. Periods 10, 50, 150 and 600 ms, at
latencies 0 and 50 % of the period; the model's stability limits are 409 ms
(latency 0) and 391 ms (50 %). Not 200 ms: there lambda T = 1 (dead-beat),
the predicted overshoot (2.15 % of the step) sits on the 2 % band, and a
settling time is then decided by which side of the band a small difference
falls (the plant measures 1.84 %: 0.27 s against a predicted 0.6 s).

* stable with margin (T < 0.7 x the limit): the run converges;
* unstable with margin (T > 1.2 x the limit): it does not, and it grows or stops;
* settling time: predicted - T - 20 ms <= measured <= predicted + 20 ms. The
  model sees its response only at the sample instants, so its settling time
  is a whole number of periods, and the plant-rate signal enters the band up
  to one period earlier (between t_k-1 and t_k); the 20 ms cover what the
  model leaves out: the PI drive against its first-order 4.4 ms lag, the
  closed-chain dynamics, and the nonlinearity of a 3 cm step (measured:
  between +3 ms and -0.7 T here);
* overshoot: none measured (below 1 % of the step) where none is predicted (below 1 %);
  else between 0.9 and 2 times the prediction (+ 0.3 mm): the model's
  overshoot is at the sample instants, a lower bound of the continuous one;
* the table is byte-for-byte the same on 1 and on 2 workers.
"""
import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.sweep import results, spec
from cosim.sweep.model import stability_limit
from cosim.sweep.run import run_sweep
from cosim.sweep.runner import run_points

ROOT = Path(__file__).resolve().parents[2]
GOAL = (0.0, -0.25, -0.7)
START = (0.0, -0.232, -0.724)           # 30 mm from the goal

BASE = f"""start = {list(START)}
goal = {list(GOAL)}
legs = [1, 3]
lambda = 5.0
duration = 2.0
tolerance = 1e-4
"""
SWEEP = """base = "base.toml"
name = "small"
[grid]
latency_fraction = [0.0, 0.5]
[[points]]
controller_period = 0.01
duration = 2.0
[[points]]
controller_period = 0.05
duration = 2.0
[[points]]
controller_period = 0.15
duration = 5.0
[[points]]
controller_period = 0.6
duration = 4.2
"""


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    (d / "base.toml").write_text(BASE)
    (d / "small.toml").write_text(SWEEP)
    return d / "small.toml"


@pytest.fixture(scope="module")
def one_worker(sweep_file, tmp_path_factory):
    """The sweep through the library on a 1-worker LocalCluster."""
    sweep = spec.load(sweep_file)
    out = tmp_path_factory.mktemp("one")
    calls = []
    result = run_sweep(sweep, out, workers=1, progress=lambda done, total: calls.append((done, total)))
    return sweep, result, out, calls


@pytest.fixture(scope="module")
def two_workers(sweep_file, tmp_path_factory):
    """The same sweep through the CLI with --workers 2 --json."""
    out = tmp_path_factory.mktemp("two")
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "sweep", str(sweep_file), "-o", str(out),
                           "--workers", "2", "--json"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), out


def test_one_and_two_workers_give_the_same_table(one_worker, two_workers):
    _, result, out1, calls = one_worker
    printed, out2 = two_workers
    assert result.cluster.workers == 1
    assert (out1 / "results.csv").read_bytes() == (out2 / "results.csv").read_bytes()
    assert printed["table"] == str(out2 / "results.csv") and len(printed["rows"]) == 8
    assert [r["point"] for r in printed["rows"]] == list(range(8))
    assert calls[-1] == (8, 8) and len(calls) == 8


def test_the_table_has_the_promised_columns(one_worker):
    sweep, result, out, _ = one_worker
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["point", "controller_period", "duration", "latency_fraction", "latency"]
    for col in ("converged", "settling_time_s", "final_error_m", "overshoot_m", "peak_qdot_rad_s", "stop_reason",
                "log", "predicted_stable", "predicted_spectral_radius", "predicted_settling_time_s"):
        assert col in header
    rows = results.read_table(out / "results.csv")
    assert rows[3]["latency"] == 0.025 and rows[3]["controller_period"] == 0.05
    assert all(r["log"] == "" for r in rows)
    for name in ("sweep.md", "settling_time.png", "final_error.png", "prediction.csv", "stability_limits.csv"):
        assert (out / name).stat().st_size > 0
    assert "| predicted stable, converged | 6 |" in (out / "sweep.md").read_text()


def margins(rows, sweep):
    for point, row in zip(sweep.points, rows):
        s = point.scenario
        limit = stability_limit(s.lam, point.values["latency_fraction"])
        yield s, row, s.controller_period / limit


def test_predicted_stable_runs_converge_and_unstable_ones_do_not(one_worker):
    sweep, result, _, _ = one_worker
    stable = unstable = 0
    for s, row, ratio in margins(result.rows, sweep):
        if ratio < 0.7:
            stable += 1
            assert row["predicted_stable"] and row["converged"], row
            assert row["stop_reason"] == "completed"
        elif ratio > 1.2:
            unstable += 1
            assert not row["predicted_stable"] and not row["converged"], row
            grew = row["final_error_m"] > row["initial_error_m"]
            assert grew or row["stop_reason"] != "completed", row
    assert stable == 6 and unstable == 2


def test_settling_time_follows_the_prediction(one_worker):
    sweep, result, _, _ = one_worker
    checked = 0
    for s, row, ratio in margins(result.rows, sweep):
        if ratio < 0.7:
            predicted, measured, T = row["predicted_settling_time_s"], row["settling_time_s"], s.controller_period
            assert predicted - T - 0.02 <= measured <= predicted + 0.02, (T, s.latency, predicted, measured)
            # the model's overshoot is at the sample instants, a lower bound of the continuous one
            predicted_overshoot, step = row["predicted_overshoot_m"], row["initial_error_m"]
            if predicted_overshoot <= 0.01 * step:          # none to speak of (the model's may be 1e-8 m)
                assert row["overshoot_m"] <= 0.01 * step, row
            else:
                assert 0.9 * predicted_overshoot <= row["overshoot_m"] <= 2 * predicted_overshoot + 3e-4, row
            checked += 1
    assert checked == 6


def test_logs_give_the_same_figures_and_a_failing_run_is_a_row(one_worker, tmp_path):
    sweep, result, _, _ = one_worker
    # the first two points again, each recorded: the figures from the logs equal the observer's
    few = replace(sweep, points=sweep.points[:2])
    logged = run_sweep(few, tmp_path, workers=1, logs=True, figures=False)
    for a, b in zip(logged.rows, result.rows[:2]):
        assert a["log"] == f"logs/point-{a['point']:04d}.mcap" and (tmp_path / a["log"]).stat().st_size > 0
        # the observer and the recorder take the same rows of the same exchanges: the same figures, to the bit
        for key in a:
            if key not in ("log", "wall_s", "real_time_factor"):
                assert a[key] == b[key] or (a[key] != a[key] and b[key] != b[key]), key
    # a point whose controller FMU does not exist: a row with the error, not a crash
    s = sweep.points[0].scenario.with_values(controller_fmu=str(tmp_path / "missing.fmu"))
    broken = [replace(sweep.points[0], scenario=s)]
    run = run_points(broken, workers=1)
    row = run.figures[0]
    assert row["stop_reason"].startswith("error: BadFMUError") and not row["converged"]
    assert math.isnan(row["settling_time_s"])


def test_bad_command_lines_are_one_line_and_status_2(sweep_file, tmp_path, capsys, monkeypatch):
    bad = tmp_path / "bad.toml"
    bad.write_text(f'base = "{sweep_file.parent / "base.toml"}"\n[grid]\ncontroller_period = [0.01, 0.005]\n'
                   "latency = [0.006]\n")
    cases = [
        ([str(bad)], "point 1 (controller_period=0.005, latency=0.006): latency 0.006 s must be"),
        ([str(tmp_path / "none.toml")], "does not exist"),
        ([str(sweep_file), "--workers", "0"], "must be at least 1"),
        ([str(sweep_file), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers applies to"),
    ]
    for argv, message in cases:
        assert status_of(["sweep", *argv]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
    monkeypatch.setattr("cosim.sweep.runner.PROBE_TIMEOUT_S", 1.0)
    assert status_of(["sweep", str(sweep_file), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "cannot connect to the Dask scheduler at tcp://127.0.0.1:9: " in err and len(err.strip().splitlines()) == 1


def status_of(argv) -> int:
    """cosim's exit status, whether main returns it or argparse exits."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_an_interrupted_sweep_writes_the_runs_it_finished(sweep_file, tmp_path):
    """Ctrl-C (a KeyboardInterrupt while the points run): the finished ones are in the table, the rest marked."""
    sweep = spec.load(sweep_file)

    def interrupt(done, total):
        raise KeyboardInterrupt
    result = run_sweep(sweep, tmp_path, workers=1, progress=interrupt)
    assert result.interrupted
    reasons = [r["stop_reason"] for r in result.rows]
    finished = [r for r in reasons if r != "interrupted: not run"]
    assert 1 <= len(finished) < len(reasons)
    assert all(r == "completed" or r.startswith("diverged") for r in finished)
    text = (tmp_path / results.TABLE_NAME).read_text()
    assert text.count("interrupted: not run") == len(reasons) - len(finished)
    assert "not run: the sweep was interrupted" in (tmp_path / "sweep.md").read_text()


def test_the_plant_trace_keeps_p_and_qdot_or_the_columns_it_is_given():
    """By default P and qdot at every physics step, the first instant included; with ``columns`` those outputs,
    the same rows for the same names."""
    from cosim import scenario, simulation
    from cosim.sweep.runner import PlantTrace
    s = scenario.load(Path(__file__).resolve().parents[2] / "scenarios" / "sim1_legs13.toml", ["duration=0.01"])
    default, chosen = PlantTrace(), PlantTrace(columns=("qdot[2]", "P[3]"))
    simulation.run(s, record=False, quiet=True, observers=[default, chosen])
    assert default.columns == PlantTrace.COLUMNS and default.P.shape == (21, 3) and default.qdot.shape == (21, 4)
    assert default.t == pytest.approx(np.arange(21) * 5e-4)
    np.testing.assert_array_equal(chosen.t_ns, default.t_ns)
    np.testing.assert_array_equal(chosen.rows, np.column_stack([default.qdot[:, 1], default.P[:, 2]]))

"""`cosim analyze` on synthetic logs whose answers are known."""
import json

import numpy as np
import pytest

from cosim.analysis import analyze_run, load_run
from cosim.analysis.report import report_markdown
from cosim.analysis.synthetic import CONTROLLER_PORTS, MEASUREMENT_PORTS, PLANT_PORTS, write_synthetic_log
from cosim.cli import main
from cosim.errors import LogError
from cosim.kinematics import ALL_LEG_SETS, reachable
from tests.analysis.conftest import GOAL, START, other_mode
from tests.conftest import sample_workspace


@pytest.mark.parametrize("name, desired", [("legs13_goal", True), ("legs12_goal", True), ("legs12_other", False)])
def test_final_position_and_assembly_mode_are_recovered(logs, name, desired):
    run = logs[name]
    r = analyze_run(load_run(run.path))
    assert not r.truncated and r.stop_reason == "completed"
    np.testing.assert_allclose(r.final_position, run.final, atol=1e-6)
    np.testing.assert_allclose(r.goal, GOAL)
    assert r.in_desired_mode is desired
    assert len(r.modes) == 2          # both pairs have two solutions at this goal
    np.testing.assert_allclose(r.modes[r.desired_mode_index].position, GOAL, atol=1e-9)
    np.testing.assert_allclose(r.modes[r.final_mode_index].position, run.final, atol=1e-6)
    assert r.final_mode_distance_m < 1e-6
    assert r.converged is desired
    if desired:
        assert r.time_to_converge_s - run.crossing_s == pytest.approx(0.00025, abs=0.00025 + 1e-12)
    else:
        assert r.time_to_converge_s is None
        assert r.final_error_m == pytest.approx(np.linalg.norm(other_mode(GOAL, (1, 2)) - GOAL), abs=1e-6)


def test_the_other_mode_run_has_zero_observed_errors_but_not_the_others(logs):
    r = analyze_run(load_run(logs["legs12_other"].path))
    final = r.series["leg_errors"][-1]
    assert np.all(final[:2] < 1e-5) and np.all(final[2:] > 1e-3)       # the paper's fig. 5, legs {1,2}


def _random_cases(n, seed):
    rng = np.random.default_rng(seed)
    for goal in sample_workspace(4 * n, seed=seed, margin=0.1):
        line = np.asarray(START) + np.linspace(0, 1, 200)[:, None] * (goal - np.asarray(START))
        if np.linalg.norm(goal - START) > 0.05 and reachable(line).all():
            yield goal, ALL_LEG_SETS[rng.integers(len(ALL_LEG_SETS))], rng.uniform(0.05, 0.2)
            n -= 1
            if n == 0:
                return


@pytest.mark.parametrize("case", range(4))
def test_random_runs_converge_where_they_were_sent(tmp_path, case):
    goal, legs, tau = list(_random_cases(4, seed=11))[case]
    run = write_synthetic_log(tmp_path / "run.mcap", start=START, goal=goal, legs=legs, duration_s=1.5, tau_s=tau,
                              tolerance=1e-3)
    r = analyze_run(load_run(run.path))
    assert r.legs == legs
    np.testing.assert_allclose(r.final_position, goal, atol=np.linalg.norm(goal - START) * np.exp(-1.5 / tau) + 1e-12)
    assert r.in_desired_mode is True
    assert 0.0 <= r.time_to_converge_s - run.crossing_s <= run.plant_step_s + 1e-12
    assert r.singularities.sigma_min.value > 0 and np.isfinite(r.accuracy_m)


def _cut(path, tmp_path, fraction=0.6):
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    return cut


def test_a_truncated_log_still_gives_a_report_marked_truncated(logs, tmp_path, capsys):
    cut = _cut(logs["legs13_goal"].path, tmp_path)
    r = analyze_run(load_run(cut))
    assert r.truncated and r.problems and r.stop_reason is None
    assert 0 < r.final_time_s < 2.0
    assert "Truncated log" in report_markdown(r)
    assert main(["analyze", str(cut), "--json", "--no-figures", "-o", str(tmp_path / "out")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["truncated"] is True and out["stop_reason"] is None
    assert "Truncated log" in (tmp_path / "out" / "report.md").read_text()


def test_analyze_of_a_damaged_log_suggests_its_recovery(logs, tmp_path, capsys):
    cut = _cut(logs["legs13_goal"].path, tmp_path, fraction=0.7)
    assert main(["analyze", str(cut), "--no-figures", "-o", str(tmp_path / "a")]) == 0
    command = f"cosim log recover {cut} -o {tmp_path / 'cut.recovered.mcap'}"
    assert command in capsys.readouterr().out and command in (tmp_path / "a" / "report.md").read_text()
    assert main(["log", "recover", str(cut)]) == 0
    capsys.readouterr()
    # the recovered file is whole: still a run cut short, but nothing to recover
    assert main(["analyze", str(tmp_path / "cut.recovered.mcap"), "--no-figures", "-o", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "TRUNCATED LOG" in out and "cosim log recover" not in out


def test_a_foreign_mcap_file_is_a_one_line_error_with_status_2(tmp_path, capsys):
    from mcap.writer import Writer
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel("/imu", "json", w.register_schema("x", "jsonschema", b"{}"))
        w.add_message(cid, 0, b"{}", 0)
        w.finish()
    with pytest.raises(LogError, match="not a quattro-cosim log"):
        load_run(other)
    assert main(["analyze", str(other)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a quattro-cosim log" in err
    assert main(["analyze", str(tmp_path / "missing.mcap")]) == 2


def test_a_log_without_a_scenario_is_a_clear_error(tmp_path):
    from cosim.master import Execution, System
    from cosim.master.sources import constant_source
    from cosim.recording.recorder import Recorder
    path = tmp_path / "bare.mcap"
    plant = constant_source("plant", PLANT_PORTS, np.zeros(len(PLANT_PORTS)), 500_000)
    Execution(System([plant]), [Recorder(path, metadata={"scenario": {"goal": [0, 0, -0.8]}})]).run(2_000_000)
    with pytest.raises(LogError, match="no scenario metadata with legs"):
        load_run(path)


def test_a_fault_is_reported_with_its_error_event(tmp_path):
    run = write_synthetic_log(tmp_path / "fault.mcap", legs=(1, 3), duration_s=1.0, fail_at_s=0.4)
    r = analyze_run(load_run(run.path))
    assert r.stop_reason.startswith("fault") and not r.truncated
    assert r.final_time_s == pytest.approx(0.4)
    assert [e[1] for e in r.error_events] == ["error"] and "synthetic plant failure" in r.error_events[0][2]


def test_a_line_reference_gives_the_tracking_error_too(tmp_path):
    run = write_synthetic_log(tmp_path / "line.mcap", legs=(1, 3), duration_s=1.0, trajectory="line")
    r = analyze_run(load_run(run.path))
    s = r.series
    assert s["tracking_error"][0] == pytest.approx(0.0, abs=1e-12)     # the reference starts at the start
    assert not np.allclose(s["tracking_error"], s["position_error"])
    np.testing.assert_allclose(r.final_reference, GOAL)


def test_accuracy_phi_comes_from_the_scenario_noise(tmp_path):
    run = write_synthetic_log(tmp_path / "noisy.mcap", legs=(1, 3), duration_s=0.5, noise_angle_deg=0.1)
    r = analyze_run(load_run(run.path))
    assert r.phi_rad == pytest.approx(np.radians(0.1)) and "noise.angle_deg" in r.phi_source
    quiet = analyze_run(load_run(run.path), phi_deg=0.01)
    assert r.accuracy_m == pytest.approx(quiet.accuracy_m * np.sin(np.radians(0.1)) / np.sin(np.radians(0.01)))


def test_cli_writes_figures_data_and_reports(logs, tmp_path, capsys):
    out = tmp_path / "analysis"
    assert main(["analyze", str(logs["legs12_other"].path), "-o", str(out), "--json", "--pdf"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("final_position", "goal", "legs", "final_error_m", "assembly_modes", "final_mode_index",
                "in_desired_mode", "min_sigma", "truncated", "time_to_converge_s", "converged", "stop_reason",
                "singularities", "accuracy_m", "error_events"):
        assert key in summary
    assert summary["in_desired_mode"] is False and summary["legs"] == [1, 2]
    assert all(len(p) == 3 for p in summary["assembly_modes"])
    for stem in ("leg_errors", "trajectory", "position_error", "actuators"):
        assert (out / f"{stem}.png").stat().st_size > 10_000 and (out / f"{stem}.pdf").exists()
    csv = np.genfromtxt(out / "leg_errors.csv", delimiter=",", names=True, skip_header=1)
    assert csv.dtype.names == ("t_s", "e_norm_1", "e_norm_2", "e_norm_3", "e_norm_4")
    assert csv["t_s"][-1] == pytest.approx(2.0)
    report = json.loads((out / "report.json").read_text())
    assert report["final_mode_index"] == summary["final_mode_index"]
    md = (out / "report.md").read_text()
    assert "**not** the desired one" in md and "![" in md


def test_cli_default_output_is_next_to_the_log(logs, capsys):
    path = logs["legs13_goal"].path
    assert main(["analyze", str(path), "--no-figures"]) == 0
    text = capsys.readouterr().out
    assert "ended in the desired assembly mode: yes" in text
    assert (path.parent / "legs13_goal_analysis" / "report.md").exists()


def test_synthetic_ports_are_those_of_the_real_participants():
    from cosim.models.controller import SPEC as controller
    from cosim.models.directions import SPEC as directions

    def outputs(spec, skip=""):
        return [(v.name, v.unit or "") for v in spec.variables(2)
                if v.causality == "output" and not (skip and v.name.startswith(skip))]
    assert outputs(controller) == [(p.name, p.unit) for p in CONTROLLER_PORTS]
    assert outputs(directions) == [(p.name, p.unit) for p in MEASUREMENT_PORTS]
    pytest.importorskip("mujoco")
    from cosim.models.plant import SPEC as plant
    # a log's /plant channel: every output but the body poses, which go to /tf
    assert outputs(plant, skip="body_pose[") == [(p.name, p.unit) for p in PLANT_PORTS]


def test_a_line_run_cut_before_its_reference_ends_still_judges_against_the_goal(tmp_path):
    run = write_synthetic_log(tmp_path / "line.mcap", legs=(1, 2), duration_s=2.0, trajectory="line",
                              flush_every_s=0.1)
    r = analyze_run(load_run(_cut(run.path, tmp_path, 0.3)))
    assert r.truncated and r.final_time_s < 1.0          # the line takes duration / 2 = 1 s
    np.testing.assert_allclose(r.final_reference, GOAL)
    np.testing.assert_allclose(r.modes[r.desired_mode_index].position, GOAL, atol=1e-9)


def test_analyze_log_makes_its_directory_once_and_none_for_a_missing_log(logs, tmp_path):
    """The directory is checked and made before the log is analysed, for a log that is there; a missing
    log is a LogError and no directory is made."""
    from cosim.analysis.report import analyze_log
    with pytest.raises(LogError, match="does not exist"):
        analyze_log(tmp_path / "none.mcap", tmp_path / "out_missing")
    assert not (tmp_path / "out_missing").exists()
    _, out, written = analyze_log(logs["legs13_goal"].path, tmp_path / "a" / "b", figures=False)
    assert out == tmp_path / "a" / "b" and sorted(f.name for f in written) == ["report.json", "report.md"]
    assert all(f.exists() for f in written)

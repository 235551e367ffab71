"""Simulation 2 with a camera (cosim.analysis.camera_runs): the runs against their first-order predictions."""
import math

import pytest

from cosim.analysis import camera_runs as cr


def _run(row, duration_s):
    rows = [row]
    orig = cr.plan
    try:
        cr.plan = lambda quick=False: rows
        return cr.camera_runs(duration_s=duration_s)[0]
    finally:
        cr.plan = orig


def test_a_calibration_error_leaves_the_offset_the_first_order_predicts():
    """The loop zeroes the measured errors, so a calibration error moves the platform by G du: within 2 %."""
    r = _run(cr.RunRow("calibration", "{1,3}", 0.5, 1.5, 100.0, 0.0, "0.5 mrad, 1 mm, 0.1 %, 0.5 px"), 6.0)
    assert r.converged
    assert r.predicted_bias_m > 10 * math.sqrt(r.predicted_rms_error_m ** 2 - r.predicted_bias_m ** 2)
    assert r.rms_error_m == pytest.approx(r.predicted_rms_error_m, rel=0.02)


def test_edge_noise_leaves_the_rms_error_the_sampled_loop_predicts():
    r = _run(cr.RunRow("noise", "{1,2,3,4}", 1.0, 1.5, 100.0, 0.0, "none"), 10.0)
    assert r.converged and r.stop_reason == "completed"
    assert r.rms_error_m == pytest.approx(r.predicted_rms_error_m, rel=0.3)          # 7 s: about 12 % (1 sigma)
    assert r.direction_rms_rad == pytest.approx(r.predicted_direction_rms_rad, rel=0.1)
    assert r.eq21_cone_m > 5 * r.rms_error_m                                          # the static bound is far above


def test_the_report_and_its_figure(tmp_path):
    rows = [cr.RunRow("noise", "{1,3}", s, 1.5, 100.0, 0.0, "none", converged=True, rms_error_m=1e-5 * s,
                      predicted_rms_error_m=1.1e-5 * s, eq21_cone_m=1e-4 * s) for s in (0.5, 1.0)]
    files = cr.write(rows, tmp_path)
    assert {f.name for f in files} == {"camera_runs.csv", "camera_runs.md", "camera_runs.png"}
    assert "| noise | {1,3} | 0.5 |" in (tmp_path / "camera_runs.md").read_text()

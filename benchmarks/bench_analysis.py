"""Offline analyses: `cosim analyze` of a 60 s log (target < 5 s), an accuracy map of 201 x 201 (target < 2 s).

The log is synthesised through the real master and recorder at the real rates
(plant 2 kHz, measurement, reference and controller 1 kHz; 300 000 messages,
about 15 MB), once, before timing. The analysis is timed whole (read, analyse,
four figures with their CSV, report.md and report.json) and in parts, so that
the share of the log reader is visible. The accuracy map is
:func:`cosim.analysis.accuracy_map` (reachable square, masking) for legs
{1,2} at z = -0.85 m; bench_kinematics times the bare eq. 21 on a fixed grid
under ``accuracy_map_201_s``.
"""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

from benchmarks._timing import repeat, summary


def run(quick: bool = False) -> dict:
    from cosim.analysis import accuracy_map, analyze_log, analyze_run, run_data
    from cosim.analysis import figures
    from cosim.analysis.synthetic import write_synthetic_log
    from cosim.recording.reader import read_log

    reps = 2 if quick else 3
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run60.mcap"
        write_synthetic_log(path, legs=(1, 3), duration_s=60.0, tau_s=0.3)
        out["analyze_60s_log_mb"] = path.stat().st_size / 1e6
        # the first call imports matplotlib (as every `cosim analyze` process does); the median is of warm calls
        out["analyze_60s_log_cold_s"] = repeat(lambda: analyze_log(path, Path(tmp) / "a"), 1)[0]
        med, spread = summary(repeat(lambda: analyze_log(path, Path(tmp) / "a"), reps))
        out["analyze_60s_log_s"], out["analyze_60s_log_s_spread"] = med, spread

        logs = []
        med, spread = summary(repeat(lambda: logs.append(read_log(path)), reps))
        out["analyze_60s_read_log_s"], out["analyze_60s_read_log_s_spread"] = med, spread
        data = run_data(logs[-1])
        med, spread = summary(repeat(lambda: analyze_run(data), reps))
        out["analyze_60s_compute_s"], out["analyze_60s_compute_s_spread"] = med, spread
        report = analyze_run(data)
        med, spread = summary(repeat(lambda: figures.run_figures(report, data, Path(tmp) / "a"), reps))
        out["analyze_60s_figures_s"], out["analyze_60s_figures_s_spread"] = med, spread

    phi = math.radians(0.01)
    med, spread = summary(repeat(lambda: accuracy_map((1, 2), -0.85, phi, grid=201), reps + 1))
    out["analysis_accuracy_map_201_s"], out["analysis_accuracy_map_201_s_spread"] = med, spread
    return out


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key:40s} {value:.4g}")

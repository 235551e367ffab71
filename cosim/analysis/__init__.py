"""Offline analyses of runs and of leg sets: pure functions over arrays read from MCAP logs.

* :mod:`~cosim.analysis.rundata`: a log's signals as arrays (:func:`load_run`);
* :mod:`~cosim.analysis.metrics`: time to converge, leg errors, singularity measures along a run;
* :mod:`~cosim.analysis.report`: the report on one run (:func:`analyze_run`, :func:`analyze_log`);
* :mod:`~cosim.analysis.maps`: accuracy maps of eq. 21 over a plane (paper, fig. 4);
* :mod:`~cosim.analysis.selection`: the leg-selection procedure of section IV-B;
* :mod:`~cosim.analysis.confirm`: its step 4, a check in co-simulation (the only part that runs MuJoCo/FMI);
* :mod:`~cosim.analysis.figures`: matplotlib figures (Agg), imported only when drawing;
* :mod:`~cosim.analysis.synthetic`: synthetic logs through the real recorder, for tests and benchmarks.

Usage from a script::

    from cosim.analysis import analyze_log, accuracy_map, select_legs
    report, outdir, files = analyze_log("logs/sim1_legs12.mcap")
    print(report.in_desired_mode, report.final_error_m)
"""
from cosim.analysis.maps import AccuracyMap, accuracy_map, reach_extent
from cosim.analysis.metrics import leg_errors, singularity_track, stacked_sigma_min, time_to_converge
from cosim.analysis.report import RunReport, accuracy_phi, analyze_log, analyze_run, hidden_modes, report_markdown
from cosim.analysis.rundata import RunData, hold, load_run, run_data
from cosim.analysis.selection import (Selection, SimulationCheck, assess_leg_set, ideal_closed_loop, select_legs,
                                      selection_summary, straight_path_check)

__all__ = [name for name in dir() if not name.startswith("_")]

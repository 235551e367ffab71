"""Sweeps on Dask: the same 16 runs on 1 and on 2 worker processes.

The sweep: the paper's Simulation 2 with legs {1,3} and white noise of 0.01
degree, 16 noise seeds, 5 s simulated each (about 1.7 s of wall time a run
on this 2-core machine, so that Dask's overhead per task, a few ms, is
small; ``--quick``: 2 s), no logs. Each cluster is started
and warmed up (every worker imports cosim, MuJoCo and FMPy) before the clock
starts; that start-up is reported apart. The wall time runs from the first
submission to the last result, so it includes Dask's scheduling and the
transfer of scenarios and results (small), not the cluster's start.

Figures: ``sweep_wall_1_worker_s``, ``sweep_wall_2_workers_s``,
``sweep_speedup_2_workers`` (target >= 1.7 on 2 cores), the start-ups, and the
mean wall time of one run on one worker.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

from cosim.sweep import spec
from cosim.sweep.runner import cluster, run_points

_BASE = Path(__file__).resolve().parents[1] / "scenarios" / "sim2_legs13.toml"
RUNS = 16


def sweep(duration_s: float):
    data = {"grid": {"noise.seed": list(range(RUNS))}, "set": {"duration": duration_s}}
    from cosim.scenario import load
    return spec.from_mapping(data, base=load(_BASE), name="bench")


def _timed(sw, workers: int) -> tuple[float, float, list[dict]]:
    """(start-up s, wall s, figures) of the sweep on a fresh LocalCluster of ``workers`` processes."""
    with cluster(workers=workers) as (client, info):
        t0 = time.perf_counter()
        run = run_points(sw.points, client=client)
        wall = time.perf_counter() - t0
    return info.startup_s, wall, run.figures


def run(quick: bool = False) -> dict:
    from cosim.models import ensure_fmu
    ensure_fmu("quattro_vs", 2, quiet=True)
    sw = sweep(2.0 if quick else 5.0)
    start1, wall1, figs1 = _timed(sw, 1)
    start2, wall2, figs2 = _timed(sw, 2)
    same = all(a["final_error_m"] == b["final_error_m"] for a, b in zip(figs1, figs2))
    return {
        "sweep_runs": RUNS,
        "sweep_run_sim_s": sw.points[0].scenario.duration,
        "sweep_run_mean_wall_s": sum(f["wall_s"] for f in figs1) / RUNS,
        "sweep_wall_1_worker_s": wall1,
        "sweep_wall_2_workers_s": wall2,
        "sweep_speedup_2_workers": wall1 / wall2,
        "sweep_startup_1_worker_s": start1,
        "sweep_startup_2_workers_s": start2,
        "sweep_same_results_1_2_workers": same,
        "sweep_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
    }


if __name__ == "__main__":
    import json
    import sys
    print(json.dumps(run(quick="--quick" in sys.argv), indent=1))

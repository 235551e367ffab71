"""The co-simulation against the bare plant in C, the recording, and memory.

Measured side by side in one process (interleaved repetitions, so drift of a
shared machine hits all alike), per simulated second:

* bare C: the plant FMU's own model stepped by ``mj_step`` in a C loop with its
  drives at a constant consistent command, from the FMU's start state
  (benchmarks/bare_plant/bare_plant.c, benchmarks._bare_c), the physical limit
  every ratio is taken against;
* bare: the same model's ``mj_step`` called from Python (the ratios against it
  are kept as ``..._ratio_python_bare_<step>``);
* cosim without recording: master + plant FMU + measurement FMU + reference +
  controller FMU (the paper's Simulation 1, legs {1,3});
* cosim with full recording: the same, every signal to MCAP plus the scene;
* at 0.5 ms also the full recording on the Python engine (``engine="python"``);

at plant timestep 0.5 ms and 1 ms, controller period 1 ms, on the engine the
run chooses (``cosim_<run>_engine_<step>`` says which). Building the system
(the FMU instances, the reference table) is done before each timed run and
reported apart as ``cosim_setup_s``. The ratios (``cosim_<run>_ratio_<step>``)
are per simulated second, against the C loop of the same repetition: the
run's stepping, without its start and stop (initialising the FMUs, opening the
log and forking its writer, closing it: ``cosim_<run>_start_stop_s_<step>``, a
fixed cost per run); the ratio of the whole run is beside them
(``..._ratio_whole_run_<step>``). Memory: peak RSS of a 10 s and a 120 s
recorded run, each in a fresh process.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import time
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks import _bare_c
from benchmarks._timing import interleaved, median_ratio, summary
from benchmarks.bench_plant import bare_plant
from cosim import scenario, simulation

_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "sim1_legs13.toml"


def _cosim(s, record: bool, path: Path, stats: dict, name: str, engine: str = "auto"):
    """Build outside the timing (setup is reported apart), time the run.

    Besides the whole run (timed by the caller), keeps in ``stats[name]`` the
    stepping alone: the run's wall time less its start (initialising the FMU,
    opening the log, forking its writer) and stop (closing the log), which are
    per run, not per simulated second; those go to ``stats[name + "_fixed"]``.
    """
    from cosim.master import Execution
    pending = {}

    def prepare():
        t0 = time.perf_counter()
        system, observers, manipulators, _ = simulation.build(s, record=record, output=path, quiet=True)
        stats.setdefault("setup_s", []).append(time.perf_counter() - t0)
        pending["run"] = Execution(system, observers, manipulators, engine=engine)

    def fn():
        execution = pending.pop("run")
        r = execution.run(s.duration_ns)
        stats.setdefault(name, []).append(r.wall_s - r.start_s - r.stop_s)
        stats.setdefault(name + "_fixed", []).append(r.start_s + r.stop_s)
        stats["engine_" + name] = execution.engine + (f" ({execution.engine_note})" if execution.engine_note else "")
        if record:
            stats["bytes_" + name] = path.stat().st_size
    fn.prepare = prepare
    return fn


def _rss_child(duration_s: float, out: Path) -> float:
    """Peak RSS (MB) of a fresh process running a recorded run of duration_s."""
    code = (
        "import resource, sys\n"
        "from cosim import scenario, simulation\n"
        f"s = scenario.load({str(_SCENARIO)!r}, ['duration={duration_s}'])\n"
        f"simulation.run(s, record=True, output={str(out)!r}, quiet=True)\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(result.stdout.strip().splitlines()[-1])


def run(quick: bool = False) -> dict:
    from cosim.models import ensure_fmu
    for model in ("quattro_mujoco", "leg_directions", "quattro_vs"):      # built before any timing
        ensure_fmu(model, 2, quiet=True)
    reps = 3 if quick else 7
    sim_s = 1.0 if quick else 2.0
    out: dict = {}
    tmp = Path(tempfile.mkdtemp(prefix="bench_cosim_"))
    for timestep in (0.0005, 0.001):
        tag = f"{timestep * 1e3:g}ms"
        s = scenario.load(_SCENARIO, [f"duration={sim_s}", f"plant_timestep={timestep}"])
        stats: dict = {}
        c_times: list = []
        nstep = int(round(sim_s / timestep))
        plant, ctrl = bare_plant(tmp / f"model_{tag}", {"timestep": timestep})
        runs = {}
        try:
            runs["bare_c"] = _bare_c.runner(plant, nstep, ctrl, c_times)
        except _bare_c.BareCUnavailable as exc:
            out["cosim_bare_c_note"] = f"{exc}: ratios against the Python loop"
        runs.update({
            "bare": _bare_c.python_runner(plant, nstep, ctrl)[0],
            "norecord": _cosim(s, False, tmp / "n.mcap", stats, "norecord"),
            "full": _cosim(s, True, tmp / f"full_{tag}.mcap", stats, "full"),
        })
        if timestep == 0.0005:    # the same on the Python loop, to show what the compiled engine buys
            runs["full_python"] = _cosim(s, True, tmp / "p.mcap", stats, "full_python", engine="python")
        times = interleaved(runs, reps)
        # the C program times its own loop (its process start and model loading are not the plant's)
        limit = c_times if c_times else times["bare"]
        if c_times:
            out[f"cosim_bare_c_s_per_sim_s_{tag}"], out[f"cosim_bare_c_s_per_sim_s_{tag}_spread"] = \
                summary(c_times, 1 / sim_s)
            out[f"cosim_bare_python_over_c_{tag}"] = median_ratio(times["bare"], c_times)
        out[f"cosim_setup_s_{tag}"] = float(np.median(stats["setup_s"]))
        bare, bare_spread = summary(times["bare"], 1 / sim_s)
        norec, _ = summary(stats["norecord"], 1 / sim_s)
        full, full_spread = summary(stats["full"], 1 / sim_s)
        # mj_step from Python, timed beside the co-simulation
        out[f"cosim_bare_s_per_sim_s_{tag}"] = bare
        out[f"cosim_bare_s_per_sim_s_{tag}_spread"] = bare_spread
        out[f"cosim_norecord_s_per_sim_s_{tag}"] = norec
        out[f"cosim_full_s_per_sim_s_{tag}"] = full
        out[f"cosim_full_s_per_sim_s_{tag}_spread"] = full_spread
        # per simulated second: the stepping of a run against the C loop of the same repetition;
        # the whole run (start and stop included) beside it, and the stepping against the Python loop
        for name in [n for n in runs if n not in ("bare", "bare_c")]:
            out[f"cosim_{name}_ratio_{tag}"] = median_ratio(stats[name], limit)
            out[f"cosim_{name}_ratio_whole_run_{tag}"] = median_ratio(times[name], limit)
            out[f"cosim_{name}_ratio_python_bare_{tag}"] = median_ratio(stats[name], times["bare"])
            out[f"cosim_{name}_start_stop_s_{tag}"] = float(np.median(stats[name + "_fixed"]))
            out[f"cosim_{name}_engine_{tag}"] = stats["engine_" + name]
        out[f"real_time_factor_full_{tag}"] = 1.0 / full
        out[f"real_time_factor_full_whole_run_{tag}"] = 1.0 / summary(times["full"], 1 / sim_s)[0]
        out[f"record_bytes_per_sim_s_{tag}"] = stats["bytes_full"] / sim_s
        log = _messages(tmp / f"full_{tag}.mcap")
        out[f"record_messages_per_sim_s_{tag}"] = log / sim_s
        out[f"record_messages_per_wall_s_{tag}"] = log / (full * sim_s)
    out["bare_plant_s_per_sim_s"] = out["cosim_bare_s_per_sim_s_0.5ms"]
    for key in ("cosim_norecord_ratio", "cosim_full_ratio", "cosim_full_ratio_python_bare", "real_time_factor_full",
                "record_bytes_per_sim_s"):
        out[key] = out[f"{key}_0.5ms"]
    out["peak_rss_10s_mb"] = _rss_child(10.0, tmp / "rss10.mcap")
    out["peak_rss_120s_mb"] = _rss_child(30.0 if quick else 120.0, tmp / "rss120.mcap")
    if quick:
        out["peak_rss_120s_mb_note"] = "quick mode: a 30 s run stands in for the 120 s one"
    shutil.rmtree(tmp, ignore_errors=True)
    return out


def _messages(path: Path) -> int:
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        return make_reader(f).get_summary().statistics.message_count


if __name__ == "__main__":
    print(json.dumps(run(quick="--quick" in sys.argv), indent=1))

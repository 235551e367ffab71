"""What watching a run live costs: ``--live`` without a client and with one, against the same run without it.

Measured side by side in one process (interleaved repetitions, so that drift of a
shared machine hits all alike), per simulated second, on the paper's Simulation 1
(legs {1,3}, plant timestep 0.5 ms, controller period 1 ms, every signal recorded),
unpaced (as fast as it can):

* ``plain``: the recorded run (bench_cosim's "full");
* ``live``: the same with the live server (``LiveSession``, port 0) and no client;
* ``live_client``: the same with a Foxglove WebSocket client connected before the run
  steps and subscribed to every channel (``benchmarks._live_client``, another process).

On a loaded machine wall times are noisy; the CPU seconds of the simulating process
(``..._cpu_ratio``, the whole run) and of the log writer, where the live server runs
(``..._writer_cpu_ratio``, its whole life: fork, server start, close), say where a
cost lands, whatever the load.

``live_ratio`` and ``live_client_ratio`` are medians over repetitions of the run's
stepping (wall time less its start and stop: forking the writer, starting the server,
the client connecting, closing the log) against the plain run of the same repetition;
``..._ratio_best`` is the fastest stepping of each over the fastest plain one (robust to
load spikes from other programs); the whole runs' ratios are beside them (with a client,
its start includes starting the client process and its stop the server's 0.25 s linger). Also: messages per simulated second in the
log and to the client, and the client's share per topic (the thinning).
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._timing import interleaved, median_ratio
from cosim import scenario, simulation

_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "sim1_legs13.toml"


def _has_websockets() -> bool:
    try:
        import websockets.sync.client  # noqa: F401
    except ImportError:
        return False
    return True


def _run(s, path: Path, stats: dict, name: str, live: bool, client: bool):
    from cosim.live.session import LiveSession
    from cosim.master import Execution
    pending = {}

    def prepare():
        session = None
        if live:
            session = LiveSession(port=0)
            if client:
                def connect(url):
                    proc = subprocess.Popen([sys.executable, "-m", "benchmarks._live_client", url],
                                            stdout=subprocess.PIPE, text=True)
                    assert proc.stdout.readline().strip() == "subscribed"
                    time.sleep(0.2)               # every subscription settled before the run steps
                    pending["client"] = proc
                session.on_ready = connect
        system, observers, manipulators, _ = simulation.build(s, output=path, quiet=True, live=session)
        pending["run"] = Execution(system, observers, manipulators, inputs=session.inputs if session else ())

    def fn():
        execution = pending.pop("run")
        cpu0, writer0 = time.process_time(), _children_cpu()
        r = execution.run(s.duration_ns)
        # CPU seconds of the whole run, here and in the log writer (a child, reaped when the log closes)
        stats.setdefault(name + "_cpu", []).append(time.process_time() - cpu0)
        stats.setdefault(name + "_writer_cpu", []).append(_children_cpu() - writer0)
        stats.setdefault(name, []).append(r.wall_s - r.start_s - r.stop_s)
        stats["engine_" + name] = r.engine
        proc = pending.pop("client", None)
        if proc is not None:
            report = json.loads(proc.stdout.read().strip().splitlines()[-1])
            stats["client_counts"] = report["counts"]
            stats.setdefault("client_cpu", []).append(report["cpu_s"])
            proc.wait(timeout=30)
    fn.prepare = prepare
    return fn


def _children_cpu() -> float:
    import resource
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(quick: bool = False) -> dict:
    from cosim.models import ensure_fmu
    for model in ("quattro_mujoco", "leg_directions", "quattro_vs"):
        ensure_fmu(model, 2, quiet=True)
    reps = 3 if quick else 15
    sim_s = 1.0 if quick else 4.0
    tmp = Path(tempfile.mkdtemp(prefix="bench_live_"))
    s = scenario.load(_SCENARIO, [f"duration={sim_s}"])
    stats: dict = {}
    runs = {"plain": _run(s, tmp / "plain.mcap", stats, "plain", live=False, client=False),
            "live": _run(s, tmp / "live.mcap", stats, "live", live=True, client=False)}
    client = _has_websockets()
    if client:
        runs["live_client"] = _run(s, tmp / "client.mcap", stats, "live_client", live=True, client=True)
    whole = interleaved(runs, reps)
    out: dict = {"live_plain_s_per_sim_s": float(np.median(stats["plain"])) / sim_s}
    for name in [n for n in runs if n != "plain"]:
        out[f"{name}_ratio"] = median_ratio(stats[name], stats["plain"])
        # the fastest of each against the fastest plain run: what is left when the load of others is not
        out[f"{name}_ratio_best"] = float(min(stats[name]) / min(stats["plain"]))
        out[f"{name}_ratio_whole_run"] = median_ratio(whole[name], whole["plain"])
        out[f"{name}_s_per_sim_s"] = float(np.median(stats[name])) / sim_s
        out[f"{name}_engine"] = stats["engine_" + name]
        for what in ("cpu", "writer_cpu"):
            out[f"{name}_{what}_ratio"] = median_ratio(stats[f"{name}_{what}"], stats[f"plain_{what}"])
    from mcap.reader import make_reader
    with open(tmp / "live.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    per_topic = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    out["live_log_messages_per_sim_s"] = sum(per_topic.values()) / sim_s
    if client:
        counts = stats["client_counts"]
        out["live_client_messages_per_sim_s"] = sum(counts.values()) / sim_s
        out["live_client_process_cpu_s_per_sim_s"] = float(np.median(stats["client_cpu"])) / sim_s
        for topic in ("/plant", "/controller", "/tf"):
            out[f"live_client_share{topic.replace('/', '_')}"] = counts.get(topic, 0) / per_topic[topic]
    else:
        out["live_client_note"] = "websockets is not installed (pip install -e '.[test]'): no client measured"
    for f in tmp.iterdir():
        f.unlink()
    tmp.rmdir()
    return out


if __name__ == "__main__":
    print(json.dumps(run(quick="--quick" in sys.argv), indent=1))

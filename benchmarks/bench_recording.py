"""The log writer alone, per message and per simulated second, for each chunk compression.

Simulation 1's own messages (one recorded run, read back), handed to the sink
(cosim.recording.sink.McapSink) in the recorder's batches of 50 ms of simulated
time, in the calling process: the work the writer's child process does in a run.
Keys per compression (lz4, zstd, none): ``recording_writer_us_per_msg_<c>``,
``recording_writer_s_per_sim_s_<c>``, ``recording_mb_per_sim_s_<c>``, and the
messages per simulated second. Against ``bench_cosim``'s C-loop plant
(about 0.05 s per simulated second here) the writer's share shows whether it can
keep up with the simulation on another core.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._timing import summary
from cosim import scenario, simulation
from cosim.recording.sink import McapSink

_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "sim1_legs13.toml"
_BATCH_NS = 50_000_000


def _messages(path: Path) -> dict:
    from mcap.reader import make_reader
    out = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if schema is not None and schema.encoding == "ros2msg":
                out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out


def _batches(messages: dict, index: dict, duration_ns: int) -> list:
    batches = []
    for lo in range(0, duration_ns + 1, _BATCH_NS):
        streams = []
        for topic, items in messages.items():
            chosen = [(t, d) for t, d in items if lo <= t < lo + _BATCH_NS]
            if chosen:
                streams.append((index[topic], np.array([t for t, _ in chosen], dtype=np.int64),
                                b"".join(d for _, d in chosen), len(chosen[0][1])))
        batches.append(streams)
    return batches


def run(quick: bool = False) -> dict:
    duration_s = 1.0 if quick else 4.0
    reps = 2 if quick else 5
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "sim1.mcap"
        simulation.run(scenario.load(_SCENARIO, [f"duration={duration_s}"]), output=log, quiet=True)
        messages = _messages(log)
        n = sum(len(v) for v in messages.values())
        out["recording_signal_messages_per_sim_s"] = n / duration_s
        for compression in ("lz4", "zstd", "none"):
            times, size = [], 0
            for _ in range(reps):
                target = Path(tmp) / f"out_{compression}.mcap"
                sink = McapSink(str(target), 1 << 20, compression)
                index = {topic: sink.channel(topic, "bench" + topic.replace("/", "_"), "ros2msg", b"float64 x",
                                             "cdr", {}) for topic in messages}
                batches = _batches(messages, index, int(duration_s * 1e9))
                t0 = time.perf_counter()
                for streams in batches:
                    sink.batch(streams, [], [])
                sink.close()
                times.append(time.perf_counter() - t0)
                size = target.stat().st_size
            median, spread = summary(times)
            out[f"recording_writer_us_per_msg_{compression}"] = median / n * 1e6
            out[f"recording_writer_s_per_sim_s_{compression}"] = median / duration_s
            out[f"recording_writer_s_per_sim_s_{compression}_spread"] = spread / duration_s
            out[f"recording_mb_per_sim_s_{compression}"] = size / 1e6 / duration_s
    return out


if __name__ == "__main__":
    import json
    print(json.dumps(run(), indent=1))

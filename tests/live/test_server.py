"""The live server on its own: thinning per channel, a failing live side that never stops the log."""
from __future__ import annotations

import socket

import numpy as np
from mcap.reader import make_reader

from cosim.live.pacing import Pacer, batch_s
from cosim.live.server import LiveSink
from cosim.recording import schemas
from cosim.recording.sink import McapSink, Tee
from cosim.master.participant import ports
from tests.live.foxglove_client import FoxgloveClient

PORTS = ports("x", "m", 2)


def _stream(index, times):
    packed = np.dtype([("header", "V4"), ("values", "<f8", (2,))])
    arr = np.zeros(len(times), dtype=packed)
    arr["header"] = schemas.CDR_HEADER
    arr["values"] = np.stack([times * 1e-9, -times * 1e-9], axis=1)
    return index, np.asarray(times, dtype=np.int64), arr.tobytes(), packed.itemsize


def _channel(sink, topic):
    return sink.channel(topic, schemas.schema_name("a"), schemas.ENCODING_SCHEMA,
                        schemas.message_definition("a", PORTS).encode(), schemas.ENCODING_MESSAGE,
                        schemas.channel_metadata(PORTS))


def test_each_channel_goes_out_at_most_rate_hz_per_second_of_log_time_the_first_of_each_interval():
    sink = LiveSink("127.0.0.1", 0, rate_hz=100.0)
    a, b = _channel(sink, "/a"), _channel(sink, "/b")
    sink.start()
    client = FoxgloveClient(sink.info["url"])
    try:
        assert client.wait_for(lambda: sink._subscribed(a) and sink._subscribed(b), 10)
        t = np.arange(0, 1_000_000_000, 500_000)              # 2 kHz for 1 s, in two batches
        t2 = np.arange(0, 1_000_000_000, 1_000_000)           # 1 kHz
        half = len(t) // 2 + 7                                # a batch boundary inside an interval
        sink.batch([_stream(a, t[:half]), _stream(b, t2[:500])], [], [])
        sink.batch([_stream(a, t[half:]), _stream(b, t2[500:])], [], [])
        sink.flush()                                          # batches close together go out as one burst
        assert client.wait_for(lambda: client.topics() == {"/a": 100, "/b": 100}, 10), client.topics()
        for topic in ("/a", "/b"):
            times = [m[0] for m in client.messages[topic]]
            assert times == list(range(0, 1_000_000_000, 10_000_000))
    finally:
        client.close()
        sink.close()


def test_a_live_side_that_fails_is_dropped_with_one_line_and_the_log_goes_on(tmp_path, capfd):
    live = LiveSink("127.0.0.1", 0)
    port = live.info["port"]
    live._reserved.close()                     # another program takes the port before the server starts
    thief = socket.socket()
    thief.bind(("127.0.0.1", port))
    thief.listen()
    try:
        sink = Tee(McapSink(str(tmp_path / "t.mcap"), 1 << 20, "zstd"), live)
        index = _channel(sink, "/a")
        sink.batch([_stream(index, np.arange(0, 10_000_000, 1_000_000))], [], [])   # the live side fails here
        assert sink.second is None
        sink.batch([_stream(index, np.arange(10_000_000, 20_000_000, 1_000_000))], [], [])
        sink.metadata("result", {"stop_reason": "completed"})
        sink.close()
    finally:
        thief.close()
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the live view stopped" in err[0] and f"port {port}" in err[0]
    assert "the run and its log go on" in err[0]
    with open(tmp_path / "t.mcap", "rb") as f:             # a whole, indexed file with every message
        stats = make_reader(f).get_summary().statistics
    assert stats.message_count == 20


def test_pacing_turns_come_every_20_ms_of_wall_time_and_batches_shrink_to_match():
    assert Pacer(1.0).live_every_ns == Pacer(1.0).sample_every_ns == 20_000_000
    assert Pacer(0.5).live_every_ns == 10_000_000
    assert batch_s(None, 0.05) == 0.05 and batch_s(1.0, 0.05) == 0.02 and batch_s(10.0, 0.05) == 0.05


def test_messages_of_varying_size_are_thinned_too():
    sink = LiveSink("127.0.0.1", 0, rate_hz=100.0)
    a = _channel(sink, "/s")
    sink.start()
    client = FoxgloveClient(sink.info["url"])
    try:
        assert client.wait_for(lambda: sink._subscribed(a), 10)
        times = np.arange(0, 100_000_000, 1_000_000)              # 1 kHz for 0.1 s
        messages = [schemas.CDR_HEADER + bytes(8 * (1 + k % 3)) for k in range(len(times))]
        sink.batch([(a, times, messages, None)], [], [])
        sink.flush()
        assert client.wait_for(lambda: client.topics() == {"/s": 10}, 10), client.topics()
        assert [p for _, p in client.messages["/s"]] == messages[::10]
    finally:
        client.close()
        sink.close()


def test_one_message_at_a_time_a_replay_is_thinned_as_the_batches_are():
    sink = LiveSink("127.0.0.1", 0, rate_hz=100.0)
    try:
        a, b = _channel(sink, "/a"), _channel(sink, "/b")
        sink._subscribed = lambda index: True                 # as with a client on every channel
        sent = []
        sink._logs[a] = (sink._logs[a][0], lambda data, t, _: sent.append(t))
        rng = np.random.default_rng(3)
        times = np.cumsum(rng.integers(0, 7_000_000, 500))    # irregular, repeated times, bin edges
        times[100:105] = [10_000_000 * 40 - 1, 10_000_000 * 40, 10_000_000 * 40, 10_000_000 * 40 + 1,
                          10_000_000 * 41]
        times = np.maximum.accumulate(times)
        went = [sink.log(a, b"x", int(t)) for t in times]
        kept = sink._keep(b, times)
        assert went == kept.tolist() and sent == times[kept].tolist()
        assert sink.log(a, b"x", int(times[-1])) is False     # the same interval again: thinned
        assert sink.log(a, b"x", int(times[-1]), thin=False) is True
    finally:
        sink.close()

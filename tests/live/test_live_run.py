"""`cosim run --live`: every channel of the log served live with the log's schemas, the log unchanged.

A real run (`cosim run ... --live --port 0 --pace 2` in a child process) and a
real Foxglove WebSocket client (tests/live/foxglove_client.py, on `websockets`).
No assertion is on wall time: pacing is checked by its effect on nothing (the
log of a paced live run equals the log of the same run, unpaced and not live).
"""
from __future__ import annotations

import base64
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from cosim.live.server import DEFAULT_RATE_HZ
from tests.live.conftest import ROOT, SIM1, run_cli, serve

DURATION_S = 2.0


def read_mcap(path):
    """Everything a log holds, as plain values, the MCAP layout (chunks, offsets) left out."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.id: c for c in summary.channels.values()}
        schemas = {s.id: (s.name, s.encoding, bytes(s.data)) for s in summary.schemas.values()}
        messages = [(channels[m.channel_id].topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
                    for _, _, m in reader.iter_messages(log_time_order=False)]
        metadata = []
        for record in reader.iter_metadata():
            values = dict(record.metadata)
            values.pop("created_unix_ns", None)          # when the run was made: differs by run
            metadata.append((record.name, values))
        attachments = [(a.name, a.media_type, a.log_time, bytes(a.data)) for a in reader.iter_attachments()]
    by_topic = {c.topic: (c.message_encoding, dict(c.metadata), schemas[c.schema_id]) for c in channels.values()}
    return {"channels": by_topic, "messages": messages, "metadata": metadata, "attachments": attachments}


@pytest.fixture(scope="module")
def live_and_plain(tmp_path_factory):
    out = tmp_path_factory.mktemp("live")
    live_log, plain_log = out / "live.mcap", out / "plain.mcap"
    served = serve(["run", SIM1, "--set", f"duration={DURATION_S}", "-o", live_log, "--live", "--port", "0",
                    "--pace", "2"])
    plain = run_cli(["run", SIM1, "--set", f"duration={DURATION_S}", "-o", plain_log])
    assert plain.returncode == 0, plain.stderr
    return served, live_log, plain_log


def test_the_live_run_completes_and_says_where_it_serves(live_and_plain):
    served, live_log, _ = live_and_plain
    assert served.returncode == 0, served.stderr
    assert served.url.startswith("ws://127.0.0.1:")
    assert "stop reason     completed at t = 2.000 s" in served.stdout
    assert "compiled engine" in served.stdout
    assert "Traceback" not in served.stderr
    assert served.client.subprotocol == "foxglove.sdk.v1"


def test_every_channel_of_the_log_is_served_with_its_schema_and_gets_messages(live_and_plain):
    served, live_log, _ = live_and_plain
    log = read_mcap(live_log)
    advertised = {c["topic"]: c for c in served.client.channels.values()}
    assert set(advertised) == set(log["channels"]) == {"/plant", "/measurement", "/reference", "/controller",
                                                       "/scene", "/tf", "/events"}
    for topic, (encoding, metadata, (schema_name, schema_encoding, schema)) in log["channels"].items():
        c = advertised[topic]
        assert (c["encoding"], c["schemaName"], c["schemaEncoding"]) == (encoding, schema_name, schema_encoding)
        if schema_encoding == "ros2msg":                      # text schemas go as text, binary ones as base64
            assert c["schema"] == schema.decode()
        else:
            assert base64.b64decode(c["schema"]) == schema
    counts = served.client.topics()
    assert all(counts.get(topic, 0) > 0 for topic in log["channels"]), counts


def test_what_is_served_is_the_log_s_own_bytes_thinned_per_channel(live_and_plain):
    served, live_log, _ = live_and_plain
    logged = {}
    for topic, t, _, _, data in read_mcap(live_log)["messages"]:
        logged.setdefault(topic, {}).setdefault(t, []).append(data)
    bin_ns = int(1e9 / DEFAULT_RATE_HZ)
    for topic, received in served.client.messages.items():
        times = [t for t, _ in received]
        assert times == sorted(times)
        for t, payload in received:
            if topic == "/scene":      # sent at a client's first /tf, then every second: the log's message
                assert any(payload in same for same in logged[topic].values())
            else:                      # one encoding: the log's message as it is
                assert payload in logged[topic][t], (topic, t)
        if topic in ("/plant", "/measurement", "/reference", "/controller"):
            bins = [t // bin_ns for t in times]
            assert len(set(bins)) == len(bins)                 # at most one message per 20 ms of log time
            # and it is the first message of its interval
            firsts = {}
            for t in sorted(logged[topic]):
                firsts.setdefault(t // bin_ns, t)
            assert all(firsts[b] == t for b, t in zip(bins, times))
    # a client connected from the start: /plant (2 kHz) comes at 50 Hz, 1 in 40
    plant = len(served.client.messages["/plant"])
    assert 0.5 * DURATION_S * DEFAULT_RATE_HZ <= plant <= DURATION_S * DEFAULT_RATE_HZ + 1
    assert len(served.client.messages["/events"]) >= 1       # the log topic is never thinned


def test_the_log_of_a_live_run_equals_the_log_of_the_same_run_without_live(live_and_plain):
    _, live_log, plain_log = live_and_plain
    live, plain = read_mcap(live_log), read_mcap(plain_log)
    assert live["channels"] == plain["channels"]
    assert len(live["messages"]) == len(plain["messages"]) > 0
    assert live["messages"] == plain["messages"]            # topic, log and publish time, sequence, bytes
    assert live["metadata"] == plain["metadata"]
    assert [a[:3] for a in live["attachments"]] == [a[:3] for a in plain["attachments"]]
    assert [a[3] for a in live["attachments"]] == [a[3] for a in plain["attachments"]]


def test_unpaced_the_log_of_a_live_run_with_a_client_is_the_same_file_byte_for_byte(live_and_plain, tmp_path):
    # the recorder's batches and chunks fall where they fall without --live: the same bytes
    _, _, plain_log = live_and_plain
    live_log = tmp_path / "unpaced.mcap"
    served = serve(["run", SIM1, "--set", f"duration={DURATION_S}", "-o", live_log, "--live", "--port", "0"])
    assert served.returncode == 0, served.stderr
    assert sum(served.client.topics().values()) > 0           # a client was there and received messages
    assert hashlib.sha256(live_log.read_bytes()).digest() == hashlib.sha256(plain_log.read_bytes()).digest()


# -- the shared tool's browser-less check of a live server (skipped where it is not installed) -------
def _live_check() -> Path | None:
    candidates = [Path(os.environ["FOXGLOVE_VIEW"])] if os.environ.get("FOXGLOVE_VIEW") else []
    candidates += [p / "shared" / "tools" / "foxglove-view" for p in ROOT.parents]
    return next((c / "live_check.py" for c in candidates if (c / "live_check.py").is_file()), None)


LIVE_CHECK = _live_check()


@pytest.mark.skipif(LIVE_CHECK is None, reason="needs the shared foxglove-view tool's live_check.py "
                                               "(FOXGLOVE_VIEW=DIR to point at it)")
def test_the_viewer_tool_s_live_check_sees_every_channel(tmp_path):
    topics = ["/plant", "/measurement", "/reference", "/controller", "/scene", "/tf", "/events"]
    found = {}

    def check(url):
        # live_check.py counts until the server closes at the end of the run (its end event included)
        args = [sys.executable, str(LIVE_CHECK), url, "--seconds", "60"] + [a for t in topics for a in ("--expect", t)]
        found["result"] = subprocess.run(args, capture_output=True, text=True, timeout=120)

    served = serve(["run", SIM1, "--set", "duration=3", "-o", tmp_path / "l.mcap", "--live", "--port", "0",
                    "--pace", "1"], connect=False, on_url=check)
    assert served.returncode == 0, served.stderr
    r = found["result"]
    assert r.returncode == 0, r.stdout + r.stderr
    summary = json.loads(r.stdout)
    assert {c["topic"] for c in summary["channels"] if c["messageCount"] > 0} == set(topics)

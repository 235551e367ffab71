"""`cosim replay LOG`: a recorded log served live the same way (schemas as recorded, the same thinning)."""
from __future__ import annotations

import pytest

from cosim import scenario, simulation
from cosim.live.server import DEFAULT_RATE_HZ
from tests.live.conftest import SIM1, run_cli, serve
from tests.live.test_live_run import read_mcap


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    simulation.run(scenario.load(SIM1, ["duration=1"]), output=path, quiet=True)
    return path


def test_a_replay_serves_every_channel_with_the_log_s_schemas_and_bytes(log):
    served = serve(["replay", log, "--port", "0", "--pace", "4"])
    assert served.returncode == 0, served.stderr
    assert "replayed        " in served.stdout and "(log time 0.000 to 1.000 s)" in served.stdout
    recorded = read_mcap(log)
    advertised = {c["topic"]: c for c in served.client.channels.values()}
    assert set(advertised) == set(recorded["channels"])
    for topic, (encoding, _, (schema_name, schema_encoding, _)) in recorded["channels"].items():
        assert (advertised[topic]["encoding"], advertised[topic]["schemaName"],
                advertised[topic]["schemaEncoding"]) == (encoding, schema_name, schema_encoding)
    by_time = {}
    for topic, t, _, _, data in recorded["messages"]:
        by_time.setdefault((topic, t), []).append(data)
    got = served.client.messages
    assert set(got) == set(recorded["channels"])
    for topic, received in got.items():
        assert all(payload in by_time[topic, t] for t, payload in received), topic
    # the replay waited for the client: it got every event, and /plant at 50 Hz of log time
    events = [m for m in recorded["messages"] if m[0] == "/events"]
    assert len(got["/events"]) == len(events)
    assert len(got["/plant"]) == DEFAULT_RATE_HZ + 1          # 0, 20 ms, ..., 1 s


def test_a_damaged_log_replays_up_to_its_damage(log, tmp_path):
    cut = tmp_path / "cut.mcap"
    data = log.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    r = run_cli(["replay", cut, "--port", "0", "--no-wait", "--pace", "20"])
    assert r.returncode == 0, r.stderr
    assert "damage          begins at byte" in r.stdout and "replayed up to there" in r.stdout

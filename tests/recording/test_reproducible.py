"""The same scenario, seed and engine give the same log, byte for byte (a rerun checks with sha256sum)."""
import hashlib
from pathlib import Path

import pytest
from mcap.reader import make_reader

from cosim import scenario, simulation

SIM2 = Path(__file__).resolve().parents[2] / "scenarios" / "sim2_legs13.toml"


def sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_two_runs_with_white_noise_write_the_same_bytes(tmp_path, engine):
    s = scenario.load(SIM2, ["duration=0.3", f"engine='{engine}'"])
    assert s.noise_kind == "white" and s.noise_angle_deg > 0       # the noise is drawn, from the seed
    paths = [tmp_path / f"run{k}.mcap" for k in (1, 2)]
    for path in paths:
        simulation.run(s, output=path, quiet=True)
    assert sha256(paths[0]) == sha256(paths[1])
    with open(paths[0], "rb") as f:
        reader = make_reader(f)
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = list(reader.iter_attachments())
    marker = records["quattro_cosim"]
    assert "created_unix_ns" not in marker                         # no wall-clock time in the bytes
    assert {"cosim_version", "git_revision"} <= set(marker)         # the provenance that matters stays
    assert "numpy" in records["versions"] and len(records["participant.controller"]["fmu.sha256"]) == 64
    assert attachments and all(a.create_time == 0 for a in attachments)
    other = scenario.load(SIM2, ["duration=0.3", f"engine='{engine}'", "noise.seed=2"])
    simulation.run(other, output=tmp_path / "seed2.mcap", quiet=True)
    assert sha256(tmp_path / "seed2.mcap") != sha256(paths[0])      # the bytes do follow the noise


def test_the_inline_and_the_process_writer_count_the_same_messages_and_write_the_same_bytes(tmp_path, monkeypatch):
    """The metadata's message count is every message but the events, /scene's updates (each second) included,
    whichever process writes the log; with it the two writers' logs are the same file."""
    import cosim.recording.recorder as recorder
    from cosim.recording import sink
    s = scenario.load(SIM2, ["duration=1.1"])
    got = {}
    for mode in ("inline", "process"):
        monkeypatch.setattr(recorder, "open_sink", lambda path, size, compression, _, also=None, mode=mode:
                            sink.open_sink(path, size, compression, mode, also))
        path = tmp_path / f"{mode}.mcap"
        simulation.run(s, output=path, quiet=True)
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            result = {m.name: m.metadata for m in reader.iter_metadata()}["result"]
        topics = {c.id: c.topic for c in summary.channels.values()}
        counts = {topics[c]: n for c, n in summary.statistics.channel_message_counts.items()}
        assert counts["/scene"] == 2                                   # at 0 and 1 s
        assert int(result["messages"]) == summary.statistics.message_count - counts["/events"]
        got[mode] = (result["messages"], sha256(path))
    assert got["inline"] == got["process"]

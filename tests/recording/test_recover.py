"""Recover damaged MCAP logs: cut at many places, and killed together with the simulator.

What counts as kept is checked against readers other than the recovery's own
code: the ``mcap`` package's non-seeking reader on the damaged file (every
message it yields before it fails is a complete message), its seeking reader
(which needs the summary and indexes) on the recovered file, and, where node is
installed, Foxglove's own TypeScript reader through the shared viewer tool's
check.mjs.
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.errors import InputError, RunError
from cosim.recording.reader import read_log
from cosim.recording.recover import recover_log
from tests.recording.test_roundtrip import run_recorded

ROOT = Path(__file__).resolve().parents[2]
COSIM = [sys.executable, "-m", "cosim.cli"]


# -- independent readers --------------------------------------------------------------------------
def stream_messages(path) -> list[tuple]:
    """Messages of a possibly damaged file, in file order, as the mcap package's non-seeking reader
    yields them until it fails: (topic, log time, publish time, sequence, data)."""
    from mcap.reader import NonSeekingReader
    out = []
    with open(path, "rb") as f:
        try:
            for _, channel, m in NonSeekingReader(f).iter_messages(log_time_order=False):
                out.append((channel.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data)))
        except Exception:  # noqa: BLE001 - wherever the damage stops it
            pass
    return out


def indexed_content(path) -> dict:
    """Everything in a complete file, read through its summary and indexes by the mcap seeking reader."""
    from mcap.reader import SeekingReader
    with open(path, "rb") as f:
        reader = SeekingReader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, "no summary"
        assert bool(summary.chunk_indexes) == (summary.statistics.message_count > 0), "messages but no chunk index"
        schemas = {s.id: s for s in summary.schemas.values()}
        messages = Counter((c.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
                           for _, c, m in reader.iter_messages(log_time_order=False))
        channels = sorted((c.topic, c.message_encoding, tuple(sorted(c.metadata.items())),
                           schemas[c.schema_id].name if c.schema_id else None) for c in summary.channels.values())
        return {
            "messages": messages,
            "message_count": summary.statistics.message_count,
            "schemas": sorted((s.name, s.encoding, bytes(s.data)) for s in schemas.values()),
            "channels": channels,
            "metadata": [(m.name, dict(m.metadata)) for m in reader.iter_metadata()],
            "attachments": [(a.name, a.media_type, a.log_time, a.create_time, bytes(a.data))
                            for a in reader.iter_attachments()],
        }


def layout(path) -> list[tuple[int, int, str]]:
    """(start, end, record type) of every record of a whole file, the magics included, by the mcap package."""
    from mcap.stream_reader import StreamReader
    out = [(0, 8, "Magic")]
    with open(path, "rb") as f:
        f.seek(8)
        start = 8
        for record in StreamReader(f, skip_magic=True, emit_chunks=True).records:
            out.append((start, f.tell(), type(record).__name__))
            start = f.tell()
    size = Path(path).stat().st_size
    assert start == size - 8, "a whole file ends with its footer and the closing magic"
    out.append((start, size, "Magic"))
    return out


def _record_at(records, cut: int):
    """The record a cut at byte ``cut`` falls in (or starts), or None at the end of the file."""
    return next(((a, b, kind) for a, b, kind in records if a <= cut < b), None)


# -- the recorded log that is cut -----------------------------------------------------------------
@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """A real log of the recorder (fake participants, 0.5 s, small chunks) and its layout."""
    path = tmp_path_factory.mktemp("whole") / "run.mcap"
    run_recorded(path, duration_ns=500_000_000, chunk_size=16 * 1024, flush_every_s=0.1)
    records = layout(path)
    kinds = Counter(kind for _, _, kind in records)
    assert kinds["Chunk"] >= 4 and kinds["Metadata"] >= 3 and kinds["Attachment"] == 1 and kinds["Footer"] == 1
    return path, records


def cut_points(records, size: int, n_random: int, seed: int) -> dict[str, int]:
    """Named cut offsets: inside each kind of place the issue names, plus seeded random ones."""
    def first(kind, k=0):
        return [r for r in records if r[2] == kind][k]
    chunks = [r for r in records if r[2] == "Chunk"]
    data_end = first("DataEnd")
    footer = first("Footer")
    points = {
        "inside the magic": 5,
        "after the magic": 8,
        "inside the header": first("Header")[0] + 20,
        "inside the first chunk": (chunks[0][0] + chunks[0][1]) // 2,
        "inside a middle chunk": (chunks[len(chunks) // 2][0] + chunks[len(chunks) // 2][1]) // 2,
        "just after a chunk, before its indexes": chunks[1][1],
        "inside the message indexes": first("MessageIndex", 1)[0] + 5,
        "inside the last chunk": (chunks[-1][0] + chunks[-1][1]) // 2,
        "inside the DataEnd record": data_end[0] + 3,
        "inside the summary section": (data_end[1] + footer[0]) // 2,
        "at the start of the summary": data_end[1],
        "just before the footer": footer[0],
        "inside the footer": footer[0] + 10,
        "inside the closing magic": size - 3,
    }
    rng = np.random.default_rng(seed)
    for k, c in enumerate(sorted(rng.integers(9, size, n_random).tolist())):
        points[f"random {k + 1}"] = c
    return points


def test_every_cut_recovers_every_complete_message(whole, tmp_path):
    path, records = whole
    data = path.read_bytes()
    original = indexed_content(path)
    summary_start = next(b for _, b, kind in records if kind == "DataEnd")
    points = cut_points(records, len(data), n_random=24, seed=14)
    for name, cut in points.items():
        damaged, fixed = tmp_path / f"cut{cut}.mcap", tmp_path / f"fixed{cut}.mcap"
        damaged.write_bytes(data[:cut])
        result = recover_log(damaged, fixed)
        expected = stream_messages(damaged)
        got = indexed_content(fixed)
        assert result.messages == len(expected) == got["message_count"], name
        assert got["messages"] == Counter(expected), name
        assert result.last_log_time_ns == (expected[-1][1] if expected else None), name
        start, _, kind = _record_at(records, cut)
        assert result.damaged_at == (0 if kind == "Magic" and cut < 8 else start), (name, kind)
        # metadata and attachments: those written whole before the cut, in order
        whole_before = [k for _, b, k in records if b <= cut]
        assert got["metadata"] == original["metadata"][:whole_before.count("Metadata")], name
        assert got["attachments"] == original["attachments"][:whole_before.count("Attachment")], name
        if cut >= summary_start:
            assert result.data_complete, name
            assert got == original, f"{name}: the data section was whole, the content must be too"
    assert {"inside the header", "inside the summary section", "just before the footer"} <= set(points)


def test_recovered_file_reads_like_the_damaged_one_in_the_project_reader(whole, tmp_path):
    path, records = whole
    data = path.read_bytes()
    chunks = [r for r in records if r[2] == "Chunk"]
    damaged, fixed = tmp_path / "cut.mcap", tmp_path / "fixed.mcap"
    damaged.write_bytes(data[:(chunks[2][0] + chunks[2][1]) // 2])
    recover_log(damaged, fixed)
    salvaged, recovered = read_log(damaged), read_log(fixed)
    assert salvaged.damaged_at is not None and recovered.damaged_at is None
    # a run cut short stays marked as such: no "result" record was recovered because none was written
    assert recovered.truncated and any("did not record how it ended" in p for p in recovered.problems)
    assert salvaged.message_counts == recovered.message_counts
    for name in ("plant", "controller"):
        np.testing.assert_array_equal(salvaged[name].t_ns, recovered[name].t_ns)
        np.testing.assert_array_equal(salvaged[name].values, recovered[name].values)
    assert salvaged.metadata == recovered.metadata and salvaged.attachments == recovered.attachments


def test_a_whole_file_is_copied_whole(whole, tmp_path):
    path, _ = whole
    result = recover_log(path, tmp_path / "copy.mcap")
    assert result.damaged_at is None and result.problem is None and result.data_complete
    assert indexed_content(tmp_path / "copy.mcap") == indexed_content(path)
    assert not read_log(tmp_path / "copy.mcap").truncated


def test_a_corrupt_chunk_ends_the_recovery_before_it(whole, tmp_path):
    """A chunk whose bytes were changed fails its CRC: nothing of it, nor after it, is trusted."""
    path, records = whole
    chunks = [r for r in records if r[2] == "Chunk"]
    data = bytearray(path.read_bytes())
    data[chunks[2][1] - 100] ^= 0xFF           # in the compressed data, near the chunk's end
    damaged = tmp_path / "corrupt.mcap"
    damaged.write_bytes(bytes(data))
    result = recover_log(damaged, tmp_path / "fixed.mcap")
    assert result.damaged_at == chunks[2][0]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(bytes(data[:chunks[2][0]]))
    assert result.messages == len(stream_messages(cut))


# -- bad input ------------------------------------------------------------------------------------
def test_bad_input_is_one_line_with_status_2_and_nothing_is_overwritten(whole, tmp_path, capsys):
    path, _ = whole
    damaged = tmp_path / "cut.mcap"
    damaged.write_bytes(path.read_bytes()[:path.stat().st_size // 2])
    text = tmp_path / "notes.mcap"
    text.write_text("not a log\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    existing = tmp_path / "existing.mcap"
    existing.write_bytes(b"keep me")
    blocker = tmp_path / "file"
    blocker.write_text("")
    cases = {
        "does not exist": [str(tmp_path / "nope.mcap"), "-o", str(tmp_path / "a.mcap")],
        "is not an MCAP file": [str(text), "-o", str(tmp_path / "b.mcap")],
        "(it is empty)": [str(empty), "-o", str(tmp_path / "c.mcap")],
        "the damaged file itself": [str(damaged), "-o", str(tmp_path / "." / "cut.mcap")],
        "exists; give another name, or --force": [str(damaged), "-o", str(existing)],
        "cannot write": [str(damaged), "-o", str(blocker / "x.mcap")],
        "is a directory": [str(damaged), "-o", str(tmp_path)],
    }
    for needle, args in cases.items():
        assert main(["log", "recover", *args]) == 2, needle
        out, err = capsys.readouterr()
        assert out == "" and needle in err and err.count("\n") == 1 and "Traceback" not in err, (needle, err)
    assert existing.read_bytes() == b"keep me"
    with pytest.raises(InputError, match="does not exist"):    # the same errors for a script
        recover_log(tmp_path / "nope.mcap", tmp_path / "d.mcap")
    assert main(["log", "recover", str(damaged), "-o", str(damaged), "--force"]) == 2   # even with --force
    capsys.readouterr()
    assert damaged.stat().st_size == path.stat().st_size // 2
    assert main(["log", "recover", str(damaged), "-o", str(existing), "--force"]) == 0
    assert existing.read_bytes() != b"keep me" and indexed_content(existing)["message_count"] > 0
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.endswith(".part")) == []


def test_a_failed_write_leaves_the_output_as_it_was(whole, tmp_path, monkeypatch):
    from cosim.recording import recover
    path, _ = whole
    target = tmp_path / "fixed.mcap"
    target.write_bytes(b"previous")

    def disk_full(scan, f, chunk_size):
        f.write(b"\x89MCAP0\r\n partial")
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(recover, "_rewrite", disk_full)
    with pytest.raises(RunError, match="No space left on device; it is left as it was"):
        recover_log(path, target, force=True)
    assert target.read_bytes() == b"previous"
    assert [p.name for p in tmp_path.iterdir()] == ["fixed.mcap"]


def test_cli_json_and_the_default_output_name(whole, tmp_path, capsys):
    path, records = whole
    damaged = tmp_path / "run.mcap"
    damaged.write_bytes(path.read_bytes()[:records[-1][0] - 5])      # inside the footer's record
    assert main(["log", "recover", str(damaged), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["output"] == str(tmp_path / "run.recovered.mcap") and out["data_complete"] is True
    assert out["damaged_at_byte"] == next(a for a, _, kind in records if kind == "Footer")
    assert out["messages"] == indexed_content(path)["message_count"]
    assert main(["log", "recover", str(damaged)]) == 2              # the default output exists now
    assert "--force" in capsys.readouterr().err


# -- a run killed together with its log writer ----------------------------------------------------
def _run_and_kill_the_group(tmp_path) -> Path:
    """``cosim run`` in its own process group, SIGKILLed (simulator and writer) once chunks are on disk."""
    log = tmp_path / "killed.mcap"
    proc = subprocess.Popen(COSIM + ["run", str(ROOT / "scenarios" / "sim1_legs13.toml"), "--set", "duration=120",
                                     "-o", str(log)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and (not log.exists() or log.stat().st_size < 1_000_000):
            time.sleep(0.05)      # a few flushed chunks (one per simulated second) are on disk
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:   # the writer is gone too when the group is empty
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    assert log.stat().st_size >= 1_000_000, "the run did not write its log in time"
    return log


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    return _run_and_kill_the_group(tmp_path_factory.mktemp("killed"))


def test_a_run_killed_with_its_writer_is_recovered(killed, tmp_path):
    expected = stream_messages(killed)
    salvaged = read_log(killed)
    # the writer died with the simulator: no footer, no "result" record
    assert salvaged.damaged_at is not None and "result" not in salvaged.metadata
    fixed = tmp_path / "fixed.mcap"
    result = recover_log(killed, fixed)
    got = indexed_content(fixed)
    assert result.messages == len(expected) == got["message_count"] > 2000
    assert got["messages"] == Counter(expected)
    assert {c[0] for c in got["channels"]} >= {"/plant", "/controller", "/measurement", "/reference", "/scene",
                                                "/tf", "/events"}
    assert [m[0] for m in got["metadata"]] == list(salvaged.metadata)
    assert {a[0] for a in got["attachments"]} == set(salvaged.attachments)
    assert read_log(fixed).message_counts == salvaged.message_counts


# -- Foxglove's own reader ------------------------------------------------------------------------
def _check_mjs() -> Path | None:
    """The shared viewer tool's check.mjs, if it and its node packages are installed."""
    candidates = [Path(os.environ["FOXGLOVE_VIEW"])] if os.environ.get("FOXGLOVE_VIEW") else []
    candidates += [p / "shared" / "tools" / "foxglove-view" for p in ROOT.parents]
    tool = next((c / "check.mjs" for c in candidates if (c / "check.mjs").is_file()), None)
    cache = Path(os.environ.get("FOXGLOVE_VIEW_CACHE") or
                 Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "foxglove-view")
    if tool is None or shutil.which("node") is None or not (cache / "node_modules" / "@mcap" / "core").is_dir():
        return None
    return tool


CHECK_MJS = _check_mjs()
needs_node = pytest.mark.skipif(
    CHECK_MJS is None, reason="needs node and the shared foxglove-view tool with its packages "
                              "(../shared/tools/foxglove-view/render.sh --install; FOXGLOVE_VIEW=DIR to point at it)")


def foxglove_check(path) -> tuple[int, dict]:
    r = subprocess.run(["node", str(CHECK_MJS), str(path)], capture_output=True, text=True, timeout=120)
    return r.returncode, json.loads(r.stdout) if r.stdout.strip() else {}


def _foxglove_reads_every_cut(whole, tmp_path, names=None, n_random=0, seed=14):
    path, records = whole
    data = path.read_bytes()
    points = cut_points(records, len(data), n_random=n_random, seed=seed)
    for name, cut in points.items():
        if names is not None and name not in names:
            continue
        damaged, fixed = tmp_path / f"cut{cut}.mcap", tmp_path / f"fixed{cut}.mcap"
        damaged.write_bytes(data[:cut])
        recover_log(damaged, fixed)
        status, out = foxglove_check(fixed)
        assert status == 0 and out["readable"] and out["indexed"], (name, out.get("error"))
        assert out["messageCount"] == len(stream_messages(damaged)) and out["warnings"] == [], name


@needs_node
def test_foxglove_reads_the_recovered_cuts(whole, tmp_path):
    _foxglove_reads_every_cut(whole, tmp_path, names={
        "inside the header", "inside a middle chunk", "inside the summary section",
        "just before the footer"})


@needs_node
@pytest.mark.slow
def test_foxglove_reads_the_recovered_file_at_every_cut(whole, tmp_path):
    _foxglove_reads_every_cut(whole, tmp_path, n_random=24)


@needs_node
def test_foxglove_refuses_the_killed_run_and_reads_its_recovery(killed, tmp_path):
    status, out = foxglove_check(killed)
    assert status == 1 and not out["readable"]
    fixed = tmp_path / "fixed.mcap"
    recover_log(killed, fixed)
    status, out = foxglove_check(fixed)
    assert status == 0 and out["readable"] and out["indexed"] and out["warnings"] == []
    assert out["messageCount"] == len(stream_messages(killed))
    assert {c["topic"] for c in out["channels"]} >= {"/plant", "/scene", "/tf", "/events"}

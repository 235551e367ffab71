"""cosim run: progress when stderr is no terminal, the duration limit, bad scenario files in one line."""
from pathlib import Path

import pytest

from cosim.cli import main
from cosim.cli import run as run_verb

SIM1 = Path(__file__).resolve().parents[2] / "scenarios" / "sim1_legs13.toml"


def test_progress_lines_when_stderr_is_not_a_terminal(monkeypatch, capsys):
    monkeypatch.setattr(run_verb, "PROGRESS_EVERY_S", 0.0)     # a line at every report, not every 5 s
    assert main(["run", str(SIM1), "--set", "duration=0.2", "--no-record"]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if line]
    assert lines and all(line.startswith("cosim run: simulated ") and " of 0.2 s (" in line for line in lines)
    simulated = [float(line.split()[3]) for line in lines]
    assert simulated == sorted(simulated) and 0 < simulated[-1] <= 0.2


def test_a_long_run_is_refused_without_the_flag(capsys):
    assert main(["run", str(SIM1), "--set", "duration=1e12"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "duration 1e+12 s is longer than 600 s" in err and "--long" in err
    assert main(["run", str(SIM1), "--set", "duration=1e12", "--long"]) == 2
    assert "at most 1e+09 s" in capsys.readouterr().err


@pytest.mark.parametrize("content, message", [
    ("start = [0.1, 0.04, -0.93]\n# café\n".encode("latin-1"), "is not a UTF-8 text file (byte 0xe9"),
    (bytes(range(256)), "is not a UTF-8 text file"),
])
def test_a_file_that_is_not_utf8_is_one_line(tmp_path, capsys, content, message):
    path = tmp_path / "s.toml"
    path.write_bytes(content)
    for verb in ("run", "sweep"):
        assert main([verb, str(path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err and f"cosim {verb}: error:" in err


def test_a_log_path_under_a_file_is_refused_before_the_run(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["run", str(SIM1), "-o", str(blocker / "x.mcap")]) == 2
    assert "is a file, not a directory" in capsys.readouterr().err


def test_the_live_line_and_the_live_session_s_defaults(capsys):
    """live_session leaves what is not given to LiveSession; run and replay say where they serve in one line."""
    import argparse

    from cosim.cli._common import announce_live, live_session
    from cosim.live.server import DEFAULT_RATE_HZ
    live = live_session(argparse.Namespace(live=True, host=None, port=0, live_rate=None))
    assert (live.host, live.port, live.rate_hz) == ("127.0.0.1", 0, DEFAULT_RATE_HZ)
    assert live_session(argparse.Namespace(live=True, host="", port=0, live_rate=2.5)).rate_hz == 2.5
    announce_live(live)
    live.on_ready("ws://127.0.0.1:1")
    announce_live(live, goals=True)
    live.on_ready("ws://127.0.0.1:1")
    assert capsys.readouterr().err.splitlines() == [
        "live            ws://127.0.0.1:1 (Foxglove: Open connection, Foxglove WebSocket)",
        'live            ws://127.0.0.1:1 (Foxglove: Open connection, Foxglove WebSocket); goals on /goal as '
        '{"position_m": [x, y, z]}']

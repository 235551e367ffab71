"""Bad input to the live options: one line on stderr naming the problem and what is valid, exit 2,
nothing run, nothing lost (a log already at the output path stays as it was)."""
from __future__ import annotations

import socket

import pytest

from cosim.errors import InputError
from cosim.live.server import LiveSink, check_address
from tests.live.conftest import SIM1, run_cli


def one_line_error(r, *words):
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert all(w in lines[0] for w in words), lines[0]
    assert r.stdout == ""


@pytest.fixture
def taken_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen()
    yield s.getsockname()[1]
    s.close()


def test_a_port_in_use_is_bad_input_and_the_old_log_stays(tmp_path, taken_port):
    log = tmp_path / "old.mcap"
    log.write_bytes(b"an earlier run's log")
    r = run_cli(["run", SIM1, "-o", log, "--live", "--port", taken_port])
    one_line_error(r, f"port {taken_port}", "in use", "0 for any free one")
    assert log.read_bytes() == b"an earlier run's log"


@pytest.mark.parametrize("host, words", [
    ("no-such-host.invalid", ("host 'no-such-host.invalid' is not a known name or address", "127.0.0.1")),
    ("192.0.2.1", ("host 192.0.2.1 is not an address of this machine", "0.0.0.0")),     # TEST-NET-1
])
def test_a_host_that_is_not_this_machine_s_is_bad_input(tmp_path, host, words):
    r = run_cli(["run", SIM1, "-o", tmp_path / "x.mcap", "--live", "--host", host, "--port", "0"])
    one_line_error(r, *words)
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.parametrize("args, words", [
    (["--live", "--port", "70000"], ("--port", "not a port number", "1 to 65535")),
    (["--port", "8765"], ("--port only go with --live",)),
    (["--live", "--no-record"], ("--live serves what the run's log records", "--no-record")),
    (["--pace", "0"], ("--pace", "must be positive")),
    (["--live", "--live-rate", "-5"], ("--live-rate", "must be positive")),
])
def test_bad_live_options_are_one_line(tmp_path, args, words):
    one_line_error(run_cli(["run", SIM1, "-o", tmp_path / "x.mcap"] + args), *words)


def test_replay_of_a_missing_or_foreign_file_is_bad_input(tmp_path):
    one_line_error(run_cli(["replay", tmp_path / "none.mcap", "--port", "0", "--no-wait"]), "does not exist")
    (tmp_path / "a.txt").write_text("hello")
    one_line_error(run_cli(["replay", tmp_path / "a.txt", "--port", "0", "--no-wait"]), "is not an MCAP file")


def test_the_server_refuses_a_taken_port_itself_too(taken_port):
    # the run checks before it builds anything, the server again when it opens (after the writer forks)
    with pytest.raises(InputError, match=f"port {taken_port} on 127.0.0.1 is in use"):
        check_address("127.0.0.1", taken_port)
    with pytest.raises(InputError, match="is in use"):
        LiveSink("127.0.0.1", taken_port)

"""`cosim sweep --scheduler` against a `dask scheduler` and a `dask worker` started here (the script does it)."""
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.errors import InputError
from cosim.sweep.runner import check_scheduler

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "dask_scheduler_check.sh"


def test_a_sweep_runs_on_an_external_scheduler_and_worker():
    env = {**os.environ, "PYTHON": sys.executable}
    proc = subprocess.run(["bash", str(SCRIPT)], capture_output=True, text=True, timeout=180, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "dask scheduler check: OK (scheduler tcp://127.0.0.1:" in proc.stdout
    assert "2 runs on the external cluster" in proc.stdout


SWEEP = Path(__file__).resolve().parents[2] / "scenarios" / "sweeps" / "period_latency.toml"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("address, message", [
    ("localhost", "'localhost' is not a Dask scheduler address (missing port number"),
    ("bad addr::", "is not a Dask scheduler address (invalid address"),
    ("tcp://127.0.0.1:99999", "is not a Dask scheduler address (host '127.0.0.1', port 99999)"),
    ("foo://h:1", "unknown address scheme 'foo'"),
    ("", "the Dask scheduler address is empty"),
    ("tcp://nosuchhost.invalid:8786", "unknown host 'nosuchhost.invalid'"),
])
def test_a_wrong_scheduler_address_is_named(address, message):
    with pytest.raises(InputError) as caught:
        check_scheduler(address)
    assert message in str(caught.value)


def test_a_port_where_nothing_listens_or_something_else_answers():
    port = free_port()
    with pytest.raises(InputError, match=f"tcp://127.0.0.1:{port}: nothing listens there"):
        check_scheduler(f"tcp://127.0.0.1:{port}")
    with socket.socket() as server:              # accepts, reads, never answers: not a Dask scheduler
        server.bind(("127.0.0.1", 0))
        server.listen()
        with pytest.raises(InputError, match="answers but is not a Dask scheduler"):
            check_scheduler(f"tcp://127.0.0.1:{server.getsockname()[1]}", timeout_s=0.5)


def test_cli_says_one_line_and_leaves_no_client_behind(tmp_path):
    # a Client that failed to connect blocked 40 s when collected and printed an ignored TimeoutError
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "sweep", str(SWEEP), "-o", str(tmp_path / "out"),
                           "--scheduler", "localhost"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "missing port number" in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()        # refused before anything was written


def test_a_sweep_probes_its_scheduler_once(monkeypatch, tmp_path):
    """run_sweep checks the address before anything is written and tells run_points it did: one probe."""
    from distributed import LocalCluster

    from cosim.sweep import run as sweep_run
    from cosim.sweep import runner, spec
    probed, real = [], runner.check_scheduler

    def counting(address, *args, **kwargs):
        probed.append(address)
        return real(address, *args, **kwargs)
    monkeypatch.setattr(runner, "check_scheduler", counting)
    monkeypatch.setattr(sweep_run, "check_scheduler", counting)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      host="127.0.0.1", dashboard_address="127.0.0.1:0") as local:
        address = local.scheduler_address
        assert runner.run_points([], scheduler=address).figures == [] and len(probed) == 1
        assert runner.run_points([], scheduler=address, scheduler_checked=True).figures == [] and len(probed) == 1
        given = {}

        def run_points(points, **kwargs):
            given.update(kwargs)
            raise KeyboardInterrupt          # stop here: what run_sweep passed on is what is checked
        monkeypatch.setattr(sweep_run, "run_points", run_points)
        with pytest.raises(KeyboardInterrupt):
            sweep_run.run_sweep(spec.load(SWEEP), tmp_path / "out", scheduler=address)
        assert len(probed) == 2 and given["scheduler"] == real(address) and given["scheduler_checked"] is True

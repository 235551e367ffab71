"""`cosim sweep --scheduler` against a `dask scheduler` and a `dask worker` started here (the script does it)."""
import os
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "dask_scheduler_check.sh"


def test_a_sweep_runs_on_an_external_scheduler_and_worker():
    env = {**os.environ, "PYTHON": sys.executable}
    proc = subprocess.run(["bash", str(SCRIPT)], capture_output=True, text=True, timeout=180, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "dask scheduler check: OK (scheduler tcp://127.0.0.1:" in proc.stdout
    assert "2 runs on the external cluster" in proc.stdout

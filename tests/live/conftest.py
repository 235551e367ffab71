"""Fixtures of the live tests: a live run as `cosim run --live` starts it, a real Foxglove client on it."""
from __future__ import annotations

import re
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.live.foxglove_client import FoxgloveClient

ROOT = Path(__file__).resolve().parents[2]
SIM1 = ROOT / "scenarios" / "sim1_legs13.toml"
COSIM = [sys.executable, "-m", "cosim.cli"]


@dataclass
class Served:
    """A command that served live, and what a client saw of it."""

    returncode: int
    stdout: str
    stderr: str
    url: str | None
    client: FoxgloveClient | None


def serve(args, *, on_client=None, on_url=None, connect: bool = True, timeout_s: float = 300.0, cwd=ROOT) -> Served:
    """Run ``cosim ARGS`` (it prints its live address on stderr), connect a client, let ``on_client(client)``
    act, and wait for the command to end (the client then sees the server close). ``connect=False``:
    no client of ours; ``on_url(url)`` is called instead."""
    proc = subprocess.Popen(COSIM + [str(a) for a in args], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    url, lines = None, []
    for line in proc.stderr:            # the address comes before anything else the run says
        lines.append(line)
        m = re.search(r"ws://\S+", line)
        if m:
            url = m.group(0)
            break
    client = None
    if url is not None and connect:
        client = FoxgloveClient(url)
        if on_client is not None:
            on_client(client)
    elif url is not None and on_url is not None:
        on_url(url)
    rest = []
    reader = threading.Thread(target=lambda: rest.append(proc.stderr.read()), daemon=True)
    reader.start()
    try:
        stdout = proc.stdout.read()
        proc.wait(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(timeout=10)
    if client is not None:
        client.closed.wait(10)
        client.close()
    return Served(proc.returncode, stdout, "".join(lines + rest), url, client)


def run_cli(args, timeout_s: float = 300.0, cwd=ROOT) -> subprocess.CompletedProcess:
    return subprocess.run(COSIM + [str(a) for a in args], cwd=cwd, capture_output=True, text=True, timeout=timeout_s)

"""Every verb that writes files checks its output path before the work starts: one line, exit status 2."""
from pathlib import Path

import pytest

from cosim.analysis.synthetic import write_synthetic_log
from cosim.cli import main

ROOT = Path(__file__).resolve().parents[2]
SWEEP = ROOT / "scenarios" / "sweeps" / "period_latency.toml"


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    write_synthetic_log(path, start=(0.1, 0.04, -0.93), goal=(0.0, -0.25, -0.7), legs=(1, 3), duration_s=0.2)
    return path


@pytest.fixture
def blocker(tmp_path):
    """An existing file where a directory is wanted."""
    f = tmp_path / "taken"
    f.write_text("keep me\n")
    return f


def verb_args(verb, out, log):
    return {"analyze": ["analyze", str(log), "-o", str(out)], "sweep": ["sweep", str(SWEEP), "-o", str(out)],
            "paper": ["paper", "-o", str(out)], "accuracy-map": ["accuracy-map", "--legs", "1,2", "-o", str(out)],
            "plant": ["plant", "export", "-o", str(out / "x.xml")],
            "camera-study": ["camera-study", "--runs", "--only-runs", "-o", str(out)]}[verb]


@pytest.mark.parametrize("verb", ["analyze", "sweep", "paper", "accuracy-map", "plant", "camera-study"])
@pytest.mark.parametrize("where", ["existing file", "under a file", "uncreatable"])
def test_a_bad_output_directory_is_one_line_before_any_work(verb, where, blocker, log, capsys):
    out = {"existing file": blocker, "under a file": blocker / "sub", "uncreatable": Path("/proc/cosim/out")}[where]
    if verb == "plant" and where == "existing file":
        out = blocker / "sub"           # plant export takes a file: its directory is what can be wrong
    status = main(verb_args(verb, out, log))
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err and ("taken" in err or "/proc/cosim" in err), err
    assert blocker.read_text() == "keep me\n"

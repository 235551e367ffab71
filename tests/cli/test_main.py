"""The cosim entry point: its description, and Ctrl-C at any moment, imports included."""
import importlib
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import cosim.cli
from cosim.cli import DESCRIPTION, main

SIM1 = Path(__file__).resolve().parents[2] / "scenarios" / "sim1_legs13.toml"


def test_help_is_a_description_not_a_docstring(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    out = " ".join(capsys.readouterr().out.split())
    assert DESCRIPTION in out and "``" not in out and ":class:" not in out


@pytest.mark.parametrize("failure", ["interrupt", "interrupt inside a C extension's import"])
def test_an_interrupt_while_the_verbs_import_is_one_line_and_status_130(monkeypatch, capsys, failure):
    real = importlib.import_module

    def slow_import(name, *args):
        if name == "cosim.cli.fmu":       # as if Ctrl-C came while fmpy loads
            if failure == "interrupt":
                raise KeyboardInterrupt
            try:                           # a C extension turns the interrupt into an ImportError
                signal.raise_signal(signal.SIGINT)
            except KeyboardInterrupt:
                raise ImportError("initialization failed") from None
        return real(name, *args)
    monkeypatch.setattr(cosim.cli.importlib, "import_module", slow_import)
    assert main(["run", str(SIM1)]) == 130
    assert capsys.readouterr().err == "cosim: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler    # restored for the caller


@pytest.mark.parametrize("delay_s", [0.0, 0.05, 0.2])
def test_ctrl_c_in_the_first_moments_of_a_run(delay_s):
    # main() starts at "ready"; from there on, imports and all, a Ctrl-C is one line
    code = ("import sys\nfrom cosim.cli import main\nprint('ready', flush=True)\n"
            f"sys.exit(main(['run', {str(SIM1)!r}, '--no-record']))\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == "ready\n"
    time.sleep(delay_s)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.count("\n") <= 1, err


def test_whole_number_options_share_one_type():
    """--seeds, --workers and --grid: a whole number, in its range where it has one (--grid: maps.MAX_GRID)."""
    import argparse

    from cosim.analysis.maps import MAX_GRID
    from cosim.cli._common import whole_type
    assert whole_type()("-3") == -3 and whole_type(1)("4") == 4 and whole_type(2, MAX_GRID)(str(MAX_GRID)) == MAX_GRID
    for kind, text, message in ((whole_type(), "2.5", "'2.5' is not a whole number"),
                                (whole_type(1), "0", "'0' must be at least 1"),
                                (whole_type(None, 9), "10", "'10' must be at most 9"),
                                (whole_type(2, MAX_GRID), str(MAX_GRID + 1),
                                 f"'{MAX_GRID + 1}' must be between 2 and {MAX_GRID}")):
        with pytest.raises(argparse.ArgumentTypeError) as caught:
            kind(text)
        assert str(caught.value) == message

"""The ``cosim`` command line: parse, call the library, print.

Each verb lives in a module of this package that defines
``register(subparsers)``; the module's handler receives the parsed arguments
and returns the exit status. Errors the library raises on purpose
(:class:`cosim.errors.CosimError`) become one line on stderr and the error's
exit status (2 for bad input, 1 for a failed run); argparse's own usage errors
are one line too, with status 2. A Ctrl-C at any point, the imports of the
first second included, is the line "interrupted" and status 130.

This module imports only the standard library and cosim.errors: the verb
modules (numpy, fmpy, ...) load inside :func:`main`, where an interrupt is
handled.
"""
from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading

from cosim.errors import CosimError

#: what `cosim --help` says the tool is
DESCRIPTION = ("Co-simulation of the Adept Quattro's visual servoing by leg observation: the MuJoCo plant "
               "against the controller FMU, MCAP logs, and the paper's analyses. Every command takes SI units; "
               "bad input is one line on stderr and exit status 2.")

# verb modules, in the order `cosim --help` lists them
_MODULES = ["kinematics", "plant", "run", "replay", "sweep", "fmu", "ssp", "analysis", "log", "paper"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump, no traceback)."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cosim", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=_version())
    subparsers = parser.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    subparsers.required = True
    for name in _MODULES:
        importlib.import_module(f"cosim.cli.{name}").register(subparsers)
    return parser


def _version() -> str:
    from cosim import __version__
    return f"cosim {__version__}"


def main(argv: list[str] | None = None) -> int:
    interrupts: list[int] = []

    def on_sigint(signum, frame):
        interrupts.append(signum)
        raise KeyboardInterrupt

    # an interrupt while a C extension initialises (numpy, mujoco) surfaces as an ImportError:
    # the handler records that it came, so that it is reported as an interrupt all the same
    previous = None
    try:
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGINT, on_sigint)
        return _main(argv, interrupts)
    except KeyboardInterrupt:          # before _main's own handling began
        print("cosim: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def _main(argv, interrupts) -> int:
    name = "cosim"
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        name = f"cosim {args.verb}"
        status = args.handler(args)
    except CosimError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (cosim ... | head): stop quietly, as Unix tools do
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except Exception:
        if interrupts:
            print(f"{name}: interrupted", file=sys.stderr)
            return 130
        raise
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())

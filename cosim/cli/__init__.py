"""The ``cosim`` command line: parse, call the library, print.

Each verb lives in a module of this package that defines
``register(subparsers)``; the module's handler receives the parsed arguments
and returns the exit status. Errors the library raises on purpose
(:class:`cosim.errors.CosimError`) become one line on stderr and the error's
exit status (2 for bad input, 1 for a failed run); argparse's own usage errors
are one line too, with status 2.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from cosim.errors import CosimError

# verb modules, in the order `cosim --help` lists them
_MODULES = ["kinematics", "plant", "run", "sweep", "fmu", "ssp", "analysis", "log", "paper"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump, no traceback)."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cosim", description=__doc__.splitlines()[0].rstrip(":"))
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
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = args.handler(args)
    except CosimError as exc:
        print(f"cosim {args.verb}: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print(f"cosim {args.verb}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (cosim ... | head): stop quietly, as Unix tools do
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())

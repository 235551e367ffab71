"""Argument types and output helpers shared by the verb modules."""
from __future__ import annotations

import argparse
import json
import math
import sys


from cosim.errors import InputError
from cosim.jsonable import to_jsonable  # noqa: F401 - re-exported for the verb modules
from cosim.kinematics import parse_legs


def finite_float(text: str) -> float:
    """argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return value


def legs_type(text: str) -> tuple[int, ...]:
    """argparse type: a leg set such as 1,3."""
    try:
        return parse_legs(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_pose(parser: argparse.ArgumentParser, what: str = "platform position") -> None:
    for axis in "XYZ":
        below = "; below the base, Z < 0" if axis == "Z" else ""
        parser.add_argument(axis, type=finite_float, help=f"{axis.lower()} of the {what} (m, base frame{below})")


def add_json(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the result as JSON (SI units)")


def print_json(obj) -> None:
    json.dump(to_jsonable(obj), sys.stdout, indent=None, allow_nan=False)
    sys.stdout.write("\n")


def table(rows: list[list[str]], header: list[str]) -> str:
    """A plain text table with right-aligned columns."""
    cells = [header] + rows
    widths = [max(len(r[c]) for r in cells) for c in range(len(header))]
    lines = ["  ".join(h.rjust(w) for h, w in zip(header, widths)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(lines)


def mm(x: float) -> str:
    """Metres as millimetres for people, without a "-0.000"."""
    v = 1e3 * float(x)
    return f"{0.0 if abs(v) < 5e-4 else v:.3f}"

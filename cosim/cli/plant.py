"""Verbs on the MuJoCo plant: plant export."""
from __future__ import annotations

import argparse
import sys

from cosim.cli._common import finite_float, mm
from cosim.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser("plant", help="the MuJoCo model of the Quattro: export it as MJCF",
                              description="The MuJoCo plant: the Adept Quattro with physical parallelograms.")
    actions = p.add_subparsers(dest="action", metavar="ACTION", parser_class=type(p))
    actions.required = True
    e = actions.add_parser("export", help="write the model as MJCF XML, assembled at a start position",
                           description="Write the plant's MuJoCo model as MJCF XML, assembled and at rest at the "
                                       "start position (its reference configuration, also saved as the keyframe "
                                       "'start'), ready to open in MuJoCo's viewer.")
    e.add_argument("-o", "--output", default="quattro.xml", help="output file, '-' for stdout (default quattro.xml)")
    e.add_argument("--start", nargs=3, type=finite_float, metavar=("X", "Y", "Z"), default=None,
                   help="platform start position in m, base frame (default 0 0 -0.85)")
    e.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="params",
                   help="override a plant parameter, e.g. --set timestep_s=0.001 (repeatable)")
    e.set_defaults(handler=_export)


def _parse_params(items: list[str]) -> dict:
    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise InputError(f"--set {item!r}: expected NAME=VALUE")
        text = text.strip()
        try:
            if "," in text:
                value = tuple(float(v) for v in text.split(","))
            elif text.lstrip("+-").isdigit():
                value = int(text)
            else:
                value = float(text)
        except ValueError:
            value = text          # a name such as integrator=euler
        out[name.strip()] = value
    return out


def _export(args: argparse.Namespace) -> int:
    from cosim.plant import QuattroPlant          # mujoco loads only for this verb
    from cosim.plant.participant import DEFAULT_START

    from cosim.outputs import output_file
    if args.output != "-":
        output_file(args.output, "MJCF file")
    start = tuple(args.start) if args.start is not None else DEFAULT_START
    plant = QuattroPlant(start, params=_parse_params(args.params))
    xml = plant.mjcf()
    if args.output == "-":
        sys.stdout.write(xml)
        return 0
    try:
        with open(args.output, "w", encoding="utf-8") as f:
            f.write(xml)
    except OSError as exc:
        raise InputError(f"cannot write {args.output}: {exc.strerror}") from None
    print(f"wrote {args.output}: the Quattro at ({mm(start[0])}, {mm(start[1])}, {mm(start[2])}) mm, "
          f"timestep {plant.params.timestep_s * 1e3:g} ms, keyframe 'start'", file=sys.stderr)
    return 0

"""Verbs on the MuJoCo plant: plant export."""
from __future__ import annotations

import argparse
import sys

from cosim.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser("plant", help="the MuJoCo model of the Quattro: export it as MJCF",
                              description="The MuJoCo plant: the Adept Quattro with its closed loops, as the plant "
                                          "FMU simulates it (docs/plant.md).")
    actions = p.add_subparsers(dest="action", metavar="ACTION", parser_class=type(p))
    actions.required = True
    e = actions.add_parser("export", help="write the model as MJCF XML, the one inside the plant FMU",
                           description="Write the plant's MuJoCo model as MJCF XML, as the plant FMU carries it "
                                       "in resources/quattro.xml (the centre-line model) or "
                                       "resources/quattro_two_rods.xml: assembled and at rest at (0, 0, -0.85) m (its "
                                       "reference configuration, also saved as the keyframe 'start'), with the "
                                       "FMU's default physics settings, ready to open in MuJoCo's viewer. The FMU "
                                       "assembles the robot at its own start parameter when it initialises.")
    e.add_argument("-o", "--output", default="quattro.xml", help="output file, '-' for stdout (default quattro.xml)")
    e.add_argument("--rod-model", choices=("centreline", "two_rods"), default="centreline",
                   help="the parallelograms as one centre-line rod each (the FMU's default) or as their two rods "
                        "(the FMU's rod_model 1)")
    e.set_defaults(handler=_export)


def _export(args: argparse.Namespace) -> int:
    from cosim.models import quattro_mjcf      # mujoco loads only for this verb
    from cosim.outputs import output_file
    if args.output != "-":
        output_file(args.output, "MJCF file")
    xml = quattro_mjcf.mjcf(rod_model=args.rod_model)
    if args.output == "-":
        sys.stdout.write(xml)
        return 0
    try:
        with open(args.output, "w", encoding="utf-8") as f:
            f.write(xml)
    except OSError as exc:
        raise InputError(f"cannot write {args.output}: {exc.strerror}") from None
    x, y, z = (1e3 * v for v in quattro_mjcf.BUILD_START)
    print(f"wrote {args.output}: the Quattro at ({x:g}, {y:g}, {z:g}) mm, timestep "
          f"{quattro_mjcf.PHYSICS['timestep'] * 1e3:g} ms, keyframe 'start'", file=sys.stderr)
    return 0

"""``cosim paper``: reproduce the paper's section V and write the comparison."""
from __future__ import annotations

import sys

from cosim.cli._common import add_json, print_json, whole_type


def register(subparsers) -> None:
    p = subparsers.add_parser("paper", help="reproduce the paper's simulations and compare (report + figures)",
                              description="Run Simulations 1 and 2 (and 2 with ten times the noise), analyse the "
                                          "logs, draw figure 4, and write reproduction.md: the paper's numbers "
                                          "beside the project's, with the reason for every difference.")
    p.add_argument("-o", "--output", default="paper", help="output folder (default: ./paper)")
    p.add_argument("--seeds", type=whole_type(), default=12,
                   help="runs with a constant measurement error per leg set of Simulation 2, 1 to 1000 (default 12)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures (faster)")
    add_json(p)
    p.set_defaults(handler=_paper)


def _paper(args) -> int:
    from cosim.analysis.reproduction import reproduce
    talk = (lambda text: print(f"  {text}", file=sys.stderr)) if not args.json else None
    result = reproduce(args.output, seeds=args.seeds, figures=not args.no_figures, progress=talk)
    if args.json:
        print_json({"report": f"{args.output}/reproduction.md", "table": result["table"]})
        return 0
    for row in result["table"]:
        print(f"[{'agrees' if row['agrees'] else 'differs'}] {row['what']}\n    paper:   {row['paper']}\n"
              f"    project: {row['project']}")
    print(f"report: {args.output}/reproduction.md")
    return 0

"""``cosim ssp export``: a scenario's whole system as an SSP archive (``cosim run X.ssp`` runs one)."""
from __future__ import annotations

from cosim.cli._common import add_json, print_json


def register(subparsers) -> None:
    ssp = subparsers.add_parser("ssp", help="write a scenario as an SSP archive other tools run",
                                description="SSP (System Structure and Parameterization) files: `cosim run "
                                            "X.ssp` runs an SSP 1.0/2.0 archive, folder or .ssd; `cosim ssp "
                                            "export` writes one (docs/cosimulation.md, SSP files).")
    actions = ssp.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True
    p = actions.add_parser("export", help="write a scenario (or a system file) as an SSP 1.0 archive",
                           description="Write the system `cosim run` builds from a scenario or a TOML system "
                                       "file as an SSP 1.0 archive: its FMUs in resources/, connections, "
                                       "parameters bound in .ssv files, the duration and libcosim's step "
                                       "annotations. Exit status 2 on what SSP cannot hold.")
    p.add_argument("scenario", help="scenario or system file, e.g. scenarios/sim1_legs13.toml")
    p.add_argument("-o", "--output", required=True, help="the .ssp archive to write")
    p.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="FMI version of a scenario's FMUs (default: 2; a system file's FMUs are the ones it names)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a key of the file first (TOML value), e.g. --set legs=[1,2]")
    add_json(p)
    p.set_defaults(handler=_export)


def _export(args) -> int:
    from cosim import ssp
    summary = ssp.export(args.scenario, args.output, fmi_version=args.fmi, overrides=args.set)
    if args.json:
        print_json(summary.as_json())
        return 0
    print(f"wrote           {summary.path} (SSP {summary.ssp_version}, FMI {summary.fmi_version}.0 FMUs)")
    for name, c in summary.components.items():
        print(f"  {name:14s}{c['fmu']}, step {c['step_s'] * 1e3:g} ms, {c['parameters']} parameters bound")
    print(f"connections     {summary.connections}")
    print(f"experiment      0 to {summary.duration_s:g} s, base step {summary.master_step_s * 1e3:g} ms")
    for note in summary.notes:
        print(f"note            {note}")
    return 0

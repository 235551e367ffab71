"""Verbs on FMUs: fmu build (the project's), fmu info and fmu validate (any)."""
from __future__ import annotations

from cosim.cli._common import add_json, print_json, table
from cosim.fmu import archive

_FMU_HELP = ("a .fmu file (or an extracted FMU directory), or a project FMU by name "
             "(quattro_vs, quattro_mujoco, leg_directions; add _fmi3 for FMI 3.0)")


def register(subparsers) -> None:
    fmu = subparsers.add_parser("fmu", help="build the project's FMUs, inspect and validate any FMU",
                                description="The project's FMUs (the controller, the MuJoCo plant, the "
                                            "measurement; docs/controller-fmu.md, docs/plant.md): build them, "
                                            "list an FMU's variables, validate FMUs.")
    actions = fmu.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True

    p = actions.add_parser("build", help="build the project's FMUs into fmus/",
                           description="Compile the project's FMUs with fmpy and cmake (needs a C compiler), "
                                       "whether or not they are up to date.")
    p.add_argument("--fmi", choices=["2", "3", "all"], default="all", help="FMI version to build (default: all)")
    p.add_argument("--model", action="append", metavar="NAME",
                   help="a model to build (quattro_vs, quattro_mujoco, leg_directions, quattro_reference; repeatable; "
                        "default: all)")
    add_json(p)
    p.set_defaults(handler=_build)

    p = actions.add_parser("info", help="list an FMU's variables",
                           description="Every variable of an FMU: name, causality, variability, type, unit, "
                                       "start value and description.")
    p.add_argument("fmu", metavar="FMU", help=_FMU_HELP)
    add_json(p)
    p.set_defaults(handler=_info)

    p = actions.add_parser("validate", help="check FMUs with fmpy's validator",
                           description="Validate FMUs (XML schema, variable names, model structure, units) "
                                       "with fmpy. Exit status 1 if any has a problem.")
    p.add_argument("fmus", metavar="FMU", nargs="*", help=f"{_FMU_HELP} (default: every project FMU)")
    add_json(p)
    p.set_defaults(handler=_validate)


def _build(args) -> int:
    from cosim.models import build_fmus, model
    versions = (2, 3) if args.fmi == "all" else (int(args.fmi),)
    names = [model(n).name for n in args.model] if args.model else None   # every name checked first
    paths = build_fmus(names, versions)
    if args.json:
        print_json({"fmus": [str(p) for p in paths]})
    else:
        for path in paths:
            print(f"built {path}")
    return 0


def _info(args) -> int:
    described = archive.info(archive.resolve(args.fmu))
    if args.json:
        print_json(described)
        return 0
    print(f"{described['path']}: FMI {described['fmi_version']}, model {described['model_identifier']}, "
          f"binaries for {', '.join(described['platforms']) or 'no platform (source only)'}")
    rows = [[v["name"], v["causality"] or "", v["variability"] or "", v["type"], v["unit"] or "",
             _start(v["start"]), v["description"] or ""] for v in described["variables"]]
    print(table(rows, ["name", "causality", "variability", "type", "unit", "start", "description"]))
    return 0


def _start(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _validate(args) -> int:
    specs = args.fmus or archive.project_names()
    paths = [archive.resolve(spec) for spec in specs]   # every name checked before any work
    report = {str(path): archive.validate(path) for path in paths}
    if args.json:
        print_json({"problems": report})
    else:
        for path, problems in report.items():
            print(f"{path}: {'ok' if not problems else f'{len(problems)} problem(s)'}")
            for problem in problems:
                print(f"  {problem}")
    return 1 if any(report.values()) else 0

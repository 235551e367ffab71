"""``cosim run``: one scenario, with a progress bar and a summary."""
from __future__ import annotations

import sys

from cosim.cli._common import add_json, mm, print_json


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="co-simulate a scenario or a system file and record it to MCAP",
                              description="Run a scenario (TOML): the MuJoCo plant against the controller FMU, "
                                          "every signal recorded to an MCAP log; or a system file (TOML with "
                                          "[participants.NAME] tables: any FMUs, the plant, sources, wired by "
                                          "name; cosim.systemfile); or an SSP 1.0/2.0 archive (.ssp), folder "
                                          "or .ssd (cosim.ssp). Exit status 0 when the run "
                                          "completed, 1 when it stopped on a fault or diverged, 2 on bad input.")
    p.add_argument("scenario", help="scenario, system file or SSP, e.g. scenarios/sim1_legs13.toml, sim1.ssp")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (TOML value), e.g. --set legs=[1,2] --set noise.seed=3")
    p.add_argument("-o", "--output", help="log path (default: the scenario's output key)")
    p.add_argument("--no-record", action="store_true", help="run without writing a log")
    p.add_argument("--engine", choices=("auto", "compiled", "python"),
                   help="which loop runs the exchange (default: the scenario's engine key, auto)")
    add_json(p)
    p.set_defaults(handler=_run)


def _run(args) -> int:
    from cosim import scenario, simulation, ssp, systemfile
    overrides = args.set + ([f"engine='{args.engine}'"] if args.engine else [])
    if ssp.is_ssp(args.scenario):
        return _run_system(args, overrides, ssp.run)
    if systemfile.is_system_file(scenario.read_toml(args.scenario)[1]):
        return _run_system(args, overrides, systemfile.run)
    s = scenario.load(args.scenario, overrides)
    bar = _progress_bar(s.duration, enabled=sys.stderr.isatty() and not args.json)
    try:
        summary = simulation.run(s, record=not args.no_record, output=args.output,
                                 progress=(lambda t_ns: bar.update_to(t_ns * 1e-9)) if bar else None)
    finally:
        if bar:
            bar.close()
    if args.json:
        print_json(summary.as_json())
    else:
        P = summary.final_position
        print(f"scenario        {summary.scenario} (legs {','.join(map(str, summary.legs))})")
        print(f"final position  ({mm(P[0])}, {mm(P[1])}, {mm(P[2])}) mm")
        print(f"final error     {mm(summary.final_error_m)} mm from the goal "
              f"({'converged' if summary.converged else 'not converged'})")
        _print_outcome(summary)
    return _status(summary)


def _run_system(args, overrides, run) -> int:
    """A system file or an SSP (``run`` is systemfile.run or ssp.run): the same summary."""
    summary = run(args.scenario, overrides=overrides, record=not args.no_record, output=args.output)
    if args.json:
        print_json(summary.as_json())
    else:
        print(f"system          {summary.system} ({', '.join(summary.participants)})")
        _print_outcome(summary)
        print("final outputs (SI units; all of them with --json):")
        for name, values in summary.final_outputs.items():
            shown = ", ".join(f"{k} = {v:.6g}" for k, v in list(values.items())[:6])
            more = f", ... ({len(values)} in all)" if len(values) > 6 else ""
            print(f"  {name}: {shown}{more}")
    return _status(summary)


def _print_outcome(summary) -> None:
    """How a run ended (cosim.simulation.RunOutcome), scenario or system file alike."""
    print(f"stop reason     {summary.stop_reason} at t = {summary.sim_time_s:.3f} s")
    print(f"log             {summary.log or '(not recorded)'}")
    print(f"real-time factor {summary.real_time_factor:.2f} ({summary.wall_s:.2f} s wall, "
          f"{summary.engine} engine{'; ' + summary.engine_note if summary.engine_note else ''})")


def _status(summary) -> int:
    return 130 if summary.stop_reason == "interrupted" else summary.exit_status


def _progress_bar(total_s: float, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    class Bar(tqdm):
        def update_to(self, t_s):
            self.update(min(t_s, self.total) - self.n)
    return Bar(total=total_s, unit="s", unit_scale=False, desc="simulated", leave=False,
               bar_format="{desc} {n:.2f}/{total:.2f} s |{bar}| {elapsed} elapsed, {remaining} left")

"""``cosim run``: one scenario, with a progress report and a summary."""
from __future__ import annotations

import sys
import time

from cosim.cli._common import add_json, add_live, announce_live, live_session, mm, print_json

#: wall time between two progress lines when stderr is not a terminal (s)
PROGRESS_EVERY_S = 5.0


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="co-simulate a scenario or a system file and record it to MCAP",
                              description="Run a scenario (TOML): the MuJoCo plant against the controller FMU, "
                                          "every signal recorded to an MCAP log; or a system file (TOML with "
                                          "[participants.NAME] tables: any FMUs, the plant, sources, wired by "
                                          "name; cosim.systemfile); or an SSP 1.0/2.0 archive (.ssp), folder "
                                          "or .ssd (cosim.ssp). Progress goes to stderr: a bar on a terminal, "
                                          f"else a line every {PROGRESS_EVERY_S:g} s of wall time. Exit status 0 "
                                          "when the run completed (or an FMU ended it), 1 when it stopped on a "
                                          "fault or diverged, 2 on bad input, 130 when interrupted.")
    p.add_argument("scenario", help="scenario, system file or SSP, e.g. scenarios/sim1_legs13.toml, sim1.ssp")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (TOML value), e.g. --set legs=[1,2] --set noise.seed=3")
    p.add_argument("-o", "--output", help="log path (default: the scenario's output key)")
    p.add_argument("--no-record", action="store_true", help="run without writing a log")
    p.add_argument("--engine", choices=("auto", "compiled", "python"),
                   help="which loop runs the exchange (default: the scenario's engine key, auto)")
    p.add_argument("--long", action="store_true",
                   help="allow a duration beyond 600 s of simulated time (refused without it, to catch a "
                        "mistyped duration)")
    add_live(p, "the run serves every channel of its log live (Foxglove WebSocket protocol) while it runs; "
                "a viewer may publish a new goal on /goal and set controller.lambda (docs/foxglove.md)")
    add_json(p)
    p.set_defaults(handler=_run)


def _run(args) -> int:
    from cosim import scenario, simulation, ssp, systemfile
    from cosim.ranges import DURATION
    overrides = args.set + ([f"engine='{args.engine}'"] if args.engine else [])
    if ssp.is_ssp(args.scenario):
        return _run_system(args, overrides, ssp.run)
    if systemfile.is_system_file(scenario.read_toml(args.scenario)[1]):
        return _run_system(args, overrides, systemfile.run)
    live = live_session(args)
    s = scenario.load(args.scenario, overrides, max_duration_s=None if args.long else DURATION.high)
    report = _progress(s.duration, terminal=sys.stderr.isatty(), bar=not args.json)
    if live is not None:
        announce_live(live, report, goals=True)
    try:
        summary = simulation.run(s, record=not args.no_record, output=args.output, progress=report, live=live,
                                 pace=args.pace)
    finally:
        if report is not None:
            report.close()
    if args.json:
        print_json(summary.as_json())
    else:
        P = summary.final_position
        print(f"scenario        {summary.scenario} (legs {','.join(map(str, summary.legs))})")
        print(f"final position  ({mm(P[0])}, {mm(P[1])}, {mm(P[2])}) mm")
        for change in summary.steering:
            at = f"at t = {change['t_ns'] * 1e-9:.3f} s"
            if change["kind"] == "goal":
                g = change["value"]
                print(f"steered         {at}: goal ({mm(g[0])}, {mm(g[1])}, {mm(g[2])}) mm from a viewer")
            else:
                print(f"steered         {at}: {change['name']} = {change['value']:g} from a viewer")
        print(f"final error     {mm(summary.final_error_m)} mm from the goal "
              f"{'set last ' if any(c['kind'] == 'goal' for c in summary.steering) else ''}"
              f"({'converged' if summary.converged else 'not converged'})")
        _print_outcome(summary)
    return _status(summary)


def _run_system(args, overrides, run) -> int:
    """A system file or an SSP (``run`` is systemfile.run or ssp.run): the same summary."""
    from cosim.ranges import DURATION
    live = live_session(args)
    if live is not None:
        announce_live(live)
    summary = run(args.scenario, overrides=overrides, record=not args.no_record, output=args.output, live=live,
                  pace=args.pace, max_duration_s=None if args.long else DURATION.high)
    if args.json:
        print_json(summary.as_json())
    else:
        print(f"system          {summary.system} ({', '.join(summary.participants)})")
        _print_outcome(summary)
        print("final outputs (SI units; all of them with --json):")
        for name, values in summary.final_outputs.items():
            shown = ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v!r}"
                              for k, v in list(values.items())[:6])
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


class _Lines:
    """Progress as a line on stderr every PROGRESS_EVERY_S of wall time, for logs and pipes."""

    def __init__(self, total_s: float):
        self.total_s = total_s
        self.t0 = time.monotonic()
        self.next = self.t0 + PROGRESS_EVERY_S

    def __call__(self, t_ns: int) -> None:
        now = time.monotonic()
        if now >= self.next:
            self.next = now + PROGRESS_EVERY_S
            t_s = t_ns * 1e-9
            print(f"cosim run: simulated {t_s:.2f} of {self.total_s:g} s ({100 * t_s / self.total_s:.0f} %), "
                  f"{now - self.t0:.0f} s wall", file=sys.stderr, flush=True)

    def close(self) -> None:
        pass


def _progress(total_s: float, terminal: bool, bar: bool):
    """A callable(t_ns) with close(): a tqdm bar on a terminal (unless ``bar`` is False), else lines."""
    if not terminal:
        return _Lines(total_s)
    if not bar:
        return None
    from tqdm import tqdm

    class Bar(tqdm):
        def __call__(self, t_ns):
            self.update(min(t_ns * 1e-9, self.total) - self.n)
    return Bar(total=total_s, unit="s", unit_scale=False, desc="simulated", leave=False,
               bar_format="{desc} {n:.2f}/{total:.2f} s |{bar}| {elapsed} elapsed, {remaining} left")

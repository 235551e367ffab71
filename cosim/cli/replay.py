"""``cosim replay``: stream a recorded log live, as the run that wrote it (cosim.live.replay does the work)."""
from __future__ import annotations

import sys

from cosim.cli._common import add_json, add_live, announce_live, live_session, print_json


def register(subparsers) -> None:
    p = subparsers.add_parser("replay", help="stream a recorded log live to Foxglove (WebSocket), paced",
                              description="Serve every channel of a recorded MCAP log over the Foxglove WebSocket "
                                          "protocol, with its schemas, at --pace times real time, as a live run "
                                          "serves it (same server, same thinning of high-rate topics; --live is "
                                          "implied). Waits for a viewer to subscribe first, unless --no-wait. A "
                                          "damaged log replays up to its damage. Exit status 0 when the log was "
                                          "streamed, 2 on bad input (a missing or non-MCAP file, a port in use, "
                                          "a host that is not this machine's).")
    p.add_argument("log", help="the MCAP log, e.g. logs/sim1_legs13.mcap")
    p.add_argument("--no-wait", action="store_true", help="start at once, without waiting for a viewer")
    add_live(p, "serve the log live (always; accepted for symmetry with cosim run)", pace_default=1.0)
    add_json(p)
    p.set_defaults(handler=_replay)


def _replay(args) -> int:
    from cosim.live.replay import replay
    live = live_session(args, always=True)
    announce_live(live)
    waiting = lambda: print("waiting         for a viewer to subscribe (Ctrl-C to stop)", file=sys.stderr,  # noqa: E731
                            flush=True)
    r = replay(args.log, live, pace=args.pace, wait_s=None if args.no_wait else float("inf"), waiting=waiting)
    if args.json:
        print_json(r.as_json())
        return 0
    span = (f"log time {r.first_ns * 1e-9:.3f} to {r.last_ns * 1e-9:.3f} s" if r.first_ns is not None
            else "no message")
    print(f"replayed        {r.messages} messages of {r.log} ({span}) in {r.wall_s:.2f} s")
    print(f"sent live       {r.sent} messages to subscribed viewers (thinned to at most {live.rate_hz:g} "
          "per channel per second of log time; /events whole)")
    if r.damaged_at is not None:
        print(f"damage          begins at byte {r.damaged_at}: {r.problem}; replayed up to there")
    return 0

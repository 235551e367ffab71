"""``cosim log recover``: rewrite a damaged MCAP log as a valid one (cosim.recording.recover does the work)."""
from __future__ import annotations

from cosim.cli._common import add_json, print_json


def register(subparsers) -> None:
    p = subparsers.add_parser("log", help="work on MCAP log files: recover a damaged one",
                              description="Operations on a run's MCAP log file.")
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True
    r = actions.add_parser(
        "recover", help="write a valid, indexed copy of a damaged log with every complete message",
        description="Read a damaged MCAP log (no footer after a kill or a power cut, cut by a full disk) up to "
                    "where the damage begins and write everything complete before it (schemas, channels, "
                    "messages, metadata, attachments) to a valid, indexed MCAP file that Foxglove opens. "
                    "Prints how many messages were kept and where the damage begins. Exit status 0 when the "
                    "file was written, 2 on bad input (a missing or non-MCAP file, an output that exists, "
                    "is the input or cannot be written), 1 when writing failed.")
    r.add_argument("log", help="the damaged MCAP log, e.g. logs/sim1_legs13.mcap")
    r.add_argument("-o", "--output", metavar="FIXED",
                   help="where to write the recovered log (default: NAME.recovered.mcap beside NAME.mcap)")
    r.add_argument("--force", action="store_true", help="replace the output file if it exists")
    add_json(r)
    r.set_defaults(handler=_recover)


def _recover(args) -> int:
    from cosim.recording.recover import default_output, recover_log
    result = recover_log(args.log, args.output or default_output(args.log), force=args.force)
    if args.json:
        print_json(result.as_json())
        return 0
    r = result
    print(f"kept            {r.messages} messages on {r.channels} channels ({r.schemas} schemas, "
          f"{r.metadata} metadata records, {r.attachments} attachments)")
    if r.messages_per_topic:
        print("                " + ", ".join(f"{t} {n}" for t, n in r.messages_per_topic.items()))
    if r.damaged_at is None:
        print("damage          none: the file was whole (the copy holds all of it)")
    else:
        lost = ("no message was lost (the data section is whole)" if r.data_complete
                else f"its last {r.source_size - r.damaged_at} bytes could not be read")
        print(f"damage          begins at byte {r.damaged_at} of {r.source_size}: {r.problem}; {lost}")
    if r.last_log_time_ns is not None:
        print(f"last message    log time {r.last_log_time_ns * 1e-9:.6f} s ({r.last_log_time_ns} ns)")
    if r.skipped_messages:
        print(f"skipped         {r.skipped_messages} messages whose channel record was lost")
    print(f"wrote           {r.output}")
    return 0

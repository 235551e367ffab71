"""A recorded log streamed live, as the run that wrote it was: ``cosim replay LOG``.

The log is read through the project's salvage path
(cosim.recording.reader.McapScan), in file order, which is time order for the
recorder's logs; a damaged log (a run killed with its writer) replays up to
where its damage begins. Every channel is served with its schema, encoding
and metadata as recorded, by the same server and thinning as a live run
(cosim.live.server.LiveSink; the log topic /events is never thinned), at
``pace`` times real time against the log's time (cosim.live.pacing.Clock).
Messages go out as recorded: the bytes are not decoded.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import InputError, LogError
from cosim.live.pacing import Clock, check_factor
from cosim.live.server import SEND_EVERY_S

#: after the first subscription, how long a waiting replay lets the viewer subscribe to the rest (s)
SETTLE_S = 0.5
#: schemas whose messages are never thinned (events)
_WHOLE = {"foxglove.Log"}


@dataclass(frozen=True)
class Replay:
    """What a replay sent. Times in ns of log time, wall time in s."""

    log: str
    url: str
    messages: int             # read from the log
    sent: int                 # went out to subscribed clients, after thinning
    first_ns: int | None
    last_ns: int | None
    wall_s: float
    damaged_at: int | None    # byte where the log's damage begins, None if whole
    problem: str | None

    def as_json(self) -> dict:
        return {"log": self.log, "url": self.url, "messages": self.messages, "sent": self.sent,
                "first_ns": self.first_ns, "last_ns": self.last_ns, "wall_s": self.wall_s,
                "damaged_at_byte": self.damaged_at, "problem": self.problem}


def replay(path, session, *, pace: float = 1.0, wait_s: float | None = None, waiting=None) -> Replay:
    """Stream the log at ``path`` through the live session's server, at ``pace`` x real time.

    ``wait_s``: first wait up to this long for a client to subscribe (None: do not wait;
    ``float("inf")``: until one does); ``waiting``: called once, before that wait.
    InputError when the file is missing or not MCAP.
    """
    from cosim.recording.reader import ChunkRecords, McapScan, chunk_records
    from mcap.records import Channel, Message, Schema
    pace = check_factor(pace)
    try:
        scan = McapScan(path)
    except LogError as exc:
        raise InputError(f"{exc}; give a .mcap log to replay") from None
    sink = session.open()
    try:
        schemas, channels = {}, {}            # id -> Schema record; channel id -> (sink index, thin)

        def register(channel) -> None:
            schema = schemas.get(channel.schema_id)
            if channel.id in channels or (schema is None and channel.schema_id != 0):
                return                        # known, or its schema was lost: no viewer could decode it
            name, encoding, data = (schema.name, schema.encoding, bytes(schema.data)) if schema else ("", "", b"")
            channels[channel.id] = (sink.channel(channel.topic, name, encoding, data, channel.message_encoding,
                                                 dict(channel.metadata)), name not in _WHOLE)

        # every channel advertised before the first message, so that a viewer can subscribe to all
        # of them while the replay waits for it (a log without a summary: as they come)
        summary = _summary(scan.path)
        if summary is not None:
            schemas.update(summary.schemas)
            for channel in sorted(summary.channels.values(), key=lambda c: c.id):
                register(channel)
        sink.start()
        session.opened(sink.info)
        if wait_s is not None:
            if waiting is not None:
                waiting()
            if sink.wait_for_subscriber(None if wait_s == float("inf") else wait_s):
                time.sleep(SETTLE_S)     # a viewer subscribes to its panels' topics one after another
        clock = Clock(pace, min_sleep_s=SEND_EVERY_S)   # messages go out in bursts, as a run's
        counts = {"read": 0, "sent": 0}
        span = [None, None]
        wall0 = time.perf_counter()
        next_time = [0.0]

        def add(record) -> None:
            if isinstance(record, Message):
                target = channels.get(record.channel_id)
                if target is None:
                    return
                t = record.log_time
                clock.wait(t)
                counts["read"] += 1
                span[0] = t if span[0] is None else span[0]
                span[1] = t
                index, thin = target
                if sink.log(index, bytes(record.data), t, thin=thin):
                    counts["sent"] += 1
                now = time.perf_counter()
                if now >= next_time[0]:           # the clients' clock, every 20 ms of wall time
                    sink.time(t)
                    next_time[0] = now + 0.02
            elif isinstance(record, Schema):
                schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):
                register(record)

        for offset, record in scan:
            if isinstance(record, ChunkRecords):
                try:
                    inner = chunk_records(record.data)
                except Exception as exc:  # noqa: BLE001 - a chunk whose records do not parse ends the replay
                    scan.damage(offset, f"the chunk at byte {offset} holds records that cannot be read ({exc})")
                    break
                for r in inner:
                    add(r)
            else:
                add(record)
        if span[1] is not None:
            sink.time(span[1])
        return Replay(log=str(Path(path)), url=sink.info["url"], messages=counts["read"], sent=counts["sent"],
                      first_ns=span[0], last_ns=span[1], wall_s=time.perf_counter() - wall0,
                      damaged_at=scan.damaged_at, problem=scan.problem)
    finally:
        sink.close()


def _summary(path: Path):
    """The log's summary section (schemas and channels), or None when it has none or it is unreadable."""
    from mcap.reader import make_reader
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - a damaged file: the scan finds what it can
        return None
    return summary if summary is not None and summary.channels else None

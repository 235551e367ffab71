"""Read a run's log into arrays, in one pass, whatever state the file is in.

The reader scans the MCAP file from the start with the ``mcap`` package's
stream reader rather than through its summary, so that a file without a
summary (the recorder was killed) or cut in the middle of a chunk (the disk
filled up) still yields every complete chunk before the damage. Such a log,
and one whose run did not end normally (no "result" metadata, or a writer
that outlived a killed simulation), is marked ``truncated`` and the problem
is said in ``problems``. It needs
nothing of the master: signals are decoded from the schemas and channel
metadata the recorder wrote.
"""
from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.errors import LogError
from cosim.recording import schemas


@dataclass
class Signals:
    """One participant's recorded outputs.

    Attributes
    ----------
    t_ns : ndarray of int64, shape (n,)
        Simulated time of each sample.
    values : ndarray, shape (n, m)
        One column per port, in ``ports`` order (SI units in ``units``).
    """

    participant: str
    ports: list[str]
    units: list[str]
    t_ns: np.ndarray
    values: np.ndarray

    @property
    def t_s(self) -> np.ndarray:
        return self.t_ns * 1e-9

    def __len__(self) -> int:
        return len(self.t_ns)

    def column(self, port: str) -> np.ndarray:
        """Samples of one port, shape (n,)."""
        try:
            return self.values[:, self.ports.index(port)]
        except ValueError:
            raise LogError(f"/{self.participant} has no signal {port!r}; it has: {', '.join(self.ports)}") from None

    __getitem__ = column

    def group(self, prefix: str, shape=None) -> np.ndarray:
        """Columns whose names start with ``prefix[`` or ``prefix.``, in order; optionally reshaped.

        ``group("u", (4, 3))`` -> (n, 4, 3) leg directions; ``group("P")`` -> (n, 3).
        """
        idx = [i for i, p in enumerate(self.ports) if p.startswith(prefix + "[") or p.startswith(prefix + ".")]
        if not idx:
            raise LogError(f"/{self.participant} has no signals {prefix}[...]; it has: {', '.join(self.ports)}")
        out = self.values[:, idx]
        return out.reshape((len(self),) + tuple(shape)) if shape is not None else out


@dataclass(frozen=True)
class Event:
    t_ns: int
    level: str
    message: str


@dataclass
class RunLog:
    """Everything read from one log."""

    path: Path
    signals: dict[str, Signals]
    events: list[Event]
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    truncated: bool
    problems: list[str] = field(default_factory=list)
    message_counts: dict[str, int] = field(default_factory=dict)

    def __getitem__(self, participant: str) -> Signals:
        try:
            return self.signals[participant]
        except KeyError:
            raise LogError(f"{self.path} has no recorded participant {participant!r}; "
                           f"it has: {', '.join(sorted(self.signals)) or 'none'}") from None

    def json_metadata(self, name: str) -> dict:
        """A metadata record whose values are JSON text, decoded (strings stay strings)."""
        out = {}
        for k, v in self.metadata.get(name, {}).items():
            try:
                out[k] = json.loads(v)
            except (json.JSONDecodeError, TypeError):
                out[k] = v
        return out

    @property
    def t_end_ns(self) -> int:
        return max((int(s.t_ns[-1]) for s in self.signals.values() if len(s)), default=0)


def read_log(path) -> RunLog:
    """Read a quattro-cosim MCAP log.

    Raises LogError when the file is missing, is not MCAP, or is an MCAP file
    another program wrote. A damaged or unfinished file is not an error: what
    could be read is returned with ``truncated`` set.
    """
    from mcap.exceptions import McapError
    from mcap.records import Attachment, Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    path = Path(path)
    if not path.is_file():
        raise LogError(f"log {path} does not exist")
    with open(path, "rb") as f:
        magic = f.read(8)
    if magic != b"\x89MCAP0\r\n":
        raise LogError(f"{path} is not an MCAP file")

    schemas_by_id: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    payloads: dict[int, list[bytes]] = {}
    times: dict[int, list[int]] = {}
    metadata: dict[str, dict[str, str]] = {}
    attachments: dict[str, bytes] = {}
    problems: list[str] = []
    complete = False
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False)
        try:
            for record in reader.records:
                if isinstance(record, Message):
                    lst = payloads.get(record.channel_id)
                    if lst is None:
                        lst = payloads[record.channel_id] = []
                        times[record.channel_id] = []
                    lst.append(record.data)
                    times[record.channel_id].append(record.log_time)
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Schema):
                    schemas_by_id[record.id] = record
                elif isinstance(record, Metadata):
                    metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Attachment):
                    attachments[record.name] = bytes(record.data)
                elif isinstance(record, Footer):
                    complete = True
        except (McapError, struct.error, ValueError, EOFError, OSError, RuntimeError) as exc:
            problems.append(f"file ends in the middle of a record ({type(exc).__name__}: {exc}); "
                            "read every complete chunk before it")
        except Exception as exc:  # decompression errors of a cut chunk come as library-specific types
            problems.append(f"unreadable data after the last complete chunk ({type(exc).__name__}: {exc})")
    if not complete and not problems:
        problems.append("file has no summary (the writer did not close it: killed or crashed)")
    result = metadata.get("result")
    if result is None and schemas.LOG_MARKER in metadata:
        problems.append("the run did not record how it ended (no 'result' metadata): it was cut short")
    elif result is not None and result.get("stop_reason", "").startswith("killed"):
        problems.append(result["stop_reason"])

    if schemas.LOG_MARKER not in metadata:
        if not channels and not metadata:
            raise LogError(f"{path} holds no quattro-cosim data (no channels or metadata could be read)")
        raise LogError(f"{path} is not a quattro-cosim log (no '{schemas.LOG_MARKER}' metadata); "
                       f"topics: {', '.join(sorted(c.topic for c in channels.values())) or 'none'}")

    signals: dict[str, Signals] = {}
    events: list[Event] = []
    counts: dict[str, int] = {}
    for cid, ch in channels.items():
        data = payloads.get(cid, [])
        counts[ch.topic] = len(data)
        schema = schemas_by_id.get(ch.schema_id)
        if schema is None:
            continue
        if schema.encoding == schemas.ENCODING_SCHEMA and schema.name.startswith(schemas.SCHEMA_PREFIX):
            ports = json.loads(ch.metadata.get("ports", "[]"))
            units = json.loads(ch.metadata.get("units", "[]"))
            name = ch.topic.lstrip("/")
            try:
                values = schemas.decode_rows(data, len(ports))
            except ValueError:
                problems.append(f"{ch.topic}: messages do not match the schema; skipped")
                continue
            signals[name] = Signals(name, ports, units, np.asarray(times[cid], dtype=np.int64), values)
        elif schema.name == "foxglove.Log" and data:
            events.extend(_decode_events(schema, data, times[cid]))
    events.sort(key=lambda e: e.t_ns)
    return RunLog(path=path, signals=signals, events=events, metadata=metadata, attachments=attachments,
                  truncated=bool(problems), problems=problems, message_counts=counts)


_LEVEL_NAMES = {0: "unknown", 1: "debug", 2: "info", 3: "warning", 4: "error", 5: "fatal"}


def _decode_events(schema, data, log_times) -> list[Event]:
    """foxglove.Log messages, decoded with the protobuf schema stored in the file."""
    from mcap_protobuf.decoder import DecoderFactory
    decode = DecoderFactory().decoder_for("protobuf", schema)
    out = []
    for payload, t in zip(data, log_times):
        msg = decode(payload)
        out.append(Event(int(t), _LEVEL_NAMES.get(int(msg.level), str(msg.level)), msg.message))
    return out

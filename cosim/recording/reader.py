"""Read a run's log into arrays, in one pass, whatever state the file is in.

The reader scans the MCAP file from the start with the ``mcap`` package's
stream reader rather than through its summary, so that a file without a
summary (the recorder was killed) or cut in the middle of a chunk (the disk
filled up) still yields every complete chunk before the damage.

Speed: the stream reader builds a Python object per message (about 9 us,
2.6 s for a 60 s log of 300 000 messages). So the ``mcap`` package parses
every record but the messages inside chunks, and each decompressed chunk is
cut into messages here: the MessageIndex records after a chunk give every
message's offset, and a message record is fixed-layout (opcode, length,
channel, sequence, log time, publish time, then the data at byte 31), so the
rows of a channel are one numpy gather per chunk; the bytes between the
indexed messages (schemas and channels, written where first used) go to the
``mcap`` package's chunk parser. A chunk whose index was cut off is parsed by
the ``mcap`` package whole. tests/recording check both paths
against the ``mcap`` package's own decoding of the same files. Such a log,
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
    from mcap.records import Attachment, Channel, Chunk, Footer, Message, MessageIndex, Metadata, Schema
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
    payloads: dict[int, list] = {}      # channel -> list of byte strings or (n, size) uint8 blocks
    times: dict[int, list] = {}
    metadata: dict[str, dict[str, str]] = {}
    attachments: dict[str, bytes] = {}
    problems: list[str] = []
    complete = False
    pending = None                        # the last chunk, waiting for its message indexes
    indexes: list = []

    def take_chunk():
        nonlocal pending, indexes
        if pending is not None:
            for record in _split_chunk(pending, indexes, payloads, times):
                if isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Schema):
                    schemas_by_id[record.id] = record
        pending, indexes = None, []

    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=True)
        try:
            for record in reader.records:
                if isinstance(record, MessageIndex):
                    indexes.append(record)
                    continue
                take_chunk()
                if isinstance(record, Chunk):
                    pending = record
                elif isinstance(record, Message):
                    payloads.setdefault(record.channel_id, []).append(record.data)
                    times.setdefault(record.channel_id, []).append(record.log_time)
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
        try:
            take_chunk()
        except Exception as exc:
            problems.append(f"the last chunk could not be decoded ({type(exc).__name__}: {exc})")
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
        counts[ch.topic] = sum(len(x) if isinstance(x, np.ndarray) else 1 for x in data)
        schema = schemas_by_id.get(ch.schema_id)
        if schema is None:
            continue
        if schema.encoding == schemas.ENCODING_SCHEMA and schema.name.startswith(schemas.SCHEMA_PREFIX):
            ports = json.loads(ch.metadata.get("ports", "[]"))
            units = json.loads(ch.metadata.get("units", "[]"))
            name = ch.topic.lstrip("/")
            try:
                values = _rows(data, len(ports))
            except ValueError:
                problems.append(f"{ch.topic}: messages do not match the schema; skipped")
                continue
            t = np.concatenate([np.asarray(x, dtype=np.int64).reshape(-1) for x in times[cid]]) if data else \
                np.zeros(0, dtype=np.int64)
            signals[name] = Signals(name, ports, units, t, values)
        elif schema.name == "foxglove.Log" and data:
            events.extend(_decode_events(schema, _messages(data), np.concatenate(
                [np.asarray(x, dtype=np.int64).reshape(-1) for x in times[cid]]).tolist()))
    events.sort(key=lambda e: e.t_ns)
    return RunLog(path=path, signals=signals, events=events, metadata=metadata, attachments=attachments,
                  truncated=bool(problems), problems=problems, message_counts=counts)


# a message record: opcode (1), record length (8), channel id (2), sequence (4), log time (8),
# publish time (8), then the message data
_MESSAGE_DATA_AT = 31
_MESSAGE_OPCODE = 0x05


def _decompress(chunk) -> bytes:
    if chunk.compression == "zstd":
        import zstandard
        return zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    if chunk.compression == "lz4":
        import lz4.frame
        return lz4.frame.decompress(chunk.data)
    if chunk.compression == "":
        return bytes(chunk.data)
    raise ValueError(f"chunk compression {chunk.compression!r} is not supported")


def _split_chunk(chunk, indexes, payloads, times) -> list:
    """Cut a chunk into messages per channel: (n, size) blocks where messages have one size.

    Returns the chunk's other records (schemas and channels, which a writer puts
    in the chunk where they are first used), parsed by the ``mcap`` package.
    """
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk
    if not indexes:                      # the index after this chunk was cut off: the library walks it
        others = []
        for record in breakup_chunk(chunk):
            if isinstance(record, Message):
                payloads.setdefault(record.channel_id, []).append(record.data)
                times.setdefault(record.channel_id, []).append(record.log_time)
            else:
                others.append(record)
        return others
    data = _decompress(chunk)
    raw = np.frombuffer(data, dtype=np.uint8)
    covered = []                         # (start, end) of every indexed message record
    for index in indexes:
        if not index.records:
            continue
        entries = np.array(index.records, dtype=np.int64)           # (n, 2): log time, offset
        entries = entries[np.argsort(entries[:, 1], kind="stable")]
        offsets = entries[:, 1]
        lengths = (raw[offsets[:, None] + 1 + np.arange(8)].astype(np.uint64)
                   @ (np.uint64(1) << (np.arange(8, dtype=np.uint64) * np.uint64(8)))).astype(np.int64)
        sizes = lengths - (_MESSAGE_DATA_AT - 9)
        covered.append(np.stack([offsets, offsets + 9 + lengths], axis=1))
        cid = index.channel_id
        if np.all(sizes == sizes[0]):
            block = raw[offsets[:, None] + _MESSAGE_DATA_AT + np.arange(sizes[0])]
            payloads.setdefault(cid, []).append(block)
        else:
            payloads.setdefault(cid, []).extend(
                data[o + _MESSAGE_DATA_AT:o + _MESSAGE_DATA_AT + n] for o, n in zip(offsets.tolist(), sizes.tolist()))
        times.setdefault(cid, []).append(entries[:, 0])
    # the bytes no message covers hold the other records: let the library parse just those
    spans = np.concatenate(covered) if covered else np.zeros((0, 2), dtype=np.int64)
    spans = spans[np.argsort(spans[:, 0])]
    starts = np.concatenate([[0], spans[:, 1]])
    ends = np.concatenate([spans[:, 0], [len(data)]])
    others = []
    for a, b in zip(starts.tolist(), ends.tolist()):
        if b > a:
            gap = Chunk(compression="", data=data[a:b], message_end_time=0, message_start_time=0,
                        uncompressed_crc=0, uncompressed_size=b - a)
            others.extend(breakup_chunk(gap))
    return others


def _rows(parts: list, n_fields: int) -> np.ndarray:
    """(n, n_fields) float64 from CDR messages held as byte strings or (k, size) uint8 blocks."""
    size = 4 + 8 * n_fields
    blocks = []
    loose = []
    for part in parts:
        if isinstance(part, np.ndarray):
            if loose:
                blocks.append(_block(loose, size))
                loose = []
            if part.shape[1] != size:
                raise ValueError("messages of unexpected length")
            blocks.append(part)
        else:
            loose.append(part)
    if loose:
        blocks.append(_block(loose, size))
    if not blocks:
        return np.zeros((0, n_fields))
    raw = np.concatenate(blocks)[:, 4:]
    return np.ascontiguousarray(raw).view("<f8").reshape(len(raw), n_fields).astype(float)


def _block(messages: list[bytes], size: int) -> np.ndarray:
    body = b"".join(messages)
    if len(body) != size * len(messages):
        raise ValueError("messages of unexpected length")
    return np.frombuffer(body, dtype=np.uint8).reshape(len(messages), size)


def _messages(parts: list) -> list[bytes]:
    """Byte strings of every message, whatever form they were kept in."""
    out = []
    for part in parts:
        if isinstance(part, np.ndarray):
            out.extend(bytes(row) for row in part)
        else:
            out.append(part)
    return out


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

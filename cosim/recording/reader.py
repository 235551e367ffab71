"""Read a run's log into arrays, in one pass, whatever state the file is in.

Two layers. :class:`McapScan` walks an MCAP file from the start with the
``mcap`` package's stream reader rather than through its summary, so that a
file without a summary (the recorder was killed) or cut in the middle of a
record (the disk filled up) still yields every complete record before the
damage, and says where the damage begins. It is the one salvage path of the
project: :func:`read_log` reads signals through it, and
cosim.recording.recover rewrites a damaged file from it.

Speed: the stream reader builds a Python object per message (about 9 us,
2.6 s for a 60 s log of 300 000 messages). So the ``mcap`` package parses
every record but the messages inside chunks, and each decompressed chunk is
cut into messages here: the MessageIndex records after a chunk give every
message's offset, and a message record is fixed-layout (opcode, length,
channel, sequence, log time, publish time, then the data at byte 31), so the
rows of a channel are one numpy gather per chunk; the bytes between the
indexed messages (schemas and channels, written where first used, and the
messages of a channel whose index was cut off) go to the ``mcap`` package's
chunk parser. tests/recording check both paths against the ``mcap`` package's
own decoding of the same files. Such a log,
and one whose run did not end normally (no "result" metadata, or a writer
that outlived a killed simulation), is marked ``truncated`` and the problem
is said in ``problems``. It needs
nothing of the master: signals are decoded from the schemas and channel
metadata the recorder wrote.
"""
from __future__ import annotations

import json
import zlib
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
        One float64 column per port, in ``ports`` order (SI units in ``units``), for arithmetic:
        integers and Booleans as floats, strings and binaries NaN.
    types : list of str
        Each port's FMI 3 type; :meth:`column` returns a port's values in it, exactly.
    """

    participant: str
    ports: list[str]
    units: list[str]
    t_ns: np.ndarray
    values: np.ndarray
    types: list[str] = field(default_factory=list)
    #: the exact columns of the ports that are not Float64 (int64, uint64, bool, float32, str, bytes arrays)
    typed: dict = field(default_factory=dict, repr=False)

    @property
    def t_s(self) -> np.ndarray:
        return self.t_ns * 1e-9

    def __len__(self) -> int:
        return len(self.t_ns)

    def column(self, port: str) -> np.ndarray:
        """Samples of one port, shape (n,), in the port's type (float64 for Float64 ports)."""
        try:
            j = self.ports.index(port)
        except ValueError:
            raise LogError(f"/{self.participant} has no signal {port!r}; it has: {', '.join(self.ports)}") from None
        return self.typed[j] if j in self.typed else self.values[:, j]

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
    #: byte offset where the file's damage begins (McapScan.damaged_at); None when the file is whole
    damaged_at: int | None = None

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


MAGIC = b"\x89MCAP0\r\n"


@dataclass
class ChunkRecords:
    """A chunk read whole, decompressed and checked, with the MessageIndex records written after it.

    ``data`` is the chunk's uncompressed records; ``indexes`` may be fewer
    than the chunk's channels when the file was cut among them.
    """

    chunk: object
    data: bytes
    indexes: list


class McapScan:
    """The readable records of an MCAP file, in file order, up to where it is damaged.

    ``for offset, record in McapScan(path)`` yields each record with the byte
    offset where it begins; a chunk comes as one :class:`ChunkRecords` instead
    of its Chunk and MessageIndex records. The records are parsed by the
    ``mcap`` package's StreamReader. The scan stops at the first record that is
    cut or cannot be read, at a chunk that does not decompress or fails its
    CRC, or where a consumer calls :meth:`damage`. After the iteration:

    ``damaged_at``: byte offset where the damage begins (the first record not
    read whole), None when the file is whole; ``problem``: what is wrong, one
    sentence, or None; ``data_complete``: the data section was read up to its
    DataEnd record, so no message is missing even if the summary is;
    ``size``: file size in bytes.

    Raises LogError when the file does not exist, is empty, or does not begin
    with the MCAP magic (a file cut inside the magic is damaged at byte 0).
    """

    def __init__(self, path):
        self.path = Path(path)
        if not self.path.is_file():
            raise LogError(f"log {self.path} does not exist")
        self.size = self.path.stat().st_size
        with open(self.path, "rb") as f:
            head = f.read(len(MAGIC))
        if not head or not MAGIC.startswith(head):
            raise LogError(f"{self.path} is not an MCAP file" + (" (it is empty)" if not head else ""))
        self.damaged_at: int | None = None
        self.problem: str | None = None
        self.data_complete = False

    def damage(self, offset: int, problem: str) -> None:
        """Mark the file damaged from ``offset`` on (the earliest damage wins); the scan yields nothing more."""
        if self.damaged_at is None or offset < self.damaged_at:
            self.damaged_at, self.problem = offset, problem

    def __iter__(self):
        from mcap.records import Chunk, DataEnd, Footer, MessageIndex
        from mcap.stream_reader import StreamReader
        with open(self.path, "rb") as f:
            if f.read(len(MAGIC)) != MAGIC:
                self.damage(0, f"the file ends after {self.size} bytes, inside the MCAP magic")
                return
            # no record is longer than the file: a cut length field or a chunk whose writer never
            # came back to fill in its length (u64 max) must not make the reader allocate it
            records = StreamReader(f, skip_magic=True, emit_chunks=True,
                                   record_size_limit=max(self.size, 1)).records
            start = f.tell()
            pending = None                     # (offset, Chunk, [MessageIndex]): waits for its indexes
            footer = False
            while self.damaged_at is None:
                try:
                    record = next(records)
                except StopIteration:
                    break
                except Exception as exc:  # noqa: BLE001 - the mcap package raises struct, Unicode, EOF... errors
                    # after the footer, the stream reader reads the closing magic
                    self.damage(start, f"the closing magic at byte {start} is cut or wrong" if footer
                                else self._unreadable(f, start, exc))
                    break
                end = f.tell()
                if isinstance(record, MessageIndex) and pending is not None:
                    pending[2].append(record)
                else:
                    if pending is not None:
                        item = self._chunk(*pending)
                        pending = None
                        if item is None:
                            return
                        yield item
                    if isinstance(record, Chunk):
                        pending = (start, record, [])
                    elif self.damaged_at is None:
                        self.data_complete |= isinstance(record, DataEnd)
                        footer |= isinstance(record, Footer)
                        yield start, record
                start = end
            if pending is not None and (self.damaged_at is None or pending[0] < self.damaged_at):
                # the file was cut after a whole chunk, or among its message indexes
                item = self._chunk(*pending)
                if item is not None:
                    yield item

    def _chunk(self, offset: int, chunk, indexes):
        """(offset, ChunkRecords), or None after marking the chunk as the damage."""
        try:
            data = _decompress(chunk)
        except Exception as exc:  # noqa: BLE001 - zstd and lz4 raise their own error types
            self.damage(offset, f"the chunk at byte {offset} does not decompress ({type(exc).__name__}: {exc})")
            return None
        if len(data) != chunk.uncompressed_size or (chunk.uncompressed_crc and
                                                    zlib.crc32(data) != chunk.uncompressed_crc):
            self.damage(offset, f"the chunk at byte {offset} fails its size or CRC check")
            return None
        return offset, ChunkRecords(chunk, data, indexes)

    def _unreadable(self, f, start: int, exc: Exception) -> str:
        """Why the record at ``start`` could not be read, for a person."""
        from mcap.opcode import Opcode
        if start >= self.size:
            return f"the file ends at byte {start}, between two records, without its summary and footer"
        f.seek(start)
        try:
            kind = Opcode(f.read(1)[0]).name.lower().replace("_", " ") + " record"
        except ValueError:
            kind = "record"
        if self._runs_past_end(f, start):
            return f"the file ends inside the {kind} that begins at byte {start}"
        return f"the {kind} at byte {start} cannot be read ({type(exc).__name__}: {exc})"

    def _runs_past_end(self, f, start: int) -> bool:
        """True when the record at ``start`` (opcode, u64 length, content) would end beyond the file."""
        f.seek(start + 1)
        field_ = f.read(8)
        return len(field_) < 8 or start + 9 + int.from_bytes(field_, "little") > self.size


def read_log(path) -> RunLog:
    """Read a quattro-cosim MCAP log.

    Raises LogError when the file is missing, is not MCAP, or is an MCAP file
    another program wrote. A damaged or unfinished file is not an error: what
    could be read is returned with ``truncated`` set (``damaged_at`` says
    where the file's damage begins, see :class:`McapScan`).
    """
    from mcap.records import Attachment, Channel, Message, Metadata, Schema

    scan = McapScan(path)
    path = scan.path
    schemas_by_id: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    payloads: dict[int, list] = {}      # channel -> list of byte strings or (n, size) uint8 blocks
    times: dict[int, list] = {}
    metadata: dict[str, dict[str, str]] = {}
    attachments: dict[str, bytes] = {}
    problems: list[str] = []

    for offset, record in scan:
        if isinstance(record, ChunkRecords):
            try:
                others, parts = _split_chunk(record)
            except Exception as exc:  # noqa: BLE001 - indexes that do not fit the chunk's bytes
                scan.damage(offset, f"the chunk at byte {offset} does not match its message indexes "
                                    f"({type(exc).__name__}: {exc})")
                break
            for cid, payload, t in parts:
                payloads.setdefault(cid, []).append(payload)
                times.setdefault(cid, []).append(t)
            for r in others:
                if isinstance(r, Channel):
                    channels[r.id] = r
                elif isinstance(r, Schema):
                    schemas_by_id[r.id] = r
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
    if scan.problem:
        problems.append(f"{scan.problem}; read every complete record before it"
                        + (" (the data section is whole: no message is missing)" if scan.data_complete else ""))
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
            types = json.loads(ch.metadata.get("types", "null")) or ["Float64"] * len(ports)
            name = ch.topic.lstrip("/")
            try:
                values, typed = _decode(data, types)
            except ValueError:
                problems.append(f"{ch.topic}: messages do not match the schema; skipped")
                continue
            t = np.concatenate([np.asarray(x, dtype=np.int64).reshape(-1) for x in times[cid]]) if data else \
                np.zeros(0, dtype=np.int64)
            signals[name] = Signals(name, ports, units, t, values, list(types), typed)
        elif schema.name == "foxglove.Log" and data:
            events.extend(_decode_events(schema, _messages(data), np.concatenate(
                [np.asarray(x, dtype=np.int64).reshape(-1) for x in times[cid]]).tolist()))
    events.sort(key=lambda e: e.t_ns)
    return RunLog(path=path, signals=signals, events=events, metadata=metadata, attachments=attachments,
                  truncated=bool(problems), problems=problems, message_counts=counts,
                  damaged_at=scan.damaged_at)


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


def chunk_records(data: bytes) -> list:
    """The records in uncompressed chunk bytes, parsed by the ``mcap`` package (Schema, Channel, Message)."""
    from mcap.records import Chunk
    from mcap.stream_reader import breakup_chunk
    return breakup_chunk(Chunk(compression="", data=data, message_end_time=0, message_start_time=0,
                               uncompressed_crc=0, uncompressed_size=len(data)))


def _split_chunk(item: ChunkRecords) -> tuple[list, list]:
    """Cut a chunk into messages per channel: (n, size) blocks where messages have one size.

    Returns (others, parts): the chunk's other records (schemas and channels,
    which a writer puts in the chunk where they are first used), and
    (channel id, payload, log times) for its messages, where a payload is an
    (n, size) uint8 block or one byte string. Messages of a channel whose
    index is missing (cut off) are found by the ``mcap`` package's parser, in
    the bytes no index covers.
    """
    from mcap.records import Message
    data = item.data
    raw = np.frombuffer(data, dtype=np.uint8)
    parts = []
    covered = []                         # (start, end) of every indexed message record
    for index in item.indexes:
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
            parts.append((cid, raw[offsets[:, None] + _MESSAGE_DATA_AT + np.arange(sizes[0])], entries[:, 0]))
        else:
            parts.extend((cid, data[o + _MESSAGE_DATA_AT:o + _MESSAGE_DATA_AT + n], t) for o, n, t in
                         zip(offsets.tolist(), sizes.tolist(), entries[:, 0].tolist()))
    # the bytes no message covers hold the other records: let the library parse just those
    spans = np.concatenate(covered) if covered else np.zeros((0, 2), dtype=np.int64)
    spans = spans[np.argsort(spans[:, 0])]
    starts = np.concatenate([[0], spans[:, 1]])
    ends = np.concatenate([spans[:, 0], [len(data)]])
    others = []
    for a, b in zip(starts.tolist(), ends.tolist()):
        if b > a:
            for record in chunk_records(data[a:b]):
                if isinstance(record, Message):
                    parts.append((record.channel_id, record.data, record.log_time))
                else:
                    others.append(record)
    return others, parts


def _decode(parts: list, types: list[str]) -> tuple[np.ndarray, dict]:
    """The messages of a channel of ports of these types: float64 values (n, m) and the exact
    columns of the ports that are not Float64 (cosim.recording.schemas says how they are encoded)."""
    m = len(types)
    if schemas.slots_only(types):
        bits = _rows(parts, m)
        typed = {}
        for j, t in enumerate(types):
            if t in ("Int64", "Enumeration"):
                typed[j] = bits[:, j].view(np.int64).copy()
            elif t == "UInt64":
                typed[j] = bits[:, j].view(np.uint64).copy()
        # bits is this call's own array (_rows: a new concatenation), and the typed columns are
        # copies: their bits are overwritten in place by the values as floats
        values = bits
        for j, column in typed.items():
            values[:, j] = column
        return values, typed
    record = schemas.layout(types)
    if record is not None:
        raw = _fixed(parts, record.itemsize)
        records = np.ascontiguousarray(raw).view(record).reshape(-1)
        typed = {j: records[f"f{j}"].copy() for j, t in enumerate(types) if t != "Float64"}
        values = np.empty((len(records), m))
        for j in range(m):
            values[:, j] = records[f"f{j}"]
        return values, typed
    decoded = [schemas.decode_message(message, types) for message in _messages(parts)]
    values = np.full((len(decoded), m), np.nan)
    typed = {}
    for j, t in enumerate(types):
        column = [row[j] for row in decoded]
        if t in ("String", "Binary"):
            typed[j] = np.array(column, dtype=object)
            continue
        exact = np.array(column, dtype=schemas._NUMPY[t]) if column else np.zeros(0, dtype=schemas._NUMPY[t])
        values[:, j] = exact
        if t != "Float64":
            typed[j] = exact
    return values, typed


def _fixed(parts: list, size: int) -> np.ndarray:
    """(n, size) uint8 from messages of one size held as byte strings or (k, size) uint8 blocks."""
    blocks, loose = [], []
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
    return np.concatenate(blocks) if blocks else np.zeros((0, size), dtype=np.uint8)


def _rows(parts: list, n_fields: int) -> np.ndarray:
    """(n, n_fields) float64 (the bits of 8-byte fields) from CDR messages held as byte strings or
    (k, size) uint8 blocks."""
    raw = _fixed(parts, 4 + 8 * n_fields)[:, 4:]
    return np.ascontiguousarray(raw).view("<f8").reshape(len(raw), n_fields)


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

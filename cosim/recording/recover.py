"""Rewrite a damaged MCAP log as a valid, indexed one with every complete message it holds.

A run killed together with its log writer (``kill -9`` of the process group,
a power cut) leaves a file without summary or footer, often ending in a
chunk the writer never finished; a full disk cuts a file anywhere. Foxglove's
reader needs the footer and refuses such a file. :func:`recover_log` reads
the damaged file through the project's one salvage path
(cosim.recording.reader.McapScan: every record before the damage, chunks
decompressed and CRC-checked) and writes what it yields with the ``mcap``
package's Writer, which builds the chunks, message indexes and summary anew.

What is kept: every message in a chunk that was written whole (and every
message outside chunks), every schema, channel, metadata record and
attachment read before the damage, in file order, with their original
fields (channel topics and metadata, message log and publish times and
sequence numbers). Schema and channel ids are renumbered from 1 in the order
they first appear, as the Writer assigns them; messages follow their
channel. A chunk whose writer was killed before it was closed has no length
and is lost whole: its messages are not complete MCAP records. The
recovered file's Header keeps the original profile and says in its library
field that it was recovered; nothing is added to its metadata, so a file
whose data section was whole (a cut in the summary) recovers to the same
content.

The output is written to a temporary file beside it and renamed over the
target only when complete, so a failure leaves nothing half written and no
existing file is replaced unless asked (``force``).
"""
from __future__ import annotations

import os
import secrets
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import InputError, LogError, RunError
from cosim.recording.reader import ChunkRecords, McapScan, chunk_records


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover_log` kept, and where the damaged file's damage begins.

    Attributes
    ----------
    source, output : Path
    messages : int
        Messages written to ``output`` (every complete message of ``source``).
    messages_per_topic : dict of topic -> int
    schemas, channels, metadata, attachments : int
        Records of each kind written.
    damaged_at : int or None
        Byte offset in ``source`` where the damage begins; None when the file was whole.
    problem : str or None
        What was wrong at ``damaged_at``, one sentence.
    data_complete : bool
        ``source``'s data section was whole (damage only in its summary): no message was lost.
    last_log_time_ns : int or None
        Log time (ns) of the last complete message, in file order: the log is
        whole up to there. None when no message survived.
    source_size : int
        Size of ``source`` in bytes.
    skipped_messages : int
        Complete messages left out because their channel (or its schema) was
        lost, so that no reader could decode them; 0 in any file cut at one place.
    """

    source: Path
    output: Path
    messages: int
    messages_per_topic: dict[str, int]
    schemas: int
    channels: int
    metadata: int
    attachments: int
    damaged_at: int | None
    problem: str | None
    data_complete: bool
    last_log_time_ns: int | None
    source_size: int
    skipped_messages: int = 0

    @property
    def damaged(self) -> bool:
        return self.damaged_at is not None

    def as_json(self) -> dict:
        """Plain JSON values (byte offsets, ns)."""
        return {"source": str(self.source), "output": str(self.output), "messages": self.messages,
                "messages_per_topic": dict(self.messages_per_topic), "schemas": self.schemas,
                "channels": self.channels, "metadata": self.metadata, "attachments": self.attachments,
                "damaged": self.damaged, "damaged_at_byte": self.damaged_at, "problem": self.problem,
                "data_complete": self.data_complete, "last_log_time_ns": self.last_log_time_ns,
                "source_size_bytes": self.source_size, "skipped_messages": self.skipped_messages}


def recover_log(source, output, *, force: bool = False, chunk_size: int = 1 << 20) -> Recovery:
    """Write every complete record of the MCAP file ``source`` to a valid, indexed MCAP file ``output``.

    ``chunk_size`` (bytes, uncompressed) bounds the output's zstd chunks.
    Raises InputError when ``source`` is missing or not MCAP, when ``output``
    is ``source``, exists (unless ``force``) or cannot be written; RunError
    when writing fails part way (``output`` is then left as it was).
    """
    source, output = Path(source), Path(output)
    try:
        scan = McapScan(source)
    except LogError as exc:            # a missing or foreign file is the caller's mistake
        raise InputError(f"{exc}; give the damaged .mcap log to recover") from None
    _check_output(source, output, force)
    # beside the target, so that the rename is atomic; "x" mode, so that the umask sets its permissions
    tmp = output.with_name(f".{output.name}.{secrets.token_hex(4)}.part")
    try:
        f = open(tmp, "xb")
    except OSError as exc:
        raise InputError(f"cannot write {output}: {exc.strerror or exc}") from None
    try:
        with f:
            result = _rewrite(scan, f, chunk_size)
        os.replace(tmp, output)
    except OSError as exc:
        raise RunError(f"writing {output} failed: {exc.strerror or exc}; it is left as it was") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return Recovery(source=source, output=output, source_size=scan.size, damaged_at=scan.damaged_at,
                    problem=scan.problem, data_complete=scan.data_complete, **result)


def recover_command(log) -> str:
    """The command a person runs to recover ``log`` (for messages that suggest it)."""
    log = Path(log)
    return f"cosim log recover {log} -o {default_output(log)}"


def default_output(source) -> Path:
    """Where ``cosim log recover`` writes by default: ``NAME.recovered.mcap`` beside ``NAME.mcap``."""
    source = Path(source)
    return source.with_name(f"{source.stem}.recovered.mcap")


def _check_output(source: Path, output: Path, force: bool) -> None:
    if output.is_dir():
        raise InputError(f"the output {output} is a directory; give a file name such as "
                         f"{output / default_output(source).name}")
    if output.exists() and os.path.samefile(source, output):
        raise InputError(f"the output {output} is the damaged file itself; give another file name")
    if (output.exists() or output.is_symlink()) and not force:
        raise InputError(f"the output {output} exists; give another name, or --force to replace it")
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot write {output}: cannot create {output.parent} ({exc.strerror or exc})") from None


def _rewrite(scan: McapScan, f, chunk_size: int) -> dict:
    """Copy the records ``scan`` yields to an mcap Writer on ``f``; the counts for Recovery."""
    from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
    from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

    writer = Writer(f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    started = False
    schema_ids: dict[int, int] = {0: 0}         # original id -> id in the output; 0 is "no schema"
    channel_ids: dict[int, int] = {}
    topics: dict[int, str] = {}
    per_topic: Counter = Counter()
    counts = Counter()
    last_time = None
    skipped = 0

    def start(profile: str = "", library: str = "") -> None:
        nonlocal started
        if not started:
            note = f"recovered by quattro-cosim with {LIBRARY_IDENTIFIER}"
            writer.start(profile=profile, library=f"{library}; {note}" if library else note)
            started = True

    def add(record) -> None:
        nonlocal last_time, skipped
        if isinstance(record, Message):
            cid = channel_ids.get(record.channel_id)
            if cid is None:           # its channel record was lost: no reader could decode it
                skipped += 1
                return
            writer.add_message(cid, record.log_time, record.data, record.publish_time, record.sequence)
            per_topic[topics[cid]] += 1
            last_time = record.log_time
        elif isinstance(record, Schema):
            if record.id not in schema_ids:     # schemas and channels repeat in the summary
                schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
                counts["schemas"] += 1
        elif isinstance(record, Channel):
            if record.id not in channel_ids and record.schema_id in schema_ids:
                cid = writer.register_channel(record.topic, record.message_encoding, schema_ids[record.schema_id],
                                              dict(record.metadata))
                channel_ids[record.id] = cid
                topics[cid] = record.topic
                counts["channels"] += 1

    for offset, record in scan:
        if isinstance(record, Header):
            start(record.profile, record.library)
            continue
        start()
        if isinstance(record, ChunkRecords):
            try:
                inner = chunk_records(record.data)
            except Exception as exc:  # noqa: BLE001 - a chunk whose CRC matched but whose records do not parse
                scan.damage(offset, f"the chunk at byte {offset} holds records that cannot be read "
                                    f"({type(exc).__name__}: {exc})")
                break
            for r in inner:
                add(r)
        elif isinstance(record, Metadata):
            writer.add_metadata(record.name, dict(record.metadata))
            counts["metadata"] += 1
        elif isinstance(record, Attachment):
            writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type,
                                  bytes(record.data))
            counts["attachments"] += 1
        else:
            add(record)               # indexes, statistics and the like are rebuilt by the Writer
    start()
    writer.finish()
    return {"messages": sum(per_topic.values()), "messages_per_topic": dict(per_topic),
            "schemas": counts["schemas"], "channels": counts["channels"], "metadata": counts["metadata"],
            "attachments": counts["attachments"], "last_log_time_ns": last_time, "skipped_messages": skipped}

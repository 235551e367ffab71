"""The recorder: an observer that writes every signal of a run to MCAP.

It only reads the master's output buffers. Each participant's outputs go to
topic ``/<participant>`` at that participant's communication rate (see
cosim.recording.schemas for the encoding); a plant FMU that communicates at
its physics step is recorded at every physics step.

Writing is batched. At a communication point the recorder only copies the
outputs into preallocated arrays; every ``batch_s`` of simulated time (and
before any event, and at the end) it packs the batch, per channel one
``tobytes`` of an array of messages, and hands it to a sink
(cosim.recording.sink) that merges the channels in time order and writes one
message at a time. By default the sink runs in a child process, so the
writer's own cost runs on another core; the plant decodes its kept physics
steps in one vectorised pass per batch. With a scene source (the plant),
the robot is drawn for Foxglove: ``/scene`` (foxglove.SceneUpdate: one
entity per body, locked to its frame, re-sent every second of simulated time
so a viewer that seeks still has it) and ``/tf`` (foxglove.FrameTransforms, world -> body, at
the display rate). Events (faults, interrupts, the end of the run) go to
``/events`` as foxglove.Log.

Nothing recorded is lost: the file is written in compressed chunks through
foxglove-sdk's MCAP writer, the current chunk is flushed every
``flush_every_s`` of simulated time, and the file is closed with its summary
on every way out of a run (end, fault, Ctrl-C, exception), after the pending
batch. After a hard kill the file has no summary, but every chunk flushed
before it can be read by a linear scan (cosim.recording.reader does that and
reports the log as truncated); what is lost is at most the last
``flush_every_s`` of simulated time.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.errors import InputError
from cosim.master.compiled import MAX_SEGMENT
from cosim.master.execution import Observer
from cosim.recording import schemas
from cosim.recording.sink import open_sink


@dataclass(frozen=True)
class Scene:
    """What the recorder draws: ``participant``'s outputs ``pose_outputs`` carry, per frame of
    ``description["frames"]``, x, y, z (m), qw, qx, qy, qz in the base frame, in that order;
    ``description["shapes"]`` are fixed to the frames (cosim.models.quattro_mjcf.scene says how)."""

    participant: str
    pose_outputs: tuple[str, ...]
    description: dict


def scene_of(participant) -> Scene | None:
    """The drawing a participant ships, or None: an FMU whose ``resources/scene.json`` has
    ``frames``, ``shapes`` and ``pose_outputs`` (the block of outputs ``NAME[i,k]`` holding frame
    i's pose, k = 1..7), as the plant FMU does (cosim.models.quattro_mjcf.scene)."""
    from cosim.errors import BadFMUError
    resource = getattr(participant, "resource", None)
    if resource is None:
        return None
    try:
        description = json.loads(resource("scene.json"))
    except (BadFMUError, ValueError):
        return None
    prefix, frames = description.get("pose_outputs"), description.get("frames", [])
    if not prefix or not frames:
        return None
    names = tuple(f"{prefix}[{i + 1},{k + 1}]" for i in range(len(frames)) for k in range(7))
    return Scene(participant.name, names, description)


class Recorder(Observer):
    """Record a run to an MCAP file.

    Parameters
    ----------
    path : path-like
        Output file; its directory must exist or be creatable.
    metadata : dict of name -> dict of str -> str
        Extra MCAP metadata records (the resolved scenario, versions, ...).
    attachments : iterable of (name, media_type, bytes)
    scene : Scene, optional
        The 3D drawing (the plant's bodies and the outputs of their poses).
    scene_rate_hz : float
        Rate of ``/tf`` messages.
    participants : iterable of str, optional
        Which participants to record (default: all).
    flush_every_s : float
        Simulated time between chunk flushes (bounds the loss after a kill).
    batch_s : float
        Simulated time between batch writes (see the module docstring).
    compression : "lz4" (default), "zstd" or "none"
        Of the chunks. Measured on Simulation 1's messages (benchmarks/bench_recording.py, 5000
        messages per simulated second): the writer spends about 2.4 us a message with lz4, 4.8
        with zstd, 2.0 with none, for 0.88, 0.79 and 1.36 MB per simulated second; lz4 keeps
        the writer at a quarter of the plant's own cost, which is what bounds a run.
    writer : "auto", "process" or "inline"
        Where the MCAP writer runs (cosim.recording.sink.open_sink).
    tee : optional
        A second consumer of everything the log receives (the live server, cosim.live): an
        object with ``open()``, called where the writer runs, that returns the consumer
        (cosim.recording.sink.Tee), and ``opened(info)``, called here once it is up with what
        it reported. It changes nothing in the log.
    """

    def __init__(self, path, *, metadata=None, attachments=(), scene=None, scene_rate_hz: float = 30.0,
                 participants=None, flush_every_s: float = 1.0, chunk_size: int = 1 << 20,
                 compression: str = "lz4", batch_s: float = 0.05, writer: str = "auto", tee=None):
        self.path = Path(path)
        self.metadata = dict(metadata or {})
        self.attachments = list(attachments)
        self.scene = scene
        self.scene_rate_hz = float(scene_rate_hz)
        self.only = None if participants is None else set(participants)
        self.flush_every_ns = int(flush_every_s * 1e9)
        self.batch_ns = max(1, int(batch_s * 1e9))
        self.chunk_size = int(chunk_size)
        if compression not in ("zstd", "lz4", "none"):
            raise InputError(f"compression {compression!r} is not zstd, lz4 or none")
        self.compression = compression
        self.writer = writer
        self.tee = tee
        self.messages = 0
        self._sink = None
        self._extra = []            # channels other observers write (add_channel): [spec, sink index, queue]
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "ab"):
                pass
        except OSError as exc:
            raise InputError(f"cannot write the log {self.path}: {exc.strerror or exc}") from None

    # -- opening ------------------------------------------------------------------------
    def start(self, system, t_ns: int) -> None:
        if sys.byteorder != "little":   # the CDR header says little endian; rows are written raw
            raise InputError("the recorder needs a little-endian machine")
        self.system = system
        self._sink = open_sink(str(self.path), self.chunk_size, self.compression, self.writer,
                               also=self.tee.open if self.tee is not None else None)
        sink = self._sink
        dt = system.master_step_ns
        batch_stride = max(1, self.batch_ns // dt)
        recorded = [p for p in system.participants if self.only is None or p.name in self.only]
        scene_cols = self._scene_columns(system)
        # one buffer per channel; per phase the (buffer, columns) pairs to copy
        self._buffers, self._channels = [], []
        self._by_phase = [[] for _ in system.schedule]
        for p in recorded:
            slot = system.slots[p.name]
            hidden = set(scene_cols.tolist()) if self.scene is not None and p.name == self.scene.participant else set()
            keep = [i for i in range(slot.n_out) if slot.out_offset + i not in hidden]
            kept_ports = [p.outputs[i] for i in keep]
            index = sink.channel(f"/{p.name}", schemas.schema_name(p.name), schemas.ENCODING_SCHEMA,
                                 schemas.message_definition(p.name, kept_ports).encode(), schemas.ENCODING_MESSAGE,
                                 schemas.channel_metadata(kept_ports))
            types = [port.type for port in kept_ports]
            if schemas.slots_only(types):      # the message is the row of slots: one copy of their bits
                packed = np.dtype([("header", "V4"), ("values", "<u8", (len(kept_ports),))])
            else:                              # a record of typed fields, or (strings) one message at a time
                packed = schemas.layout(types)
            # a batch is written at the first block end past its time (cosim.master.compiled)
            capacity = batch_stride // slot.stride + 2 + MAX_SEGMENT
            buf = _Buffer(np.empty((capacity, len(kept_ports))), np.empty(capacity, dtype=np.int64), index, packed,
                          types)
            cols = slot.out_offset + np.array(keep, dtype=np.intp)
            if any(port.type in ("String", "Binary") for port in kept_ports):
                buf.object_cols = cols.tolist()
                buf.objects = [None] * capacity
            # a slice where the kept outputs are contiguous (every project FMU): a view, not a gather
            if len(cols) and cols[-1] - cols[0] + 1 == len(cols):
                cols = slice(int(cols[0]), int(cols[-1]) + 1)
            self._buffers.append(buf)
            self._channels.append((buf, cols, slot.stride))
            for phase in range(len(system.schedule)):
                if phase % slot.stride == 0:
                    self._by_phase[phase].append((buf, cols))
        if self.scene is not None:
            sink.scene(self.scene.description)
            self._scene_cols = scene_cols
            self._scene_stride = max(1, round(1e9 / self.scene_rate_hz / dt))
            self._scene_stride -= self._scene_stride % system.slots[self.scene.participant].stride
            self._scene_stride = max(self._scene_stride, system.slots[self.scene.participant].stride)
        else:
            self._scene_stride = 0
        self._scene_times, self._scene_poses = [], []
        self._batch_stride = batch_stride
        self._next_batch_k = batch_stride
        self._next_flush_ns = self.flush_every_ns
        self._k = 0
        for extra in self._extra:
            extra[1] = sink.channel(*extra[0])
        self._write_metadata(system)
        for name, media_type, data in self.attachments:
            sink.attach(t_ns, name, media_type, data)
        self.event(t_ns, "info", f"run started: participants {', '.join(p.name for p in system.participants)}; "
                                 f"master step {dt} ns")
        if self.tee is not None:        # its channels are all registered: it serves from now on
            self.tee.opened(getattr(sink, "info", None))

    def _scene_columns(self, system) -> np.ndarray:
        """Positions in the output buffer of the scene's pose outputs, frame by frame (n_frames * 7)."""
        if self.scene is None:
            return np.zeros(0, dtype=np.intp)
        return np.array([system.signal(self.scene.participant, name) for name in self.scene.pose_outputs],
                        dtype=np.intp)

    def _write_metadata(self, system) -> None:
        # what made the run, and nothing of when: the same scenario, seed and engine give the same bytes
        # (a rerun checks with sha256sum); the file's own time stamps say when it was written
        from cosim import __version__
        from cosim.provenance import git_revision, package_versions
        marker = {"format_version": schemas.LOG_FORMAT_VERSION, "cosim_version": __version__,
                  "git_revision": git_revision(), "master_step_ns": str(system.master_step_ns),
                  "participants": json.dumps([p.name for p in system.participants]),
                  "connections": json.dumps([str(c) for c in system.connections]),
                  "steps_ns": json.dumps({p.name: int(p.step_ns) for p in system.participants})}
        self._sink.metadata(schemas.LOG_MARKER, marker)
        self._sink.metadata("versions", package_versions())
        for p in system.participants:
            info = {str(k): str(v) for k, v in p.describe().items()}
            if info:
                self._sink.metadata(f"participant.{p.name}", info)
        for name, record in self.metadata.items():
            self._sink.metadata(name, {str(k): _text(v) for k, v in record.items()})

    # -- the hot path -------------------------------------------------------------------
    def sample(self, t_ns: int, phase: int) -> None:
        outputs = self.system.outputs
        for buf, cols in self._by_phase[phase]:
            n = buf.n
            buf.values[n] = outputs[cols]
            buf.times[n] = t_ns
            if buf.objects is not None:
                objects = self.system.objects
                buf.objects[n] = [objects[c] for c in buf.object_cols]
            buf.n = n + 1
        k = self._k
        if self._scene_stride and k % self._scene_stride == 0:
            self._scene_times.append(t_ns)
            self._scene_poses.append(outputs[self._scene_cols].reshape(-1, 7))
        self._k = k + 1
        if self._k % self._batch_stride == 0:
            self._write_batch(t_ns)

    def sample_block(self, t_ns: np.ndarray, phases: np.ndarray, rows: np.ndarray) -> None:
        """The exchanges at ``t_ns`` (n,) as rows (n, all outputs) of the master's buffer, in time order."""
        if not len(t_ns):
            return
        for buf, cols, stride in self._channels:
            n = buf.n
            if stride == 1:
                m = len(t_ns)
                buf.values[n:n + m] = rows[:, cols]
                buf.times[n:n + m] = t_ns
            else:
                # the rows it communicates at (phase % stride == 0): every stride-th from the first,
                # as the phases are consecutive master steps mod the hyperperiod, which every
                # stride divides (cosim.master.execution); only the channel's columns of them
                on = slice((-int(phases[0])) % stride, None, stride)
                values = rows[on, cols]
                m = len(values)
                buf.values[n:n + m] = values
                buf.times[n:n + m] = t_ns[on]
            buf.n = n + m
        if self._scene_stride:
            first = (-self._k) % self._scene_stride        # the exchanges k with k % scene stride == 0
            if first < len(t_ns):
                on = slice(first, None, self._scene_stride)
                self._scene_times.extend(t_ns[on].tolist())
                self._scene_poses.extend(rows[on, self._scene_cols].reshape(-1, len(self._scene_cols) // 7, 7))
        self._k += len(t_ns)
        if self._k >= self._next_batch_k:
            self._write_batch(int(t_ns[-1]))
            self._next_batch_k = (self._k // self._batch_stride + 1) * self._batch_stride

    # -- channels of other observers ------------------------------------------------------
    def add_channel(self, topic: str, schema_name: str, schema_encoding: str, schema: bytes, message_encoding: str,
                    metadata: dict | None = None) -> int:
        """A channel for messages another observer makes (a camera's images, say); returns the handle
        :meth:`write` takes. May be called before :meth:`start` (the channel opens with the log)."""
        spec = (topic, schema_name, schema_encoding, bytes(schema), message_encoding,
                {str(k): str(v) for k, v in (metadata or {}).items()})
        self._extra.append([spec, None if self._sink is None else self._sink.channel(*spec), []])
        return len(self._extra) - 1

    def write(self, handle: int, t_ns: int, payload: bytes) -> None:
        """One message (its encoded bytes) on a channel of :meth:`add_channel` at log time ``t_ns``; it goes
        to the file with the next batch, in time order with the signals."""
        self._extra[handle][2].append((int(t_ns), bytes(payload)))

    def _write_batch(self, t_ns: int) -> None:
        """Pack everything buffered and hand it to the sink."""
        streams = []
        for buf in self._buffers:
            if buf.n:
                streams.append(_pack(buf))
                buf.n = 0
        for extra in self._extra:
            if extra[2] and extra[1] is not None:
                times = np.array([t for t, _ in extra[2]], dtype=np.int64)
                streams.append((extra[1], times, [p for _, p in extra[2]], None))
                extra[2] = []
        if streams or self._scene_times:
            self.messages += self._sink.batch(streams, self._scene_times, self._scene_poses)
            self._scene_times, self._scene_poses = [], []
        if t_ns >= self._next_flush_ns:
            self._sink.flush()
            self._next_flush_ns = t_ns + self.flush_every_ns

    # -- events and closing -------------------------------------------------------------
    def event(self, t_ns: int, level: str, message: str) -> None:
        if self._sink is None:
            return
        if hasattr(self, "_buffers"):
            self._write_batch(-1)       # keep the file in time order: signals up to now first
        self._sink.event(t_ns, level, message)

    def stop(self, t_ns: int, reason: str) -> None:
        if self._sink is None:
            return
        try:
            self._write_batch(t_ns)
            self.event(t_ns, "info", f"run ended at t = {t_ns * 1e-9:.6f} s: {reason}")
            self._sink.metadata("result", {"stop_reason": reason, "t_end_ns": str(t_ns),
                                           "messages": str(self.messages)})
        finally:
            self._sink.close()
            self._sink = None


class _Buffer:
    """Rows of one channel waiting for the next batch: slots, times, and (String and Binary
    ports) the objects of each row."""

    __slots__ = ("values", "times", "n", "index", "packed", "types", "objects", "object_cols")

    def __init__(self, values, times, index, packed, types):
        self.values, self.times, self.n, self.index, self.packed = values, times, 0, index, packed
        self.types = types
        self.objects = self.object_cols = None


def _pack(buf: _Buffer):
    """(channel index, times, messages, message size): CDR messages back to back in one bytes object,
    or (size None) a list of messages of varying size."""
    n = buf.n
    times, rows = buf.times[:n].copy(), buf.values[:n]
    if buf.packed is None:
        # each row's objects are those of every kept port, by position (None for the numbers)
        messages = [schemas.encode_message(rows[r], buf.objects[r], buf.types) for r in range(n)]
        return buf.index, times, messages, None
    if buf.packed.names == ("header", "values"):
        arr = np.empty(n, dtype=buf.packed)
        arr["header"] = schemas.CDR_HEADER
        arr["values"] = rows.view(np.uint64)
    else:
        arr = schemas.pack_records(rows, buf.types, buf.packed)
    return buf.index, times, arr.tobytes(), buf.packed.itemsize


def _text(value) -> str:
    return value if isinstance(value, str) else json.dumps(value)

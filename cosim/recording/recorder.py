"""The recorder: an observer that writes every signal of a run to MCAP.

It only reads the master's output buffers. Each participant's outputs go to
topic ``/<participant>`` at that participant's own rate (see
cosim.recording.schemas for the encoding): its communication rate, or, for a
participant that runs several internal steps per communication step and
keeps their outputs (``keep_samples`` / ``drain_samples``: the plant's physics
steps), every internal step.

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
from pathlib import Path

import numpy as np

from cosim.errors import InputError
from cosim.master.compiled import MAX_SEGMENT
from cosim.master.execution import Observer
from cosim.recording import schemas
from cosim.recording.sink import open_sink


class Recorder(Observer):
    """Record a run to an MCAP file.

    Parameters
    ----------
    path : path-like
        Output file; its directory must exist or be creatable.
    metadata : dict of name -> dict of str -> str
        Extra MCAP metadata records (the resolved scenario, versions, ...).
    attachments : iterable of (name, media_type, bytes)
    scene : object with ``visual_bodies()`` and ``body_poses()``, optional
        Source of the 3D drawing (the plant).
    scene_rate_hz : float
        Rate of ``/tf`` messages.
    participants : iterable of str, optional
        Which participants to record (default: all).
    flush_every_s : float
        Simulated time between chunk flushes (bounds the loss after a kill).
    batch_s : float
        Simulated time between batch writes (see the module docstring).
    writer : "auto", "process" or "inline"
        Where the MCAP writer runs (cosim.recording.sink.open_sink).
    """

    def __init__(self, path, *, metadata=None, attachments=(), scene=None, scene_rate_hz: float = 30.0,
                 participants=None, flush_every_s: float = 1.0, chunk_size: int = 1 << 20,
                 compression: str = "zstd", batch_s: float = 0.05, writer: str = "auto"):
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
        self.messages = 0
        self._sink = None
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
        self._sink = open_sink(str(self.path), self.chunk_size, self.compression, self.writer)
        sink = self._sink
        dt = system.master_step_ns
        batch_stride = max(1, self.batch_ns // dt)
        recorded = [p for p in system.participants if self.only is None or p.name in self.only]
        # one buffer per channel; per phase the (buffer, output view) pairs to copy
        self._buffers, self._drained, self._channels = [], [], []
        self._by_phase = [[] for _ in system.schedule]
        for p in recorded:
            index = sink.channel(f"/{p.name}", schemas.schema_name(p.name), schemas.ENCODING_SCHEMA,
                                 schemas.message_definition(p.name, p.outputs).encode(), schemas.ENCODING_MESSAGE,
                                 schemas.channel_metadata(p.outputs))
            packed = np.dtype([("header", "V4"), ("values", "<f8", (len(p.outputs),))])
            if callable(getattr(p, "drain_samples", None)):
                p.keep_samples(True)
                self._drained.append((p, index, packed))
                continue
            slot = system.slots[p.name]
            # a batch is written at the first block end past its time (cosim.master.compiled)
            capacity = batch_stride // slot.stride + 2 + MAX_SEGMENT
            buf = _Buffer(np.empty((capacity, len(p.outputs))), np.empty(capacity, dtype=np.int64), index, packed)
            self._buffers.append(buf)
            self._channels.append((buf, slot.out_offset, slot.out_offset + slot.n_out, slot.stride))
            view = system.output_view(p.name)
            for phase in range(len(system.schedule)):
                if phase % slot.stride == 0:
                    self._by_phase[phase].append((buf, view))
        if self.scene is not None:
            sink.scene(list(self.scene.visual_bodies()))
        self._scene_stride = max(1, round(1e9 / self.scene_rate_hz / dt)) if self.scene is not None else 0
        self._scene_times, self._scene_poses = [], []
        # on the compiled engine the scene is drawn from the live plant: at these times
        self.live_every_ns = self._scene_stride * dt if self._scene_stride else None
        self._batch_stride = batch_stride
        self._next_batch_k = batch_stride
        self._next_flush_ns = self.flush_every_ns
        self._k = 0
        self._write_metadata(system)
        for name, media_type, data in self.attachments:
            sink.attach(t_ns, name, media_type, data)
        self.event(t_ns, "info", f"run started: participants {', '.join(p.name for p in system.participants)}; "
                                 f"master step {dt} ns")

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
        for buf, view in self._by_phase[phase]:
            n = buf.n
            buf.values[n] = view
            buf.times[n] = t_ns
            buf.n = n + 1
        k = self._k
        if self._scene_stride and k % self._scene_stride == 0:
            self._scene_times.append(t_ns)
            self._scene_poses.append(self.scene.body_poses())
        self._k = k + 1
        if self._k % self._batch_stride == 0:
            self._write_batch(t_ns)

    def sample_block(self, t_ns: np.ndarray, phases: np.ndarray, rows: np.ndarray) -> None:
        """The exchanges at ``t_ns`` (n,) as rows (n, all outputs) of the master's buffer, in time order."""
        for buf, lo, hi, stride in self._channels:
            n = buf.n
            if stride == 1:
                m = len(t_ns)
                buf.values[n:n + m] = rows[:, lo:hi]
                buf.times[n:n + m] = t_ns
            else:
                on = phases % stride == 0
                m = int(np.count_nonzero(on))
                buf.values[n:n + m] = rows[on, lo:hi]
                buf.times[n:n + m] = t_ns[on]
            buf.n = n + m
        self._k += len(t_ns)
        if self._k >= self._next_batch_k:
            self._write_batch(int(t_ns[-1]))
            self._next_batch_k = (self._k // self._batch_stride + 1) * self._batch_stride

    def sample_live(self, t_ns: int, phase: int) -> None:
        """At ``live_every_ns``: the robot's pose for the scene."""
        self._scene_times.append(t_ns)
        self._scene_poses.append(self.scene.body_poses())

    def _write_batch(self, t_ns: int) -> None:
        """Pack everything buffered and hand it to the sink."""
        streams = []
        for buf in self._buffers:
            if buf.n:
                streams.append(_pack(buf.index, buf.times[:buf.n].copy(), buf.values[:buf.n], buf.packed))
                buf.n = 0
        for p, index, packed in self._drained:
            times, rows = p.drain_samples()
            if len(times):
                streams.append(_pack(index, times, rows, packed))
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
            for p, _, _ in self._drained:
                p.keep_samples(False)
            self._sink.close()
            self._sink = None


class _Buffer:
    """Rows of one channel waiting for the next batch."""

    __slots__ = ("values", "times", "n", "index", "packed")

    def __init__(self, values, times, index, packed):
        self.values, self.times, self.n, self.index, self.packed = values, times, 0, index, packed


def _pack(index: int, times, rows, packed):
    """(channel index, times, bytes of all messages, message size): CDR messages back to back."""
    arr = np.empty(len(times), dtype=packed)
    arr["header"] = schemas.CDR_HEADER
    arr["values"] = rows
    return index, times, arr.tobytes(), packed.itemsize


def _text(value) -> str:
    return value if isinstance(value, str) else json.dumps(value)

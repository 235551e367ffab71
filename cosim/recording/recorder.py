"""The recorder: an observer that writes every signal of a run to MCAP.

It only reads the master's output buffers. Each participant's outputs go to
topic ``/<participant>`` at that participant's own communication rate (see
cosim.recording.schemas for the encoding). With a scene source (the plant),
the robot is drawn for Foxglove: ``/scene`` (foxglove.SceneUpdate: one
entity per body, locked to its frame, re-sent every second so a viewer that
seeks still has it) and ``/tf`` (foxglove.FrameTransforms, world -> body, at
the display rate). Events (faults, interrupts, the end of the run) go to
``/events`` as foxglove.Log.

Nothing recorded is lost: the file is written in compressed chunks through
foxglove-sdk's MCAP writer, the current chunk is flushed every
``flush_every_s`` of simulated time, and the file is closed with its summary
on every way out of a run (end, fault, Ctrl-C, exception). After a hard kill
the file has no summary, but every chunk flushed before it can be read by a
linear scan (cosim.recording.reader does that and reports the log as
truncated).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from cosim.errors import InputError
from cosim.master.execution import Observer
from cosim.recording import schemas

_LEVELS = {"debug": "Debug", "info": "Info", "warning": "Warning", "error": "Error", "fatal": "Fatal"}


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
    """

    def __init__(self, path, *, metadata=None, attachments=(), scene=None, scene_rate_hz: float = 30.0,
                 participants=None, flush_every_s: float = 1.0, chunk_size: int = 1 << 20,
                 compression: str = "zstd"):
        self.path = Path(path)
        self.metadata = dict(metadata or {})
        self.attachments = list(attachments)
        self.scene = scene
        self.scene_rate_hz = float(scene_rate_hz)
        self.only = None if participants is None else set(participants)
        self.flush_every_ns = int(flush_every_s * 1e9)
        self.chunk_size = int(chunk_size)
        if compression not in ("zstd", "lz4", "none"):
            raise InputError(f"compression {compression!r} is not zstd, lz4 or none")
        self.compression = compression
        self.messages = 0
        self._writer = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, "ab"):
                pass
        except OSError as exc:
            raise InputError(f"cannot write the log {self.path}: {exc.strerror or exc}") from None

    # -- opening ------------------------------------------------------------------------
    def start(self, system, t_ns: int) -> None:
        import foxglove
        import foxglove.channels as fc
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions

        if sys.byteorder != "little":   # the CDR header says little endian; rows are written raw
            raise InputError("the recorder needs a little-endian machine")
        self.system = system
        self._ctx = foxglove.Context()
        compression = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, "none": None}[self.compression]
        options = MCAPWriteOptions(compression=compression, chunk_size=self.chunk_size,
                                   compression_threads=0)
        try:
            self._writer = foxglove.open_mcap(str(self.path), allow_overwrite=True, context=self._ctx,
                                              writer_options=options)
        except Exception as exc:
            raise InputError(f"cannot write the log {self.path}: {exc}") from None

        recorded = [p for p in system.participants if self.only is None or p.name in self.only]
        self._channels = {}
        for p in recorded:
            schema = foxglove.Schema(name=schemas.schema_name(p.name), encoding=schemas.ENCODING_SCHEMA,
                                     data=schemas.message_definition(p.name, p.outputs).encode())
            ch = foxglove.Channel(f"/{p.name}", schema=schema, message_encoding=schemas.ENCODING_MESSAGE,
                                  context=self._ctx, metadata=schemas.channel_metadata(p.outputs))
            self._channels[p.name] = ch
        self._events = fc.LogChannel("/events", context=self._ctx)
        if self.scene is not None:
            self._scene_ch = fc.SceneUpdateChannel("/scene", context=self._ctx)
            self._tf_ch = fc.FrameTransformsChannel("/tf", context=self._ctx)
            self._bodies = list(self.scene.visual_bodies())
            self._scene_msg = _scene_update(self._bodies)
        # per phase: (log function, output view) of the participants that communicate then
        self._by_phase = []
        for plain, feeds in system.schedule:
            row = []
            for slot in plain + feeds:
                ch = self._channels.get(slot.participant.name)
                if ch is not None:
                    row.append((ch.base.log, system.output_view(slot.participant.name)))
            self._by_phase.append(row)
        dt = system.master_step_ns
        self._scene_stride = max(1, round(1e9 / self.scene_rate_hz / dt)) if self.scene is not None else 0
        self._scene_refresh = max(1, round(1e9 / dt))
        self._flush_stride = max(1, self.flush_every_ns // dt)
        self._k = 0

        self._write_metadata(system)
        for name, media_type, data in self.attachments:
            self._writer.attach(log_time=t_ns, create_time=time.time_ns(), name=name, media_type=media_type,
                                data=data)
        self.event(t_ns, "info", f"run started: participants {', '.join(p.name for p in system.participants)}; "
                                 f"master step {dt} ns")

    def _write_metadata(self, system) -> None:
        from cosim import __version__
        from cosim.provenance import git_revision, package_versions
        marker = {"format_version": schemas.LOG_FORMAT_VERSION, "cosim_version": __version__,
                  "git_revision": git_revision(), "master_step_ns": str(system.master_step_ns),
                  "participants": json.dumps([p.name for p in system.participants]),
                  "connections": json.dumps([str(c) for c in system.connections]),
                  "steps_ns": json.dumps({p.name: int(p.step_ns) for p in system.participants}),
                  "created_unix_ns": str(time.time_ns())}
        self._writer.write_metadata(schemas.LOG_MARKER, marker)
        self._writer.write_metadata("versions", package_versions())
        for p in system.participants:
            info = {str(k): str(v) for k, v in p.describe().items()}
            if info:
                self._writer.write_metadata(f"participant.{p.name}", info)
        for name, record in self.metadata.items():
            self._writer.write_metadata(name, {str(k): _text(v) for k, v in record.items()})

    # -- the hot path -------------------------------------------------------------------
    def sample(self, t_ns: int, phase: int) -> None:
        header = schemas.CDR_HEADER
        for log, view in self._by_phase[phase]:
            log(header + view.tobytes(), t_ns, None)
        self.messages += len(self._by_phase[phase])
        k = self._k
        if self._scene_stride and k % self._scene_stride == 0:
            if k % self._scene_refresh == 0:
                self._scene_ch.log(self._scene_msg, log_time=t_ns)
            self._tf_ch.log(_transforms(self._bodies, self.scene.body_poses(), t_ns), log_time=t_ns)
            self.messages += 1
        if k and k % self._flush_stride == 0:
            self._writer.flush()
        self._k = k + 1

    # -- events and closing -------------------------------------------------------------
    def event(self, t_ns: int, level: str, message: str) -> None:
        from foxglove.messages import Log, LogLevel, Timestamp
        if self._writer is None:
            return
        msg = Log(timestamp=Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000),
                  level=getattr(LogLevel, _LEVELS.get(level, "Info")), message=message, name="cosim")
        self._events.log(msg, log_time=t_ns)

    def stop(self, t_ns: int, reason: str) -> None:
        if self._writer is None:
            return
        self.event(t_ns, "info", f"run ended at t = {t_ns * 1e-9:.6f} s: {reason}")
        self._writer.write_metadata("result", {"stop_reason": reason, "t_end_ns": str(t_ns),
                                               "messages": str(self.messages)})
        self._writer.close()
        self._writer = None


def _text(value) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def _scene_update(bodies):
    """One frame-locked entity per body, drawn in the body's own frame."""
    from foxglove.messages import (Color, CubePrimitive, CylinderPrimitive, Pose, Quaternion, SceneEntity,
                                   SceneUpdate, SpherePrimitive, Vector3)
    entities = []
    for body in bodies:
        rgba = body.get("rgba", (0.6, 0.6, 0.6, 1.0))
        color = Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
        pos = body.get("offset", (0.0, 0.0, 0.0))
        quat = body.get("offset_quat", (1.0, 0.0, 0.0, 0.0))
        pose = Pose(position=Vector3(x=pos[0], y=pos[1], z=pos[2]),
                    orientation=Quaternion(x=quat[1], y=quat[2], z=quat[3], w=quat[0]))
        size = body["size"]
        kind = body["kind"]
        prims = {}
        if kind in ("capsule", "cylinder"):
            radius, length = size[0], size[1]
            prims["cylinders"] = [CylinderPrimitive(pose=pose, size=Vector3(x=2 * radius, y=2 * radius, z=length),
                                                    bottom_scale=1.0, top_scale=1.0, color=color)]
        elif kind == "sphere":
            prims["spheres"] = [SpherePrimitive(pose=pose, size=Vector3(x=2 * size[0], y=2 * size[0],
                                                                        z=2 * size[0]), color=color)]
        else:
            prims["cubes"] = [CubePrimitive(pose=pose, size=Vector3(x=size[0], y=size[1], z=size[2]),
                                            color=color)]
        entities.append(SceneEntity(frame_id=body["name"], id=body["name"], frame_locked=True, **prims))
    return SceneUpdate(entities=entities)


def _transforms(bodies, poses: np.ndarray, t_ns: int):
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3
    stamp = Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=stamp, parent_frame_id="world", child_frame_id=body["name"],
                       translation=Vector3(x=p[0], y=p[1], z=p[2]),
                       rotation=Quaternion(x=p[4], y=p[5], z=p[6], w=p[3]))
        for body, p in zip(bodies, poses.tolist())])

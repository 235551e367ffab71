"""Where a recording is written: the MCAP writer, in this process or in a child.

The recorder (cosim.recording.recorder) buffers and packs messages; a sink
writes them. Two sinks with the same calls:

``McapSink``      owns foxglove-sdk's MCAP writer, in the calling process.
``ProcessSink``   runs an McapSink in a child process and forwards every call
                  through a pipe, in order. The writer's own cost (about 3 us
                  a message, most of the recording's cost) then runs on another
                  core, in parallel with the simulation. If the parent dies
                  (even by SIGKILL), the child sees the pipe close, writes what
                  it got, records the stop reason "killed: ..." and closes the
                  file with its summary; if the child dies, the next call
                  raises RunError and the run stops on that fault.

A child cannot be started from a daemonic process (e.g. a Dask worker), and
forking a process that runs other threads is unsafe; ``open_sink`` falls back
to the in-process sink then.

A second consumer may take everything the log takes: ``open_sink(..., also=f)``
calls ``f()`` where the writer runs (in the child, so it too runs off the
simulation's core) and the two are joined by a :class:`Tee`. The live server
(cosim.live.server) is one. It sees the same channels, schemas and packed
messages as the file, and a failure on its side never stops the log.
"""
from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import sys
import threading

import numpy as np

from cosim.errors import InputError, RunError

_LEVELS = {"debug": "Debug", "info": "Info", "warning": "Warning", "error": "Error", "fatal": "Fatal"}


class ChannelSink:
    """Channels, messages, events and the 3D scene, logged on a foxglove-sdk Context.

    Whatever the context's sink is (an MCAP file below, a WebSocket server in
    cosim.live.server) receives them; this class only encodes and orders.
    """

    def __init__(self):
        import foxglove
        self._ctx = foxglove.Context()
        self._logs = []
        self._events = None
        self._scene = None

    def channel(self, topic: str, schema_name: str, schema_encoding: str, schema: bytes, message_encoding: str,
                metadata: dict) -> int:
        """Register a channel; returns its index for ``batch``."""
        import foxglove
        ch = foxglove.Channel(topic, schema=foxglove.Schema(name=schema_name, encoding=schema_encoding, data=schema),
                              message_encoding=message_encoding, context=self._ctx, metadata=metadata)
        self._logs.append((ch, ch.base.log))
        return len(self._logs) - 1

    def scene(self, description: dict) -> None:
        """Set up /scene and /tf for a scene: {"frames": [...], "shapes": [...]} (cosim.recording.recorder.Scene)."""
        import foxglove.channels as fc
        frames = list(description["frames"])
        self._scene = (fc.SceneUpdateChannel("/scene", context=self._ctx),
                       fc.FrameTransformsChannel("/tf", context=self._ctx), frames,
                       _scene_update(description["shapes"]))
        self._refresh = SceneRefresh()

    def batch(self, streams: list, scene_times: list, scene_poses: list) -> int:
        """Write packed messages of several channels and scene poses, merged in time order.

        ``streams``: (channel index, times int64 (n,), packed bytes, message size), or with size
        None a list of n messages. Returns the number of messages written (see :func:`batch_count`).
        """
        parts = [np.asarray(t, dtype=np.int64) for _, t, _, _ in streams]
        if scene_times:
            parts.append(np.asarray(scene_times, dtype=np.int64))
        if not parts:
            return 0
        times = np.concatenate(parts)
        which = np.concatenate([np.full(len(p), i) for i, p in enumerate(parts)]).tolist()
        index = np.concatenate([np.arange(len(p)) for p in parts]).tolist()
        order = np.argsort(times, kind="stable").tolist()
        times = times.tolist()
        # the /scene updates due with the poses (the last part, in time order)
        due = [self._refresh.due(t) for t in times[len(times) - len(scene_times):]] if scene_times else []
        logs = [(self._logs[c][1], data, size) for c, _, data, size in streams]
        n_streams = len(logs)
        for j in order:
            w, i, t = which[j], index[j], times[j]
            if w < n_streams:
                log, data, size = logs[w]
                log(data[i] if size is None else data[i * size:(i + 1) * size], t, None)
            else:
                self._scene_message(t, scene_poses[i], due[i])
        return batch_count(streams, scene_times, sum(due))

    def _scene_message(self, t: int, poses, refresh: bool) -> None:
        scene_ch, tf_ch, bodies, update = self._scene
        if refresh:
            scene_ch.log(update, log_time=t)
        tf_ch.log(_transforms(bodies, poses, t), log_time=t)

    def event(self, t_ns: int, level: str, message: str) -> None:
        import foxglove.channels as fc
        from foxglove.messages import Log, LogLevel, Timestamp
        if self._events is None:
            self._events = fc.LogChannel("/events", context=self._ctx)
        msg = Log(timestamp=Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000),
                  level=getattr(LogLevel, _LEVELS.get(level, "Info")), message=message, name="cosim")
        self._events.log(msg, log_time=t_ns)


class SceneRefresh:
    """When the drawing (/scene) goes out again with a pose (/tf): at the first pose, then at the first
    pose a second of log time or more after the last time it went out, so that a viewer that seeks
    still has it. The writer's rule, kept also by a ProcessSink to count those messages."""

    __slots__ = ("next_ns",)

    def __init__(self):
        self.next_ns = 0

    def due(self, t_ns: int) -> bool:
        """Whether it goes out with the pose at ``t_ns`` (poses in time order); if so, the next is due a
        second later."""
        if t_ns < self.next_ns:
            return False
        self.next_ns = t_ns + 1_000_000_000
        return True


def batch_count(streams: list, scene_times: list, refreshes: int) -> int:
    """The messages a batch adds to the log (``ChannelSink.batch``'s arguments), the one count of both
    writers: every stream's, one /tf per scene pose, and ``refreshes`` /scene updates (SceneRefresh)."""
    return sum(len(t) for _, t, _, _ in streams) + len(scene_times) + refreshes


class McapSink(ChannelSink):
    """Writes channels, messages, metadata, attachments, events and the 3D scene to one MCAP file."""

    def __init__(self, path: str, chunk_size: int, compression: str):
        import foxglove
        from foxglove.mcap import MCAPCompression, MCAPWriteOptions
        super().__init__()
        codec = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, "none": None}[compression]
        options = MCAPWriteOptions(compression=codec, chunk_size=chunk_size, compression_threads=0)
        try:
            self._writer = foxglove.open_mcap(path, allow_overwrite=True, context=self._ctx, writer_options=options)
        except Exception as exc:
            raise InputError(f"cannot write the log {path}: {exc}") from None

    def metadata(self, name: str, record: dict) -> None:
        self._writer.write_metadata(name, record)

    def attach(self, log_time: int, name: str, media_type: str, data: bytes) -> None:
        # create_time 0 is MCAP's "not available": a wall-clock time would make reruns differ in bytes
        self._writer.attach(log_time=log_time, create_time=0, name=name, media_type=media_type,
                            data=data)

    def flush(self) -> None:
        self._writer.flush()

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            for ch, _ in self._logs:
                ch.close()


class Tee:
    """The log's sink and a second consumer (the live server): every call goes to both, the log first.

    The log's errors are the caller's. The second consumer's are not: if one of its calls
    raises, it is closed and dropped, with one line on stderr, and the log goes on without it.
    Calls the second does not define (metadata, attachments, flushes) are the log's alone.
    """

    def __init__(self, first, second):
        self.first, self.second = first, second
        #: what the second reported when it opened (the live server's address), or None
        self.info = getattr(second, "info", None)

    def __getattr__(self, name):
        primary = getattr(self.first, name)

        def call(*args):
            result = primary(*args)
            self._also(name, args)
            return result
        return call

    def _also(self, name: str, args) -> None:
        second = self.second
        fn = getattr(second, name, None) if second is not None else None
        if fn is None:
            return
        try:
            fn(*args)
        except Exception as exc:
            self.second = None
            print(f"cosim: the live view stopped ({type(exc).__name__}: {exc}); the run and its log go on",
                  file=sys.stderr)
            if name != "close":
                try:
                    second.close()
                except Exception:
                    pass

    def close(self) -> None:
        try:
            self.first.close()
        finally:
            self._also("close", ())


def _open(args, also):
    """The sink of a writer: the MCAP file, joined by ``also()`` when given.

    ``also()`` comes first, so that a live server that cannot start (its port is taken) is
    bad input before the log file is touched.
    """
    if also is None:
        return McapSink(*args)
    second = also()
    try:
        return Tee(McapSink(*args), second)
    except BaseException:
        second.close()
        raise


def _child(conn, parent_end, args, also=None) -> None:
    """The writer process: apply the calls that arrive, in order, until told to close or orphaned."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the parent's to handle; we finish the file
    # the fork copied the parent's end of the pipe: close it, or the pipe never reports the
    # parent's death (end of file) and an orphaned writer would wait for ever
    parent_end.close()
    sink = None
    try:
        sink = _open(args, also)
        conn.send(("ok", getattr(sink, "info", None)))
        while True:
            try:
                name, payload = pickle.loads(conn.recv_bytes())
            except (EOFError, OSError):
                # the parent is gone without closing: say so, and close what we have
                sink.metadata("result", {"stop_reason": "killed: the simulating process ended without "
                                                        "closing the log; everything it sent is here"})
                break
            result = getattr(sink, name)(*payload)
            if name == "close":
                conn.send(("ok", None))
                return
            if name == "channel":
                conn.send(("ok", result))
    except BaseException as exc:  # report to the parent, which turns it into a RunError
        try:
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
        except OSError:
            pass
    finally:
        if sink is not None:
            sink.close()


class ProcessSink:
    """The log's sink (an McapSink, or a Tee of it and a second consumer) in a child process; same calls,
    forwarded in order."""

    def __init__(self, path: str, chunk_size: int, compression: str, context, also=None):
        # imported here, once per process, so that each forked writer has it (else ~10 ms a run)
        import foxglove.channels  # noqa: F401
        import foxglove.mcap  # noqa: F401
        parent, child = context.Pipe()
        self._conn = parent
        self._refresh = None               # the writer's /scene updates, counted here (batch)
        self._proc = context.Process(target=_child, args=(child, parent, (path, chunk_size, compression), also),
                                     name="cosim-log-writer", daemon=True)
        self._proc.start()
        child.close()
        #: what the second consumer reported when it opened (Tee.info), or None
        self.info = self._answer()

    def _answer(self):
        if not self._conn.poll(30.0):
            raise RunError("the log writer process did not answer within 30 s")
        status, value = self._conn.recv()
        if status == "error":
            if value.startswith("InputError"):
                raise InputError(value.split(": ", 1)[1])
            raise RunError(f"the log writer process failed: {value}")
        return value

    def _send(self, name: str, *payload) -> None:
        try:
            self._conn.send_bytes(pickle.dumps((name, payload), protocol=pickle.HIGHEST_PROTOCOL))
        except (BrokenPipeError, OSError):
            detail = ""
            if self._conn.poll(0):
                try:
                    detail = ": " + str(self._conn.recv()[1])
                except (EOFError, OSError):
                    pass
            raise RunError(f"the log writer process died (exit code {self._proc.exitcode}){detail}") from None

    def channel(self, *args) -> int:
        self._send("channel", *args)
        return self._answer()

    def scene(self, bodies) -> None:
        self._send("scene", bodies)
        self._refresh = SceneRefresh()

    def metadata(self, name, record) -> None:
        self._send("metadata", name, record)

    def attach(self, log_time, name, media_type, data) -> None:
        self._send("attach", log_time, name, media_type, data)

    def batch(self, streams, scene_times, scene_poses) -> int:
        self._send("batch", streams, scene_times, scene_poses)
        # the writer's count, without asking it: its /scene rule, on the same times, in the same order
        refresh = self._refresh
        return batch_count(streams, scene_times, sum(refresh.due(int(t)) for t in scene_times) if refresh else 0)

    def event(self, t_ns, level, message) -> None:
        self._send("event", t_ns, level, message)

    def flush(self) -> None:
        self._send("flush")

    def close(self) -> None:
        if self._proc is None:
            return
        try:
            self._send("close")
            self._answer()
        finally:
            self._proc.join(timeout=60)
            self._conn.close()
            self._proc = None


def open_sink(path: str, chunk_size: int, compression: str, mode: str = "auto", also=None):
    """A sink for ``path``: "process" (a child writer), "inline", or "auto" (process when safe).

    ``also``: optional callable, run where the writer runs, that returns a second consumer of
    every call (see :class:`Tee`); the sink's ``info`` is what that consumer reported.
    """
    if mode not in ("auto", "process", "inline"):
        raise InputError(f"writer mode {mode!r} is not auto, process or inline")
    if mode == "auto":
        daemonic = multiprocessing.current_process().daemon
        threads = threading.active_count() > 1
        mode = "process" if os.name == "posix" and not daemonic and not threads else "inline"
    if mode == "inline":
        return _open((path, chunk_size, compression), also)
    # fork is fast and safe here: no other thread runs, and the child only writes a file
    return ProcessSink(path, chunk_size, compression, multiprocessing.get_context("fork"), also)


def _scene_update(shapes):
    """One frame-locked entity per frame, holding the shapes fixed to it, each at its pose in the frame."""
    from foxglove.messages import (Color, CubePrimitive, CylinderPrimitive, Pose, Quaternion, SceneEntity,
                                   SceneUpdate, SpherePrimitive, Vector3)
    by_frame: dict[str, dict] = {}
    for shape in shapes:
        rgba = shape.get("rgba", (0.6, 0.6, 0.6, 1.0))
        color = Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
        pos = shape.get("position", (0.0, 0.0, 0.0))
        quat = shape.get("orientation", (1.0, 0.0, 0.0, 0.0))
        pose = Pose(position=Vector3(x=pos[0], y=pos[1], z=pos[2]),
                    orientation=Quaternion(x=quat[1], y=quat[2], z=quat[3], w=quat[0]))
        size = Vector3(x=shape["size"][0], y=shape["size"][1], z=shape["size"][2])
        prims = by_frame.setdefault(shape["frame"], {"cylinders": [], "spheres": [], "cubes": []})
        if shape["kind"] in ("capsule", "cylinder"):
            prims["cylinders"].append(CylinderPrimitive(pose=pose, size=size, bottom_scale=1.0, top_scale=1.0,
                                                        color=color))
        elif shape["kind"] == "sphere":
            prims["spheres"].append(SpherePrimitive(pose=pose, size=size, color=color))
        else:
            prims["cubes"].append(CubePrimitive(pose=pose, size=size, color=color))
    return SceneUpdate(entities=[SceneEntity(frame_id=frame, id=frame, frame_locked=True, **prims)
                                 for frame, prims in by_frame.items()])


def _transforms(frames, poses, t_ns: int):
    """world -> each frame, from poses (n_frames, 7): x, y, z, qw, qx, qy, qz."""
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3
    stamp = Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=stamp, parent_frame_id="world", child_frame_id=frame,
                       translation=Vector3(x=p[0], y=p[1], z=p[2]),
                       rotation=Quaternion(x=p[4], y=p[5], z=p[6], w=p[3]))
        for frame, p in zip(frames, np.asarray(poses).tolist())])

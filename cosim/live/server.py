"""The live server: a run's log channels over the Foxglove WebSocket protocol.

:class:`LiveSink` is a second consumer of what the recorder writes
(cosim.recording.sink.Tee): it gets the same channel registrations, the same
packed CDR messages, the same 3D scene and events as the MCAP file, in the
writer's process, and logs them on its own foxglove-sdk Context, whose only
sink is foxglove-sdk's WebSocket server. Same topics, schemas, encodings and
channel metadata as the log, so a layout made for a log works live.

Thinning, for the viewer only. A channel's messages go out live at most
``rate_hz`` per second of simulated time: the first message of each
``1 / rate_hz`` interval of log time (20 ms at the default 50 Hz), per
channel. At the project's rates /plant (2 kHz) keeps one message in 40,
/measurement, /reference and /controller (1 kHz) one in 20; /tf (30 Hz),
/scene (1 Hz) and /events pass whole. 50 Hz resolves the loop's responses
(time constant 1/lambda = 0.2 s) in a plot, and each message sent costs the
server about 20 us of CPU with a client subscribed (benchmarks/bench_live.py):
a viewer gets what it can show, the simulation keeps its core. A channel no
client subscribes to costs nothing: it is skipped before thinning. The log
never sees any of this. Messages go out in bursts at most every
``SEND_EVERY_S`` of wall time (see there).

Client input. The server lets clients publish (``clientPublish``) and get and
set parameters (``parameters``); what they send goes, untouched, to the
simulating process through ``inbox`` (a one-way pipe): ``("message", topic,
client id, payload bytes)`` and ``("parameter", name, client id, value)``.
The simulating process decides (cosim.live.input) and answers on ``outbox``
with ``("parameter", name, value)``, the value in force, which the server
publishes to the clients. Events at warning level or above are also sent to
the clients as status messages (the viewer shows them as problems).
"""
from __future__ import annotations

import errno
import logging
import select
import socket
import threading
import time

import numpy as np
from foxglove import Parameter, StatusLevel
from foxglove.websocket import ServerListener

from cosim.errors import InputError
from cosim.recording.sink import ChannelSink

#: where clients publish a new goal for the platform, and its one accepted message (JSON, metres)
GOAL_TOPIC = "/goal"
GOAL_EXAMPLE = '{"position_m": [0.0, -0.25, -0.7]}'
#: default live rate per channel (Hz of simulated time)
DEFAULT_RATE_HZ = 50.0
SERVER_NAME = "quattro-cosim"
#: how long a server with clients stays up after its last message (s)
LINGER_S = 0.25
#: wall time between two bursts of live messages (s): each burst wakes the server's sending
#: threads once (about 0.4 ms of CPU here), so an unpaced run's batches, a few ms apart, are
#: sent together; a paced run's (every 20 ms) go one by one
SEND_EVERY_S = 0.015


def check_address(host: str, port: int) -> None:
    """InputError unless a server could listen on (host, port) now; port 0 is any free port.

    Called before a run builds anything, so that a taken port or a host that is not this
    machine's is one line of bad input. (The server binds again when it starts; the answer
    is then the same unless another program took the port in between.)
    """
    reserve(host, port).close()


def reserve(host: str, port: int) -> socket.socket:
    """A socket bound to (host, port), not listening: the port held for a server about to start.

    InputError (one line, with what would be valid) when it cannot be bound.
    """
    if not isinstance(port, int) or isinstance(port, bool) or not 0 <= port <= 65535:
        raise InputError(f"port {port!r} is not a port number: give 1 to 65535, or 0 for any free port")
    if not isinstance(host, str) or not host.strip():
        raise InputError("the host is empty: give an address of this machine, e.g. 127.0.0.1 "
                         "(this machine only) or 0.0.0.0 (every interface)")
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    except (socket.gaierror, UnicodeError) as exc:
        raise InputError(f"host {host!r} is not a known name or address ({exc.args[-1]}); give an address of "
                         "this machine, e.g. 127.0.0.1 (this machine only) or 0.0.0.0 (every interface)") from None
    s = socket.socket(family, kind, proto)
    # as the server does: a port left in TIME_WAIT by an earlier run is free
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        s.bind(address)
    except OSError as exc:
        s.close()
        raise InputError(_bind_problem(host, port, exc.errno, exc.strerror)) from None
    return s


def _bind_problem(host: str, port: int, code, text: str) -> str:
    if code == errno.EADDRINUSE:
        return (f"port {port} on {host} is in use (another server or run?); give another port "
                "(1 to 65535), or 0 for any free one")
    if code == errno.EADDRNOTAVAIL:
        return (f"host {host} is not an address of this machine; give one of its addresses, e.g. "
                "127.0.0.1 (this machine only) or 0.0.0.0 (every interface)")
    if code == errno.EACCES:
        return f"port {port} needs privileges on this machine; give a port from 1024 to 65535, or 0 for any free one"
    return f"cannot listen on {host}:{port}: {text}"


class LiveSink(ChannelSink):
    """The live side of a run's recording (a Tee's second consumer), or of a replay.

    Parameters
    ----------
    host, port : where to listen (port 0: any free port; ``info["port"]`` says which)
    rate_hz : float
        At most this many messages per channel per second of log time (see the module docstring);
        a positive finite number, which cosim.live.session.LiveSession checks.
    inbox : multiprocessing Connection (send end), optional
        Where client messages and parameter requests go.
    outbox : multiprocessing Connection (receive end), optional
        The parameter values in force, from the simulating process.
    parameters : dict name -> float
        The client-settable parameters and their values at the start (none: no parameters).
    """

    def __init__(self, host: str, port: int, *, rate_hz: float = DEFAULT_RATE_HZ, inbox=None, outbox=None,
                 parameters=None):
        import foxglove
        from foxglove.websocket import Capability
        super().__init__()
        self._bin_ns = max(1, int(round(1e9 / rate_hz)))
        self._last_bin: dict = {}
        self._outbox = outbox
        # a poll object made once: Connection.poll builds a selector per call (~0.2 ms), this is ~1 us
        self._outbox_ready = select.poll()
        if outbox is not None:
            self._outbox_ready.register(outbox.fileno(), select.POLLIN)
        self._listener = _Listener(inbox, dict(parameters or {}))
        self._capabilities = [Capability.Time]
        if inbox is not None:
            self._capabilities.append(Capability.ClientPublish)
            if parameters:
                self._capabilities.append(Capability.Parameters)
        # The port is held now (a taken port is bad input before the log is touched) and the
        # server starts at the first message, once the channels are registered: a client then
        # learns them all when it connects. (A channel advertised to a connected client and
        # subscribed to within a millisecond can be refused by foxglove-sdk 0.30's server as
        # unknown; registering first avoids that for every channel of the log.)
        self._reserved = reserve(host, port)
        # what the SDK logs about single clients (a browser killed without closing its connection) is
        # no news for the run or its user; the server's own failures come back as exceptions
        logging.getLogger("foxglove.websocket").setLevel(logging.CRITICAL)
        port = self._reserved.getsockname()[1]
        self._host = host
        self._server = None
        shown = f"[{host}]" if ":" in host else host
        #: where the server listens (Tee.info): host, port, url
        self.info = {"host": host, "port": port, "url": f"ws://{shown}:{port}"}
        self._closed = False
        self._pending, self._flushed, self._time = [], 0.0, None

    def start(self) -> None:
        """Start serving (the first message does it; call it to serve before any)."""
        if self._server is not None or self._closed:
            return
        import foxglove
        import foxglove.channels as fc
        if self._events is None:             # the log topic is there from the start too
            self._events = fc.LogChannel("/events", context=self._ctx)
        port = self.info["port"]
        self._reserved.close()
        try:
            self._server = foxglove.start_server(name=SERVER_NAME, host=self._host, port=port,
                                                 capabilities=self._capabilities, server_listener=self._listener,
                                                 supported_encodings=["json"], context=self._ctx)
        except RuntimeError as exc:
            self._closed = True
            raise InputError(_start_problem(self._host, port, str(exc))) from None

    # -- thinning -----------------------------------------------------------------------
    def _keep(self, key, times: np.ndarray) -> np.ndarray:
        """Which of ``times`` (int64 ns, increasing) open a new live interval of channel ``key``."""
        bins = times // self._bin_ns
        before = np.empty_like(bins)
        if len(bins):
            before[0] = self._last_bin.get(key, -1)
            before[1:] = bins[:-1]
            self._last_bin[key] = int(bins[-1])
        return bins != before

    def _subscribed(self, index: int) -> bool:
        return self._logs[index][0].has_sinks()

    # -- what the recorder sends --------------------------------------------------------
    def batch(self, streams: list, scene_times: list, scene_poses: list) -> int:
        self.start()
        self._answers()
        kept = []
        for c, times, data, size in streams:
            if not self._subscribed(c):
                continue
            times = np.asarray(times, dtype=np.int64)
            keep = self._keep(c, times)
            if keep.all():
                kept.append((c, times, data, size))
            elif keep.any() and size is None:         # messages of varying size (strings), one by one
                kept.append((c, times[keep], [m for m, k in zip(data, keep.tolist()) if k], None))
            elif keep.any():
                rows = np.frombuffer(data, dtype=np.uint8).reshape(len(times), size)[keep]
                kept.append((c, times[keep], rows.tobytes(), size))
        if scene_times and self._scene is not None and (self._scene[0].has_sinks() or self._scene[1].has_sinks()):
            times = np.asarray(scene_times, dtype=np.int64)
            keep = self._keep("scene", times)
            scene_times = times[keep].tolist()
            scene_poses = [p for p, k in zip(scene_poses, keep.tolist()) if k]
        else:
            scene_times, scene_poses = [], []
        ends = [int(t[-1]) for _, t, _, _ in streams if len(t)]
        if kept or scene_times:
            self._pending.append((kept, scene_times, scene_poses))
        if ends:
            self._time = max(ends) if self._time is None else max(max(ends), self._time)
        if time.perf_counter() - self._flushed >= SEND_EVERY_S:
            self._flush()
        return sum(len(t) for _, t, _, _ in kept) + len(scene_times)

    def flush(self) -> None:
        """Send what is pending now (the recorder flushes the log every simulated second)."""
        self._flush()

    def _flush(self) -> None:
        """Send what is pending, in one burst (see SEND_EVERY_S)."""
        pending, self._pending = self._pending, []
        for kept, scene_times, scene_poses in pending:
            super().batch(kept, scene_times, scene_poses)
        if self._time is not None:
            self._server.broadcast_time(self._time)
        self._flushed = time.perf_counter()

    def log(self, index: int, data: bytes, t_ns: int, thin: bool = True) -> bool:
        """One message of channel ``index`` (a replay), thinned like a batch unless not ``thin``;
        True if it went out to a client."""
        self.start()
        if not self._subscribed(index):
            return False
        if thin:
            # _keep's rule for one message, in integers (an array per message costs 30 times more)
            b = int(t_ns) // self._bin_ns
            if b == self._last_bin.get(index, -1):
                return False
            self._last_bin[index] = b
        self._logs[index][1](data, t_ns, None)
        return True

    def time(self, t_ns: int) -> None:
        """Tell the clients the current (log) time."""
        self.start()
        self._server.broadcast_time(int(t_ns))

    def event(self, t_ns: int, level: str, message: str) -> None:
        self.start()
        self._flush()                # in time order: the signals up to now first
        super().event(t_ns, level, message)
        if level in ("warning", "error", "fatal"):
            self._server.publish_status(message, StatusLevel.Warning if level == "warning" else StatusLevel.Error)
        self._answers()

    def wait_for_subscriber(self, timeout_s: float | None = None) -> bool:
        """Block until a client has subscribed to a channel (True), or ``timeout_s`` passed (False)."""
        self.start()
        return self._listener.subscribed.wait(timeout_s)

    def _answers(self) -> None:
        """Publish the parameter values the simulating process has decided since the last call."""
        outbox = self._outbox
        if outbox is None or not self._outbox_ready.poll(0):
            return
        changed = []
        while outbox.poll():
            kind, name, value = outbox.recv()
            if kind == "parameter":
                self._listener.parameters[name] = float(value)
                changed.append(Parameter(name, value=float(value)))
        if changed:
            self._server.publish_parameter_values(changed)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._server is None:
            self._reserved.close()
            return
        self._flush()
        if self._listener.subscribed.is_set():
            time.sleep(LINGER_S)     # the last messages are still on their way to the clients
        for ch, _ in self._logs:
            ch.close()
        self._server.stop()


def _start_problem(host: str, port: int, text: str) -> str:
    """The server's bind error (foxglove-sdk's RuntimeError text) as one line of bad input."""
    lowered = text.lower()
    if "address already in use" in lowered:
        return _bind_problem(host, port, errno.EADDRINUSE, "")
    if "cannot assign requested address" in lowered:
        return _bind_problem(host, port, errno.EADDRNOTAVAIL, "")
    if "lookup address" in lowered:
        return (f"host {host!r} is not a known name or address; give an address of this machine, e.g. "
                "127.0.0.1 (this machine only) or 0.0.0.0 (every interface)")
    return f"cannot start the live server on {host}:{port}: {text}"


class _Listener(ServerListener):
    """What clients send, passed on untouched to the simulating process (cosim.live.input decides)."""

    def __init__(self, inbox, parameters: dict):
        self.inbox = inbox
        self.parameters = parameters          # name -> value in force (updated from the outbox)
        #: set when a client first subscribes to a channel
        self.subscribed = threading.Event()
        self._topics: dict = {}               # (client id, client channel id) -> topic
        self._lock = threading.Lock()         # the server calls back from several threads

    def _send(self, item) -> None:
        if self.inbox is None:
            return
        with self._lock:
            try:
                self.inbox.send(item)
            except (OSError, ValueError):     # the simulating process is gone: nobody to tell
                self.inbox = None

    def on_subscribe(self, client, channel) -> None:
        self.subscribed.set()

    def on_client_advertise(self, client, channel) -> None:
        self._topics[client.id, channel.id] = channel.topic

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        self._topics.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        topic = self._topics.get((client.id, client_channel_id), f"(channel {client_channel_id})")
        self._send(("message", topic, int(client.id), bytes(data)))

    def on_get_parameters(self, client, param_names: list, request_id=None) -> list:
        return [Parameter(name, value=value) for name, value in self.parameters.items()
                if not param_names or name in param_names]

    def on_set_parameters(self, client, parameters: list, request_id=None) -> list:
        for p in parameters:
            try:
                value = p.get_value()
            except Exception:   # noqa: BLE001 - an unset or undecodable value: the run says why
                value = None
            self._send(("parameter", p.name, int(client.id), value))
        # the values in force until the run has decided (it answers through the outbox)
        return [Parameter(name, value=value) for name, value in self.parameters.items()]


__all__ = ["GOAL_TOPIC", "GOAL_EXAMPLE", "DEFAULT_RATE_HZ", "LiveSink", "check_address"]

"""A live session: what ties a run (or a replay) to its live server.

The session is made before the run, so that its address is checked before
anything is built. The recorder takes it as its ``tee`` (cosim.recording.recorder):
``open()`` runs where the log writer runs and starts the server
(cosim.live.server.LiveSink) as a second consumer of the log's messages;
``opened(info)`` comes back to the simulating process with the server's
address. Two one-way pipes, made here before the writer process is forked,
carry client input to the run (``receive``) and the run's answers back to
the server (``answer``). ``inputs`` is what the execution polls
(cosim.live.input.ClientInput, set up by cosim.simulation.build).

Typical use (what ``cosim run --live`` does)::

    live = LiveSession(host="127.0.0.1", port=8765, on_ready=print)
    summary = cosim.simulation.run(scenario, live=live, pace=1.0)
"""
from __future__ import annotations

import multiprocessing
import select
from typing import Callable

from cosim.errors import InputError
from cosim.live.server import DEFAULT_RATE_HZ, LiveSink, check_address


class LiveSession:
    """Where and how a run is served live.

    Parameters
    ----------
    host : str
        Address to listen on (127.0.0.1: this machine only; 0.0.0.0: every interface).
    port : int
        Port to listen on; 0 for any free port (``url`` then says which).
    rate_hz : float
        Live messages per channel per simulated second, at most (cosim.live.server).
    on_ready : callable(url), optional
        Called in the simulating process once the server listens.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, *, rate_hz: float = DEFAULT_RATE_HZ,
                 on_ready: Callable[[str], None] | None = None):
        try:
            rate_hz = float(rate_hz)
        except (TypeError, ValueError):
            rate_hz = float("nan")
        if not (rate_hz > 0 and rate_hz < float("inf")):
            raise InputError(f"live rate must be a positive number of messages per simulated second "
                             f"(default {DEFAULT_RATE_HZ:g}), got {rate_hz!r}")
        check_address(host, port)
        self.host, self.port, self.rate_hz = host, port, rate_hz
        self.on_ready = on_ready
        #: client-settable parameters and their values at the start (set by the run's builder)
        self.parameters: dict[str, float] = {}
        #: what the execution polls (cosim.live.input.ClientInput; set by the run's builder)
        self.inputs: list = []
        #: ws://host:port once the server listens
        self.url: str | None = None
        self._inbox, self._inbox_send = multiprocessing.Pipe(duplex=False)
        self._outbox_recv, self._outbox = multiprocessing.Pipe(duplex=False)
        self._inbox_ready = select.poll()
        self._inbox_ready.register(self._inbox.fileno(), select.POLLIN)

    # -- the recorder's tee -----------------------------------------------------------------
    def open(self) -> LiveSink:
        """Start the server (where the log writer runs); it receives what the log receives."""
        # clients may publish only to a run that takes their input in (else nobody would read it)
        taken = bool(self.inputs)
        return LiveSink(self.host, self.port, rate_hz=self.rate_hz, inbox=self._inbox_send if taken else None,
                        outbox=self._outbox_recv, parameters=dict(self.parameters) if taken else None)

    def opened(self, info) -> None:
        """The server listens: remember and announce its address."""
        if info:
            self.url = info["url"]
            if self.on_ready is not None:
                self.on_ready(self.url)

    # -- the run's side -----------------------------------------------------------------------
    def receive(self) -> list:
        """What clients sent since the last call (cosim.live.server's inbox items), without waiting."""
        if not self._inbox_ready.poll(0):     # the common case, in ~1 us (Connection.poll: ~0.2 ms)
            return []
        items = []
        while self._inbox.poll():
            items.append(self._inbox.recv())
        return items

    def answer(self, name: str, value: float) -> None:
        """Tell the server the value in force of a client-settable parameter."""
        try:
            self._outbox.send(("parameter", name, float(value)))
        except OSError:
            pass   # the server is gone (it failed, or the run is closing): the log has the event

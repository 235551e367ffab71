"""A Foxglove WebSocket client for the tests, on the ``websockets`` package: the protocol as a viewer speaks it.

It connects with the subprotocol ``foxglove.sdk.v1`` (foxglove.websocket.v1 under
the name foxglove-sdk servers accept), subscribes to every channel the server
advertises, keeps every message it receives (per topic: log times and
payloads), the server's status messages and parameter values, and can
publish on a client channel and set parameters, as Foxglove's Publish and
Parameters panels do.
"""
from __future__ import annotations

import contextlib
import json
import struct
import threading
import time

from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
OP_MESSAGE_DATA = 0x01          # server -> client: subscription id (u32), log time (u64), payload
OP_TIME = 0x02                  # server -> client: time (u64)
OP_CLIENT_MESSAGE = 0x01        # client -> server: client channel id (u32), payload


class FoxgloveClient:
    def __init__(self, url: str, timeout_s: float = 10.0):
        # a live run announces its address as its server starts: retry a refused connection a little
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self._stack = contextlib.ExitStack()
                self.ws = self._stack.enter_context(connect(url, subprotocols=[SUBPROTOCOL], open_timeout=timeout_s,
                                                            max_size=None, compression=None, close_timeout=1))
                break
            except ConnectionRefusedError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.02)
        self.subprotocol = self.ws.subprotocol
        self.server_info = None
        self.channels: dict[int, dict] = {}          # server channel id -> advertised channel
        self.messages: dict[str, list] = {}          # topic -> [(log time ns, payload bytes)]
        self.statuses: list[dict] = []
        self.parameters: dict[str, object] = {}
        self.times: list[int] = []
        self.closed = threading.Event()
        self._subs: dict[int, int] = {}              # subscription id -> channel id
        self._next_sub = 1
        self._next_client_channel = 1
        self._client_channels: dict[str, int] = {}
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    # -- receiving ------------------------------------------------------------------------
    def _read(self) -> None:
        try:
            for msg in self.ws:
                if isinstance(msg, bytes):
                    self._binary(msg)
                else:
                    self._text(json.loads(msg))
        except Exception:   # noqa: BLE001 - the server went away: the run ended
            pass
        finally:
            self.closed.set()

    def _binary(self, msg: bytes) -> None:
        if msg[0] == OP_MESSAGE_DATA:
            sub, t_ns = struct.unpack_from("<IQ", msg, 1)
            ch = self.channels.get(self._subs.get(sub))
            if ch is not None:
                with self._lock:
                    self.messages.setdefault(ch["topic"], []).append((t_ns, msg[13:]))
        elif msg[0] == OP_TIME:
            self.times.append(struct.unpack_from("<Q", msg, 1)[0])

    def _text(self, m: dict) -> None:
        op = m.get("op")
        if op == "serverInfo":
            self.server_info = m
        elif op == "advertise":
            new = []
            for c in m.get("channels", []):
                if c["id"] not in self.channels:
                    self.channels[c["id"]] = c
                    self._subs[self._next_sub] = c["id"]
                    new.append({"id": self._next_sub, "channelId": c["id"]})
                    self._next_sub += 1
            if new:
                self.ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
        elif op == "status":
            self.statuses.append(m)
        elif op == "parameterValues":
            for p in m.get("parameters", []):
                self.parameters[p["name"]] = p.get("value")

    # -- sending ----------------------------------------------------------------------------
    def publish(self, topic: str, message: dict | bytes, schema_name: str = "quattro_cosim/Goal") -> None:
        """Publish one JSON message on ``topic`` (advertised as a client channel the first time)."""
        cid = self._client_channels.get(topic)
        if cid is None:
            cid = self._client_channels[topic] = self._next_client_channel
            self._next_client_channel += 1
            self.ws.send(json.dumps({"op": "advertise", "channels": [
                {"id": cid, "topic": topic, "encoding": "json", "schemaName": schema_name}]}))
        payload = message if isinstance(message, bytes) else json.dumps(message).encode()
        self.ws.send(struct.pack("<BI", OP_CLIENT_MESSAGE, cid) + payload)

    def set_parameter(self, name: str, value) -> None:
        self.ws.send(json.dumps({"op": "setParameters", "parameters": [{"name": name, "value": value}],
                                 "id": f"set-{name}"}))

    def get_parameters(self) -> None:
        """Ask for every parameter, and for their updates (as Foxglove's Parameters panel does)."""
        self.ws.send(json.dumps({"op": "getParameters", "parameterNames": [], "id": "get"}))

    def subscribe_parameters(self, names) -> None:
        self.ws.send(json.dumps({"op": "subscribeParameterUpdates", "parameterNames": list(names)}))

    # -- helpers ------------------------------------------------------------------------------
    def topics(self) -> dict[str, int]:
        with self._lock:
            return {t: len(v) for t, v in self.messages.items()}

    def wait_for(self, predicate, timeout_s: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            if self.closed.is_set():
                return bool(predicate())
            time.sleep(0.01)
        return False

    def close(self) -> None:
        try:
            self._stack.close()
        except Exception:   # noqa: BLE001
            pass
        self._reader.join(timeout=5)

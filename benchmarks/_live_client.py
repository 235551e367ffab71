"""A Foxglove WebSocket client for the live benchmark: ``python -m benchmarks._live_client URL``.

Subscribes to every channel the server advertises, prints ``subscribed`` once it
has, then counts the messages per topic until the server closes, and prints
them as one JSON line. Needs the ``websockets`` package (the test extra).
"""
from __future__ import annotations

import json
import struct
import sys
import time

from websockets.sync.client import connect


def main(url: str) -> int:
    deadline = time.monotonic() + 10
    while True:
        try:
            ws = connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None, compression=None)
            break
        except ConnectionRefusedError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.02)
    topics, subs, counts = {}, {}, {}
    announced = False
    with ws:
        try:
            for msg in ws:
                if isinstance(msg, bytes):
                    if msg[0] == 0x01:
                        topic = topics[subs[struct.unpack_from("<I", msg, 1)[0]]]
                        counts[topic] = counts.get(topic, 0) + 1
                    continue
                m = json.loads(msg)
                if m.get("op") == "advertise":
                    new = []
                    for c in m["channels"]:
                        topics[c["id"]] = c["topic"]
                        subs[len(subs) + 1] = c["id"]
                        new.append({"id": len(subs), "channelId": c["id"]})
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                    if not announced:
                        print("subscribed", flush=True)
                        announced = True
        except Exception:  # noqa: BLE001 - the server closed at the end of the run
            pass
    print(json.dumps(counts), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))

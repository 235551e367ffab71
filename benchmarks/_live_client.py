"""A Foxglove WebSocket client for the live benchmark: ``python -m benchmarks._live_client URL``.

Subscribes to every channel the server advertises, prints ``subscribed`` once it
has, then counts the messages per topic until the server closes, and prints
them and its CPU time since it subscribed as one JSON line. On ``websockets``' asyncio client
(the test extra), as the shared viewer tool's live_check.py is.
"""
from __future__ import annotations

import asyncio
import json
import struct
import sys
import time


async def main(url: str) -> dict:
    import websockets
    deadline = time.monotonic() + 10
    while True:
        try:
            ws = await websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None, compression=None,
                                          ping_interval=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.02)
    topics, subs, counts = {}, {}, {}
    announced = False
    cpu0 = [0.0]
    try:
        async for msg in ws:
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
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                if not announced:
                    print("subscribed", flush=True)
                    announced = True
                    cpu0[0] = time.process_time()
    except websockets.ConnectionClosed:
        pass                        # the server closed at the end of the run
    return {"counts": counts, "cpu_s": time.process_time() - cpu0[0]}


if __name__ == "__main__":
    print(json.dumps(asyncio.run(main(sys.argv[1]))), flush=True)

#!/usr/bin/env python3
"""A Foxglove WebSocket client for the foxglove_bridge tests (tests/integration/foxglove.rs).

Connects with the subprotocol `foxglove.sdk.v1` (PyPI `websockets`, installed by
scripts/setup-test-deps), prints what the server says as one JSON object per line on stdout, and
subscribes to channels:

  {"event": "connected", "subprotocol": "foxglove.sdk.v1"}
  {"event": "serverInfo", "message": {...}}          the server's JSON, as sent
  {"event": "advertise", "channels": [...]}          each advertise, as sent
  {"event": "subscribed", "topics": [...]}
  {"event": "message", "topic": "/wind", "log_time": 1388534400000000000, "data": "000100..."}
                                                     the first --count messageData frames of each
                                                     subscribed topic: log time [ns] and payload (hex)
  {"event": "summary", "counts": {...}, "closed": true, "reason": "..."}

It stops once every subscribed topic has --count messages (or, with --until-close, when the server
closes the connection), or after --timeout seconds. Exit code 0 when the goal was reached, 3 on
timeout, 2 when it could not connect within --connect-timeout.
"""

import argparse
import json
import struct
import sys
import time

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
OP_MESSAGE_DATA = 0x01


def emit(**event):
    print(json.dumps(event), flush=True)


def open_connection(url, deadline):
    last = None
    while time.monotonic() < deadline:
        try:
            return connect(url, subprotocols=[SUBPROTOCOL], open_timeout=5, max_size=None)
        except (OSError, TimeoutError) as e:  # not listening yet
            last = e
            time.sleep(0.1)
    emit(event="summary", counts={}, closed=False, reason=f"cannot connect to {url}: {last}")
    sys.exit(2)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("url")
    p.add_argument("--subscribe", action="append", default=[], help="a topic (repeatable)")
    p.add_argument("--all", action="store_true", help="subscribe to every advertised channel")
    p.add_argument("--count", type=int, default=1, help="messages per topic to print (and wait for)")
    p.add_argument("--until-close", action="store_true", help="read until the server closes")
    p.add_argument("--timeout", type=float, default=60.0)
    p.add_argument("--connect-timeout", type=float, default=20.0)
    a = p.parse_args()

    start = time.monotonic()
    with open_connection(a.url, start + a.connect_timeout) as ws:
        emit(event="connected", subprotocol=ws.subprotocol)
        counts, closed, reason = read(ws, a, start + a.timeout)
    reached = reason == "done" or (a.until_close and closed)
    emit(event="summary", counts=counts, closed=closed, reason=reason)
    sys.exit(0 if reached else 3)


def read(ws, a, deadline):
    """Reads until the goal, the server's close or the deadline: (counts, closed, reason)."""
    subscriptions = {}  # subscription id -> topic
    counts = {}
    wanted = set(a.subscribe)

    def done():
        if a.until_close or not subscriptions:
            return False
        return all(counts.get(t, 0) >= a.count for t in subscriptions.values())

    try:
        while not done():
            left = deadline - time.monotonic()
            if left <= 0:
                return counts, False, "timeout"
            try:
                frame = ws.recv(timeout=left)
            except TimeoutError:
                return counts, False, "timeout"
            if isinstance(frame, str):
                msg = json.loads(frame)
                op = msg.get("op")
                if op == "serverInfo":
                    emit(event="serverInfo", message=msg)
                elif op == "advertise":
                    emit(event="advertise", channels=msg["channels"])
                    new = []
                    for ch in msg["channels"]:
                        if a.all or ch["topic"] in wanted:
                            sid = len(subscriptions) + 1
                            subscriptions[sid] = ch["topic"]
                            counts.setdefault(ch["topic"], 0)
                            new.append({"id": sid, "channelId": ch["id"]})
                    if new:
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                        emit(event="subscribed", topics=[subscriptions[s["id"]] for s in new])
                else:
                    emit(event=op or "unknown", message=msg)
            elif frame and frame[0] == OP_MESSAGE_DATA:
                sid, log_time = struct.unpack_from("<IQ", frame, 1)
                topic = subscriptions.get(sid, f"?{sid}")
                counts[topic] = counts.get(topic, 0) + 1
                if counts[topic] <= a.count:
                    emit(event="message", topic=topic, log_time=log_time, data=frame[13:].hex())
    except ConnectionClosed as e:
        code = e.rcvd.code if e.rcvd else "no close frame"
        return counts, True, f"server closed the connection ({code})"
    return counts, False, "done"

if __name__ == "__main__":
    main()

"""A Foxglove WebSocket client for the tests, written from the protocol, not the SDK.

It speaks what the Foxglove app speaks (the ws-protocol spec): the subprotocol
``foxglove.sdk.v1`` (the SDK's name for the ``foxglove.websocket.v1`` messages), the
``serverInfo`` / ``advertise`` / ``status`` JSON messages from the server, ``subscribe``
from the client, and binary message-data frames: opcode 0x01, the subscription id
(uint32 LE), the log time (uint64 LE, ns) and the payload. ``stalled_client`` is a
client that subscribes and never reads again. ``bench/foxglove_live.py`` uses both.
"""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import threading
from dataclasses import dataclass
from typing import Any

import websockets.sync.client

SUBPROTOCOLS = [websockets.Subprotocol("foxglove.sdk.v1")]
MESSAGE_DATA = 0x01
GUARD_SECONDS = 60.0  # only stops a hung test; nothing here measures speed
_HEADER = struct.Struct("<BIQ")


@dataclass(frozen=True)
class Message:
    topic: str
    log_time: int  # ns since the Unix epoch
    data: bytes

    def json(self) -> Any:
        return json.loads(self.data)


class FoxgloveClient:
    """Connects, reads in a thread, keeps every JSON op and every message it gets."""

    def __init__(self, url: str) -> None:
        self.socket = websockets.sync.client.connect(
            url, subprotocols=SUBPROTOCOLS, max_size=None, open_timeout=GUARD_SECONDS
        )
        self.ops: list[dict[str, Any]] = []
        self.channels: dict[int, dict[str, Any]] = {}  # advertised, by channel id
        self.messages: list[Message] = []
        self._topic_of: dict[int, str] = {}  # subscription id -> topic
        self._changed = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    @property
    def subprotocol(self) -> str | None:
        return self.socket.subprotocol

    def _read(self) -> None:
        try:
            for frame in self.socket:
                with self._changed:
                    if isinstance(frame, str):
                        op = json.loads(frame)
                        self.ops.append(op)
                        if op.get("op") == "advertise":
                            for channel in op["channels"]:
                                self.channels[channel["id"]] = channel
                    elif frame[0] == MESSAGE_DATA:
                        _, subscription, log_time = _HEADER.unpack_from(frame)
                        topic = self._topic_of[subscription]
                        self.messages.append(Message(topic, log_time, frame[_HEADER.size :]))
                    self._changed.notify_all()
        except websockets.ConnectionClosed:
            pass

    def wait(self, predicate: Any, timeout: float = GUARD_SECONDS) -> bool:
        with self._changed:
            return self._changed.wait_for(lambda: predicate(self), timeout)

    def topics(self) -> dict[str, dict[str, Any]]:
        with self._changed:
            return {channel["topic"]: channel for channel in self.channels.values()}

    def subscribe(self, topics: list[str]) -> None:
        by_topic = self.topics()
        subscriptions = []
        with self._changed:
            for topic in topics:
                subscription = len(self._topic_of) + 1
                self._topic_of[subscription] = topic
                subscriptions.append({"id": subscription, "channelId": by_topic[topic]["id"]})
        self.send({"op": "subscribe", "subscriptions": subscriptions})

    def send(self, message: dict[str, Any] | bytes) -> None:
        self.socket.send(message if isinstance(message, bytes) else json.dumps(message))

    def received(self, topic: str) -> list[Message]:
        with self._changed:
            return [m for m in self.messages if m.topic == topic]

    def close(self) -> None:
        self.socket.close()
        self._reader.join()


def _masked_text_frame(text: str) -> bytes:
    payload, mask = text.encode(), os.urandom(4)
    n = len(payload)
    header = bytes([0x81]) + (
        bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n)
    )
    return header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


def stalled_client(port: int, channel_ids: list[int]) -> socket.socket:
    """A websocket client that subscribes to ``channel_ids`` and never reads again."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        (
            f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
            "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
        ).encode()
    )
    response = b""
    while b"\r\n\r\n" not in response:
        response += sock.recv(1)  # byte by byte: nothing past the handshake is read
    assert b" 101 " in response.split(b"\r\n")[0], response
    subscriptions = [{"id": i + 1, "channelId": c} for i, c in enumerate(channel_ids)]
    sock.sendall(
        _masked_text_frame(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
    )
    return sock

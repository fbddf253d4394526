"""A browser tab without a browser: a raw viser websocket client for attack tests.

It connects over a real loopback websocket, speaks viser's wire format in both
directions (``app.dashboard.viser_wire``), registers like a browser does
(its first camera message) and records everything the server sends, so a test can
send any message a hostile page could and wait for what comes back.
"""

from __future__ import annotations

import base64
import os
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import websockets.sync.client
from websockets.frames import Frame, Opcode

from app.dashboard.viser_wire import REGISTER_CAMERA, SUBPROTOCOL, decode_frame, encode_message

# Guards against a hung test only; nothing here measures speed.
GUARD_SECONDS = 60.0
PROTOCOL = websockets.Subprotocol(SUBPROTOCOL)
POSE_TYPES = ("SetPositionMessage", "SetOrientationMessage")
_TCP_CLOSE, _TCP_CLOSE_WAIT = 7, 8  # linux/tcp_states.h: reset, or the peer's FIN


def connect(url: str, headers: dict[str, str] | None = None) -> Any:
    return websockets.sync.client.connect(
        url,
        subprotocols=[PROTOCOL],
        max_size=None,
        open_timeout=GUARD_SECONDS,
        additional_headers=headers or {},
    )


class RawTab:
    def __init__(self, url: str, headers: dict[str, str] | None = None) -> None:
        self.socket = connect(url, headers)
        self.messages: list[dict[str, Any]] = []
        self.scene_frames = 0  # frames that moved the scene
        self._changed = threading.Condition()
        self._closed = False
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.send(REGISTER_CAMERA)  # viser counts a tab as connected from its first camera message

    def _read(self) -> None:
        try:
            for frame in self.socket:
                assert isinstance(frame, bytes)
                decoded = decode_frame(frame)
                with self._changed:
                    self.messages.extend(decoded)
                    self.scene_frames += any(m["type"] in POSE_TYPES for m in decoded)
                    self._changed.notify_all()
        except websockets.ConnectionClosed:
            pass
        finally:
            with self._changed:
                self._closed = True
                self._changed.notify_all()

    def send(self, message: dict[str, Any]) -> None:
        self.socket.send(encode_message(message))

    def close(self) -> None:
        self.socket.close()
        self._reader.join()

    def __enter__(self) -> RawTab:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- waiting -------------------------------------------------------------------------
    def wait_for(
        self, predicate: Callable[[dict[str, Any]], bool], start: int = 0
    ) -> dict[str, Any]:
        """The first message (from index ``start``) that matches, waiting for it."""
        with self._changed:
            index = start
            while True:
                for message in self.messages[index:]:
                    if predicate(message):
                        return message
                index = len(self.messages)
                assert not self._closed, "the server closed the connection"
                assert self._changed.wait(GUARD_SECONDS), "nothing arrived (hung test guard)"

    def download(self, start: int = 0) -> tuple[dict[str, Any], bytes]:
        """The first file download after message ``start``: its start message (name,
        declared size) and the bytes of its parts, in order."""
        begin = self.wait_for(lambda m: m["type"] == "FileTransferStartDownload", start)
        parts = [
            self.wait_for(
                lambda m, i=i: (
                    m["type"] == "FileTransferPart"
                    and m["transfer_uuid"] == begin["transfer_uuid"]
                    and m["part_index"] == i
                ),
                start,
            )["content"]
            for i in range(begin["part_count"])
        ]
        return begin, b"".join(parts)

    def scene_rate(self, frames: int) -> float:
        """Scene frames a second over the next ``frames`` frames (a measurement, not
        a limit: it waits as long as they take)."""
        with self._changed:
            start, t0 = self.scene_frames, time.perf_counter()
            while self.scene_frames < start + frames:
                assert not self._closed, "the server closed the connection"
                assert self._changed.wait(GUARD_SECONDS), "no scene frame (hung test guard)"
            return (self.scene_frames - start) / (time.perf_counter() - t0)

    def mark(self) -> int:
        with self._changed:
            return len(self.messages)

    def notification(self, text: str, start: int = 0) -> dict[str, Any]:
        def matches(m: dict[str, Any]) -> bool:
            if m["type"] != "NotificationShowMessage":
                return False
            props = m.get("props", m)
            return text in f"{props.get('title')} {props.get('body')}"

        return self.wait_for(matches, start)

    # ---- the tab's widgets ---------------------------------------------------------------------
    def widget(self, label: str, kind: str | None = None) -> dict[str, Any]:
        """The creation message of the (latest) widget with this label."""

        def matches(m: dict[str, Any]) -> bool:
            return (
                m["type"].startswith("Gui")
                and m["type"].endswith("Message")
                and m.get("props", {}).get("label") == label
                and (kind is None or m["type"] == kind)
            )

        self.wait_for(matches)
        with self._changed:
            return [m for m in self.messages if matches(m)][-1]

    def set_value(self, label: str, value: Any, kind: str | None = None) -> None:
        uuid = self.widget(label, kind)["uuid"]
        self.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})

    def click(self, label: str) -> None:
        self.set_value(label, True, "GuiButtonMessage")

    def command(self, name: str) -> None:
        register = self.wait_for(
            lambda m: m["type"] == "RegisterCommandMessage" and m["props"]["label"] == name
        )
        self.send({"type": "CommandTriggerMessage", "uuid": register["uuid"]})


class SilentTab:
    """A tab that registers and then never reads: a plain socket with a 4 KiB receive
    buffer, the websocket handshake by hand, one camera message, then nothing. (A
    websockets client would keep reading into its own queue in a background thread.)

    ``status`` is the HTTP status of the handshake: 101 (accepted) or the refusal's,
    whose text is ``refusal``.
    """

    def __init__(self, port: int) -> None:
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        self.socket.settimeout(GUARD_SECONDS)
        self.socket.connect(("127.0.0.1", port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.socket.sendall(
            f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
            f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n".encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.socket.recv(1)  # byte by byte: read the head and nothing after
            assert chunk, "the server closed the connection during the handshake"
            head += chunk
        self.status = int(head.split()[1])
        self.refusal = ""
        if self.status != 101:
            self.refusal = self._rest_of_refusal(head)
            self.close()
            return
        frame = Frame(Opcode.BINARY, encode_message(REGISTER_CAMERA))
        self.socket.sendall(frame.serialize(mask=True))

    def _rest_of_refusal(self, head: bytes) -> str:
        length = 0
        for line in head.decode("latin-1").split("\r\n"):
            if line.lower().startswith("content-length:"):
                length = int(line.split(":", 1)[1])
        body = b""
        while len(body) < length:
            chunk = self.socket.recv(length - len(body))
            if not chunk:
                break
            body += chunk
        return body.decode(errors="replace")

    def send(self, message: dict[str, Any]) -> None:
        """Send a message as a tab does (a masked frame); still reading nothing."""
        self.socket.sendall(Frame(Opcode.BINARY, encode_message(message)).serialize(mask=True))

    def closed_by_server(self) -> bool:
        """Whether the server has closed or reset this connection, read from the
        kernel's TCP state (Linux ``TCP_INFO``), so the tab still reads nothing: unread
        data would stand in front of the end of the stream."""
        state = self.socket.getsockopt(socket.IPPROTO_TCP, socket.TCP_INFO, 1)[0]
        return state in (_TCP_CLOSE, _TCP_CLOSE_WAIT)

    def close(self) -> None:
        self.socket.close()

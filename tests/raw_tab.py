"""A browser tab without a browser: a raw viser websocket client for attack tests.

It connects over a real loopback websocket, speaks viser's wire format in both
directions (``app.dashboard.viser_wire``), registers like a browser does
(its first camera message) and records everything the server sends, so a test can
send any message a hostile page could and wait for what comes back.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import websockets.sync.client

from app.dashboard.viser_wire import REGISTER_CAMERA, SUBPROTOCOL, decode_frame, encode_message

# Guards against a hung test only; nothing here measures speed.
GUARD_SECONDS = 60.0
PROTOCOL = websockets.Subprotocol(SUBPROTOCOL)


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

"""A minimal viser protocol client for server tests without a browser (helpers + self-test).

It speaks the real wire format (``app.dashboard.viser_wire``) over a real websocket, so a test sees exactly what a browser
would be sent.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import websockets.sync.client

from app.dashboard.viser_wire import SUBPROTOCOL, decode_frame

# Guards against a hung test only; nothing here measures speed.
_RECV_GUARD_SECONDS = 60.0


def receive_until(
    port: int, predicate: Callable[[dict[str, Any]], bool], host: str = "127.0.0.1"
) -> dict[str, Any]:
    """Connect like a browser tab and return the first message matching ``predicate``."""
    with websockets.sync.client.connect(
        f"ws://{host}:{port}",
        subprotocols=[websockets.Subprotocol(SUBPROTOCOL)],
        max_size=None,
        open_timeout=_RECV_GUARD_SECONDS,
    ) as socket:
        while True:
            frame = socket.recv(timeout=_RECV_GUARD_SECONDS)
            assert isinstance(frame, bytes)
            for message in decode_frame(frame):
                if predicate(message):
                    return message


def listening_addresses(port: int) -> set[str]:
    """Local IPv4/IPv6 addresses with a TCP socket listening on ``port`` (Linux /proc)."""
    addresses = set()
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except FileNotFoundError:
            continue
        for line in lines:
            fields = line.split()
            local, state = fields[1], fields[3]
            address_hex, port_hex = local.split(":")
            if state == "0A" and int(port_hex, 16) == port:  # 0A = LISTEN
                addresses.add(_decode_address(address_hex, width))
    return addresses


def _decode_address(address_hex: str, width: int) -> str:
    import ipaddress

    raw = bytes.fromhex(address_hex)
    # /proc stores each 32-bit word in host (little-endian) order.
    words = [raw[i : i + 4][::-1] for i in range(0, len(raw), 4)]
    packed = b"".join(words)
    return str(ipaddress.ip_address(packed))


def test_proc_address_decoding() -> None:
    assert _decode_address("0100007F", 8) == "127.0.0.1"
    assert _decode_address("00000000000000000000000001000000", 32) == "::1"

"""DNS rebinding against a real server on loopback: a page served under an attacker's
name that then resolves to 127.0.0.1 sends that name as ``Host`` (and as ``Origin``, so
the origin check alone cannot tell). The Host check parses the name instead of
matching a prefix: only literal loopback addresses, ``localhost`` and ``*.localhost``
pass. Every request here goes over a real socket with exactly the headers a rebinding
browser would send: the page with ``http.client``, the websocket upgrade raw.
"""

from __future__ import annotations

import base64
import os
import socket

import pytest
from dashboard_fixtures import http_get
from raw_tab import GUARD_SECONDS

from app.dashboard.app import Dashboard
from app.dashboard.viser_wire import SUBPROTOCOL

# From dashboard_fixtures (a plugin of the whole suite, tests/conftest.py): recordings, dashboard

# Names an attacker owns in DNS and can point at 127.0.0.1: each used to pass as a
# name "starting with 127." or would pass a check by prefix or suffix.
REBINDING_NAMES = (
    "127.attacker.example",
    "127.0.0.1.nip.io",
    "localhost.attacker.example",
    "127.0.0.1.attacker.example",
    "localhost-attacker.example",
    "attacker.example",
)
THIS_MACHINE = ("127.0.0.1", "127.0.0.2", "localhost", "fdms.localhost", "[::1]")


def upgrade_status(port: int, host: str, origin: str | None) -> int:
    """The HTTP status of a websocket upgrade to ``127.0.0.1:port`` with these
    ``Host`` / ``Origin`` headers (101: the websocket was accepted)."""
    key = base64.b64encode(os.urandom(16)).decode()
    lines = [
        "GET / HTTP/1.1",
        f"Host: {host}",
        "Upgrade: websocket",
        "Connection: Upgrade",
        f"Sec-WebSocket-Key: {key}",
        "Sec-WebSocket-Version: 13",
        f"Sec-WebSocket-Protocol: {SUBPROTOCOL}",
        *([f"Origin: {origin}"] if origin is not None else []),
    ]
    with socket.create_connection(("127.0.0.1", port), timeout=GUARD_SECONDS) as sock:
        sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        answer = b""
        while b"\r\n" not in answer:
            chunk = sock.recv(4096)
            assert chunk, "the server closed the connection without an answer"
            answer += chunk
    return int(answer.split(b" ", 2)[1])


def page_status(port: int, host: str, origin: str | None) -> int:
    headers = {"Host": host, **({"Origin": origin} if origin is not None else {})}
    return http_get(port, "/", headers).status


@pytest.mark.parametrize("with_origin", [False, True], ids=["no-origin", "own-origin"])
@pytest.mark.parametrize("name", REBINDING_NAMES)
def test_rebinding_names_get_403_on_the_page_and_the_websocket(
    dashboard: Dashboard, name: str, with_origin: bool
) -> None:
    port = dashboard.server.get_port()  # type: ignore[union-attr]
    sessions = set(dashboard.sessions)
    for host in (f"{name}:{port}", name):
        origin = f"http://{host}" if with_origin else None  # the rebinding page's own
        assert page_status(port, host, origin) == 403, host
        assert upgrade_status(port, host, origin) == 403, host
    assert set(dashboard.sessions) == sessions  # no tab registered, none took control


@pytest.mark.parametrize("with_origin", [False, True], ids=["no-origin", "own-origin"])
@pytest.mark.parametrize("name", THIS_MACHINE)
def test_names_of_this_machine_are_served(
    dashboard: Dashboard, name: str, with_origin: bool
) -> None:
    # The positive control of the test above: same requests, a name that is ours.
    port = dashboard.server.get_port()  # type: ignore[union-attr]
    host = f"{name}:{port}"
    origin = f"http://{host}" if with_origin else None
    assert page_status(port, host, origin) == 200
    assert upgrade_status(port, host, origin) == 101


@pytest.mark.parametrize(
    "host",
    ["", "127.0.0.1:abc", "[::1", "[127.0.0.1]:80", "127.0.0.1:80@attacker.example", "::1:80"],
)
def test_malformed_hosts_are_403_not_a_server_error(dashboard: Dashboard, host: str) -> None:
    port = dashboard.server.get_port()  # type: ignore[union-attr]
    assert upgrade_status(port, host, None) == 403

"""Who may load the dashboard's page and open its websocket: the ``Host`` header,
the ``Origin`` and the access token (plain HTTP rules, no viser internals;
``viser_guard`` applies them to every request)."""

from __future__ import annotations

import contextlib
import hmac
import ipaddress
import re
from dataclasses import dataclass
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qs

_PORT = re.compile(r"[0-9]{1,5}")
_LABEL = re.compile(r"[a-z0-9](?:[a-z0-9-]{0,61}[a-z0-9])?")


def _header_host(header: str) -> str | None:
    """The name or address of a ``Host`` header without its port; None if malformed."""
    text = header.strip().lower()
    if text.startswith("["):  # [v6] or [v6]:port; brackets hold an IPv6 address only
        inside, bracket, rest = text[1:].partition("]")
        if not bracket or ":" not in inside:
            return None
        if rest and not (rest.startswith(":") and _PORT.fullmatch(rest[1:])):
            return None
        return inside
    if text.count(":") > 1:
        return text  # a bare IPv6 address: no port can follow it
    name, colon, port = text.partition(":")
    if colon and not _PORT.fullmatch(port):
        return None
    return name


def is_loopback_host_header(header: str) -> bool:
    """Whether a ``Host`` header names this machine by what it *is*, not by what it
    resolves to: a literal loopback address (127.0.0.0/8, ::1, an IPv4-mapped
    127.x; with or without port and brackets), ``localhost`` or ``*.localhost``
    (RFC 6761: never looked up in DNS). Nothing by prefix: ``127.attacker.example``,
    ``127.0.0.1.nip.io`` and ``localhost.attacker.example`` are names whose DNS the
    attacker controls, so a rebinding page under them must not pass."""
    name = _header_host(header)
    if not name:
        return False
    try:
        address = ipaddress.ip_address(name)
    except ValueError:
        labels = name.split(".")
        return labels[-1] == "localhost" and all(_LABEL.fullmatch(x) for x in labels[:-1])
    mapped = getattr(address, "ipv4_mapped", None)
    return address.is_loopback or (mapped is not None and mapped.is_loopback)


@dataclass(frozen=True)
class AccessPolicy:
    """Who may load the page and open the websocket.

    ``loopback``: the server is bound to a loopback address; then the ``Host`` header
    must name this machine (a DNS-rebinding page cannot use our port under its own
    name). ``token``: required, when set, on the page (``?token=``, which sets a
    cookie) and on the websocket (the cookie, or ``?token=`` for scripts); mandatory
    off loopback. A browser's websocket ``Origin`` must be the page's own origin
    (``http://`` + the ``Host`` it asked for) or one of ``allowed_origins``.
    """

    loopback: bool
    token: str | None
    allowed_origins: tuple[str, ...] = ()

    def cookie_name(self, port: int) -> str:
        return f"fdms-token-{port}"  # cookies ignore ports: one name per server

    def refusal(self, path: str, headers: Any, port: int) -> str | None:
        """Why this request is refused, or None to let viser serve it."""
        hosts, origins = headers.get_all("Host"), headers.get_all("Origin")
        if len(hosts) != 1 or len(origins) > 1:
            return "one Host header, and at most one Origin header, are required"
        host = hosts[0]
        if self.loopback and not (
            is_loopback_host_header(host) or _header_host(host) in self._origin_hosts()
        ):
            return f"host {host[:100]!r} is not this machine (see --allow-origin)"
        if origins:
            origin = origins[0]
            allowed = {
                f"http://{host}".lower(),
                *(o.rstrip("/").lower() for o in self.allowed_origins),
            }
            if origin.rstrip("/").lower() not in allowed:
                return f"origin {origin[:100]!r} is not allowed (see --allow-origin)"
        if self.token is not None and not self._has_token(path, headers, port):
            return "a valid access token is required (open the URL printed at start)"
        return None

    def _origin_hosts(self) -> set[str]:
        """Names the operator vouched for with ``--allow-origin`` (a proxy, an alias)."""
        names = {
            _header_host(o.partition("://")[2].partition("/")[0]) for o in self.allowed_origins
        }
        return {n for n in names if n}  # an origin without a host vouches for no Host

    def _has_token(self, path: str, headers: Any, port: int) -> bool:
        assert self.token is not None
        offered = parse_qs(path.partition("?")[2]).get("token", [])
        cookies: SimpleCookie = SimpleCookie()
        for header in headers.get_all("Cookie"):
            with contextlib.suppress(Exception):
                cookies.load(header)
        morsel = cookies.get(self.cookie_name(port))
        if morsel is not None:
            offered.append(morsel.value)
        return any(hmac.compare_digest(t.encode(), self.token.encode()) for t in offered)

    def set_cookie(self, path: str, port: int) -> str | None:
        """The ``Set-Cookie`` for a page request that presented the token in its URL."""
        if self.token is None or not parse_qs(path.partition("?")[2]).get("token"):
            return None
        return f"{self.cookie_name(port)}={self.token}; Path=/; HttpOnly; SameSite=Strict"

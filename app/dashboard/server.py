"""Starting the viser server safely: loopback by default, no silent port hopping, no
tunnel, same-origin only, a token off loopback.

viser binds 0.0.0.0 by default and, when the port is taken, silently tries port+1,
port+2, ...; a teleop dashboard that can move a robot hand must do neither. We check
the port ourselves before viser sees it, and check again what viser bound. The origin
and token checks, the message gate and the removal of viser's share handler are in
``viser_guard`` (the one module that touches viser internals).
"""

from __future__ import annotations

import errno
import secrets
import socket
import sys
from typing import Any

import viser

from app.dashboard.access import AccessPolicy
from app.dashboard.config import DEFAULT_MAX_TABS
from app.dashboard.viser_guard import Gate, start_guarded_viser
from app.streams.exposure import is_loopback_host
from synergies.errors import FdmsError, FdmsRuntimeError


class PortInUseError(FdmsRuntimeError):
    """The requested dashboard port is already taken."""


class ServerBindError(FdmsRuntimeError):
    """The dashboard could not bind where it was asked to."""


def exposure_warning(host: str, port: int) -> str | None:
    """The warning to print for a host reachable from other machines, or None."""
    if is_loopback_host(host):
        return None
    return (
        f"warning: the dashboard listens on {host}:{port}, reachable from other machines. "
        "It asks for the access token in the URL below; anyone who has that URL can take "
        "control and move the hand and arm, and plain HTTP is not encrypted. Use it only "
        "on a trusted network, or --host 127.0.0.1 to keep it local."
    )


def ensure_port_free(host: str, port: int) -> None:
    """Raise ``PortInUseError`` if a server already listens on ``host:port``.

    We bind with SO_REUSEADDR like asyncio's server does, so a port in TIME_WAIT after
    a previous run counts as free (viser would bind it) while a listening one does not.
    Port 0 (ask the OS for a free port) is never in use, but the host is still checked:
    an address this machine does not have would leave viser's thread failing alone.
    """
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as err:
        raise ServerBindError(f"cannot resolve host {host!r}: {err.strerror}") from None
    for family, kind, proto, _, address in infos:
        with socket.socket(family, kind, proto) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind(address)
            except OSError as err:
                if err.errno == errno.EADDRINUSE:
                    raise PortInUseError(
                        f"port {port} on {host} is already in use; stop the other server "
                        f"or pick another port with --port"
                    ) from None
                raise ServerBindError(f"cannot bind {host}:{port}: {err.strerror}") from None


class TokenRequiredError(FdmsError):
    """Off loopback, the dashboard runs only with an access token."""


def new_token() -> str:
    return secrets.token_urlsafe(24)


def access_policy(
    host: str, token: str | None, allowed_origins: tuple[str, ...] = ()
) -> AccessPolicy:
    """The policy for a bind address; off loopback without a token is refused."""
    loopback = is_loopback_host(host)
    if not loopback and not token:
        raise TokenRequiredError(
            f"--host {host} is reachable from other machines: a token is required"
        )
    return AccessPolicy(loopback=loopback, token=token or None, allowed_origins=allowed_origins)


def _camera_only(scope: Any, client_id: int, message: Any) -> bool:
    return scope is not None and type(message).__name__ == "ViewerCameraMessage"


def start_viser(
    host: str,
    port: int,
    *,
    verbose: bool = False,
    policy: AccessPolicy | None = None,
    gate: Gate = _camera_only,
    max_tabs: int = DEFAULT_MAX_TABS,
) -> viser.ViserServer:
    """A viser server bound exactly to ``host:port``, share button hidden, every
    request checked by ``policy`` and every client message by ``gate`` (by default
    only camera moves pass), at most ``max_tabs`` tabs open.

    Raises ``PortInUseError`` when the port is taken (before or while starting).
    """
    policy = policy or access_policy(host, None)
    ensure_port_free(host, port)
    server = start_guarded_viser(host, port, policy, gate, verbose=verbose, max_tabs=max_tabs)
    bound = server.get_port()
    if port != 0 and bound != port:
        # Someone took the port between our check and viser's bind: viser moved on.
        server.stop()
        raise PortInUseError(
            f"port {port} on {host} is already in use (viser fell back to {bound})"
        )
    # The share button opens a public tunnel to this machine; never offer it.
    server.gui.configure_theme(show_share_button=False, control_width="medium")
    return server


def print_exposure_warning(host: str, port: int) -> None:
    warning = exposure_warning(host, port)
    if warning:
        print(warning, file=sys.stderr)

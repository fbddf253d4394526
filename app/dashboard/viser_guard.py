"""Every place the dashboard reaches into viser's internals, checked at start-up.

viser (1.x) has no public hook for the three things a robot-control server needs, nor
for a cheap pose update (the last section; there a changed viser only costs speed, as
the scene falls back to viser's public setters):

- **what the HTTP server and the websocket accept**: viser passes its own
  ``process_request`` to ``websockets.asyncio.server.serve`` inside its server
  thread. While our ``ViserServer`` is being built we wrap that call and put the
  ``AccessPolicy`` (origin, host, token) in front of viser's handler; until the
  whole guard is in place every request is refused (503), so there is no window in
  which an unchecked connection gets in.
- **which client messages reach viser's handlers**: each connection dispatches
  incoming messages through ``_handle_incoming_message``; we replace it, on the
  server and on every connection before its first message, with the ``MessageGate``
  (the dashboard's validation layer). Messages of a type the gate does not know are
  dropped: fail closed.
- **the share tunnel**: viser registers a ``ShareUrlRequest`` handler that asks a
  public service for a tunnel. We unregister it, and ``request_share_url`` of our
  server subclass refuses anyway.
- **how many tabs, and what a tab that does not read may cost**: the tab limit, the
  backlog bound and viser's cross-thread event made thread-safe (``viser_tabs``); and
  each scene pose serialized once for all tabs (``viser_share``; speed only).

If any of these internals is not where this module expects it (a viser upgrade),
``start_guarded_viser`` stops the server and raises ``ViserInternalsChanged``: the
dashboard does not run unguarded.
"""

from __future__ import annotations

import asyncio
import contextlib
import http
import inspect
import sys
import threading
from collections.abc import Callable, Coroutine, Iterator, Mapping
from typing import Any

import numpy as np
import viser
import viser._messages as messages
import websockets.asyncio.server as ws_server

from app.dashboard import viser_sliders
from app.dashboard.access import AccessPolicy
from app.dashboard.config import DEFAULT_MAX_TABS
from app.dashboard.viser_share import share_serialization
from app.dashboard.viser_tabs import TabLimit, connection_buffers, make_thread_safe
from synergies.errors import FdmsError

# A part of an upload is 512 KiB; nothing a tab sends legitimately is near this.
# viser's own limit (50 MB a message) would let one message take 50 MB of memory.
MAX_MESSAGE_BYTES = 4 * 1024 * 1024
_VISER_HTTP_HANDLER = "viser_http_server"
_SERVE_LOCK = threading.Lock()  # one guarded construction at a time patches serve()
_GATE_ERRORS = [0]


class ViserInternalsChanged(FdmsError):
    """viser no longer looks the way this module was written against: refuse to run."""


class _HttpGuard:
    def __init__(self, policy: AccessPolicy, tabs: TabLimit) -> None:
        self.policy = policy
        self.tabs = tabs
        self.ready = False  # refuse everything until the whole guard is installed
        self.installed = False
        self.refused = 0

    def wrap(self, inner: Callable[..., Any]) -> Callable[..., Any]:
        self.installed = True

        def guarded(connection: Any, request: Any) -> Any:
            port = connection.local_address[1]
            if not self.ready:
                return connection.respond(http.HTTPStatus.SERVICE_UNAVAILABLE, "starting\n")
            why = self.policy.refusal(request.path, request.headers, port)
            if why is not None:
                self.refused += 1
                return connection.respond(http.HTTPStatus.FORBIDDEN, f"refused: {why}\n")
            too_many = self.tabs.refusal(connection, request)
            if too_many is not None:
                return too_many
            response = inner(connection, request)
            cookie = self.policy.set_cookie(request.path, port)
            if response is not None and cookie is not None:
                response.headers["Set-Cookie"] = cookie
            return response

        return guarded


@contextlib.contextmanager
def _guarded_serve(guard: _HttpGuard) -> Iterator[None]:
    original = ws_server.serve

    def serve(handler: Any, *args: Any, **kwargs: Any) -> Any:
        inner = kwargs.get("process_request")
        if getattr(inner, "__name__", None) == _VISER_HTTP_HANDLER:
            kwargs["process_request"] = guard.wrap(inner)  # type: ignore[arg-type]
            kwargs["max_size"] = MAX_MESSAGE_BYTES
            handler = guard.tabs.quiet(handler)  # undecodable messages: one line, capped
        return original(handler, *args, **kwargs)

    with _SERVE_LOCK:
        ws_server.serve = serve  # type: ignore[assignment,misc]
        try:
            yield
        finally:
            ws_server.serve = original  # type: ignore[misc]


# ---- the server ----------------------------------------------------------------------------
class GuardedViserServer(viser.ViserServer):
    """A ``ViserServer`` that never opens viser's public share tunnel."""

    share_requests_refused = 0

    def request_share_url(self, verbose: bool = True) -> str | None:
        type(self).share_requests_refused += 1
        return None

    def disconnect_share_url(self) -> None:
        return None


# The gate: ``gate(scope, client_id, message) -> bool``; scope is None for the server.
Gate = Callable[[Any, int, Any], bool]


def start_guarded_viser(
    host: str,
    port: int,
    policy: AccessPolicy,
    gate: Gate,
    *,
    verbose: bool = False,
    max_tabs: int = DEFAULT_MAX_TABS,
) -> GuardedViserServer:
    """Start viser with the access policy, the message gate, the tab limit and no
    share handler."""
    http_guard = _HttpGuard(policy, TabLimit(max_tabs))
    with _guarded_serve(http_guard):
        server = GuardedViserServer(host=host, port=port, verbose=verbose)
    try:
        _install(server, http_guard, gate)
    except BaseException:
        server.stop()
        raise
    http_guard.ready = True
    server._fdms_http_guard = http_guard  # type: ignore[attr-defined]  # tests read refused
    server._fdms_tabs = http_guard.tabs  # type: ignore[attr-defined]  # and the tab counts
    return server


def _install(server: GuardedViserServer, http_guard: _HttpGuard, gate: Gate) -> None:
    if not http_guard.installed:
        raise ViserInternalsChanged(
            "viser no longer serves HTTP through 'viser_http_server'; refusing to start "
            "without the origin/token check"
        )
    websock = getattr(server, "_websock_server", None)
    handlers = getattr(websock, "_incoming_handlers", None)
    connect_callbacks = getattr(websock, "_client_connect_cb", None)
    disconnect_callbacks = getattr(websock, "_client_disconnect_cb", None)
    loop = getattr(websock, "_background_event_loop", None)
    broadcast = getattr(websock, "_broadcast_buffer", None)
    if (
        not isinstance(handlers, dict)
        or not isinstance(connect_callbacks, list)
        or not isinstance(disconnect_callbacks, list)
        or not isinstance(getattr(websock, "_live_connections", None), dict)
        or not isinstance(getattr(broadcast, "message_event", None), asyncio.Event)
        or not isinstance(loop, asyncio.AbstractEventLoop)
        or not inspect.iscoroutinefunction(getattr(websock, "_handle_incoming_message", None))
    ):
        raise ViserInternalsChanged("viser's websocket server internals changed")
    for share in (messages.ShareUrlRequest, messages.ShareUrlDisconnect):
        handlers.pop(share, None)
    _gate_dispatch(websock, None, gate)
    tabs = http_guard.tabs
    make_thread_safe(broadcast.message_event, loop)  # type: ignore[union-attr]
    server._fdms_shared = share_serialization(broadcast)  # type: ignore[attr-defined]  # speed only

    async def gate_connection(connection: Any) -> None:
        # Runs before viser's own connect callbacks, so before the first message.
        _gate_dispatch(connection, connection, gate)
        found = connection_buffers(websock, connection)
        if found is None:  # fail closed: a tab whose writes cannot be watched
            print("fdms: viser's connection internals changed; tab closed", file=sys.stderr)
            raw = getattr(websock, "_live_connections", {}).get(connection.client_id)
            if raw is not None:
                raw.transport.abort()
            return
        raw, buffers = found
        make_thread_safe(buffers[0].message_event, loop)  # type: ignore[arg-type]
        tabs.watch(connection.client_id, raw, buffers)

    async def forget_connection(connection: Any) -> None:
        tabs.forget(connection.client_id)

    connect_callbacks.insert(0, gate_connection)
    disconnect_callbacks.insert(0, forget_connection)
    tabs.start_checks(loop)  # type: ignore[arg-type]


def _gate_dispatch(handler: Any, scope: Any, gate: Gate) -> None:
    original: Callable[[int, Any], Coroutine[Any, Any, None]] = handler._handle_incoming_message

    async def gated(client_id: int, message: Any) -> None:
        try:
            allowed = gate(scope, client_id, message)
        except Exception as err:  # the gate failing must refuse, never let through
            _GATE_ERRORS[0] += 1
            if _GATE_ERRORS[0] <= 5:  # a hostile tab must not flood the log
                print(f"fdms: message gate error, message dropped: {err!r}", file=sys.stderr)
            return
        if allowed:
            await original(client_id, message)

    handler._handle_incoming_message = gated


# ---- small accessors of client and handle internals ----------------------------------------
def tab_limit(server: viser.ViserServer) -> TabLimit:
    """The tab limit and backlog watch of a server from ``start_guarded_viser``."""
    return server._fdms_tabs  # type: ignore[attr-defined,no-any-return]


def gui_input_handle(client: viser.ClientHandle, uuid: str) -> Any:
    """The client-scoped GUI input with this uuid, or None."""
    return gui_inputs(client).get(uuid)


def gui_inputs(client: viser.ClientHandle) -> Mapping[str, Any]:
    """The tab's GUI inputs by uuid: viser's own map, to read only."""
    return client.gui._gui_input_handle_from_uuid


def in_hidden_container(handle: Any) -> bool:
    """Whether a folder or tab group enclosing ``handle`` is hidden: a widget's own
    ``visible`` says nothing of its folder's (the hidden Replay folder's slider is
    visible itself). A container that cannot be found counts as hidden: fail closed."""
    node = handle
    for _ in range(32):  # panels nest three deep; a cycle must not loop forever
        if isinstance(node, viser.GuiTabHandle):
            node = node._parent  # a tab of a tab group: the group can be hidden
        impl = getattr(node, "_impl", None)
        parent_id = getattr(impl, "parent_container_id", None)
        if parent_id == "root":
            return False
        try:
            node = impl.gui_api._resolve_container_handle(parent_id)  # type: ignore[union-attr]
        except (AttributeError, KeyError):
            return True
        if not getattr(node, "visible", True):
            return True
    return True


def command_handle(client: viser.ClientHandle, uuid: str) -> Any:
    return client.gui._command_handle_from_uuid.get(uuid)


def transform_controls(client: viser.ClientHandle, name: str) -> Any:
    return client.scene._handle_from_transform_controls_name.get(name)


def send_to_client(client: viser.ClientHandle, message: Any) -> None:
    client._websock_connection.queue_message(message)


def handle_uuid(handle: Any) -> str:
    """The id viser's messages use for a GUI handle or command."""
    return str(handle._impl.uuid)


def as_stored(handle: Any, value: Any) -> Any:
    """``value`` from a tab cast the way viser casts it before storing it in ``handle``
    (JavaScript sends 3 for 3.0, and lists for tuples)."""
    current = handle.value
    if isinstance(current, tuple):
        return tuple(type(current[0])(v) for v in value) if current else tuple(value)
    return type(current)(value)


def resync_value(handle: Any) -> None:
    """Send a handle's server-side value back to its tab (undo a refused edit there)."""
    handle._queue_update("value", handle.value)


def wrap_callbacks(handle: Any, attribute: str, wrap: Callable[[Any], Any]) -> None:
    """Wrap each callback in ``handle._impl.<attribute>`` once (idempotent)."""
    callbacks = getattr(handle._impl, attribute)
    for i, callback in enumerate(callbacks):
        if not getattr(callback, "_fdms_wrapped", False):
            callbacks[i] = wrap(callback)


def check_handle_internals(client: viser.ClientHandle) -> None:
    """Fail closed when the per-client internals the gate reads (and the slider
    ranges the Coordinates panel sets, ``viser_sliders``) are gone."""
    for owner, name in (
        (client.gui, "_gui_input_handle_from_uuid"),
        (client.gui, "_command_handle_from_uuid"),
        (client.gui, "_resolve_container_handle"),
        (client.scene, "_handle_from_transform_controls_name"),
        (client, "_websock_connection"),
        *viser_sliders.INTERNALS,
    ):
        if not hasattr(owner, name):
            raise ViserInternalsChanged(f"viser internals changed: no {name}")


def ack_upload_part(
    client: viser.ClientHandle, button_uuid: str, transfer_uuid: str, done: int, total: int
) -> None:
    send_to_client(client, messages.FileTransferPartAck(button_uuid, transfer_uuid, done, total))


# The type of a command's hotkey (a Literal of viser's key names), for the arm panel.
HotkeyKey = messages.HotkeyKey


# ---- scene poses: viser's pose setter in its two effective steps ----------------------
# ``handle.position = ...`` costs ~50 us in viser 1.1 (vector cast, ``np.allclose`` against
# the old value, message). The scene sync knows already which poses changed, so it does
# the setter's two effective steps: store the value in the node's state and queue the
# same message through the same scene-API method (~14 us).
POSE_MESSAGES = ("SetPositionMessage", "SetOrientationMessage")


def direct_pose_nodes(handles: list[viser.SceneNodeHandle]) -> list[Any] | None:
    """The handles' node states, if this viser exposes what a pose update needs; None
    (use the public setters) otherwise, or for no handles."""
    if not handles or not all(hasattr(messages, name) for name in POSE_MESSAGES):
        return None
    nodes = [getattr(handle, "_impl", None) for handle in handles]
    for node in nodes:
        if not (
            node is not None
            and isinstance(getattr(node, "position", None), np.ndarray)
            and isinstance(getattr(node, "wxyz", None), np.ndarray)
            and isinstance(getattr(node, "name", None), str)
            and callable(getattr(getattr(node, "api", None), "_queue_scene_message", None))
        ):
            return None
    return nodes


def _queue_poses(nodes: list[Any], which: list[int], rows: list[list[float]], field: str) -> None:
    """Set ``field`` (``position`` or ``wxyz``) of ``nodes[which[j]]`` to ``rows[j]``."""
    message = messages.SetPositionMessage if field == "position" else messages.SetOrientationMessage
    for i, row in zip(which, rows, strict=True):
        node, vector = nodes[i], tuple(row)
        getattr(node, field)[:] = vector
        node.api._queue_scene_message(message(node.name, vector))


def queue_positions(nodes: list[Any], which: list[int], rows: list[list[float]]) -> None:
    """Set ``nodes[which[j]]``'s position to ``rows[j]`` (nodes of ``direct_pose_nodes``)."""
    _queue_poses(nodes, which, rows, "position")


def queue_orientations(nodes: list[Any], which: list[int], rows: list[list[float]]) -> None:
    """Set ``nodes[which[j]]``'s orientation (wxyz) to ``rows[j]``."""
    _queue_poses(nodes, which, rows, "wxyz")

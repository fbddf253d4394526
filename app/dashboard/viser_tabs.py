"""Tabs the server can afford: a limit on open tabs, a bound on what a tab that does
not read may leave queued, and viser's cross-thread wake-up made thread-safe.

Part of the guard (``viser_guard`` installs it; the same rule: each viser internal it
needs is checked, and a changed viser refuses to start):

- **limit**: at most ``max_tabs`` websockets are open. One more is refused in its
  HTTP upgrade (503 with the reason), so it never gets a connection, a session or a
  slot; the page itself is refused the same way while the limit is reached. A slot
  is free again when its socket has closed, however it closed.
- **backlog**: viser queues a tab's messages and writes them on its event loop; a
  tab that does not read blocks only its own writer there. What waits for it stays
  bounded: viser keeps only the newest pose of each scene node for a tab that is
  behind (older scene frames are dropped, never the glove's samples, which no tab
  is sent), plus the frame being written. A tab whose write has not completed while
  ``MAX_BACKLOG_MESSAGES`` newer messages were queued for it (a few seconds of
  scene) is closed: it frees its slot instead of holding it.
- **log**: a message viser cannot decode (an unknown type, bad msgpack, wrong
  fields) raises in viser's reader before the gate sees it and ends the tab's
  handler; websockets then printed a ~13-line "connection handler failed" traceback
  per connection. The handler is wrapped: such a tab is closed (1003) with one line
  on the operator's terminal, the first ``MAX_LOGGED`` times, then one line that
  says the rest are not logged (as for the gate's errors and the backlog resets).
- **wake-up**: viser sets its buffers' ``asyncio.Event`` from whatever thread queues
  a message (the dashboard's view loop); ``asyncio.Event`` is not thread-safe, and
  under many tabs that raised ``RuntimeError: deque mutated during iteration`` in the
  live loop. Off the event loop's thread the event now only records the flag and
  wakes its waiters through ``loop.call_soon_threadsafe``.
"""

from __future__ import annotations

import asyncio
import contextlib
import http
import itertools
import socket
import struct
import sys
import threading
from collections.abc import Awaitable, Callable
from typing import Any

# ~8 s of a moving scene (~1,300 pose messages a second); a tab that reads takes each
# frame within milliseconds on loopback and within a second on a slow network.
MAX_BACKLOG_MESSAGES = 10_000
CHECK_PERIOD_S = 0.25
# The kernel's send buffer of a tab's socket (Linux doubles it). Left to autotuning it
# grows to 4 MB, and a tab that does not read would look like one that does until that
# is full (a minute of scene); 128 KiB still carries ~1 MB/s across a 100 ms round
# trip, ten times what a tab is sent.
SEND_BUFFER_BYTES = 64 * 1024
# A tab this far behind gets no panel refreshes until it catches up: it would not
# see them soon, and a silent tab must not cost the view loop what a watching one does.
BEHIND_MESSAGES = 500
_PAGE_PATHS = ("/", "/index.html")
MAX_LOGGED = 5  # lines a hostile page can put on the operator's terminal, per kind
UNSUPPORTED_DATA = 1003  # websocket close code: a message this server cannot take


class ThreadSafeEvent(asyncio.Event):
    """An ``asyncio.Event`` that may be set from any thread (see the module text).

    Off the loop's thread ``set`` only raises the flag (so ``is_set()`` is true at
    once, as viser expects): viser follows each such ``set`` with its own
    ``loop.call_soon_threadsafe(event.set)`` (at once, or when the atomic block
    ends), and that ``set``, on the loop's thread, wakes the waiters even though the
    flag is already up. No extra wake-up per message, none from the wrong thread.
    """

    _fdms_loop: asyncio.AbstractEventLoop

    def set(self) -> None:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self._fdms_loop:
            self._value = False  # wake the waiters an earlier off-thread set left waiting
            super().set()
        else:
            self._value = True


def make_thread_safe(event: Any, loop: asyncio.AbstractEventLoop) -> None:
    """Turn viser's ``asyncio.Event`` into a ``ThreadSafeEvent`` in place: its state
    and waiters stay, only ``set`` changes."""
    if type(event) is asyncio.Event:
        event.__class__ = ThreadSafeEvent
        event._fdms_loop = loop


class _Watch:
    """One open tab's writes: while one is pending, how much queued up behind it."""

    def __init__(self, connection: Any, buffers: tuple[Any, ...]) -> None:
        self.connection = connection
        self.buffers = buffers  # the tab's own buffer and the broadcast buffer
        # Each pending write (viser has two writers a tab: its own buffer and the
        # broadcast) -> the messages queued when it began. A tab that reads, however
        # slowly, completes its oldest write; one that does not, never.
        self._pending: dict[int, int] = {}
        self._writes = itertools.count()

    def queued(self) -> int:
        return sum(int(buffer.message_counter) for buffer in self.buffers)

    def wrap_send(self) -> None:
        original = self.connection.send

        async def send(*args: Any, **kwargs: Any) -> Any:
            write = next(self._writes)
            self._pending[write] = self.queued()
            try:
                return await original(*args, **kwargs)
            finally:
                del self._pending[write]

        self.connection.send = send

    def backlog(self) -> int:
        """Messages queued for this tab since its oldest pending write began."""
        starts = list(self._pending.values())
        return self.queued() - min(starts) if starts else 0


class TabLimit:
    """The open-tab count and the backlog watch (state of one server)."""

    def __init__(self, max_tabs: int, max_backlog: int = MAX_BACKLOG_MESSAGES) -> None:
        self.max_tabs = max_tabs
        self.max_backlog = max_backlog
        self.open = 0
        self.refused = 0  # tabs refused at the limit
        self.dropped = 0  # tabs closed for their backlog
        self.undecodable = 0  # tabs closed for a message viser could not decode
        self._watches: dict[int, _Watch] = {}
        self._lock = threading.Lock()  # the count is read by tests from other threads

    def why_full(self) -> str:
        return (
            f"too many tabs: {self.open} are open, the limit (--max-tabs {self.max_tabs}); "
            "close one and reload"
        )

    def refusal(self, connection: Any, request: Any) -> Any:
        """A 503 response for a websocket (or the page) at the limit, else None; an
        accepted websocket takes a slot until its socket closes. Runs on the loop."""
        is_socket = (request.headers.get("Upgrade") or "").lower() == "websocket"
        page = request.path.split("?", 1)[0] in _PAGE_PATHS
        with self._lock:
            full = self.open >= self.max_tabs
            if full and (is_socket or page):
                self.refused += int(is_socket)
                return connection.respond(
                    http.HTTPStatus.SERVICE_UNAVAILABLE, f"refused: {self.why_full()}\n"
                )
            if is_socket:
                self.open += 1
        if is_socket:
            raw = connection.transport.get_extra_info("socket")
            if raw is not None:
                raw.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
            asyncio.get_running_loop().create_task(self._free_slot_when_closed(connection))
        return None

    async def _free_slot_when_closed(self, connection: Any) -> None:
        try:
            await connection.wait_closed()
        finally:
            with self._lock:
                self.open -= 1

    # ---- backlog ------------------------------------------------------------------------
    def watch(self, client_id: int, connection: Any, buffers: tuple[Any, ...]) -> None:
        """Watch a new tab's writes (on the loop, before its first message is sent)."""
        watch = _Watch(connection, buffers)
        watch.wrap_send()
        self._watches[client_id] = watch

    def behind(self, client_id: int) -> bool:
        """Whether this tab has a write pending while ``BEHIND_MESSAGES`` queued up."""
        watch = self._watches.get(client_id)
        return watch is not None and watch.backlog() > BEHIND_MESSAGES

    def forget(self, client_id: int) -> None:
        self._watches.pop(client_id, None)

    def start_checks(self, loop: asyncio.AbstractEventLoop) -> None:
        loop.call_soon_threadsafe(self._check, loop)

    # ---- tabs that send what viser cannot decode ------------------------------------------
    def quiet(self, handler: Callable[[Any], Awaitable[None]]) -> Callable[[Any], Awaitable[None]]:
        """viser's connection handler with its errors one capped line each, not a
        traceback from websockets (see the module text)."""

        async def handle(connection: Any) -> None:
            try:
                await handler(connection)
            except Exception as err:  # viser has run its own teardown (its finally)
                self.undecodable += 1
                if self.undecodable <= MAX_LOGGED:
                    why = f"{type(err).__name__}: {err}".splitlines()[0][:120]
                    print(
                        f"fdms: tab closed: it sent a message that is not viser's ({why})",
                        file=sys.stderr,
                    )
                elif self.undecodable == MAX_LOGGED + 1:
                    print(
                        "fdms: more tabs closed for undecodable messages; not logged",
                        file=sys.stderr,
                    )
                with contextlib.suppress(Exception):
                    await connection.close(UNSUPPORTED_DATA, "undecodable message")

        return handle

    def _check(self, loop: asyncio.AbstractEventLoop) -> None:
        """Close every tab past the backlog bound; again every ``CHECK_PERIOD_S``
        (a timer callback, not a task: nothing is left pending when the loop stops)."""
        for client_id, watch in list(self._watches.items()):
            backlog = watch.backlog()
            if backlog > self.max_backlog:
                self._watches.pop(client_id, None)
                self.dropped += 1
                if self.dropped <= 5:  # a hostile page must not flood the log
                    print(
                        f"fdms: tab {client_id} closed: it read nothing while {backlog} "
                        "messages were queued for it",
                        file=sys.stderr,
                    )
                _reset(watch.connection.transport)
        if not loop.is_closed():
            loop.call_later(CHECK_PERIOD_S, self._check, loop)


def _reset(transport: Any) -> None:
    """Close at once and discard what the tab did not read: a reset (linger 0), not a
    closing handshake, which would wait for a tab that does not read."""
    raw = transport.get_extra_info("socket")
    if raw is not None:
        raw.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    transport.abort()


def connection_buffers(websock: Any, connection: Any) -> tuple[Any, Any] | None:
    """The raw websocket and (own, broadcast) message buffers of a new viser client
    connection, or None if viser no longer keeps them where this module reads them."""
    raw = getattr(websock, "_live_connections", {}).get(getattr(connection, "client_id", None))
    own = getattr(getattr(connection, "_state", None), "message_buffer", None)
    broadcast = getattr(websock, "_broadcast_buffer", None)
    for buffer in (own, broadcast):
        if not hasattr(buffer, "message_counter") or not hasattr(buffer, "message_event"):
            return None
    if raw is None or not hasattr(raw, "send") or not hasattr(raw, "transport"):
        return None
    return raw, (own, broadcast)

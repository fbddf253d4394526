"""Downloads sent to a tab part by part, as fast as it takes them, in bounded memory.

viser's ``send_file_download`` takes the whole file as bytes and queues every 1 MB
part of it in the tab's buffer at once. A tab that does not read kept all of it: a
viewer clicking Download on a 60 MB session twelve times grew the server by ~60 MB a
click, never freed (the backlog bound counts messages, and a click is only ~60 of
them). Here:

- the file is read from its open descriptor one part at a time, and the next part is
  queued only when the tab's writer has taken the previous one out of the buffer:
  what a download holds is one part queued and one being written (``PARTS_HELD``);
- a tab has at most one download in flight; another click is refused with a
  notification in that tab until it is done;
- all tabs together have a byte budget (``BUDGET_BYTES``: ``MAX_DOWNLOADS`` downloads
  of ``PARTS_HELD`` parts); a click past it is refused the same way;
- a download ends when its tab is gone, when the server stops, and when its tab took
  nothing for ``IDLE_SECONDS`` (a tab that does not read also meets the backlog bound
  of ``viser_tabs`` and is closed).

Part of the guard: it reads a tab's message buffer (viser's internals). If the buffer
is not where this module expects it, downloads are refused, never sent unbounded.
"""

from __future__ import annotations

import contextlib
import mimetypes
import threading
import time
import uuid
from collections.abc import Callable
from typing import IO, Any

import viser
import viser._messages as messages

from synergies.errors import FdmsError, FdmsRuntimeError

PART_BYTES = 1024 * 1024  # viser's part size; its client reassembles any
PARTS_HELD = 2  # one queued in the tab's buffer, one in the write that took it
MAX_DOWNLOADS = 4  # downloads in flight at once, all tabs together
BUDGET_BYTES = MAX_DOWNLOADS * PARTS_HELD * PART_BYTES
IDLE_SECONDS = 60.0  # a tab that took no part for this long: the download is dropped
_POLL_S = (0.002, 0.05)  # how often a sender looks whether its part was taken

Opener = Callable[[], tuple[IO[bytes], int]]  # an open file and its size


def _buffer(client: viser.ClientHandle) -> Any:
    """The tab's own message buffer, or None if viser keeps it elsewhere now."""
    buffer = getattr(getattr(client, "_websock_connection", None), "_state", None)
    buffer = getattr(buffer, "message_buffer", None)
    needed = ("id_from_redundancy_key", "buffer_lock", "done", "push")
    return buffer if all(hasattr(buffer, name) for name in needed) else None


class DownloadSender:
    """The downloads in flight (state of one server, shared by its tabs)."""

    def __init__(self, budget_bytes: int = BUDGET_BYTES, idle_seconds: float = IDLE_SECONDS):
        self.budget_bytes = budget_bytes
        self.idle_seconds = idle_seconds
        self.refused = 0  # clicks refused: one in flight for the tab, or over budget
        self.dropped = 0  # downloads ended before their last part (tab gone, idle)
        self._active: set[int] = set()  # client ids with a download in flight
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()
        self._closed = threading.Event()

    @property
    def in_flight(self) -> int:
        with self._lock:
            return len(self._active)

    def send(self, client: viser.ClientHandle, name: str, open_file: Opener) -> None:
        """Start sending ``name`` to ``client``; a refusal is ``FdmsError`` (the tab's
        notification). ``open_file`` runs only when the download may start."""
        buffer = _buffer(client)
        if buffer is None:
            raise FdmsRuntimeError("downloads are unavailable: viser's internals changed")
        client_id = client.client_id
        with self._lock:
            why = None
            if client_id in self._active:
                why = "a download to this tab is still being sent; wait for it to finish"
            elif (len(self._active) + 1) * PARTS_HELD * PART_BYTES > self.budget_bytes:
                why = f"the server is sending {len(self._active)} downloads; try again soon"
            elif self._closed.is_set():
                why = "the server is stopping"
            if why is not None:
                self.refused += 1
                raise FdmsError(why)
            self._active.add(client_id)
        try:
            stream, size = open_file()
        except BaseException:
            self._release(client_id)
            raise
        thread = threading.Thread(
            target=self._send,
            args=(client, buffer, name, stream, size),
            name="fdms-download",
            daemon=True,
        )
        with self._lock:
            self._threads = [t for t in self._threads if t.is_alive()] + [thread]
        thread.start()

    def _release(self, client_id: int) -> None:
        with self._lock:
            self._active.discard(client_id)

    def _send(
        self, client: viser.ClientHandle, buffer: Any, name: str, stream: IO[bytes], size: int
    ) -> None:
        transfer = uuid.uuid4().hex
        count = -(-size // PART_BYTES)  # viser's client: ceil(size / part size) parts
        mime = mimetypes.guess_type(name, strict=False)[0] or "application/octet-stream"
        try:
            with stream:
                self._queue(
                    buffer,
                    messages.FileTransferStartDownload(False, transfer, name, mime, count, size),
                )
                for index in range(count):
                    if index and not self._taken(
                        buffer, f"FileTransferPart-{transfer}-{index - 1}"
                    ):
                        self.dropped += 1
                        return
                    content = stream.read(min(PART_BYTES, size - index * PART_BYTES))
                    if len(content) != min(PART_BYTES, size - index * PART_BYTES):
                        self._notify(client, name, "the file changed while it was sent")
                        return
                    self._queue(buffer, messages.FileTransferPart(None, transfer, index, content))
                if count and not self._taken(buffer, f"FileTransferPart-{transfer}-{count - 1}"):
                    self.dropped += 1
        except OSError as err:
            self._notify(client, name, f"cannot read it ({err.strerror})")
        finally:
            self._release(client.client_id)

    @staticmethod
    def _queue(buffer: Any, message: Any) -> None:
        if not buffer.done:
            buffer.push(message)

    def _taken(self, buffer: Any, key: str) -> bool:
        """Wait until the tab's writer took the message with this redundancy key out
        of the buffer; False when the tab is gone, the server stops, or it idles."""
        delay, last = _POLL_S[0], time.monotonic()
        while True:
            with buffer.buffer_lock:
                queued = key in buffer.id_from_redundancy_key
            if not queued:
                return True
            if buffer.done or time.monotonic() - last >= self.idle_seconds:
                return False
            if self._closed.wait(delay):
                return False
            delay = min(delay * 2, _POLL_S[1])

    @staticmethod
    def _notify(client: viser.ClientHandle, name: str, why: str) -> None:
        with contextlib.suppress(Exception):  # the tab is gone
            client.add_notification(
                title="Download failed", body=f"{name}: {why}", color="red", auto_close_seconds=6.0
            )

    def close(self) -> None:
        """Stop every download (the server stops) and wait for their threads."""
        self._closed.set()
        with self._lock:
            threads = list(self._threads)
        for thread in threads:
            thread.join()

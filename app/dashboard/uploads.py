"""Uploads streamed to disk, part by part, never held in memory.

viser would collect every part of an upload in a dict and join them into one bytes
object (a 200 MB upload: +650 MB of RSS that stayed). The gate hands upload messages
here instead: a transfer is accepted only for an upload button the panel registered
(``ClientSession.on_upload_file``), from the controlling tab, with a declared size
within the cap; its parts must arrive in order and add up to the declared size. They
go to a hidden temporary file in the recordings directory; the finished file is
passed to the panel's callback (off the event loop), which validates it and links it
under its final name. A refused, abandoned or failed transfer deletes its file.

A transfer holds one of the few upload slots only while its tab controls the hand and
keeps sending: it is dropped when the tab loses control (``drop_all_but``) or
disconnects, and after ``idle_seconds`` without a part (a watcher thread that runs
while transfers are open), so a former controller's stalled uploads cannot block the
next controller's.

A server killed mid-upload (SIGKILL, power loss) cannot delete its part file. Each
server holds an exclusive ``flock`` on every part file it has, from its creation to its
deletion; the kernel drops the lock with the process. A receiver starting on a folder
deletes the part files nobody holds a lock on and nobody has written to for
ORPHAN_AGE_SECONDS (another server sharing the folder holds the locks of its own).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import stat
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from app.dashboard import viser_guard

if TYPE_CHECKING:
    from app.dashboard.tab import ClientSession

MAX_PARTS_PER_MB = 64  # the browser sends 512 KiB parts; refuse absurd part counts
MAX_UPLOADS_AT_ONCE = 2
IDLE_SECONDS = 60.0  # a transfer with no part for this long is dropped
# An unlocked part file untouched this long is a dead server's (its own server would
# have dropped it after IDLE_SECONDS).
ORPHAN_AGE_SECONDS = 600.0
PART_GLOB = ".upload-*.part"


def sweep_orphaned_parts(directory: Path, min_age: float = ORPHAN_AGE_SECONDS) -> int:
    """Delete the part files in ``directory`` of servers that died mid-upload: regular
    files no process holds a lock on, not written to for ``min_age`` seconds. How many."""
    try:
        candidates = list(directory.glob(PART_GLOB))
    except OSError:
        return 0
    removed = 0
    for path in candidates:
        try:
            fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
        except OSError:  # gone meanwhile, a link, unreadable: not ours to judge
            continue
        try:
            info = os.fstat(fd)
            if not stat.S_ISREG(info.st_mode) or time.time() - info.st_mtime < min_age:
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue  # a live server's transfer
            path.unlink(missing_ok=True)
            removed += 1
        finally:
            os.close(fd)
    return removed


@dataclass
class _Transfer:
    session: ClientSession
    button_uuid: str
    filename: str
    size: int
    part_count: int
    path: Path
    file: IO[bytes]
    next_part: int = 0
    received: int = 0
    last_data: float = field(default_factory=time.monotonic)


class UploadReceiver:
    def __init__(self, directory: Path, max_bytes: int, idle_seconds: float = IDLE_SECONDS) -> None:
        self.directory = directory
        self.max_bytes = max_bytes
        self.idle_seconds = idle_seconds
        self._transfers: dict[str, _Transfer] = {}
        self._lock = threading.Lock()
        self._workers = ThreadPoolExecutor(max_workers=1, thread_name_prefix="fdms-upload")
        self._closed = threading.Event()
        self._watcher: threading.Thread | None = None  # runs while transfers are open
        # Set when a transfer starts or the receiver closes: the watcher then works out
        # its next deadline again instead of sleeping to the one it had.
        self._wake = threading.Event()
        self.swept = sweep_orphaned_parts(directory)  # part files of a killed server

    @property
    def in_progress(self) -> int:
        with self._lock:
            return len(self._transfers)

    def receive(self, session: ClientSession, message: Any) -> None:
        if hasattr(message, "size_bytes"):
            self._start(session, message)
        else:
            self._part(session, message)

    def _start(self, session: ClientSession, message: Any) -> None:
        callback = session.upload_callback(message.source_component_uuid)
        if callback is None:
            return
        name = str(message.filename)
        self.expire()  # a stalled transfer's slot is free for this one
        why = None
        if not session.is_controller():
            why = "view only: take control to upload"
        elif (
            not isinstance(message.size_bytes, int) or not 0 <= message.size_bytes <= self.max_bytes
        ):
            why = f"larger than the {self.max_bytes // 1024**2} MB upload limit (--max-upload-mb)"
        elif (
            not 0 <= message.part_count <= 1 + MAX_PARTS_PER_MB * (message.size_bytes // 2**20 + 1)
        ):
            why = "malformed transfer"
        elif len(name) > 255 or "\0" in name:
            why = "invalid file name"
        if why is not None:
            session.refuse(None, f"upload {name[:80]!r} refused: {why}")
            return
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            fd, temp = tempfile.mkstemp(dir=self.directory, prefix=".upload-", suffix=".part")
        except OSError as err:
            session.notify(
                "Upload failed", f"cannot write to {self.directory}: {err.strerror}", error=True
            )
            return
        # Held while this server has the file (see sweep_orphaned_parts): a new, unique
        # file, so nobody else holds it. A folder without locks (some network file
        # systems) goes on without: a sweep there cannot lock a file, so deletes none.
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        transfer = _Transfer(
            session,
            message.source_component_uuid,
            name,
            message.size_bytes,
            message.part_count,
            Path(temp),
            os.fdopen(fd, "wb"),
        )
        with self._lock:
            # Checked and taken under one lock: the slot count and the transfer id.
            # A start that reuses the id of a transfer in progress (the browser makes
            # a new one each time) replaces it: the old one is aborted (its file
            # deleted), never left behind, and the new one takes its slot.
            replaced = self._transfers.pop(message.transfer_uuid, None)
            full = len(self._transfers) >= MAX_UPLOADS_AT_ONCE
            if not full:
                self._transfers[message.transfer_uuid] = transfer
                if self._watcher is None and not self._closed.is_set():
                    self._watcher = threading.Thread(target=self._watch, name="fdms-upload-idle")
                    self._watcher.start()
                else:
                    self._wake.set()
        if replaced is not None:
            self._discard(replaced, "restarted under the same transfer id")
        if full:
            self._discard(transfer, "another upload is in progress")
            return
        if transfer.part_count == 0:
            self._finish(message.transfer_uuid, transfer)

    def _part(self, session: ClientSession, message: Any) -> None:
        with self._lock:
            transfer = self._transfers.get(message.transfer_uuid)
        if transfer is None or transfer.session is not session:
            return
        if not session.is_controller():  # control moved on before drop_all_but ran
            self._abort(message.transfer_uuid, "this tab no longer controls the hand")
            return
        content = message.content
        if (
            message.part_index != transfer.next_part
            or not isinstance(content, bytes)
            or transfer.received + len(content) > transfer.size
        ):
            self._abort(message.transfer_uuid, "its parts do not match its declared size")
            return
        try:
            transfer.file.write(content)
        except ValueError:  # closed meanwhile: dropped by the watcher or a control change
            return
        except OSError as err:
            self._abort(message.transfer_uuid, f"cannot write it ({err.strerror})")
            return
        transfer.last_data = time.monotonic()
        transfer.next_part += 1
        transfer.received += len(content)
        viser_guard.ack_upload_part(
            session.client,
            transfer.button_uuid,
            message.transfer_uuid,
            transfer.received,
            transfer.size,
        )
        if transfer.next_part == transfer.part_count:
            if transfer.received != transfer.size:
                self._abort(message.transfer_uuid, "its parts do not match its declared size")
            else:
                self._finish(message.transfer_uuid, transfer)

    def _finish(self, transfer_uuid: str, transfer: _Transfer) -> None:
        with self._lock:
            if self._transfers.pop(transfer_uuid, None) is not transfer:
                return  # dropped meanwhile (its file is gone)
        # Flushed, kept open (and so locked) until the file is stored or refused.
        try:
            transfer.file.flush()
        except OSError as err:
            self._discard(transfer, f"cannot write it ({err.strerror})")
            return
        callback = transfer.session.upload_callback(transfer.button_uuid)
        if callback is None:
            transfer.path.unlink(missing_ok=True)
            transfer.file.close()
            return

        def store() -> None:
            try:
                transfer.session.guarded(lambda _: callback(transfer.path, transfer.filename))(None)
            finally:
                transfer.path.unlink(missing_ok=True)  # stored under its name, or refused
                transfer.file.close()

        try:
            self._workers.submit(store)
        except RuntimeError:  # the receiver closed meanwhile: nothing is stored
            transfer.path.unlink(missing_ok=True)
            transfer.file.close()

    def _abort(self, transfer_uuid: str, why: str) -> None:
        with self._lock:
            transfer = self._transfers.pop(transfer_uuid, None)
        if transfer is not None:
            self._discard(transfer, why)

    @staticmethod
    def _discard(transfer: _Transfer, why: str) -> None:
        """A transfer no longer in the table: delete its file, tell its tab."""
        with contextlib.suppress(OSError):
            transfer.file.close()
        transfer.path.unlink(missing_ok=True)
        transfer.session.refuse(None, f"upload {transfer.filename[:80]!r} refused: {why}")

    def drop_all_but(self, controller_id: int | None) -> None:
        """Control changed: every other tab's transfers end (each tab is told)."""
        with self._lock:
            gone = [u for u, t in self._transfers.items() if t.session.client_id != controller_id]
        for transfer_uuid in gone:
            self._abort(transfer_uuid, "this tab no longer controls the hand")

    def expire(self) -> None:
        """Drop the transfers that sent nothing for ``idle_seconds``."""
        now = time.monotonic()
        with self._lock:
            stale = [
                u for u, t in self._transfers.items() if now - t.last_data >= self.idle_seconds
            ]
        for transfer_uuid in stale:
            self._abort(transfer_uuid, f"no data for {self.idle_seconds:g} s")

    def _watch(self) -> None:
        while True:
            with self._lock:
                if not self._transfers or self._closed.is_set():
                    self._watcher = None
                    return
                oldest = min(t.last_data for t in self._transfers.values())
            wait = oldest + self.idle_seconds - time.monotonic()
            self._wake.wait(max(wait, 0.0) + 0.01)
            self._wake.clear()
            if self._closed.is_set():
                continue  # closing: the loop ends under the lock above
            self.expire()

    def drop_client(self, client_id: int) -> None:
        """A tab that left mid-upload: delete what it had sent."""
        with self._lock:
            gone = [u for u, t in self._transfers.items() if t.session.client_id == client_id]
            transfers = [self._transfers.pop(u) for u in gone]
        for transfer in transfers:
            with contextlib.suppress(OSError):
                transfer.file.close()
            transfer.path.unlink(missing_ok=True)

    def close(self) -> None:
        self._closed.set()
        self._wake.set()
        with self._lock:
            watcher = self._watcher
        if watcher is not None:
            watcher.join()
        self._workers.shutdown(wait=True)
        with self._lock:
            ids = list(self._transfers)
        for transfer_uuid in ids:
            with self._lock:
                transfer = self._transfers.pop(transfer_uuid, None)
            if transfer is not None:
                transfer.file.close()
                transfer.path.unlink(missing_ok=True)

"""``Recorder``: records a live session in the background, for the dashboard and the CLI.

A ``ChannelFeed`` (``feed.py``, which the live Foxglove view shares) whose messages go
to an MCAP file. The live loop only pays for a ``time.time_ns()`` and a queue put per
message: payload building, JSON encoding, compression and file I/O run on the
recorder's own thread, which flushes at least every 50 ms
(``writer.DEFAULT_FLUSH_INTERVAL_S``) so a crash loses at most 100 ms. The log time of
each message is the wall clock when the live loop handed it over. Every event's ``t``
is seconds since the recording started on that same clock (``(log_time -
started_at_ns) / 1e9``); the producer's own time of an event, where it has one, goes
into its ``detail`` (``stream_t``: the glove stream's sample clock; ``sim_t``:
simulation time).

An attachment is not written again when a reader already gets the same bytes for its
name: from the last attachment of that name or, while there is none, from the
layout-independent one it falls back to (``calibration-22.yaml`` -> ``calibration.yaml``).

A write error (disk full, file deleted, device gone) stops the recording, sets
``error`` to a one-line message and leaves the file readable up to the last flush.
"""

from __future__ import annotations

import contextlib
import re
import time
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from app.mcapfile.errors import RecordingError, RecordingRefusedError
from app.mcapfile.metadata import SessionInfo, write_session_header
from app.mcapfile.schemas import EVENTS
from app.mcapfile.writer import DEFAULT_FLUSH_INTERVAL_S, RecordingWriter
from app.recording.feed import TF_PERIOD_NS, Attachment, ChannelFeed

DEFAULT_DIRECTORY = Path("recordings")
MAX_QUEUED = 200_000  # ~ 5 min of a stalled disk at 100 Hz x 7 channels, then drop
_LAYOUT_SUFFIX = re.compile(r"-\d+(\.[A-Za-z0-9]+)$")  # calibration-22.yaml: per glove layout


def _already_attached(attached: Mapping[str, bytes], name: str, data: bytes) -> bool:
    """The same bytes are what a reader gets for ``name`` already: the last attachment
    of that name, or, while there is none, the one it falls back to
    (``calibration-22.yaml`` -> ``calibration.yaml``, see ``reprojection``)."""
    if name in attached:
        return attached[name] == data
    fallback = _LAYOUT_SUFFIX.sub(r"\1", name)
    return fallback != name and attached.get(fallback) == data


def default_recording_path(name: str = "session", directory: Path = DEFAULT_DIRECTORY) -> Path:
    """``recordings/<UTC timestamp>-<name>.mcap``, never an existing file."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-.") or "session"
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    path = directory / f"{stamp}-{safe}.mcap"
    n = 1
    while path.exists():
        n += 1
        path = directory / f"{stamp}-{safe}-{n}.mcap"
    return path


@dataclass(frozen=True)
class RecorderStatus:
    recording: bool
    path: Path | None
    started_at_ns: int | None
    elapsed_s: float
    messages: int
    bytes: int
    dropped: int  # objects not recorded: queue overflow (stalled disk) or malformed
    error: str | None

    @property
    def text(self) -> str:
        """One status line for the dashboard."""
        if self.error:
            return f"recording stopped: {self.error}"
        if not self.recording:
            return f"saved {self.path} ({self.messages} messages)" if self.path else "not recording"
        minutes, seconds = divmod(int(self.elapsed_s), 60)
        return f"REC {minutes:02d}:{seconds:02d} · {self.bytes / 1e6:.1f} MB · {self.path}"


class Recorder(ChannelFeed):
    """Start/stop recording; feed it pipeline outputs, simulation states and events
    (the ``record_*`` methods of ``ChannelFeed``: no-ops while not recording)."""

    max_queued = MAX_QUEUED
    thread_name = "fdms-recorder"

    def __init__(self, flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S) -> None:
        # Half the flush interval keeps data on disk within 100 ms of a crash.
        super().__init__(wake_interval_s=flush_interval_s / 2)
        self.flush_interval_s = flush_interval_s
        self._writer: RecordingWriter | None = None
        self._path: Path | None = None
        self._error: str | None = None

    # -- control ---------------------------------------------------------------------
    def start(
        self,
        path: str | Path | None = None,
        session: SessionInfo | None = None,
        *,
        directory: Path = DEFAULT_DIRECTORY,
        overwrite: bool = True,
    ) -> Path:
        """Open the file and start recording; raises ``RecordingError`` if it cannot.

        ``overwrite=False`` refuses an existing ``path``; a default path (``path`` None)
        never replaces an existing file.
        """
        session = session or SessionInfo()
        with self._lock:
            if self._active:
                raise RecordingRefusedError(f"already recording to {self._path}")
            if path is None:
                target, overwrite = default_recording_path(session.name, directory), False
            else:
                target = Path(path)
            writer = RecordingWriter(
                target, flush_interval_s=self.flush_interval_s, overwrite=overwrite
            )
            started = time.time_ns()
            try:
                write_session_header(writer, session, started)
            except BaseException:
                writer.abandon()  # what was written stays a readable (empty) recording
                raise
            self._writer, self._path, self._error = writer, target, None
            self._begin(started)
        self._event("recording_started", str(target), started, {"source": session.source})
        self._describe_scene(session.scene, started)
        return target

    def stop(self) -> RecorderStatus:
        """Write everything queued, close the file (summary + footer), return the status."""
        self._end()
        return self.status

    @property
    def recording(self) -> bool:
        return self._active

    @property
    def error(self) -> str | None:
        return self._error

    @property
    def path(self) -> Path | None:
        return self._path

    @property
    def status(self) -> RecorderStatus:
        writer = self._writer
        end = self._stopped_ns if self._stopped_ns is not None else time.time_ns()
        return RecorderStatus(
            recording=self._active,
            path=self._path,
            started_at_ns=self._started_ns,
            elapsed_s=0.0 if self._started_ns is None else (end - self._started_ns) / 1e9,
            messages=self._messages,
            bytes=writer.bytes_written if writer is not None else 0,
            dropped=self._dropped,
            error=self._error,
        )

    # -- the recorder's thread: where the feed's messages go --------------------------
    def _emit(self, topic: str, payload: dict[str, Any], log_ns: int) -> None:
        assert self._writer is not None
        self._writer.write(topic, payload, log_ns)

    def _attach(self, attachment: Attachment, log_ns: int) -> None:
        writer = self._writer
        assert writer is not None
        if not _already_attached(writer.attachments, attachment.name, attachment.data):
            writer.add_attachment(attachment.name, attachment.media_type, attachment.data, log_ns)

    def _after_batch(self, stopping: bool) -> None:
        assert self._writer is not None
        self._writer.maybe_flush()
        if stopping:
            self._writer.close()

    def _fail(self, message: str) -> None:
        self._error = message
        super()._fail(message)
        writer = self._writer
        if writer is not None and not writer.closed:
            # Keep what is flushed; try to finish the file properly if the disk allows.
            with contextlib.suppress(RecordingError):
                writer.close()


__all__ = ["Recorder", "RecorderStatus", "default_recording_path", "EVENTS", "TF_PERIOD_NS"]

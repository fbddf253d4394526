"""The recordings directory as a list of sessions, and uploads into it.

For the dashboard's sessions list (and download / upload): listing reads only
record headers and message times, never decodes payloads, so it stays cheap; a
damaged file is listed with its one-line problem instead of breaking the list.
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from app.mcapfile.errors import CorruptRecordingError, RecordingError, RecordingRefusedError
from app.mcapfile.reader import recording_info
from app.mcapfile.scan import open_regular, scan_mcap
from app.recording.recorder import DEFAULT_DIRECTORY

MAX_UPLOAD_BYTES = 512 * 1024**2  # the dashboard's default; --max-upload-mb
MAX_NAME_CHARS = 100
MAX_SAME_NAME = 1000


@dataclass(frozen=True)
class SessionListing:
    path: Path
    bytes: int
    modified: float  # st_mtime, seconds since the Unix epoch
    messages: int
    start_ns: int | None
    duration_s: float
    recovered: bool  # truncated (crash, or still being written)
    problem: str | None  # why the file cannot be read; None when it can

    @property
    def name(self) -> str:
        return self.path.name


def describe_session(path: Path) -> SessionListing:
    stat = path.stat()
    try:
        info = recording_info(path)
    except CorruptRecordingError as err:
        return SessionListing(path, stat.st_size, stat.st_mtime, 0, None, 0.0, False, str(err))
    channels = [c for c in info["channels"].values() if c["messages"]]  # empty: null times
    start = min((c["first_log_time"] for c in channels), default=None)
    end = max((c["last_log_time"] for c in channels), default=None)
    duration = 0.0 if start is None or end is None else (end - start) / 1e9
    messages = sum(c["messages"] for c in channels)
    return SessionListing(
        path, stat.st_size, stat.st_mtime, messages, start, duration, info["recovered"], None
    )


def list_sessions(directory: str | os.PathLike[str] = DEFAULT_DIRECTORY) -> list[SessionListing]:
    """Every ``*.mcap`` in ``directory``, newest first (an absent directory: none)."""
    folder = Path(directory)
    if not folder.is_dir():
        return []
    paths = sorted(folder.glob("*.mcap"), key=lambda p: p.stat().st_mtime, reverse=True)
    return [describe_session(p) for p in paths]


def upload_name(filename: str) -> str:
    """A safe stem for an uploaded file: no directory, no hidden name, no NUL."""
    base = filename.replace("\\", "/").rsplit("/", 1)[-1]
    stem = base[: -len(".mcap")] if base.lower().endswith(".mcap") else base
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "-", stem).strip("-.")[:MAX_NAME_CHARS]
    return stem or "upload"


def store_upload(
    received: Path, filename: str, directory: str | os.PathLike[str] = DEFAULT_DIRECTORY
) -> Path:
    """Keep an uploaded file (already on disk, in ``directory``) as a recording.

    It is validated first (a file that is not a readable recording is refused with
    ``CorruptRecordingError`` and deleted), then linked under a sanitized, non-hidden
    name that never replaces an existing file (``name.mcap``, ``name-1.mcap``, ...):
    ``os.link`` fails rather than overwrite, so two uploads cannot race into one name.
    """
    folder = Path(directory)
    try:
        try:
            scan_mcap(received)
        except CorruptRecordingError as err:  # (a DecompressionBombError stays one)
            # the temporary file's name tells the user nothing: the upload's name does
            why = str(err).removeprefix(f"{received}: ").removeprefix("refused, ")
            raise type(err)(f"upload {filename!r} refused: {why}") from None
        stem = upload_name(filename)
        for n in range(MAX_SAME_NAME):
            target = folder / (f"{stem}.mcap" if n == 0 else f"{stem}-{n}.mcap")
            try:
                os.link(received, target)
                return target
            except FileExistsError:
                continue
            except OSError as err:
                raise RecordingError(f"cannot store upload in {folder}: {err.strerror}") from None
        raise RecordingError(f"too many uploads named {stem}.mcap")
    finally:
        received.unlink(missing_ok=True)


def save_upload(
    data: bytes, filename: str, directory: str | os.PathLike[str] = DEFAULT_DIRECTORY
) -> Path:
    """``store_upload`` of bytes held in memory (scripts and tests)."""
    if len(data) > MAX_UPLOAD_BYTES:
        raise RecordingRefusedError(f"upload {filename!r} is larger than {MAX_UPLOAD_BYTES} bytes")
    folder = Path(directory)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=folder, prefix=".upload-", suffix=".part")
        with os.fdopen(fd, "wb") as stream:
            stream.write(data)
    except OSError as err:
        raise RecordingError(f"cannot store upload in {folder}: {err.strerror}") from None
    return store_upload(Path(name), filename, folder)


def open_listed_session(
    directory: str | os.PathLike[str], name: str, max_bytes: int = MAX_UPLOAD_BYTES
) -> tuple[BinaryIO, int]:
    """Session ``name`` opened for a download, and its size, only if it is one of the
    listed sessions: a plain ``*.mcap`` name in ``directory`` (no path, not hidden)
    whose real path, links resolved, is still in ``directory``, a regular file of at
    most ``max_bytes``. Anything else is refused with ``RecordingError``. The caller
    reads it part by part (a download never holds the whole file) and closes it."""
    folder = Path(directory).resolve()
    if (
        "\0" in name
        or "/" in name
        or "\\" in name
        or name.startswith(".")
        or not name.endswith(".mcap")
        or name not in {p.name for p in folder.glob("*.mcap")}
    ):
        raise RecordingError(f"{name!r} is not one of the listed sessions")
    try:
        path = (folder / name).resolve(strict=True)
    except OSError as err:
        raise RecordingError(f"{name}: {err.strerror}") from None
    if path.parent != folder:
        raise RecordingError(f"{name!r} points outside the recordings directory")
    try:
        stream, size = open_regular(path)
    except CorruptRecordingError as err:
        raise RecordingError(str(err)) from None
    if size > max_bytes:
        stream.close()
        raise RecordingError(f"{name} is larger than the {max_bytes // 1024**2} MB download limit")
    return stream, size

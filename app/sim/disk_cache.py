"""A small on-disk cache of float arrays (the arm paths' IK solutions), never trusted.

Where: ``$FDMS_CACHE_DIR``, else ``$XDG_CACHE_HOME/fdms-teleop``, else
``~/.cache/fdms-teleop``. An entry is one file named after its key: a fixed magic, a
bounded JSON header (key, dtype, shape, SHA-256 of the payload) and the payload. A
file is used only if every one of those matches what the caller expects and every
value is finite; anything else (truncated, corrupt, another key's, another shape,
unreadable, not a regular file, a link) counts as a miss, and the caller computes the
value again and writes it over the bad entry. Writes are atomic (a temporary file in the cache directory, then
``os.replace``), so a reader never sees half an entry. The directory is bounded:
past MAX_BYTES the least recently used entries are deleted. A cache that cannot be
written (read-only home, full disk) only costs the time to compute.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import stat
import struct
import tempfile
import time
from pathlib import Path

import numpy as np

CACHE_ENV = "FDMS_CACHE_DIR"
APP_DIR = "fdms-teleop"
MAGIC = b"FDMSARR1"
SUFFIX = ".fdc"
MAX_HEADER = 4096
MAX_ENTRY_BYTES = 64 * 1024 * 1024
MAX_BYTES = 200 * 1024 * 1024
_DTYPE = "<f8"


def cache_dir() -> Path:
    explicit = os.environ.get(CACHE_ENV, "")
    if explicit:
        return Path(explicit)
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / APP_DIR


def _entry(key: str) -> Path:
    if not key.isalnum() or len(key) > 128:
        raise ValueError(f"cache key must be alphanumeric, got {key!r}")
    return cache_dir() / f"{key}{SUFFIX}"


def load(key: str, shape: tuple[int, ...]) -> np.ndarray | None:
    """The float64 array stored under ``key`` if it is intact and of ``shape``."""
    path = _entry(key)
    expected = int(np.prod(shape)) * 8
    try:
        # Non-blocking and no links followed: a FIFO or a link to /dev/zero in the cache
        # is a miss, not a hang or an endless read.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0))
        with os.fdopen(fd, "rb") as f:
            st = os.fstat(f.fileno())
            largest = len(MAGIC) + 4 + MAX_HEADER + expected
            if not stat.S_ISREG(st.st_mode) or st.st_size > largest:
                return None
            head = f.read(len(MAGIC) + 4)
            if len(head) != len(MAGIC) + 4 or head[: len(MAGIC)] != MAGIC:
                return None
            (size,) = struct.unpack("<I", head[len(MAGIC) :])
            if size > MAX_HEADER or expected > MAX_ENTRY_BYTES:
                return None
            header = json.loads(f.read(size).decode("utf-8"))
            payload = f.read(expected + 1)
    except (OSError, ValueError, UnicodeDecodeError, RecursionError):  # a header "[[[[...": a miss
        return None
    if (
        not isinstance(header, dict)
        or header.get("key") != key
        or header.get("dtype") != _DTYPE
        or header.get("shape") != list(shape)
        or len(payload) != expected
        or header.get("sha256") != hashlib.sha256(payload).hexdigest()
    ):
        return None
    array = np.frombuffer(payload, dtype=_DTYPE).reshape(shape).copy()
    if not np.all(np.isfinite(array)):
        return None
    with contextlib.suppress(OSError):
        os.utime(path)  # recently used: evicted last
    return array


def store(key: str, array: np.ndarray) -> bool:
    """Write ``array`` under ``key`` atomically; False if the cache is not writable."""
    data = np.ascontiguousarray(array, dtype=_DTYPE)
    payload = data.tobytes()
    if len(payload) > MAX_ENTRY_BYTES:
        return False
    header = json.dumps(
        {
            "key": key,
            "dtype": _DTYPE,
            "shape": list(data.shape),
            "sha256": hashlib.sha256(payload).hexdigest(),
        }
    ).encode()
    path = _entry(key)
    try:
        path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=SUFFIX)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(MAGIC + struct.pack("<I", len(header)) + header + payload)
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    except OSError:
        return False
    _evict(path.parent)
    return True


def _evict(directory: Path, limit: int = MAX_BYTES) -> None:
    """Delete the least recently used entries while the cache is over ``limit`` (and
    temporary files a crashed writer left, after an hour)."""
    entries = []
    stale_tmp = time.time() - 3600
    with contextlib.suppress(OSError):
        for child in directory.iterdir():
            if child.suffix != SUFFIX:
                continue
            with contextlib.suppress(OSError):
                st = child.stat()
                if not child.name.startswith(".tmp-"):
                    entries.append((st.st_mtime_ns, st.st_size, child))
                elif st.st_mtime < stale_tmp:
                    child.unlink()
    total = sum(size for _, size, _ in entries)
    for _, size, child in sorted(entries):
        if total <= limit:
            break
        with contextlib.suppress(OSError):
            child.unlink()
            total -= size

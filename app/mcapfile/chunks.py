"""Chunk decompression with bounded output: a decompression bomb is refused, never inflated.

A chunk declares its uncompressed size, but neither library bounds its output by it:
``lz4.frame.decompress`` has no output limit, and zstandard's ``decompress`` trusts the
frame's own content size over ``max_output_size``. Either would inflate a chunk that
declares 100 bytes to whatever its frame holds (1 GB from 4 MB of lz4). Here every chunk
goes through a streaming decompressor asked for at most its declared size plus one
byte: that extra byte is a refusal, so no chunk ever produces more than it declared.

On top of that, per file: a chunk may declare at most ``MAX_CHUNK_BYTES``, and all the
chunks of a file together at most ``MAX_RATIO`` times the file's size (at least
``MIN_BUDGET_BYTES``, so small files are not held to a ratio, at most
``MAX_TOTAL_BYTES``), checked before a chunk is inflated. fdms chunks are at most
32 KiB and its recordings inflate 4x (a hand held still for minutes, /tf every frame:
16.5x); foreign writers use chunks of 1-4 MB.

The records inside the chunks are bounded too: at most one per ``BYTES_PER_RECORD``
bytes of the file (at least ``MIN_RECORDS``), counted while a chunk's framing is
checked, before any is handled. Each record costs a reader microseconds of Python
however small it is, so without it 1.6 MB of zstd could hold 2.8 M empty records
within the byte budget (seconds to scan, where a recording of that size takes a tenth);
fdms recordings hold one record per 175 bytes (25 for a hand held still). A refusal is ``DecompressionBombError``
(an ``FdmsError``: one line, exit 2; the dashboard shows it in the tab).
"""

from __future__ import annotations

from dataclasses import dataclass

import zstandard

from app.mcapfile.errors import DecompressionBombError

MAX_CHUNK_BYTES = 64 * 1024**2
MAX_RATIO = 64
MIN_BUDGET_BYTES = 8 * 1024**2
MAX_TOTAL_BYTES = 16 * 1024**3
BYTES_PER_RECORD = 4
MIN_RECORDS = 1_000_000


class Damaged(Exception):
    """A record that is not what its header says: reading stops here (the file is
    recovered up to it)."""


def _mib(n: int) -> str:
    return f"{n / 1024**2:.0f} MiB" if n >= 1024**2 else f"{n} bytes"


@dataclass
class InflateBudget:
    """How many uncompressed bytes the chunks of one file may still produce."""

    file_bytes: int
    limit: int
    used: int = 0
    records_limit: int = MIN_RECORDS
    records: int = 0

    @classmethod
    def for_file(cls, file_bytes: int) -> InflateBudget:
        limit = min(MAX_TOTAL_BYTES, max(MIN_BUDGET_BYTES, MAX_RATIO * file_bytes))
        return cls(
            file_bytes, limit, records_limit=max(MIN_RECORDS, file_bytes // BYTES_PER_RECORD)
        )

    @property
    def records_left(self) -> int:
        return self.records_limit - self.records

    def take_records(self, n: int) -> None:
        """Count a chunk's records before they are handled, or refuse the file."""
        self.records += n
        if self.records > self.records_limit:
            raise DecompressionBombError(
                f"its chunks hold more than {self.records_limit} records (limit: one per "
                f"{BYTES_PER_RECORD} bytes of the file's {self.file_bytes}, at least {MIN_RECORDS})"
            )

    def take(self, declared: int) -> None:
        """Reserve a chunk's declared size before it is inflated, or refuse the file."""
        if declared > MAX_CHUNK_BYTES:
            raise DecompressionBombError(
                f"a chunk declares {_mib(declared)} uncompressed, over the "
                f"{_mib(MAX_CHUNK_BYTES)} limit per chunk"
            )
        if self.used + declared > self.limit:
            raise DecompressionBombError(
                f"its chunks inflate to more than {_mib(self.limit)} (limit: {MAX_RATIO}x "
                f"the file's {self.file_bytes} bytes, at least {_mib(MIN_BUDGET_BYTES)}, "
                f"at most {_mib(MAX_TOTAL_BYTES)})"
            )
        self.used += declared


def inflate(compression: str, data: memoryview, declared: int) -> bytes:
    """A chunk's records, exactly ``declared`` bytes: more is ``DecompressionBombError``,
    fewer (a cut or damaged frame) is ``Damaged``."""
    if compression == "":
        records = bytes(data)
    elif compression == "zstd":
        records = _zstd(data, declared + 1)
    elif compression == "lz4":
        records = _lz4(data, declared + 1)
    else:
        raise Damaged(f"unknown chunk compression {compression!r}")
    if len(records) > declared:
        raise DecompressionBombError(
            f"a chunk inflates past its declared {declared} bytes ({compression})"
        )
    if len(records) != declared:
        raise Damaged("chunk size does not match its header")
    return records


def _zstd(data: memoryview, limit: int) -> bytes:
    """At most ``limit`` bytes of the chunk's zstd frame (one frame, as writers make)."""
    content_size = zstandard.frame_content_size(data)  # from the frame header; -1: unknown
    if 0 <= content_size < limit:
        # The output buffer is exactly the header's size and zstd does not write past
        # it ("Destination buffer is too small"): bounded, and the fast path for every
        # writer that records the size (mcap's and ours do).
        return zstandard.ZstdDecompressor().decompress(data)
    parts: list[bytes] = []
    got = 0
    with zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=False) as reader:
        while got < limit:
            part = reader.read(limit - got)
            if not part:
                break
            parts.append(part)
            got += len(part)
    return parts[0] if len(parts) == 1 else b"".join(parts)


def _lz4(data: memoryview, limit: int) -> bytes:
    """At most ``limit`` bytes of the chunk's lz4 frame (the first frame, like
    ``lz4.frame.decompress``)."""
    import lz4.frame  # optional: only foreign files use it

    decompressor = lz4.frame.LZ4FrameDecompressor()
    parts = [decompressor.decompress(data, max_length=limit)]
    got = len(parts[0])
    # Short of the limit the frame ended or ran out of input; at the limit with more
    # output pending (needs_input False) one byte past the declared size is enough.
    while got < limit and not decompressor.eof and not decompressor.needs_input:
        part = decompressor.decompress(b"", max_length=limit - got)
        if not part:
            break
        parts.append(part)
        got += len(part)
    return parts[0] if len(parts) == 1 else b"".join(parts)

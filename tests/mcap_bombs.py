"""Hostile MCAP files for the decompression-bomb tests, built in a test's tmp_path (never
committed), and the peak memory of a child process.

The files are valid MCAP around their chunks (magic, header, a JSON channel, chunks, data
end, footer, magic), so every reader gets as far as the chunks. A chunk's content is one
private record (opcode 0x80, which readers skip) padded with zeros: it compresses to
almost nothing, and only inflating it costs memory. The compressed frames are built
incrementally from a zero block, so the tests never hold what they ask a reader to
inflate.
"""

from __future__ import annotations

import struct
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import lz4.frame
import zstandard

from app.mcapfile.scan import MAGIC
from app.mcapfile.schemas import GLOVE_RAW

MiB = 1024**2
_BLOCK = MiB  # zeros compressed per step


def _string(text: str) -> bytes:
    data = text.encode()
    return struct.pack("<I", len(data)) + data


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


def _zeros_record(size: int) -> Iterator[bytes]:
    """``size`` bytes of chunk content: one private record of zeros, in blocks."""
    yield struct.pack("<BQ", 0x80, size - 9)
    left = size - 9
    while left:
        n = min(left, _BLOCK)
        yield bytes(n)
        left -= n


def message_records(n: int) -> bytes:
    """Chunk content of ``n`` glove messages on channel 1: what a real chunk holds."""
    records = []
    for i in range(n):
        payload = b'{"t": %.2f, "name": ["a"], "position": [%d.5]}' % (i / 100, i)
        head = struct.pack("<HIQQ", 1, i, 10**18 + i * 10**7, 10**18 + i * 10**7)
        records.append(_record(0x05, head + payload))
    return b"".join(records)


def frame_of(compression: str, content: bytes, *, size_in_header: bool = True) -> bytes:
    """``content`` as one lz4 or zstd frame, its size stated in the frame header or not."""
    if compression == "lz4":
        return lz4.frame.compress(content, store_size=size_in_header)
    return zstandard.ZstdCompressor(write_content_size=size_in_header).compress(content)


def lz4_frame(size: int) -> bytes:
    """An lz4 frame of ``size`` bytes of chunk content (1 GB: about 4 MB)."""
    compressor = lz4.frame.LZ4FrameCompressor(block_size=lz4.frame.BLOCKSIZE_MAX4MB)
    parts = [compressor.begin()]
    parts += [compressor.compress(block) for block in _zeros_record(size)]
    parts.append(compressor.flush())
    return b"".join(parts)


def zstd_frame(size: int, *, size_in_header: bool = True) -> bytes:
    """A zstd frame of ``size`` bytes of chunk content (200 MB: about 6 KB); with
    ``size_in_header`` its header states the size, as one-shot compressors write it."""
    compressor = zstandard.ZstdCompressor(level=19, write_content_size=size_in_header)
    chunker = compressor.compressobj(size=size if size_in_header else -1)
    parts = [chunker.compress(block) for block in _zeros_record(size)]
    parts.append(chunker.flush())
    return b"".join(parts)


def write_mcap(path: Path, chunks: list[tuple[str, bytes, int]], *, padding: bytes = b"") -> Path:
    """An MCAP file whose data section is these chunks: (compression, frame, declared
    uncompressed size), no CRC (0: not checked); ``padding``: an attachment's data."""
    out = [MAGIC, _record(0x01, _string("") + _string("fdms-bomb"))]
    schema = struct.pack("<H", 1) + _string("s") + _string("jsonschema") + _string("{}")
    out.append(_record(0x03, schema))
    channel = struct.pack("<HH", 1, 1) + _string(GLOVE_RAW) + _string("json")
    out.append(_record(0x04, channel + struct.pack("<I", 0)))
    if padding:
        attachment = struct.pack("<QQ", 1, 1) + _string("pad.bin") + _string("")
        attachment += struct.pack("<Q", len(padding)) + padding + struct.pack("<I", 0)
        out.append(_record(0x09, attachment))
    for compression, frame, declared in chunks:
        head = struct.pack("<QQQI", 0, 0, declared, 0) + _string(compression)
        out.append(_record(0x06, head + struct.pack("<Q", len(frame)) + frame))
    out.append(_record(0x0F, struct.pack("<I", 0)))  # data end
    out.append(_record(0x02, struct.pack("<QQI", 0, 0, 0)))  # footer: no summary
    out.append(MAGIC)
    path.write_bytes(b"".join(out))
    return path


def lz4_bomb(path: Path) -> Path:
    """An lz4 chunk that declares 100 bytes and inflates to 1 GB."""
    return write_mcap(path, [("lz4", lz4_frame(1024 * MiB), 100)])


def zstd_bombs(path: Path) -> Path:
    """About 26 KB: four zstd chunks of 200 MB each, each declaring its true size."""
    frame = zstd_frame(200 * MiB)
    return write_mcap(path, [("zstd", frame, 200 * MiB)] * 4)


# Linux carries the parent's peak over into a child's ru_maxrss at exec, so a child of
# pytest would report pytest's own peak: a small Python process in between starts the
# command and reports the command's peak alone.
_MEASURE = """
import os, subprocess, sys
proc = subprocess.Popen(sys.argv[2:])
_, status, usage = os.wait4(proc.pid, 0)
with open(sys.argv[1], "w") as report:
    report.write(str(usage.ru_maxrss))
sys.exit(os.waitstatus_to_exitcode(status))
"""


def run_peak(args: list[str]) -> tuple[subprocess.CompletedProcess, int]:
    """``python -m app.cli ARGS`` to its end (output captured) and its peak resident
    memory in bytes (``ru_maxrss`` of that one process)."""
    with tempfile.NamedTemporaryFile("r") as report:
        command = [sys.executable, "-c", _MEASURE, report.name]
        result = subprocess.run(
            [*command, sys.executable, "-m", "app.cli", *args], capture_output=True, text=True
        )
        return result, int(report.read()) * 1024  # KiB on Linux


def vm_hwm(pid: int) -> int:
    """Peak resident memory of a running process, bytes (/proc/PID/status VmHWM)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    raise AssertionError(f"no VmHWM for {pid}")

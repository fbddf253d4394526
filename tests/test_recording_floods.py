"""Record floods: a recording of millions of tiny records (Metadata, attachments,
channels) inflates within the decompression budget, yet each parsed record would be
tens of Python objects. What a scan keeps is bounded (the project's ``fdms.*``
metadata always kept), the rest counted; chunks hold at most one record per 4 bytes
of the file (``app.mcapfile.chunks``). The hostile files are built in tmp_path."""

from __future__ import annotations

import io
import struct
import tracemalloc
import zlib
from pathlib import Path

import pytest
import zstandard
from mcap.writer import CompressionType, Writer
from mcap_bombs import run_peak

from app.mcapfile.chunks import MIN_RECORDS
from app.mcapfile.errors import CorruptRecordingError, DecompressionBombError
from app.mcapfile.reader import load_recording
from app.mcapfile.scan import (
    MAX_ATTACHMENTS,
    MAX_CHANNELS,
    MAX_FDMS_METADATA,
    MAX_METADATA,
    read_mcap,
    scan_mcap,
)
from app.recording.listing import describe_session

SAMPLE = Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap"


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


def _string(data: bytes) -> bytes:
    return struct.pack("<I", len(data)) + data


def metadata(name: bytes, key: bytes = b"", value: bytes = b"") -> bytes:
    entries = _string(key) + _string(value) if key else b""
    return _record(0x0C, _string(name) + _string(entries))


def attachment(name: bytes) -> bytes:
    body = struct.pack("<QQ", 0, 0) + _string(name) + _string(b"") + struct.pack("<Q", 0)
    return _record(0x09, body + struct.pack("<I", 0))


def channel(channel_id: int) -> bytes:
    body = struct.pack("<HH", channel_id, 1) + _string(b"/c%d" % channel_id) + _string(b"json")
    return _record(0x04, body + struct.pack("<I", 0))


def zstd_chunk(records: bytes) -> bytes:
    data = zstandard.ZstdCompressor(level=3).compress(records)
    head = struct.pack("<QQQI", 0, 0, len(records), zlib.crc32(records)) + _string(b"zstd")
    return _record(0x06, head + struct.pack("<Q", len(data)) + data)


def flood_file(path: Path, chunks: list[bytes], *, pad: int = 0) -> Path:
    """A valid recording (one JSON channel, one message), then ``chunks`` of records,
    then ``pad`` bytes of a private record (skipped by readers: a larger budget)."""
    head = io.BytesIO()
    writer = Writer(head, compression=CompressionType.NONE, use_chunking=False)
    writer.start(profile="", library="flood")
    schema = writer.register_schema("x", "jsonschema", b"{}")
    writer.add_message(
        writer.register_channel("/t", "json", schema), log_time=0, publish_time=0, data=b"{}"
    )
    body = head.getvalue()  # magic, header, schema, channel, message: no end yet
    tail = _record(0x0F, bytes(4)) + _record(0x02, bytes(20)) + b"\x89MCAP0\r\n"
    padding = _record(0x80, bytes(pad)) if pad else b""
    path.write_bytes(body + b"".join(chunks) + padding + tail)
    return path


def test_a_metadata_flood_keeps_the_sessions_metadata_and_counts_the_rest(
    tmp_path: Path,
) -> None:
    n = 200_000
    flood = b"".join(metadata(b"%x" % i) for i in range(n))
    # fdms's own metadata after the flood is still read, a repeat of it is not
    session = metadata(b"fdms.session", b"scene", b"switch")
    repeat = metadata(b"fdms.session", b"scene", b"hostile")
    path = flood_file(tmp_path / "flood.mcap", [zstd_chunk(flood + session + repeat)])
    tracemalloc.start()
    try:
        raw = scan_mcap(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(raw.metadata) == MAX_METADATA + 1
    assert raw.metadata["fdms.session"] == {"scene": "switch"}
    assert raw.metadata_skipped == n - MAX_METADATA + 1
    # The inflated chunk (4.2 MB) and its view: no per-record objects (unbounded: 44 MB)
    assert peak < 3 * len(flood), peak
    assert load_recording(path).metadata["fdms.session"] == {"scene": "switch"}


def test_only_so_many_fdms_names_are_kept_past_the_limit(tmp_path: Path) -> None:
    names = [metadata(b"x%d" % i) for i in range(MAX_METADATA)]
    names += [metadata(b"fdms.%d" % i) for i in range(3 * MAX_FDMS_METADATA)]
    raw = scan_mcap(flood_file(tmp_path / "f.mcap", [zstd_chunk(b"".join(names))]))
    assert len(raw.metadata) == MAX_METADATA + MAX_FDMS_METADATA
    assert raw.metadata_skipped == 2 * MAX_FDMS_METADATA


def test_attachment_names_are_bounded_in_number_and_length(tmp_path: Path) -> None:
    records = [attachment(b"a%d" % i) for i in range(MAX_ATTACHMENTS + 500)]
    records.append(attachment(b"L" * 1_000_000))
    path = flood_file(tmp_path / "a.mcap", [zstd_chunk(b"".join(records))])
    for read in (scan_mcap, read_mcap):
        raw = read(path)
        assert len(raw.attachment_names) == MAX_ATTACHMENTS
        assert raw.attachments_skipped == 501
    long_first = flood_file(tmp_path / "l.mcap", [zstd_chunk(attachment(b"L" * 1_000_000))])
    assert [len(name) for name in scan_mcap(long_first).attachment_names] == [1024]


def test_too_many_channels_is_refused_in_one_line(tmp_path: Path) -> None:
    records = b"".join(channel(i) for i in range(2, MAX_CHANNELS + 3))
    path = flood_file(tmp_path / "c.mcap", [zstd_chunk(records)])
    with pytest.raises(CorruptRecordingError, match=f"more than {MAX_CHANNELS} channels"):
        scan_mcap(path)
    assert "more than" in (describe_session(path).problem or "")


def test_chunks_holding_more_records_than_the_file_allows_are_refused(tmp_path: Path) -> None:
    empty = metadata(b"")  # 17 bytes; a million of them compress to ~2 KB
    block = empty * 100_000
    chunks = [zstd_chunk(block)] * (MIN_RECORDS // 100_000 + 1)
    # within the byte budget (18.7 MB inflated: 64x the file's 300 KB)
    path = flood_file(tmp_path / "r.mcap", chunks, pad=300_000)
    with pytest.raises(DecompressionBombError, match=f"more than {MIN_RECORDS} records"):
        scan_mcap(path)
    # the same records in a file large enough for them (one per 4 bytes) are read
    big = flood_file(tmp_path / "big.mcap", chunks, pad=4 * (MIN_RECORDS + 100_000))
    assert scan_mcap(big).metadata_skipped == MIN_RECORDS + 100_000 - 1


def test_fdms_info_on_a_metadata_flood_is_flat_in_memory(tmp_path: Path) -> None:
    """The issue's file, smaller: 900,000 Metadata records in zstd chunks (650 KB)."""
    chunks = [
        zstd_chunk(b"".join(metadata(b"%x" % i) for i in range(lo, lo + 300_000)))
        for lo in range(0, 900_000, 300_000)
    ]
    path = flood_file(tmp_path / "meta.mcap", chunks)
    small, small_peak = run_peak(["info", str(SAMPLE)])
    result, peak = run_peak(["info", str(path)])
    assert small.returncode == 0 and result.returncode == 0, result.stderr
    assert "not read: 899936 metadata records" in result.stdout
    # One inflated chunk (6.3 MB) more than a small file (unbounded: +190 MB)
    assert peak - small_peak < 40 * 1024**2, (peak, small_peak)

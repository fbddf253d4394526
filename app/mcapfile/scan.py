"""Read the records of an MCAP file, complete or cut short by a crash, incrementally.

One front-to-back walk over the file serves every reader: record headers are read
one at a time, each chunk is read, decompressed and CRC-checked on its own, and its
records are handed to a sink; nothing holds more than one chunk of the file at once.
Decompression is bounded (``app.mcapfile.chunks``): a chunk never inflates past its
declared size, nor a file past a multiple of its own size; a file that would is
refused whole with ``DecompressionBombError``, whatever the walk had read before.
``read_mcap`` keeps every message (a replay needs them all); ``scan_mcap`` keeps only
counts and first/last times per channel, so ``fdms info`` and the dashboard's
sessions list stay flat in memory on an hour-long recording.

What is kept besides the messages is bounded whatever the file holds: a record costs
its bytes once inflated, but a parsed one is tens of Python objects, so millions of
tiny Metadata records (2.8 M fit in 1.6 MB of zstd within the inflate budget) would be
gigabytes. Kept: the first ``MAX_METADATA`` metadata names (and ``fdms.*`` ones beyond
them, up to ``MAX_FDMS_METADATA``), the first record of each name, at most
``MAX_METADATA_BYTES`` in all; ``MAX_ATTACHMENTS`` attachments (their names, cut to
``MAX_NAME_CHARS`` by a scan, and their data for ``read_mcap``).
The rest are only counted (``metadata_skipped``, ``attachments_skipped``); a skipped
record's name is the only part read. More than ``MAX_CHANNELS`` channels or schemas is
not a recording: refused.

A finished file ends with a footer and the magic. A file whose process was killed has
neither and usually ends inside a record: it is read up to its last complete record
and marked ``recovered``. A damaged chunk (CRC mismatch, undecodable data) ends the
reading the same way, keeping what precedes it. Only regular files are read: a
device or a FIFO (``/dev/zero``) would never end. Files that are not MCAP at all, or
whose damage leaves no message, fail with one line.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO, TypeVar

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Header, Metadata, Schema

from app.mcapfile.chunks import Damaged as _Damaged
from app.mcapfile.chunks import InflateBudget, inflate
from app.mcapfile.errors import CorruptRecordingError, DecompressionBombError
from synergies.errors import first_line
from synergies.textfile import open_regular_file

MAGIC = b"\x89MCAP0\r\n"
_CHUNK, _MESSAGE = int(Opcode.CHUNK), int(Opcode.MESSAGE)  # plain ints: faster to compare
_RECORD_HEAD = struct.Struct("<BQ")  # opcode, record length
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
# A record larger than this is damage, not data: the writer's chunks are 32 KiB and an
# attachment is a config file. Bounds what one damaged length field can make us read.
MAX_RECORD_BYTES = 256 * 1024**2
# fdms writes two metadata records (fdms.session, fdms.synergy_database), a few
# attachments (calibrations, retarget maps, a database) and ~15 channels.
MAX_METADATA = 64
MAX_FDMS_METADATA = 16  # fdms.* names kept beyond MAX_METADATA: what the project reads
MAX_METADATA_BYTES = 256 * 1024  # all kept metadata records together (fdms's: ~2 KB)
MAX_ATTACHMENTS = 1024
MAX_NAME_CHARS = 1024  # of an attachment name a scan keeps
MAX_CHANNELS = 4096  # and as many schemas


@dataclass
class RawMessage:
    topic: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes


@dataclass
class RawRecording:
    """Undecoded contents of one MCAP file, messages in file order."""

    path: Path
    recovered: bool  # truncated or damaged: read up to the last complete, intact record
    problem: str | None  # why reading stopped early, for the user
    library: str = ""
    channels: dict[int, Channel] = field(default_factory=dict)
    schemas: dict[int, Schema] = field(default_factory=dict)
    messages: list[RawMessage] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: list[Attachment] = field(default_factory=list)
    counts: dict[int, list[int]] = field(default_factory=dict)  # channel: [n, first, last]
    attachment_names: list[str] = field(default_factory=list)
    metadata_skipped: int = 0  # metadata records counted, not kept (see MAX_METADATA)
    attachments_skipped: int = 0  # attachments past MAX_ATTACHMENTS, counted

    def topics(self) -> list[str]:
        return [channel.topic for channel in self.channels.values()]

    @property
    def message_count(self) -> int:
        return sum(n for n, _, _ in self.counts.values())


def open_regular(path: str | os.PathLike[str]) -> tuple[BinaryIO, int]:
    """Open ``path`` for reading if it is a regular file (``open_regular_file``: not a
    FIFO, a device, a directory); (stream, size)."""
    fd, info = open_regular_file(path, CorruptRecordingError, "not a regular file, not a recording")
    try:
        return os.fdopen(fd, "rb"), info.st_size
    except BaseException:
        os.close(fd)
        raise


def read_mcap(path: str | os.PathLike[str]) -> RawRecording:
    """Every record of the file, messages included."""
    return _walk(Path(path), keep_messages=True)


def scan_mcap(path: str | os.PathLike[str]) -> RawRecording:
    """The file's channels, metadata, attachment names and per-channel message counts
    and times, without keeping any message (``messages`` stays empty)."""
    return _walk(Path(path), keep_messages=False)


def _walk(path: Path, *, keep_messages: bool) -> RawRecording:
    stream, size = open_regular(path)
    with stream:
        if size == 0:
            raise CorruptRecordingError(f"{path}: empty file, not an MCAP recording")
        if stream.read(len(MAGIC)) != MAGIC:
            raise CorruptRecordingError(f"{path}: not an MCAP file (bad magic bytes)")
        raw = RawRecording(path, recovered=True, problem=None)
        sink = _Sink(raw, keep_messages, InflateBudget.for_file(size))
        try:
            end, complete = _walk_records(stream, size, sink)
        except DecompressionBombError as err:  # refused whole, whatever came before
            raise DecompressionBombError(f"{path}: refused, a decompression bomb: {err}") from None
        except _Damaged as err:
            if sink.n_messages == 0:
                raise CorruptRecordingError(f"{path}: corrupt MCAP data ({err})") from None
            raw.problem = f"damaged after {sink.n_messages} messages, rest skipped ({err})"
            return raw
    raw.recovered = not complete
    if not complete:
        raw.problem = f"truncated: no summary; read {end} of {size} bytes"
    if not raw.library and not raw.channels:
        raise CorruptRecordingError(f"{path}: no readable MCAP records ({raw.problem})")
    return raw


def _walk_records(stream: BinaryIO, size: int, sink: _Sink) -> tuple[int, bool]:
    """Feed top-level records to ``sink``; (bytes read up to the last complete record,
    whether a footer and the closing magic ended the file)."""
    offset = len(MAGIC)
    in_data = True  # records after DataEnd are the summary: repeated, not new data
    while offset + _RECORD_HEAD.size <= size:
        opcode, length = _RECORD_HEAD.unpack(_read_exactly(stream, _RECORD_HEAD.size))
        end = offset + _RECORD_HEAD.size + length
        if end > size:  # cut inside this record: keep everything before it
            break
        if length > MAX_RECORD_BYTES:
            raise _Damaged(f"record of {length} bytes")
        body = memoryview(_read_exactly(stream, length))
        offset = end
        if opcode == Opcode.FOOTER:
            return (
                (offset + len(MAGIC), True)
                if stream.read(len(MAGIC)) == MAGIC
                else (
                    offset,
                    False,
                )
            )
        if opcode == Opcode.DATA_END:
            in_data = False
        elif in_data or opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA):
            _guarded(sink.record, opcode, body)
    return offset, False


def _guarded(visit: Callable[[int, memoryview], None], opcode: int, body: memoryview) -> None:
    try:
        visit(opcode, body)
    except (_Damaged, CorruptRecordingError):  # a bomb, too many channels: refused
        raise
    except Exception as err:  # parsing damaged bytes: struct, unicode, zstd, ... errors
        raise _Damaged(_why(err)) from None


class _Sink:
    """Collects what one walk keeps."""

    def __init__(self, raw: RawRecording, keep_messages: bool, budget: InflateBudget) -> None:
        self.raw = raw
        self.keep_messages = keep_messages
        self.budget = budget
        self.n_messages = 0
        self._fdms_beyond = 0  # fdms.* metadata kept past MAX_METADATA
        self._metadata_bytes = 0  # of the metadata records kept

    def record(self, opcode: int, body: memoryview) -> None:
        if opcode == _CHUNK:
            self._chunk(body)
        elif opcode == _MESSAGE:
            self._message(body)
        else:
            self._other(opcode, body)

    def _chunk(self, body: memoryview) -> None:
        """The records of a chunk: slices of the inflated chunk, not copies (a chunk of
        tiny records must not become millions of objects), in a loop kept tight, since a
        chunk may hold millions of them."""
        records = _inflated_chunk(body, self.budget)
        view, size, offset = memoryview(records), len(records), 0
        unpack, message, other = _RECORD_HEAD.unpack_from, self._message, self._other
        while offset < size:
            opcode, length = unpack(records, offset)
            start = offset + _RECORD_HEAD.size
            offset = start + length
            if opcode == _MESSAGE:
                message(view[start:offset])
            else:
                other(opcode, view[start:offset])

    def _other(self, opcode: int, body: memoryview) -> None:
        raw = self.raw
        if opcode == Opcode.METADATA:
            if self._keeps_metadata(body):
                metadata = _parse(Metadata, body)
                raw.metadata[metadata.name] = dict(metadata.metadata)
            else:
                raw.metadata_skipped += 1
        elif opcode == Opcode.HEADER:
            raw.library = _parse(Header, body).library or "unknown"
        elif opcode == Opcode.SCHEMA:
            schema = _parse(Schema, body)
            raw.schemas[schema.id] = schema
            self._bounded(len(raw.schemas), "schemas")
        elif opcode == Opcode.CHANNEL:
            channel = _parse(Channel, body)
            raw.channels[channel.id] = channel
            raw.counts.setdefault(channel.id, [0, -1, -1])
            self._bounded(len(raw.channels), "channels")
        elif opcode == Opcode.ATTACHMENT:
            if len(raw.attachment_names) >= MAX_ATTACHMENTS:
                raw.attachments_skipped += 1
            elif self.keep_messages:
                attachment = _parse(Attachment, body)
                raw.attachments.append(attachment)
                raw.attachment_names.append(attachment.name)
            else:  # log time, create time, then the name: read no further
                (name_length,) = struct.unpack_from("<I", body, 16)
                name = bytes(body[20 : 20 + min(name_length, MAX_NAME_CHARS)])
                raw.attachment_names.append(name.decode(errors="replace"))

    def _keeps_metadata(self, body: memoryview) -> bool:
        """Whether to parse and keep this Metadata record: read from its name only."""
        kept = self.raw.metadata
        full = len(kept) >= MAX_METADATA
        if full and (self._fdms_beyond >= MAX_FDMS_METADATA or body[4:9] != b"fdms."):
            return False  # the common case of a flood: decided without a Python string
        (name_length,) = struct.unpack_from("<I", body, 0)
        name = bytes(body[4 : 4 + name_length]).decode()
        if name in kept or self._metadata_bytes + len(body) > MAX_METADATA_BYTES:
            return False  # (the first record of a name wins)
        self._fdms_beyond += full
        self._metadata_bytes += len(body)
        return True

    def _bounded(self, n: int, what: str) -> None:
        if n > MAX_CHANNELS:
            raise CorruptRecordingError(
                f"{self.raw.path}: more than {MAX_CHANNELS} {what}, not a recording"
            )

    def _message(self, body: memoryview) -> None:
        channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(body)
        channel = self.raw.channels.get(channel_id)
        if channel is None:
            raise _Damaged(f"message on unknown channel {channel_id}")
        self.n_messages += 1
        count = self.raw.counts[channel_id]
        count[0] += 1
        count[1] = log_time if count[1] < 0 else min(count[1], log_time)
        count[2] = max(count[2], log_time)
        if self.keep_messages:
            data = bytes(body[_MESSAGE_HEAD.size :])  # a copy: the chunk can go
            self.raw.messages.append(
                RawMessage(channel.topic, log_time, publish_time, sequence, data)
            )


def _inflated_chunk(body: memoryview, budget: InflateBudget) -> bytes:
    """The records inside a chunk, after checking its CRC and framing (all or none: a
    damaged chunk contributes nothing)."""
    _start, _end, uncompressed_size, crc = _CHUNK_HEAD.unpack_from(body)
    at = _CHUNK_HEAD.size
    (compression_length,) = struct.unpack_from("<I", body, at)
    at += 4
    compression = bytes(body[at : at + compression_length]).decode()
    at += compression_length
    (data_length,) = struct.unpack_from("<Q", body, at)
    at += 8
    data = body[at : at + data_length]
    if len(data) != data_length:
        raise _Damaged("chunk length does not match its header")
    budget.take(uncompressed_size)  # before inflating: a refusal inflates nothing
    records = inflate(compression, data, uncompressed_size)
    if crc != 0 and zlib.crc32(records) != crc:
        raise _Damaged("chunk CRC mismatch")
    offset, size, unpack = 0, len(records), _RECORD_HEAD.unpack_from
    n, left = 0, budget.records_left
    while offset < size and n <= left:  # framing first, so that a bad chunk yields nothing
        offset += _RECORD_HEAD.size + unpack(records, offset)[1]
        n += 1
    budget.take_records(n)  # (stopped at one past what is left: refused)
    if offset > size:
        raise _Damaged("record runs past the end of its chunk")
    return records


_Record = TypeVar("_Record", Attachment, Channel, Header, Metadata, Schema)


def _parse(kind: type[_Record], body: memoryview) -> _Record:
    return kind.read(ReadDataStream(io.BytesIO(body)))


def _read_exactly(stream: BinaryIO, n: int) -> bytes:
    data = stream.read(n)
    if len(data) != n:  # the file shrank while we read it
        raise _Damaged("file ended early")
    return data


def _why(err: Exception) -> str:
    name = type(err).__name__
    return f"{name}: {first_line(err)}" if str(err).strip() else name

"""Export a recording to CSV (one file per topic) or one NPZ archive.

Every channel, one row (CSV) or one array entry (NPZ) per message. CSV columns:
``log_time_ns`` then every payload field, vectors split into one column per entry
named after their labels (``position.thumb_rot``), every other nested value (/tf's
``transforms``, /scene's ``entities``, an event's ``detail``) as JSON text; floats
are written with ``repr`` (in JSON too) so they read back bit-identical. NPZ keys are
``<topic>.<field>`` (topic without the leading slash, inner slashes as dots:
``glove.raw.position``) holding the stacked arrays, nested values as an array of
JSON strings (``tf.transforms``: one per message), label lists as
``<field>.labels`` and the session metadata as JSON under ``_metadata``; it loads
with ``allow_pickle=False``.

A topic's name in the export (its CSV file, its NPZ prefix) is that form with control
characters as ``_``, cut to 200 bytes; when two topics get the same name (``/a/b`` and
``/a.b``, or names differing in case only) the later one in the export's order gets
``-2``, then ``-3`` ... (``a.b-2.csv``). Two NPZ arrays or CSV columns that would still
share a name (``/a``'s field ``b.c`` and ``/a/b``'s ``c``; a field ``log_time_ns``)
are one line, never one silently in place of the other.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from app.mcapfile.errors import (
    CONTROL_CHARACTER,
    CorruptRecordingError,
    RecordingError,
    RecordingRefusedError,
    quoted_name,
)
from app.mcapfile.reader import ChannelData, Recording, json_text
from synergies.atomicfile import write_files
from synergies.errors import FdmsError

EXPORT_FORMATS = ("csv", "npz")
# An NPZ string array's room (entries x the longest, in characters) may be at most this
# many times its text, unless it is small (64 MB).
MAX_TEXT_PADDING = 8
SMALL_TEXT_ROOM = 2**24
MAX_KEY_BYTES = 200


def topic_key(topic: str) -> str:
    """A topic's name in an export: without the leading slash, inner slashes as dots,
    control characters (NUL: no file name holds one) as ``_``, at most
    ``MAX_KEY_BYTES`` bytes of UTF-8 (a file name holds 255)."""
    key = CONTROL_CHARACTER.sub("_", topic.strip("/").replace("/", "."))
    key = key.encode()[:MAX_KEY_BYTES].decode("utf-8", "ignore")
    return key or "root"


def topic_keys(topics: list[str]) -> dict[str, str]:
    """Each topic's ``topic_key``, made distinct: a name an earlier topic has (``/a/b``
    and ``/a.b`` are both ``a.b``; also one differing in case only, the same file on
    macOS and Windows) gets ``-2``, ``-3``, ... in the order the topics are given."""
    keys: dict[str, str] = {}
    taken: set[str] = set()
    for topic in topics:
        base = key = topic_key(topic)
        n = 1
        while key.casefold() in taken:
            n += 1
            key = f"{base}-{n}"
        taken.add(key.casefold())
        keys[topic] = key
    return keys


def _cell(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if value is None:
        return ""
    return str(value)


def _text(value: object) -> str:
    value = json_text(value)
    return "" if value is None else str(value)


def write_channel_csv(channel: ChannelData, path: Path) -> None:
    table = channel.table()
    headers = list(table)
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(headers)
        columns = [table[h].tolist() for h in headers]  # plain Python values, exact floats
        for row in zip(*columns, strict=True):
            writer.writerow([_cell(value) for value in row])


def export_csv(recording: Recording, out: Path, topics: list[str]) -> list[Path]:
    """One CSV per topic into directory ``out``; or into file ``out`` for a single topic."""
    if out.suffix.lower() == ".csv":
        if len(topics) != 1:
            raise FdmsError(
                f"{out} is one CSV file; pick one topic with --topic or give a directory"
            )
        targets = [(recording[topics[0]], out)]
    else:
        keys = topic_keys(topics)
        targets = [(recording[t], out / f"{keys[t]}.csv") for t in topics]
    return write_all([(path, partial(write_channel_csv, channel)) for channel, path in targets])


def write_all(writes: list[tuple[Path, Callable[[Path], None]]]) -> list[Path]:
    """Every file of an export, or none (:func:`synergies.atomicfile.write_files`): a
    path that cannot be a file is refused (exit 2), a failure part way, a full disk,
    is the world's (exit 1); the directories ``-o`` names are made, and removed again
    when the export fails."""
    return write_files(writes, refused=RecordingRefusedError, failed=RecordingError, make_dirs=True)


def text_array(topic: str, name: str, texts: list[str]) -> np.ndarray:
    """``texts`` as a numpy string array, which gives every entry the longest one's room
    (4 bytes a character): refused when that is mostly padding, as one 2 MB text among
    20,000 short ones would be (149 GiB; CSV keeps each text as long as it is)."""
    width = max(map(len, texts), default=0)
    room = len(texts) * width
    if room > max(SMALL_TEXT_ROOM, MAX_TEXT_PADDING * sum(map(len, texts))):
        raise CorruptRecordingError(
            f"channel {quoted_name(topic)} field {quoted_name(name)}: {len(texts)} texts up to {width} "
            "characters "
            f"would take {4 * room / 2**30:.1f} GiB as an NPZ string array, mostly padding; "
            "export it as CSV"
        )
    return np.array(texts, dtype=str)


def export_npz(recording: Recording, out: Path, topics: list[str]) -> list[Path]:
    arrays: dict[str, np.ndarray] = {
        "_metadata": np.array(json.dumps({"recovered": recording.recovered, **recording.metadata})),
    }
    keys = topic_keys(topics)
    owners: dict[str, str] = {}  # NPZ key -> the topic whose array it holds

    def put(topic: str, name: str, array: np.ndarray) -> None:
        # Distinct topics can still meet through a field (/a's "b.c" and /a/b's "c"),
        # and a payload may have a field "log_time_ns": refused, never one lost.
        key = CONTROL_CHARACTER.sub("_", f"{keys[topic]}.{name}")  # a zip entry name ends at NUL
        if key in arrays:
            other = owners[key]
            why = (
                "twice"
                if other == topic
                else f"as channel {quoted_name(other)} does; export them apart with --topic"
            )
            raise CorruptRecordingError(
                f"channel {quoted_name(topic)} field {quoted_name(name)} makes NPZ array {key} {why}"
            )
        arrays[key], owners[key] = array, topic

    for topic in topics:
        channel = recording[topic]
        put(topic, "log_time_ns", channel.log_time)
        put(topic, "publish_time_ns", channel.publish_time)
        headed = channel.headed_labels()
        for name, column in channel.columns.items():
            if column.dtype != object:
                put(topic, name, column)
            elif name in headed:  # the same names in every message: stored once
                labels = [str(label) for label in column[0]]
                put(topic, f"{name}.labels", text_array(topic, name, labels))
            else:
                put(topic, name, text_array(topic, name, [_text(v) for v in column]))

    def write(path: Path) -> None:
        with open(path, "wb") as handle:  # a handle: given a name, numpy appends .npz
            np.savez_compressed(handle, **arrays)  # type: ignore[arg-type]  # numpy stub quirk

    return write_all([(out, write)])


def check_output(out: Path, fmt: str, n_topics: int) -> None:
    """A name that says what is written: ``X.npz`` for npz; for csv a ``X.csv`` file
    (one topic) or a directory -- an existing one, or a name without a file suffix."""
    if fmt == "npz":
        if out.suffix.lower() != ".npz":
            raise FdmsError(f"npz output must be a .npz file, got {out}")
        if out.is_dir():
            raise FdmsError(f"npz output {out} is a directory")
        return
    if out.suffix.lower() == ".csv":
        if n_topics != 1:
            raise FdmsError(
                f"{out} is one CSV file for {n_topics} topics; pick one with --topic "
                "or give a directory"
            )
        if out.is_dir():
            raise FdmsError(f"csv output {out} is a directory; a .csv file was meant")
        return
    if out.exists() and not out.is_dir():
        raise FdmsError(f"csv output {out} is an existing file, not a directory")
    if out.suffix and not out.is_dir():
        raise FdmsError(
            f"csv output {out} looks like a file name; give a directory (one CSV per topic) "
            "or a .csv file (one topic)"
        )


def choose_topics(recording: Recording, topics: list[str] | None) -> list[str]:
    """The channels to export: the given ones, each with messages, or every channel
    that has messages; a recording with no message at all has nothing to export."""
    with_messages = [t for t, c in recording.channels.items() if len(c)]
    if not topics:
        if not with_messages:
            raise FdmsError(f"{recording.path}: the recording has no messages; nothing to export")
        return with_messages
    for topic in topics:
        if not len(recording[topic]):  # recording[topic]: one line for an unknown topic
            listed = ", ".join(with_messages) or "none"
            raise FdmsError(
                f"{recording.path}: channel {topic} has no messages; "
                f"channels with messages: {listed}"
            )
    return list(dict.fromkeys(topics))


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def _targets(out: Path, fmt: str, topics: list[str]) -> list[Path]:
    """The files an export of ``topics`` to ``out`` writes."""
    if fmt == "npz" or out.suffix.lower() == ".csv":
        return [out]
    keys = topic_keys(topics)
    return [out / f"{keys[t]}.csv" for t in topics]


def export_recording(
    recording: Recording,
    out: str | os.PathLike[str],
    fmt: str,
    topics: list[str] | None = None,
    *,
    overwrite: bool = False,
) -> list[Path]:
    """Write ``recording`` as ``fmt``; ``topics`` defaults to every non-empty channel.

    Bad input (unknown format or topic, an empty channel, an output name that does not
    fit the format, the recording itself as output, a file it would write that exists
    already and ``overwrite`` not given, a channel too sparse to be a table, a file it
    would write that is a directory) raises ``FdmsError`` before anything is written.
    A failure while writing replaces nothing (``write_all``).
    """
    if fmt not in EXPORT_FORMATS:
        raise FdmsError(f"unknown export format {fmt!r}; valid: {', '.join(EXPORT_FORMATS)}")
    chosen = choose_topics(recording, topics)
    out_path = Path(out)
    check_output(out_path, fmt, len(chosen))
    if _same_file(out_path, Path(recording.path)):
        raise FdmsError(f"output {out_path} is the recording being exported")
    existing = [t for t in _targets(out_path, fmt, chosen) if t.exists() or t.is_symlink()]
    if existing and not overwrite:  # as fdms record: nothing is replaced unless asked
        more = f" (and {len(existing) - 1} more)" if len(existing) > 1 else ""
        raise FdmsError(
            f"output {existing[0]}{more} already exists; pass --overwrite to replace it"
        )
    for topic in chosen:  # a channel refused as a table: before any file is written
        if fmt == "csv":
            recording[topic].table_plan()
        else:
            _ = recording[topic].columns
    if fmt == "csv":
        return export_csv(recording, out_path, chosen)
    return export_npz(recording, out_path, chosen)

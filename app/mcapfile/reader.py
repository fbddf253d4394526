"""``load_recording(path)``: an fdms recording as per-channel numpy arrays.

Every channel becomes a ``ChannelData`` with its MCAP log and publish times (int64 ns
since the Unix epoch), the decoded JSON payloads, and columns: one numpy array per
payload field (nested objects flattened with dots, lists of numbers stacked into
``(n, k)`` arrays, JSON null back to NaN, lists of strings as label tuples, anything
else nested -- /tf's transforms, /scene's entities -- kept as it is, one value per
message; ``table()`` writes those as JSON text). ``Recording.recovered`` says the file was
cut short (a crash, a full disk) or damaged, and was read up to its last complete,
intact chunk; ``Recording.problem`` says which.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from app.mcapfile.errors import CorruptRecordingError, quoted_name
from app.mcapfile.scan import RawRecording, read_mcap, scan_mcap
from app.mcapfile.schemas import EVENTS, MESSAGE_ENCODING
from synergies.errors import FdmsError, first_line
from synergies.textfile import real_number

# How deep a message's JSON may nest. fdms's deepest is 4 (/scene's entities, /tf's
# transforms); a payload nested 100,000 deep makes json.loads raise RecursionError, one
# 985 deep passes it and fails json.dumps in an export, and both blow the stack of any
# recursive walk after. Deeper is refused before it is parsed.
MAX_JSON_DEPTH = 32
# How sparse a channel's table may be: its cells (a column per distinct field, as long
# as the channel) at most this many per value the messages hold, unless it is small.
MAX_CELLS_PER_VALUE = 8
SMALL_TABLE_CELLS = 1_000_000
_JSON_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"')
_BRACKET_STEP = np.zeros(256, dtype=np.int8)
_BRACKET_STEP[[ord("["), ord("{")]] = 1
_BRACKET_STEP[[ord("]"), ord("}")]] = -1


def json_depth_bound(data: bytes) -> int:
    """At least how deep JSON text nests, exactly when that is over ``MAX_JSON_DEPTH``
    (below, the count of its opening brackets may be answered instead). Brackets inside
    strings do not count; all of it is done in C (bytes.count, numpy, a regular
    expression only for text with backslashes), never a Python loop per byte: /tf's
    6 kB messages cost a tenth of their json.loads."""
    openers = data.count(b"[") + data.count(b"{")
    if openers <= MAX_JSON_DEPTH:
        return openers
    if b"\\" in data:  # escaped quotes: strings found by the expression
        data = _JSON_STRING.sub(b"", data)
    text = np.frombuffer(data, dtype=np.uint8)
    # Outside strings, every quote before a byte is matched: an even count.
    inside = np.cumsum(text == ord('"'), dtype=np.int32) & 1
    steps = _BRACKET_STEP[text] * (1 - inside)
    return int(np.cumsum(steps, dtype=np.int32).max(initial=0))


def _payloads(raw: RawRecording, topic: str, messages: list[Any]) -> list[Any]:
    """The decoded payloads of one channel; refused whole (one line) when one is not
    JSON or nests deeper than ``MAX_JSON_DEPTH``."""
    payloads = []
    for i, message in enumerate(messages):
        depth = json_depth_bound(message.data)
        if depth > MAX_JSON_DEPTH:
            raise CorruptRecordingError(
                f"{raw.path}: channel {topic} message {i} nests {depth} deep, over the "
                f"{MAX_JSON_DEPTH} levels of a recording's JSON"
            )
        try:
            payloads.append(json.loads(message.data))
        except (ValueError, UnicodeDecodeError, RecursionError) as err:
            raise CorruptRecordingError(
                f"{raw.path}: channel {topic} holds invalid JSON ({first_line(err)})"
            ) from None
    return payloads


def _flatten(payload: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in payload.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and key != "detail":  # event details stay objects
            flat.update(_flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def _is_int64(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and -(2**63) <= value < 2**63


def _is_float(value: Any) -> bool:
    """A JSON number a float64 holds, NaN and inf too (a float column holds them): JSON
    integers have no limit, and one past a float's range would stop numpy
    (OverflowError); such a field is kept as it is."""
    # A float first: this runs for every number of a recording, nearly all floats.
    return isinstance(value, float) or real_number(value) is not None


def _column(values: list[Any]) -> np.ndarray:
    """One payload field over all messages as the narrowest sensible numpy array."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return np.array(values, dtype=object if len(present) < len(values) else bool)
    if present and len(present) == len(values) and all(_is_int64(v) for v in present):
        return np.array(values, dtype=np.int64)
    if all(v is None or _is_float(v) for v in values):
        return np.array([np.nan if v is None else v for v in values], dtype=np.float64)
    column = np.empty(len(values), dtype=object)
    if present and all(isinstance(v, list) for v in values):
        lengths = {len(v) for v in values}
        flat = [x for v in values for x in v]
        numeric = all(x is None or _is_float(x) for x in flat)
        if len(lengths) == 1 and numeric and flat:  # always empty: nested, stays a list
            k = lengths.pop()
            matrix = np.array([np.nan if x is None else x for x in flat], dtype=np.float64)
            return matrix.reshape(len(values), k)
        if flat and all(isinstance(x, str) for x in flat):
            values = [tuple(v) for v in values]  # labels: joint names
    for i, value in enumerate(values):  # one by one: numpy would stack equal-length lists
        column[i] = value  # nested values (lists of objects, ragged lists) as they are
    return column


def _is_labels(column: np.ndarray) -> bool:
    return column.dtype == object and len(column) > 0 and isinstance(column[0], tuple)


def check_table_size(topic: str, fields: int, messages: int, values: int) -> None:
    """Refuse a channel whose table (a column per field, a cell per message in each)
    would be mostly empty cells: its memory would grow with fields x messages, not with
    the file (20,000 messages in 460 KB, each with a field of its own, made 3.2 GB).
    fdms's own channels fill at least half their cells; a small table always passes."""
    cells = fields * messages
    if cells > max(SMALL_TABLE_CELLS, MAX_CELLS_PER_VALUE * values):
        raise CorruptRecordingError(
            f"channel {quoted_name(topic)}: {fields} fields over {messages} messages would make a table "
            f"of {cells} cells for {values} values; a channel's table may have at most "
            f"{MAX_CELLS_PER_VALUE} cells per value (or {SMALL_TABLE_CELLS} in all)"
        )


def json_text(value: Any) -> Any:
    """A nested value (object, list, tuple) as JSON text; anything else as it is."""
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True)
    return value


@dataclass
class ChannelData:
    """All messages of one topic, in the order they were written."""

    topic: str
    schema_name: str
    log_time: np.ndarray  # int64 ns since the Unix epoch
    publish_time: np.ndarray  # int64 ns
    messages: list[dict[str, Any]] = field(repr=False)
    sequence: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)

    def __len__(self) -> int:
        return len(self.messages)

    @cached_property
    def columns(self) -> dict[str, np.ndarray]:
        if not self.messages:
            return {}
        flats = [_flatten(m) for m in self.messages]
        keys: dict[str, None] = {}
        for flat in flats:
            keys.update(dict.fromkeys(flat))
        check_table_size(self.topic, len(keys), len(flats), sum(map(len, flats)))
        return {key: _column([flat.get(key) for flat in flats]) for key in keys}

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise FdmsError(
                f"channel {self.topic} has no field {name!r}; fields: {', '.join(self.columns)}"
            ) from None

    def label_field(self, field_name: str) -> str:
        """The field that names the entries of a vector field: ``position`` -> ``name``."""
        return field_name.replace("position", "name") if "position" in field_name else ""

    def names_of(self, field_name: str) -> tuple[str, ...] | None:
        """Labels for the entries of a vector field, if every message has the same."""
        labels = self.columns.get(self.label_field(field_name))
        if labels is None or not _is_labels(labels):
            return None
        first = labels[0]
        return first if all(names == first for names in labels) else None

    def headed_labels(self) -> set[str]:
        """The label fields that ``table()`` puts in the headers of a vector field (and
        so leaves out as columns of their own)."""
        return {
            self.label_field(key)
            for key, column in self.columns.items()
            if column.ndim == 2 and len(self.names_of(key) or ()) == column.shape[1]
        }

    def table_plan(self) -> list[tuple[str, np.ndarray]]:
        """``table()``'s headers, each with the column it is cut from (a vector's entry:
        a view, an object column: before its JSON text); one line when two headers
        would be the same (a field "log_time_ns", or "position.a" beside a vector
        labelled "a"), never one column silently in place of the other."""
        plan: list[tuple[str, np.ndarray]] = [("log_time_ns", self.log_time)]
        headed = self.headed_labels()
        for key, column in self.columns.items():
            if column.ndim == 2:
                names = self.names_of(key)
                if names is None or len(names) != column.shape[1]:
                    names = tuple(str(i) for i in range(column.shape[1]))
                plan.extend((f"{key}.{name}", column[:, i]) for i, name in enumerate(names))
            elif key not in headed:  # joint names: the headers of their vector's columns
                plan.append((key, column))
        seen: set[str] = set()
        for name, _ in plan:
            if name in seen:
                raise CorruptRecordingError(
                    f"channel {quoted_name(self.topic)}: two fields make the column {quoted_name(name)}"
                )
            seen.add(name)
        return plan

    def table(self) -> dict[str, np.ndarray]:
        """Flat 1-D columns for CSV / DataFrame, one row per message: vectors split into
        one column per entry, every other nested value as JSON text."""
        return {
            name: np.array([json_text(v) for v in column], dtype=object)
            if column.dtype == object
            else column
            for name, column in self.table_plan()
        }

    def dataframe(self) -> Any:
        """A pandas DataFrame of ``table()``; pandas is optional, so ask for it only here."""
        try:
            import pandas as pd
        except ImportError:
            raise FdmsError("pandas is not installed; use the numpy columns instead") from None
        frame = pd.DataFrame(self.table())
        frame.index = pd.to_datetime(self.log_time, unit="ns", utc=True)
        return frame


@dataclass
class Recording:
    path: Path
    recovered: bool
    problem: str | None
    library: str
    channels: dict[str, ChannelData]
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]  # the last attachment of each name wins

    def __getitem__(self, topic: str) -> ChannelData:
        try:
            return self.channels[topic]
        except KeyError:
            raise FdmsError(
                f"{self.path} has no channel {topic!r}; channels: {', '.join(self.channels)}"
            ) from None

    @property
    def topics(self) -> list[str]:
        return list(self.channels)

    @property
    def events(self) -> list[dict[str, Any]]:
        channel = self.channels.get(EVENTS)
        return [] if channel is None else list(channel.messages)

    @property
    def start_ns(self) -> int | None:
        starts = [int(c.log_time.min()) for c in self.channels.values() if len(c)]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> int | None:
        ends = [int(c.log_time.max()) for c in self.channels.values() if len(c)]
        return max(ends) if ends else None

    @property
    def duration_s(self) -> float:
        start, end = self.start_ns, self.end_ns
        return 0.0 if start is None or end is None else (end - start) / 1e9

    def dataframe(self, topic: str) -> Any:
        return self[topic].dataframe()


def load_recording(path: str | os.PathLike[str]) -> Recording:
    """Read a recording; a truncated one is read up to its last complete chunk."""
    raw = read_mcap(path)
    return decode_recording(raw)


def decode_recording(raw: RawRecording) -> Recording:
    by_topic: dict[str, list[Any]] = {c.topic: [] for c in raw.channels.values()}
    for channel in raw.channels.values():
        if channel.message_encoding != MESSAGE_ENCODING:
            raise CorruptRecordingError(
                f"{raw.path}: channel {channel.topic} is {channel.message_encoding!r}, "
                "not JSON; not an fdms recording"
            )
    for message in raw.messages:
        by_topic[message.topic].append(message)
    channels: dict[str, ChannelData] = {}
    for channel in raw.channels.values():
        schema = raw.schemas.get(channel.schema_id)
        messages = by_topic[channel.topic]
        payloads = _payloads(raw, channel.topic, messages)
        if not all(isinstance(p, dict) for p in payloads):
            raise CorruptRecordingError(
                f"{raw.path}: channel {channel.topic} holds JSON that is not an object"
            )
        channels[channel.topic] = ChannelData(
            topic=channel.topic,
            schema_name=schema.name if schema else "",
            log_time=np.array([m.log_time for m in messages], dtype=np.int64),
            publish_time=np.array([m.publish_time for m in messages], dtype=np.int64),
            messages=payloads,
            sequence=np.array([m.sequence for m in messages], dtype=np.int64),
        )
    return Recording(
        path=raw.path,
        recovered=raw.recovered,
        problem=raw.problem,
        library=raw.library,
        channels=channels,
        metadata=raw.metadata,
        attachments={a.name: bytes(a.data) for a in raw.attachments},
    )


def recording_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The ``fdms info --format json`` document, without decoding or keeping any payload
    (one incremental pass: flat in memory however long the recording).

    Every channel of the file is listed (in the order the file declares them), also
    one without messages: ``messages`` 0 and null ``first_log_time``/``last_log_time``.
    """
    return raw_info(scan_mcap(path), path)


def raw_info(raw: RawRecording, path: str | os.PathLike[str]) -> dict[str, Any]:
    """``recording_info`` of an already read (or scanned) file."""
    channels: dict[str, dict[str, Any]] = {}
    for channel_id, channel in raw.channels.items():
        n, first, last = raw.counts.get(channel_id, (0, -1, -1))
        channels[channel.topic] = {
            "messages": n,
            "first_log_time": first if n else None,
            "last_log_time": last if n else None,
        }
    return {"path": str(path), "recovered": raw.recovered, "channels": channels}

"""Exporting an untrusted recording: whatever its payloads or topic names hold, the
export is exact or one line (exit 2), and its memory grows with the file."""

from __future__ import annotations

import csv
import json
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer

from app.cli import main
from app.mcapfile.errors import CorruptRecordingError
from app.mcapfile.reader import load_recording

T0 = 1_800_000_000 * 10**9  # a log time in ns since the Unix epoch


def _write(path: Path, messages: list[tuple[str, dict[str, Any]]]) -> Path:
    """A JSON MCAP file of ``messages`` on any topics (fdms's writer has its own only)."""
    with open(path, "wb") as handle:
        writer = Writer(handle, compression=CompressionType.ZSTD)
        writer.start(profile="", library="test")
        schema = writer.register_schema("x", "jsonschema", b"{}")
        channels: dict[str, int] = {}
        for i, (topic, payload) in enumerate(messages):
            if topic not in channels:
                channels[topic] = writer.register_channel(topic, "json", schema)
            writer.add_message(channels[topic], T0 + i, json.dumps(payload).encode(), T0 + i)
        writer.finish()
    return path


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fdms export: error: "), err
    return err


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


# -- JSON numbers past numpy's range: kept exactly, as text -------------------------------

HUGE = {
    "past int64": ([10**30, 1], [1e30, 1.0]),
    "past float": ([10**400, 1.5], [str(10**400), "1.5"]),
    "in a vector": ([[10**400, 1], [1, 2]], [json.dumps([10**400, 1]), "[1, 2]"]),
}


@pytest.mark.parametrize(("values", "exported"), HUGE.values(), ids=HUGE.keys())
def test_integers_past_numpys_range_export(
    tmp_path: Path, values: list[Any], exported: list[Any]
) -> None:
    path = _write(tmp_path / "huge.mcap", [("/x", {"k": v}) for v in values])
    assert main(["export", str(path), "--to", "npz", "-o", str(tmp_path / "x.npz")]) == 0
    with np.load(tmp_path / "x.npz", allow_pickle=False) as npz:
        assert npz["x.k"].tolist() == exported
    assert main(["export", str(path), "--to", "csv", "-o", str(tmp_path / "x.csv")]) == 0
    cells = [row["k"] for row in _csv_rows(tmp_path / "x.csv")]
    assert cells == [v if isinstance(v, str) else repr(v) for v in exported]


# -- memory grows with the file, not with fields x messages -------------------------------


def test_a_channel_whose_every_message_has_its_own_field_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """3,000 messages each with a field of its own: a 3,000 x 3,000 table (72 MB, and
    20,000 of them in 460 KB were 3.2 GB) is refused before it is built."""
    path = _write(tmp_path / "keys.mcap", [("/x", {f"k{i}": 1}) for i in range(3000)])
    channel = load_recording(path)["/x"]
    tracemalloc.start()
    try:
        with pytest.raises(CorruptRecordingError, match="3000 fields over 3000 messages"):
            _ = channel.columns
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # what the messages take (a file inflates 64x at most), not the table (72 MB)
    assert peak < 64 * path.stat().st_size
    for fmt, out in (("npz", "x.npz"), ("csv", "csv")):
        assert main(["export", str(path), "--to", fmt, "-o", str(tmp_path / out)]) == 2
        assert "at most 8 cells per value" in _one_line_error(capsys)
        assert not (tmp_path / out).exists()


def test_tables_of_fields_that_come_and_go_still_export(tmp_path: Path) -> None:
    """Within the bound: messages of two kinds (half their cells empty), and a wide
    table whose every message has all 1,000 fields."""
    kinds = [
        ("/x", {"a": i, "b": 1.5}) if i % 2 else ("/x", {"c": "s", "d": i}) for i in range(2000)
    ]
    wide = [("/y", {f"f{k}": i for k in range(1000)}) for i in range(1100)]
    path = _write(tmp_path / "ok.mcap", kinds + wide)
    assert main(["export", str(path), "--to", "npz", "-o", str(tmp_path / "x.npz")]) == 0
    with np.load(tmp_path / "x.npz", allow_pickle=False) as npz:
        assert np.isnan(npz["x.b"][0::2]).all() and (npz["x.b"][1::2] == 1.5).all()
        assert npz["y.f999"].tolist() == list(range(1100))


def test_one_long_text_among_short_ones_is_npz_one_line_and_csv_exact(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """NumPy gives every string the longest one's room: one 10,000-character text among
    2,000 short ones is 80 MB of padding (2 MB among 20,000 was 149 GiB)."""
    texts = ["a" * 10_000] + ["b"] * 1999
    path = _write(tmp_path / "text.mcap", [("/x", {"s": s}) for s in texts])
    assert main(["export", str(path), "--to", "npz", "-o", str(tmp_path / "x.npz")]) == 2
    err = _one_line_error(capsys)
    assert "channel /x field s: 2000 texts up to 10000 characters" in err and "CSV" in err
    assert not (tmp_path / "x.npz").exists()
    assert main(["export", str(path), "--to", "csv", "-o", str(tmp_path / "x.csv")]) == 0
    assert [row["s"] for row in _csv_rows(tmp_path / "x.csv")] == texts


# -- topic and field names: distinct files and arrays, or one line ------------------------

TOPICS = ["/a/b", "/a.b", "/A/B", "/n\x00ul", "/" + "é" * 300, "/", ""]
# documented in app/recording/export.py: topic_key, then -2, -3 ... for a name taken
KEYS = ["a.b", "a.b-2", "A.B-3", "n_ul", "é" * 100, "root", "root-2"]


def test_topics_with_the_same_export_name_get_distinct_ones(tmp_path: Path) -> None:
    path = _write(tmp_path / "names.mcap", [(t, {"v": i}) for i, t in enumerate(TOPICS)])
    assert main(["export", str(path), "--to", "csv", "-o", str(tmp_path / "csv")]) == 0
    assert sorted(p.name for p in (tmp_path / "csv").iterdir()) == sorted(f"{k}.csv" for k in KEYS)
    for i, key in enumerate(KEYS):
        assert [row["v"] for row in _csv_rows(tmp_path / "csv" / f"{key}.csv")] == [str(i)]
    assert main(["export", str(path), "--to", "npz", "-o", str(tmp_path / "x.npz")]) == 0
    with np.load(tmp_path / "x.npz", allow_pickle=False) as npz:
        assert [npz[f"{key}.v"].tolist() for key in KEYS] == [[i] for i in range(len(KEYS))]


def test_names_that_meet_through_a_field_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cross = _write(tmp_path / "cross.mcap", [("/a", {"b": {"c": 1}}), ("/a/b", {"c": 2})])
    assert main(["export", str(cross), "--to", "npz", "-o", str(tmp_path / "x.npz")]) == 2
    assert _one_line_error(capsys).endswith(
        "channel /a/b field c makes NPZ array a.b.c as channel /a does; "
        "export them apart with --topic\n"
    )
    assert main(["export", str(cross), "--to", "csv", "-o", str(tmp_path / "csv")]) == 0
    own = _write(tmp_path / "own.mcap", [("/x", {"log_time_ns": 1, "v\x00w": 2})])
    for fmt, out, error in (
        ("npz", "own.npz", "makes NPZ array x.log_time_ns twice\n"),
        ("csv", "own", "two fields make the column log_time_ns"),
    ):
        assert main(["export", str(own), "--to", fmt, "-o", str(tmp_path / out)]) == 2
        assert error in _one_line_error(capsys)
        assert not (tmp_path / out).exists()
    ok = _write(tmp_path / "ok.mcap", [("/x", {"v\x00w": 2, "v\nw": 3})])
    assert main(["export", str(ok), "--to", "npz", "-o", str(tmp_path / "ok.npz")]) == 2
    assert "field 'v\\nw' makes NPZ array x.v_w twice" in _one_line_error(capsys)

"""Exporting an untrusted recording: whatever its payloads or topic names hold, the
export is exact or one line (exit 2), and its memory grows with the file."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer

from app.cli import main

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

"""JSON nested too deep in a recording: refused with one line before it is parsed (exit
2 from the CLI), not a RecursionError in json.loads, an export's json.dumps or a walk."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fdms_cli import run_fdms
from mcap.writer import CompressionType, Writer

from app.mcapfile.errors import CorruptRecordingError
from app.mcapfile.reader import MAX_JSON_DEPTH, json_depth_bound, load_recording
from app.mcapfile.schemas import GLOVE_RAW

SAMPLE = Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap"
GOOD = b'{"t": 0.0, "name": ["a"], "position": [0.5]}'
# json.loads raises RecursionError; passes json.loads, fails json.dumps; just over the limit
NESTED = {
    "100000-lists": b"[" * 100_000 + b"]" * 100_000,
    "985-lists-in-an-object": b'{"a":' + b"[" * 985 + b"]" * 985 + b"}",
    "33-objects": b'{"a":' * 33 + b"1" + b"}" * 33,
}


def _recording(path: Path, payloads: list[bytes]) -> Path:
    with open(path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="", library="nesting")
        schema = writer.register_schema("x", "jsonschema", b"{}")
        channel = writer.register_channel(GLOVE_RAW, "json", schema)
        for i, payload in enumerate(payloads):
            writer.add_message(channel, log_time=i, publish_time=i, data=payload, sequence=i)
        writer.finish()
    return path


def test_the_depth_bound_counts_brackets_outside_strings_only() -> None:
    deep = b'{"a":' * 40 + b"1" + b"}" * 40
    assert json_depth_bound(deep) == 40
    in_strings = json.dumps(["[" * 100, {'k\\"[[': "{{{" * 50}]).encode()
    assert json_depth_bound(in_strings) == 2
    for message in load_recording(SAMPLE).channels.values():  # fdms's own: far below
        assert all(json_depth_bound(json.dumps(m).encode()) <= 8 for m in message.messages)


@pytest.mark.parametrize("payload", NESTED.values(), ids=NESTED.keys())
def test_a_message_nested_too_deep_is_refused_in_one_line(tmp_path: Path, payload: bytes) -> None:
    path = _recording(tmp_path / "nested.mcap", [GOOD, payload])
    with pytest.raises(CorruptRecordingError) as caught:
        load_recording(path)
    assert f"{GLOVE_RAW} message 1 nests" in str(caught.value)
    assert f"over the {MAX_JSON_DEPTH} levels" in str(caught.value)
    shallow = _recording(tmp_path / "ok.mcap", [GOOD, b'{"a":' * 31 + b"1" + b"}" * 31])
    assert len(load_recording(shallow)[GLOVE_RAW]) == 2


@pytest.mark.parametrize("payload", NESTED.values(), ids=NESTED.keys())
def test_export_and_replay_of_nested_json_exit_2_with_one_line(
    tmp_path: Path, payload: bytes
) -> None:
    path = _recording(tmp_path / "nested.mcap", [GOOD, payload])
    for args in (
        ("export", str(path), "--to", "csv", "-o", str(tmp_path / "out")),
        ("export", str(path), "--to", "npz", "-o", str(tmp_path / "out.npz")),
        ("project", "--source", f"recording:{path}", "--seconds", "0.2"),
    ):
        result = run_fdms(*args, timeout=120)
        assert result.returncode == 2, (args, result.stderr)
        assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
        assert "nests" in result.stderr, result.stderr
    assert not (tmp_path / "out").exists() and not (tmp_path / "out.npz").exists()

"""``fdms export`` keeps every channel: /tf's transforms and /scene's entities (and any
other nested value) come back from the CSV and the NPZ exactly as mcap's own reader reads
them from the recording, one row or array entry per message."""

from __future__ import annotations

import csv
import errno
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from app.cli import main
from app.mcapfile.errors import RecordingError
from app.mcapfile.reader import load_recording
from app.mcapfile.schemas import FRAME_TRANSFORMS, GLOVE_RAW, HAND_TARGET, SCENE
from app.mcapfile.writer import RecordingWriter
from app.recording.export import topic_key

# The nested fields of the Foxglove channels, each one JSON value per message.
NESTED = {FRAME_TRANSFORMS: ("transforms",), SCENE: ("entities", "deletions")}


def _by_mcap(path: Path) -> dict[str, list[tuple[int, dict[str, Any]]]]:
    """Every message as mcap's reader reads it: topic -> [(log time, payload)]."""
    messages: dict[str, list[tuple[int, dict[str, Any]]]] = {}
    with open(path, "rb") as handle:
        for _, channel, message in make_reader(handle).iter_messages(log_time_order=False):
            payload = json.loads(message.data)
            messages.setdefault(channel.topic, []).append((message.log_time, payload))
    return messages


def _covers(exported: list[str], payload: dict[str, Any], prefix: str = "") -> list[str]:
    """The payload's fields that no exported name holds (a field, or a vector/object
    split into ``field.part`` names); label lists may be in the vector's names."""
    missing = []
    for key in payload:
        name = f"{prefix}{key}"
        if name in exported or any(e.startswith(f"{name}.") for e in exported):
            continue
        if "name" in key and any(
            e.startswith(f"{prefix}{key.replace('name', 'position')}.") for e in exported
        ):
            continue  # joint names: the headers of the position columns
        missing.append(name)
    return missing


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("export") / "scene.mcap"
    argv = ["record", "--source", "synthetic:switch", "--seconds", "0.6", "--scene", "switch"]
    assert main([*argv, "-o", str(path)]) == 0
    return path


def test_csv_keeps_every_channel_and_tf_and_scene_exactly(session: Path, tmp_path: Path) -> None:
    expected = _by_mcap(session)
    assert len(expected[FRAME_TRANSFORMS]) >= 5 and len(expected[SCENE]) == 1
    assert main(["export", str(session), "--to", "csv", "-o", str(tmp_path / "csv")]) == 0
    for topic, messages in expected.items():
        with open(tmp_path / "csv" / f"{topic_key(topic)}.csv", newline="") as handle:
            rows = list(csv.DictReader(handle))
        assert [int(r["log_time_ns"]) for r in rows] == [t for t, _ in messages], topic
        for row, (_, payload) in zip(rows, messages, strict=True):
            assert _covers(list(row), payload) == [], topic
        for field in NESTED.get(topic, ()):
            assert [json.loads(r[field]) for r in rows] == [p[field] for _, p in messages]
    # the transforms are the numbers, not only the times (bit-identical floats)
    with open(tmp_path / "csv" / "tf.csv", newline="") as handle:
        first = json.loads(next(csv.DictReader(handle))["transforms"])
    assert {"child_frame_id", "parent_frame_id", "rotation", "translation"} <= set(first[0])


def test_npz_keeps_every_channel_and_tf_and_scene_exactly(session: Path, tmp_path: Path) -> None:
    expected = _by_mcap(session)
    out = tmp_path / "r.npz"
    assert main(["export", str(session), "--to", "npz", "-o", str(out)]) == 0
    with np.load(out, allow_pickle=False) as npz:
        for topic, messages in expected.items():
            key = topic_key(topic)
            assert npz[f"{key}.log_time_ns"].tolist() == [t for t, _ in messages], topic
            names = [k.removeprefix(f"{key}.") for k in npz.files if k.startswith(f"{key}.")]
            for _, payload in messages:
                assert _covers(names, payload) == [], topic
            for name in names:  # one entry per message, whatever the field
                assert len(npz[f"{key}.{name}"]) == len(messages) or name.endswith(".labels")
        for topic, fields in NESTED.items():
            for field in fields:
                column = npz[f"{topic_key(topic)}.{field}"]
                assert column.dtype.kind == "U"  # text, no pickles
                assert [json.loads(v) for v in column] == [p[field] for _, p in expected[topic]]


def test_ragged_vectors_and_changing_labels_are_kept_as_json(tmp_path: Path) -> None:
    """A vector whose length or names change between messages has no one set of column
    headers: it is exported as JSON text, not dropped."""
    path = tmp_path / "ragged.mcap"
    payloads = [
        {"t": 0.0, "name": ["a", "b"], "position": [1.5, 2.5]},
        {"t": 0.01, "name": ["a", "b", "c"], "position": [0.1, 0.2, 0.3]},
    ]
    with RecordingWriter(path) as writer:
        for i, payload in enumerate(payloads):
            writer.write(GLOVE_RAW, payload, 10**18 + i)
    out = tmp_path / "glove.csv"
    assert main(["export", str(path), "--to", "csv", "-o", str(out)]) == 0
    with open(out, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [json.loads(r["position"]) for r in rows] == [p["position"] for p in payloads]
    assert [json.loads(r["name"]) for r in rows] == [p["name"] for p in payloads]
    assert main(["export", str(path), "--to", "npz", "-o", str(tmp_path / "g.npz")]) == 0
    with np.load(tmp_path / "g.npz", allow_pickle=False) as npz:
        assert [json.loads(v) for v in npz["glove.raw.position"]] == [
            p["position"] for p in payloads
        ]
        assert "glove.raw.name.labels" not in npz.files


def test_export_replaces_no_existing_file_without_overwrite(tmp_path: Path) -> None:
    """As ``fdms record``: an existing .npz, .csv or a topic's CSV in the output
    directory is refused in one line (exit 2, nothing written), replaced with
    --overwrite."""
    from fdms_cli import run_fdms

    sample = Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap"
    npz, one, folder = tmp_path / "out.npz", tmp_path / "target.csv", tmp_path / "csv"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine")  # not a file the export writes
    (folder / "hand.target.csv").write_text("mine")
    for path in (npz, one):
        path.write_text("mine")
    cases = [
        (["--to", "npz", "-o", str(npz)], npz, npz),
        (["--to", "csv", "--topic", "/hand/target", "-o", str(one)], one, one),
        (["--to", "csv", "-o", str(folder)], folder / "hand.target.csv", folder / "glove.raw.csv"),
    ]
    for args, existing, written in cases:
        refused = run_fdms("export", str(sample), *args, timeout=120)
        assert refused.returncode == 2, refused.stderr
        assert refused.stderr == (
            f"fdms export: error: output {existing} already exists; pass --overwrite to "
            "replace it\n"
        ), refused.stderr
        assert existing.read_text() == "mine"
        assert written == existing or not written.exists()  # nothing else written either
        replaced = run_fdms("export", str(sample), *args, "--overwrite", timeout=120)
        assert replaced.returncode == 0, replaced.stderr
        assert existing.read_bytes() != b"mine" and written.exists()
    assert (folder / "notes.txt").read_text() == "mine"


def _two_topics(path: Path) -> Path:
    with RecordingWriter(path) as writer:
        for i in range(3):
            payload = {"t": i / 100, "name": ["a", "b"], "position": [1.5, 2.5]}
            writer.write(GLOVE_RAW, payload, 10**18 + i)
            writer.write(HAND_TARGET, payload, 10**18 + i)
    return path


def _listing(folder: Path) -> dict[str, bytes | None]:
    return {p.name: None if p.is_dir() else p.read_bytes() for p in folder.iterdir()}


def test_a_directory_in_the_way_of_one_csv_writes_none(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--overwrite and a directory where a later topic's CSV goes: one line (exit 2)
    before any CSV is written; the one there already is as it was."""
    recording = _two_topics(tmp_path / "two.mcap")
    folder = tmp_path / "out"
    (folder / "hand.target.csv").mkdir(parents=True)
    (folder / "glove.raw.csv").write_text("mine")
    before = _listing(folder)
    argv = ["export", str(recording), "--to", "csv", "-o", str(folder), "--overwrite"]
    assert main(argv) == 2
    assert _listing(folder) == before
    err = capsys.readouterr().err
    assert err == f"fdms export: error: cannot write {folder}/hand.target.csv: it is a directory\n"


@pytest.mark.parametrize("fmt", ["csv", "npz"])
def test_a_failed_export_replaces_and_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fmt: str
) -> None:
    """A write failing part way (a full disk), after the first CSV was written: the
    files that were there are as they were (before, npz truncated its file and csv had
    replaced the first topic's CSV), no temporary is left, nor a directory the export
    made; the line names the user's file (exit 1)."""
    import app.recording.export as export

    recording = load_recording(_two_topics(tmp_path / "two.mcap"))
    writes: list[object] = []
    real_csv = export.write_channel_csv

    def fill_the_disk(*args: Any, **arrays: Any) -> None:
        writes.append(args[0])
        if fmt == "npz":
            args[0].write(b"PK half an archive")
        elif len(writes) == 2:
            args[1].write_text("log_time_ns,half a table")
        else:
            return real_csv(*args)
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(export, "write_channel_csv", fill_the_disk)
    monkeypatch.setattr(export.np, "savez_compressed", fill_the_disk)
    folder = tmp_path / "mine"
    folder.mkdir()
    names = ["r.npz"] if fmt == "npz" else ["glove.raw.csv", "hand.target.csv"]
    for name in names:
        (folder / name).write_text("mine")
    before = _listing(folder)
    outs = [folder / "r.npz"] if fmt == "npz" else [folder, folder / "new" / "deeper"]
    for out in outs:
        writes.clear()
        failing = out if fmt == "npz" else out / "hand.target.csv"
        with pytest.raises(RecordingError, match=f"^cannot write {failing}: No space left"):
            export.export_recording(recording, out, fmt, overwrite=True)
        assert len(writes) == (1 if fmt == "npz" else 2)
        assert _listing(folder) == before  # "new" removed, no temporary

"""Replaying an untrusted recording: malformed samples, log times that go back, YAML
attachments that are not YAML. Each ends in a replay or one line, never a traceback."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from app.cli import main
from app.mcapfile.errors import CorruptRecordingError
from app.mcapfile.metadata import (
    DATABASE_NPZ_ATTACHMENT,
    DATABASE_YAML_ATTACHMENT,
    recorded_database,
)
from app.mcapfile.reader import load_recording
from app.mcapfile.schemas import EVENTS, GLOVE_RAW, HAND_TARGET
from app.mcapfile.writer import RecordingWriter
from app.recording.reprojection import reproject
from app.streams.sources.recording import ReplaySource
from synergies.database import SynergyDatabase
from synergies.glove import GLOVE_22
from synergies.hand import HAND

T0 = 1_800_000_000 * 10**9  # a log time in ns since the Unix epoch
PERIOD_NS = 10**7  # 100 Hz


def _sample(i: int) -> dict[str, Any]:
    return {"t": i / 100, "kind": "raw", "name": list(GLOVE_22), "position": [0.3] * 22}


def _write(
    path: Path,
    payloads: list[dict[str, Any]],
    log_times: list[int] | None = None,
    attachments: dict[str, bytes] | None = None,
) -> Path:
    log_times = log_times or [T0 + i * PERIOD_NS for i in range(len(payloads))]
    with RecordingWriter(path) as writer:
        for name, data in (attachments or {}).items():
            writer.add_attachment(name, "application/yaml", data, T0)
        for payload, log_time in zip(payloads, log_times, strict=True):
            writer.write(GLOVE_RAW, payload, log_time)
    return path


def _replay_to_the_end(path: Path) -> ReplaySource:
    """The source after it played the whole file (``finished``), stopped."""
    source = ReplaySource(path, speed=4.0).start()
    try:
        while not source.finished:
            source.read(timeout=0.1)
    finally:
        source.close()
    return source


def _one_line_error(capsys: pytest.CaptureFixture[str], command: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"fdms {command}: error: "), err
    return err


# -- malformed samples: dropped and counted, as a live source's ---------------------------

MALFORMED = [
    {"t": "x", "kind": "raw", "name": ["a"], "position": [1]},
    {"t": 0.0, "kind": "raw", "name": 5, "position": [1]},
    {"t": 0.0, "kind": "raw", "name": list(GLOVE_22)},
    {"t": 0.0, "kind": "raw", "name": ["a"], "position": ["q"]},
    {"t": 0.0, "kind": "raw", "name": ["a"], "position": 5},
    {"t": [1], "kind": "raw", "name": ["a"], "position": [1]},
    {"t": 0.0, "kind": 7, "name": list(GLOVE_22), "position": [0.3] * 22},
    {"t": 0.0, "kind": "raw", "name": list(GLOVE_22), "position": [10**400] + [0.3] * 21},
    {"t": 0.0, "kind": "raw", "name": list(GLOVE_22), "position": [0.3] * 22, "status": "x"},
]


@pytest.mark.parametrize("where", [0, 10])
@pytest.mark.parametrize("bad", MALFORMED)
def test_a_malformed_sample_is_dropped_as_garbage_where_it_falls(
    tmp_path: Path, bad: dict[str, Any], where: int
) -> None:
    payloads = [_sample(i) for i in range(30)]
    payloads[where] = bad
    source = _replay_to_the_end(_write(tmp_path / "bad.mcap", payloads))
    stats = source.stats()
    assert stats.received == 30 and stats.accepted == 29
    assert stats.dropped == {"garbage": 1}
    frame = source.recorded_frame(where)
    assert frame is not None and np.isnan(frame.t)


def test_a_recorded_target_past_a_floats_range_is_left_out(tmp_path: Path) -> None:
    """The ghost hand's recorded target: a JSON integer too large for a float is
    malformed like a string (before: OverflowError on every view iteration)."""
    path = tmp_path / "huge.mcap"
    with RecordingWriter(path) as writer:
        writer.write(GLOVE_RAW, _sample(0), T0)
        target = {"t": 0.0, "name": list(HAND.joints), "position": [10**400] + [0.1] * 9}
        writer.write(HAND_TARGET, target, T0)
    source = ReplaySource(path, playing=False)
    source.close()
    frame = source.recorded_frame(0, joints=10)
    assert frame is not None and frame.target is None
    assert frame.problem is not None and source.bad_frames == 1


def test_project_and_record_replay_a_file_with_a_malformed_sample(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    payloads = [_sample(i) for i in range(30)]
    payloads[0] = MALFORMED[1]
    path = _write(tmp_path / "bad.mcap", payloads)
    assert main(["project", "--source", f"recording:{path}"]) == 0
    assert '"dropped": {"garbage": 1}' in capsys.readouterr().out
    out = tmp_path / "again.mcap"
    assert main(["record", "--source", f"recording:{path}", "-o", str(out)]) == 0
    assert len(load_recording(out)[GLOVE_RAW]) == 29


def test_a_file_without_any_sample_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path / "none.mcap", MALFORMED[:3])
    with pytest.raises(
        CorruptRecordingError, match=f"none of the 3 messages of channel {GLOVE_RAW}"
    ):
        ReplaySource(path)
    for command in (["project"], ["record", "-o", str(tmp_path / "out.mcap")]):
        assert main([*command, "--source", f"recording:{path}"]) == 2
        assert "is a sample" in _one_line_error(capsys, command[0])


def test_reproject_leaves_a_malformed_sample_out(tmp_path: Path) -> None:
    payloads = [_sample(i) for i in range(30)]
    payloads[3] = MALFORMED[0]
    recording = load_recording(_write(tmp_path / "bad.mcap", payloads))
    database = SynergyDatabase.build_default()
    result = reproject(recording, database=database, synergy="grasp", pcs=2)
    assert not result.accepted[3] and result.accepted.sum() == 29
    assert np.isnan(result.t[3]) and np.isnan(result.targets[3]).all()


# -- log times that go back: replayed in order ----------------------------------------------


def _stepped_back(n: int = 50, at: int = 20) -> list[int]:
    """Log times of a session whose wall clock stepped back an hour before sample ``at``."""
    return [T0 + i * PERIOD_NS - (3600 * 10**9 if i >= at else 0) for i in range(n)]


def test_a_clock_that_stepped_back_replays_everything_in_order(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log_times = _stepped_back()
    path = tmp_path / "back.mcap"
    with RecordingWriter(path) as writer:
        for i, log_time in enumerate(log_times):
            writer.write(GLOVE_RAW, {**_sample(i), "order": 2 * i}, log_time)
            target = {"t": i / 100, "name": list(HAND.joints), "position": [i / 100] * 10}
            writer.write(HAND_TARGET, {**target, "order": 2 * i + 1}, log_time)
        # logged with sample 30, after the step: its marker goes with that sample
        writer.write(EVENTS, {"t": 0.3, "type": "note", "order": 61}, log_times[30])
    source = ReplaySource(path, playing=False)
    try:
        # 49 periods: the step back counts as one
        assert source.duration == pytest.approx(0.49)
        assert source.timeline_events()[0][0] == pytest.approx(0.30)
        for i in (5, 25, 49):
            frame = source.recorded_frame(i, joints=10)
            assert frame is not None and frame.target is not None
            assert frame.target[0] == pytest.approx(i / 100)
    finally:
        source.close()
    assert _replay_to_the_end(path).stats().accepted == 50
    assert main(["project", "--source", f"recording:{path}"]) == 0  # ends by itself
    assert '"accepted": 50' in capsys.readouterr().out


# -- YAML attachments that are not YAML: one line naming the attachment --------------------

NOT_YAML = {
    "syntax": b"a: [1, 2\n",
    "nesting": b"[" * 100_000,
    "date": b"when: 2020-02-30\n",
}


@pytest.mark.parametrize("attachment", ["calibration.yaml", "retarget-22.yaml", "keypoints.yaml"])
@pytest.mark.parametrize("text", NOT_YAML.values(), ids=NOT_YAML.keys())
def test_an_attachment_that_is_not_yaml_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], attachment: str, text: bytes
) -> None:
    payloads = [_sample(i) for i in range(10)]
    path = _write(tmp_path / "att.mcap", payloads, attachments={attachment: text})
    with pytest.raises(CorruptRecordingError, match=f"attachment {attachment} is not valid YAML"):
        ReplaySource(path)
    assert main(["project", "--source", f"recording:{path}"]) == 2
    assert attachment in _one_line_error(capsys, "project")


@pytest.mark.parametrize("text", NOT_YAML.values(), ids=NOT_YAML.keys())
def test_a_recorded_database_that_is_not_yaml_is_one_line(text: bytes) -> None:
    attachments = {DATABASE_YAML_ATTACHMENT: text, DATABASE_NPZ_ATTACHMENT: b"PK"}
    with pytest.raises(CorruptRecordingError, match=DATABASE_YAML_ATTACHMENT):
        recorded_database(attachments, {})


def test_a_valid_attachment_still_loads(tmp_path: Path) -> None:
    document = {"layout": 22, "joints": {"thumb_rot": {"ThumbRotate": 1.0}}}
    payloads = [_sample(i) for i in range(10)]
    text = yaml.safe_dump(document).encode()
    path = _write(tmp_path / "ok.mcap", payloads, attachments={"retarget.yaml": text})
    source = ReplaySource(path, playing=False)
    source.close()
    assert source.retarget is not None

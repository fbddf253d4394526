"""Replaying an untrusted recording: YAML attachments that are not YAML are one line
naming the attachment, never a traceback."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from app.cli import main
from app.mcapfile.errors import CorruptRecordingError
from app.mcapfile.metadata import (
    DATABASE_NPZ_ATTACHMENT,
    DATABASE_YAML_ATTACHMENT,
    recorded_database,
)
from app.mcapfile.schemas import GLOVE_RAW
from app.mcapfile.writer import RecordingWriter
from app.streams.sources.recording import ReplaySource
from synergies.glove import GLOVE_22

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

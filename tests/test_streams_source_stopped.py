"""A source whose reader stops on an error ends `fdms project` and `fdms record`
with one line and exit 1; before, both held the last posture and said only "stream
lost" (project, exit 0) or recorded nothing more until --seconds ran out."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import app.commands.project as project_command
import app.commands.record as record_command
from app.cli import main
from app.streams.base import QueueSource, Sample
from app.streams.spec import SourceSpec
from synergies.hand import HAND, JOINTS


class BrokenReader(QueueSource):
    """Hands on a few samples, then its reader fails (a driver's bug, a device's reply
    nobody foresaw)."""

    def __init__(self, spec: SourceSpec | None = None) -> None:
        super().__init__("broken:0")

    def _run(self) -> None:
        posture = np.asarray(HAND.flat_posture()) + 0.1
        for i in range(3):
            self._emit(Sample(0.01 * i, posture, JOINTS, "hand", time.perf_counter()))
        raise RuntimeError("the driver fell over\n  in function 'read'\n")  # OpenCV's kind


@pytest.fixture()
def broken_source(monkeypatch: pytest.MonkeyPatch) -> None:
    """Both commands open the broken reader whatever --source says."""
    open_broken = lambda spec: BrokenReader().start()  # noqa: E731
    monkeypatch.setattr(project_command, "open_source", open_broken)
    monkeypatch.setattr(record_command, "open_source", open_broken)


def test_project_prints_what_came_then_one_line_and_exits_1(
    broken_source: None, capsys: pytest.CaptureFixture[str]
) -> None:
    # 600 s: without the fix the command would wait out the whole time.
    code = main(["project", "--source", "synthetic", "--seconds", "600"])
    out, err = capsys.readouterr()
    assert code == 1
    lines = out.splitlines()
    assert len(lines) == 4 and '"summary"' in lines[-1]  # three targets, then the summary
    assert err.strip().splitlines()[-1] == (
        "fdms project: error: broken:0: reader stopped: the driver fell over"
    )


def test_record_keeps_the_file_and_says_the_reader_stopped(
    broken_source: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_path = tmp_path / "session.mcap"
    code = main(["record", "--source", "synthetic", "--seconds", "600", "-o", str(out_path)])
    _, err = capsys.readouterr()
    assert code == 1 and out_path.stat().st_size > 0
    last = err.strip().splitlines()[-1]
    assert last.startswith("fdms record: error: broken:0: reader stopped: the driver fell over")
    assert last.endswith(f"{out_path} holds what came before")

"""Regressions from the recording QA pass: outputs are never clobbered, info and export
agree on channels, output names fit the format, help is plain. (Points 5 and 6, what is
inside the file -- events on one clock, attachments once -- are in
tests/test_recording_contents.py.)"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.commands.info import channel_rate
from app.mcapfile.errors import RecordingRefusedError
from app.mcapfile.reader import load_recording, recording_info
from app.mcapfile.schemas import ARM_POSE, EVENTS, GLOVE_RAW, SIM_JOINT_STATE, TOPICS
from app.mcapfile.writer import RecordingWriter
from app.recording.listing import describe_session
from app.recording.recorder import Recorder
from app.sim.model import SCENES
from app.streams.base import Sample
from synergies.glove import GLOVE_22

T0 = 1_800_000_000 * 10**9  # a log time in ns since the Unix epoch


def _glove_recording(path: Path, n: int = 60) -> Path:
    """A small recording of raw glove samples, replayable as ``recording:PATH``."""
    rng = np.random.default_rng(2)
    recorder = Recorder()
    recorder.start(path)
    for i in range(n):
        values = rng.random(len(GLOVE_22))
        recorder.record_sample(Sample(10.0 + i / 100, values, GLOVE_22, "raw", time.perf_counter()))
    assert recorder.stop().error is None
    return path


def _one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"fdms {command}: error: "), err
    return err


# -- 1. record never clobbers an existing file unasked, nor ever its own input ------------


def test_record_refuses_to_overwrite_its_replayed_input(tmp_path, capsys, monkeypatch):
    source = _glove_recording(tmp_path / "r.mcap")
    before = source.read_bytes()
    monkeypatch.chdir(tmp_path)
    link = tmp_path / "link.mcap"
    link.symlink_to(source)
    spellings = [str(source), "r.mcap", f"./sub/../{source.name}", str(link)]
    (tmp_path / "sub").mkdir()
    for output in spellings:
        for extra in ([], ["--overwrite"]):  # --overwrite does not make it acceptable
            argv = ["record", "--source", f"recording:{source}", "--seconds", "1"]
            assert main([*argv, "-o", output, *extra]) == 2, (output, extra)
            err = _one_line_error(capsys, "record")
            assert "is the recording being replayed" in err
            assert source.read_bytes() == before  # the session is intact
    # the replayed file given with options and a relative path is the same file too
    argv = ["record", "--source", "recording:r.mcap?speed=2", "--seconds", "1", "-o", str(source)]
    assert main([*argv, "--overwrite"]) == 2
    _one_line_error(capsys, "record")
    assert source.read_bytes() == before


def test_record_refuses_an_existing_output_unless_overwrite(tmp_path, capsys):
    existing = tmp_path / "old.mcap"
    existing.write_bytes(b"precious")
    argv = ["record", "--source", "synthetic:switch", "--seconds", "0.2", "-o", str(existing)]
    assert main(argv) == 2
    err = _one_line_error(capsys, "record")
    assert "already exists" in err and "--overwrite" in err
    assert existing.read_bytes() == b"precious"

    # a replayed recording into another, existing file: also refused without --overwrite
    source = _glove_recording(tmp_path / "in.mcap")
    argv = ["record", "--source", f"recording:{source}", "--seconds", "5", "-o", str(existing)]
    assert main(argv) == 2
    _one_line_error(capsys, "record")
    assert existing.read_bytes() == b"precious"

    assert main([*argv, "--overwrite"]) == 0
    rec = load_recording(existing)
    assert not rec.recovered and len(rec[GLOVE_RAW]) > 0


def test_recorder_and_writer_can_refuse_an_existing_file(tmp_path):
    existing = tmp_path / "x.mcap"
    existing.write_bytes(b"keep")
    recorder = Recorder()
    with pytest.raises(RecordingRefusedError, match="already exists"):
        recorder.start(existing, overwrite=False)
    assert not recorder.recording and existing.read_bytes() == b"keep"
    with pytest.raises(RecordingRefusedError, match="already exists"):
        RecordingWriter(existing, overwrite=False)
    assert existing.read_bytes() == b"keep"
    fresh = tmp_path / "new.mcap"
    with RecordingWriter(fresh, overwrite=False):
        pass
    assert recording_info(fresh)["recovered"] is False


# -- 2. info shows a rate only for streams -------------------------------------------------


def _mixed_recording(path: Path) -> Path:
    """100 Hz glove for 1 s, 3 events within 1 ms, 2 poses 1 ms apart, no sim state."""
    with RecordingWriter(path) as writer:
        for i in range(101):
            payload = {"t": i / 100, "name": ["a"], "position": [0.5]}
            writer.write(GLOVE_RAW, payload, T0 + i * 10_000_000)
        for i, kind in enumerate(("recording_started", "source_change", "synergy_switch")):
            writer.write(EVENTS, {"t": i * 1e-4, "type": kind}, T0 + i * 100_000)
        pose = {"timestamp": {"sec": 0, "nsec": 0}, "frame_id": "world", "pose": {}}
        writer.write(ARM_POSE, pose, T0)
        writer.write(ARM_POSE, pose, T0 + 1_000_000)
    return path


def test_info_text_shows_rates_only_where_they_mean_something(tmp_path, capsys):
    path = _mixed_recording(tmp_path / "mixed.mcap")
    assert main(["info", str(path)]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()[2:]}
    assert lines[GLOVE_RAW].endswith("100.0 Hz")
    for sparse in (EVENTS, ARM_POSE, SIM_JOINT_STATE):
        assert "Hz" not in lines[sparse], lines[sparse]
    assert " 3 messages" in lines[EVENTS] and " 0 messages" in lines[SIM_JOINT_STATE]

    info = recording_info(path)["channels"]
    assert channel_rate(GLOVE_RAW, info[GLOVE_RAW]) == pytest.approx(100.0)
    assert channel_rate(EVENTS, info[EVENTS]) is None
    assert channel_rate(ARM_POSE, info[ARM_POSE]) is None  # 2 messages over 1 ms
    assert channel_rate(SIM_JOINT_STATE, info[SIM_JOINT_STATE]) is None


# -- 3. info and export agree on channels; empty channels and recordings -------------------


def test_info_lists_every_channel_and_export_refuses_empty_ones(tmp_path, capsys):
    path = _mixed_recording(tmp_path / "mixed.mcap")
    assert main(["info", str(path), "--format", "json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert set(document) == {"path", "recovered", "channels"}
    assert list(document["channels"]) == list(TOPICS)
    empty = document["channels"][SIM_JOINT_STATE]
    assert empty == {"messages": 0, "first_log_time": None, "last_log_time": None}
    assert document["channels"][GLOVE_RAW]["first_log_time"] == T0
    assert document["channels"][ARM_POSE]["last_log_time"] == T0 + 1_000_000

    # what export lists as channels is what info lists
    assert main(["export", str(path), "--format", "csv", "--topic", "/nope", "-o", "x"]) == 2
    err = _one_line_error(capsys, "export")
    assert err.rstrip().endswith(", ".join(document["channels"]))

    for fmt, out in (("csv", tmp_path / "j.csv"), ("csv", tmp_path / "d"), ("npz", "j.npz")):
        target = tmp_path / out
        argv = ["export", str(path), "--format", fmt, "--topic", SIM_JOINT_STATE]
        assert main([*argv, "-o", str(target)]) == 2
        assert "channel /sim/joint_state has no messages" in _one_line_error(capsys, "export")
        assert not target.exists()

    # without --topic: the channels with messages, and none of the empty ones
    assert main(["export", str(path), "--format", "csv", "-o", str(tmp_path / "all")]) == 0
    written = sorted(p.name for p in (tmp_path / "all").iterdir())
    assert written == ["arm.pose.csv", "events.csv", "glove.raw.csv"]


def test_a_recording_without_messages(tmp_path, capsys):
    path = tmp_path / "nothing.mcap"
    with RecordingWriter(path):
        pass
    assert main(["info", str(path), "--format", "json"]) == 0
    channels = json.loads(capsys.readouterr().out)["channels"]
    assert list(channels) == list(TOPICS)
    assert all(
        c == {"messages": 0, "first_log_time": None, "last_log_time": None}
        for c in channels.values()
    )
    assert main(["info", str(path)]) == 0
    assert "no messages" in capsys.readouterr().out
    for fmt, out in (("csv", "out"), ("csv", "out.csv"), ("npz", "out.npz")):
        assert main(["export", str(path), "--format", fmt, "-o", str(tmp_path / out)]) == 2
        assert "has no messages" in _one_line_error(capsys, "export")
        assert not (tmp_path / out).exists()
    listing = describe_session(path)
    assert listing.problem is None and listing.messages == 0 and listing.start_ns is None


# -- 4. output names that say what they are ----------------------------------------------


def test_output_names_must_fit_the_format(tmp_path, capsys):
    out = tmp_path / "x.txt"
    assert main(["record", "--source", "synthetic:switch", "--seconds", "1", "-o", str(out)]) == 2
    assert ".mcap" in _one_line_error(capsys, "record")
    assert not out.exists()

    path = _mixed_recording(tmp_path / "mixed.mcap")
    for fmt, name in (("npz", "e9.txt"), ("npz", "e9"), ("csv", "e9.txt"), ("csv", "e9.npz")):
        target = tmp_path / name
        assert main(["export", str(path), "--format", fmt, "-o", str(target)]) == 2, name
        _one_line_error(capsys, "export")
        assert not target.exists(), name
    # a single CSV file holds one topic only
    assert main(["export", str(path), "--format", "csv", "-o", str(tmp_path / "a.csv")]) == 2
    _one_line_error(capsys, "export")
    # the recording itself is never an export target
    argv = ["export", str(path), "--format", "csv", "--topic", GLOVE_RAW, "-o", str(path)]
    assert main(argv) == 2
    _one_line_error(capsys, "export")
    assert load_recording(path)[GLOVE_RAW].messages

    # what is accepted: .npz, a .csv for one topic, a new plain directory, an existing one
    (tmp_path / "run.v2").mkdir()
    for fmt, name, topic in (
        ("npz", "E.NPZ", []),
        ("csv", "one.csv", ["--topic", GLOVE_RAW]),
        ("csv", "plain", []),
        ("csv", "run.v2", []),
    ):
        assert main(["export", str(path), "--format", fmt, "-o", str(tmp_path / name), *topic]) == 0
        assert (tmp_path / name).exists()
    capsys.readouterr()


# -- 7. help texts -----------------------------------------------------------------------


@pytest.mark.parametrize("command", ["record", "info", "export"])
def test_help_is_plain_text(command, capsys):
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert "``" not in out
    description = out.split("\n\n")[1]
    assert description[0].isupper(), description
    if command == "record":
        flat = " ".join(out.split())
        assert f"(one of: {', '.join(SCENES)})" in flat
        assert "--overwrite" in flat


def test_record_from_a_replay_ends_with_the_recording(tmp_path: Path) -> None:
    """No --seconds: the run ends when the replayed recording (no loop) is exhausted."""
    import subprocess
    import sys

    sample = Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap"
    out = tmp_path / "again.mcap"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "record",
            "--source",
            f"recording:{sample}",
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,  # a hang guard only (the replay lasts 3 s), never a speed limit
    )
    assert done.returncode == 0, done.stderr
    from app.mcapfile.reader import load_recording

    assert len(load_recording(out)["/glove/raw"].log_time) == len(
        load_recording(sample)["/glove/raw"].log_time
    )

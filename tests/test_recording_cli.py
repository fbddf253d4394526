"""``fdms record`` end to end: real synthetic glove, real pipeline, real simulation."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import jsonschema
import numpy as np

from app.cli import main
from app.mcapfile.errors import CorruptRecordingError
from app.mcapfile.reader import load_recording, recording_info
from app.mcapfile.scan import read_mcap
from app.mcapfile.schemas import ARM_POSE, GLOVE_RAW, HAND_TARGET, SCHEMAS, SIM_JOINT_STATE


def test_record_with_a_scene_writes_every_channel(tmp_path, capsys):
    path = tmp_path / "session.mcap"
    argv = ["record", "--source", "synthetic:switch", "--seconds", "0.6", "--scene", "bare"]
    assert main([*argv, "--synergy", "fdms:MMFFF", "--pcs", "2", "-o", str(path)]) == 0
    assert str(path) in capsys.readouterr().out
    rec = load_recording(path)
    assert not rec.recovered
    for topic in (GLOVE_RAW, HAND_TARGET, SIM_JOINT_STATE, ARM_POSE, "/synergy/coords"):
        assert len(rec[topic]) > 0, topic
    assert set(rec[HAND_TARGET]["synergy"]) == {"fdms:MMFFF"}
    pose = rec[ARM_POSE]
    quat = np.stack([pose[f"pose.orientation.{k}"] for k in "xyzw"], axis=1)
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-6)
    assert rec[SIM_JOINT_STATE]["hand_position"].shape[1] == 10
    session = rec.metadata["fdms.session"]
    assert session["scene"] == "bare" and session["source"] == "synthetic:switch"
    assert rec.metadata["fdms.synergy_database"]["file"] == "embedded default"
    assert {"calibration.yaml", "retarget-22.yaml"} <= set(rec.attachments)
    assert "calibration-22.yaml" not in rec.attachments  # the same bytes as calibration.yaml
    assert {e["type"] for e in rec.events} >= {"recording_started", "source_change"}
    for message in read_mcap(path).messages:  # every payload fits its channel's schema
        jsonschema.validate(json.loads(message.data), SCHEMAS[message.topic][1])


def test_record_default_path_and_bad_arguments(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["record", "--source", "synthetic:grasps", "--seconds", "0.2"]) == 0
    (made,) = (tmp_path / "recordings").glob("*.mcap")
    assert made.name.endswith("Z-synthetic-grasps.mcap") and made.name[:8].isdigit()
    capsys.readouterr()
    blocker = tmp_path / "file"
    blocker.write_text("")
    for argv in (
        ["record", "--source", "synthetic:nope", "--seconds", "1"],
        ["record", "--source", "synthetic", "--seconds", "-1"],
        ["record", "--source", "synthetic", "--seconds", "inf"],  # as `fdms project` says
        ["record", "--source", "synthetic", "--pcs", "0"],  # 0 PCs would record the mean
        ["record", "--source", "synthetic", "--seconds", "1", "-o", str(blocker / "x.mcap")],
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("fdms record: error:"), err


def _wait_for_samples(path, proc, n):
    """Wait until the running recorder has flushed n glove samples (the file is read
    while it is being written: that is the recovery path)."""
    while True:
        assert proc.poll() is None, proc.stderr.read()
        if path.exists():
            try:
                info = recording_info(path)
            except CorruptRecordingError:  # created, header not flushed yet
                info = {"channels": {}}
            if info["channels"].get(GLOVE_RAW, {}).get("messages", 0) >= n:
                return
        time.sleep(0.02)  # poll interval, not a deadline: spare the shared CPU


def _spawn_record(path):
    command = [sys.executable, "-m", "app.cli", "record", "--source", "synthetic:switch"]
    return subprocess.Popen(
        [*command, "-o", str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


def test_sigterm_finishes_the_file_and_sigkill_leaves_it_readable(tmp_path):
    finished = tmp_path / "term.mcap"
    proc = _spawn_record(finished)
    _wait_for_samples(finished, proc, 30)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert recording_info(finished)["recovered"] is False

    killed = tmp_path / "kill.mcap"
    proc = _spawn_record(killed)
    _wait_for_samples(killed, proc, 30)
    proc.kill()
    proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    rec = load_recording(killed)
    assert rec.recovered and len(rec[GLOVE_RAW]) >= 30
    assert len(rec[HAND_TARGET]) >= len(rec[GLOVE_RAW]) - 1  # whole steps survive together

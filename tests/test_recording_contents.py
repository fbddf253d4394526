"""Regressions from the recording QA pass, inside the file: every event on one clock
(seconds since the recording started; the switcher's own time travels as detail, so a
replay re-projects the same), each attachment once, and the shipped sample re-projects
on the embedded data. (Points 5 and 6; the outputs, info, export and help are in
tests/test_recording_qa.py.)"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.mcapfile.metadata import SessionInfo
from app.mcapfile.reader import load_recording
from app.mcapfile.scan import read_mcap
from app.mcapfile.schemas import EVENTS, GLOVE_RAW, HAND_TARGET, SCHEMAS
from app.recording.recorder import Recorder
from app.recording.reprojection import reproject, stream_time
from app.streams.pipeline import Pipeline
from app.streams.registry import open_source
from synergies.database import SynergyDatabase
from synergies.errors import FdmsError
from synergies.hand import HAND
from synergies.switching import SynergySwitcher


@pytest.fixture(scope="module")
def database() -> SynergyDatabase:
    return SynergyDatabase.build_default()


# -- 5. every event on one clock: seconds since the recording started ---------------------


def _record_with_switches(path: Path, database: SynergyDatabase) -> None:
    source = open_source("synthetic:switch?realtime=0&seed=4")
    switcher = SynergySwitcher(database, "fdms:MMMFF", 2, HAND.flat_posture(), t=0.0)
    pipeline = Pipeline.for_source(source, switcher)
    recorder = Recorder()
    recorder.start(path, SessionInfo(source="synthetic:switch", database=database))
    recorder.record_event("source_change", text="synthetic:switch", source="synthetic:switch")
    done, switched = 0, False
    try:
        while done < 300:
            done += len(recorder.process(pipeline, source, max_items=25))
            if done >= 150 and not switched:
                with pipeline.lock:
                    switcher.activate("fdms:MMFFF", 2, pipeline.hold_posture, pipeline.last.t)
                switched = True
        recorder.record_event("note", text="end")
    finally:
        source.close()
    assert recorder.stop().error is None


def test_every_event_t_is_seconds_since_the_recording_started(tmp_path, database):
    path = tmp_path / "clock.mcap"
    _record_with_switches(path, database)
    rec = load_recording(path)
    started = int(rec.metadata["fdms.session"]["started_at_ns"])
    events = rec[EVENTS]
    types = [e["type"] for e in events.messages]
    assert types[0] == "recording_started" and events.messages[0]["t"] == 0.0
    assert {"source_change", "synergy_switch", "unit_toggle", "note"} <= set(types)
    for log_ns, event in zip(events.log_time, events.messages, strict=True):
        assert event["t"] == (int(log_ns) - started) / 1e9, event  # the same clock, exactly
        assert 0.0 <= event["t"] <= rec.duration_s
    assert all(np.diff([e["t"] for e in events.messages]) >= 0)
    # the switcher's own time of a switch (the sample clock) travels as detail.stream_t
    raw_t = rec[GLOVE_RAW]["t"]
    toggles = [e for e in events.messages if e["type"] == "unit_toggle"]
    assert len(toggles) == 1 and toggles[0]["detail"]["synergy"] == "fdms:MMFFF"
    assert raw_t[0] <= toggles[0]["detail"]["stream_t"] <= raw_t[-1]
    # ... which is what a replay with the recorded synergy needs to blend the same way
    again = reproject(rec)
    recorded = rec[HAND_TARGET]["position"]
    np.testing.assert_allclose(again.targets[again.accepted], recorded, rtol=0, atol=1e-9)


def test_event_times_are_the_recorders_and_older_files_still_replay(database):
    recorder = Recorder()
    with pytest.raises(FdmsError, match="stream_t"):
        recorder.record_event("note", t=12.5)
    # before events had one clock, a switch kept its sample-clock time in t
    assert stream_time({"t": 3.25, "type": "synergy_switch", "detail": {}}) == 3.25
    assert stream_time({"t": 0.5, "type": "synergy_switch", "detail": {"stream_t": 9.0}}) == 9.0
    sample = Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap"
    rec = load_recording(sample)
    again = reproject(rec, database=database)
    np.testing.assert_allclose(
        again.targets[again.accepted], rec[HAND_TARGET]["position"], rtol=0, atol=1e-9
    )


def test_event_schema_documents_the_clock():
    description = SCHEMAS[EVENTS][1]["properties"]["t"]["description"]
    assert "seconds since the recording started" in description


# -- 6. the same attachment once ---------------------------------------------------------


def test_record_attaches_the_calibration_once(tmp_path, capsys):
    path = tmp_path / "att.mcap"
    assert (
        main(["record", "--source", "synthetic:switch", "--seconds", "0.3", "-o", str(path)]) == 0
    )
    capsys.readouterr()
    attachments = read_mcap(path).attachments
    names = [a.name for a in attachments]
    assert len(names) == len(set(names))
    contents = [bytes(a.data) for a in attachments]
    assert len(contents) == len(set(contents)), names  # no content twice
    assert "calibration.yaml" in names and "calibration-22.yaml" not in names
    # the replay still finds the calibration (through the layout-independent name)
    source = open_source(f"recording:{path}")
    try:
        assert source.calibration is not None
    finally:
        source.close()


def test_recorder_skips_only_attachments_a_reader_already_gets(tmp_path):
    recorder = Recorder()
    path = recorder.start(tmp_path / "a.mcap", SessionInfo(calibration_yaml="gain: 1\n"))
    recorder.record_attachment("calibration-22.yaml", "application/yaml", b"gain: 1\n")  # dup
    recorder.record_attachment("retarget-22.yaml", "application/yaml", b"map: A\n")
    recorder.record_attachment("retarget-22.yaml", "application/yaml", b"map: A\n")  # dup
    recorder.record_attachment("retarget-18.yaml", "application/yaml", b"map: A\n")  # other layout
    recorder.record_attachment("calibration-22.yaml", "application/yaml", b"gain: 2\n")  # new
    recorder.record_attachment("calibration-22.yaml", "application/yaml", b"gain: 1\n")  # back
    recorder.stop()
    written = [(a.name, bytes(a.data)) for a in read_mcap(path).attachments]
    assert written == [
        ("calibration.yaml", b"gain: 1\n"),
        ("retarget-22.yaml", b"map: A\n"),
        ("retarget-18.yaml", b"map: A\n"),
        ("calibration-22.yaml", b"gain: 2\n"),
        ("calibration-22.yaml", b"gain: 1\n"),
    ]
    assert load_recording(path).attachments["calibration-22.yaml"] == b"gain: 1\n"


# -- the shipped sample -----------------------------------------------------------------


def test_sample_recording_matches_the_embedded_database() -> None:
    """The shipped sample re-projects on the embedded data without being told the database.

    If this fails, the embedded data changed: regenerate the sample with the command in
    recordings/README.md.
    """
    sample = Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap"
    recording = load_recording(sample)
    result = reproject(recording)
    recorded = recording["/hand/target"]["position"]
    np.testing.assert_allclose(result.targets[result.accepted], recorded, atol=1e-9)

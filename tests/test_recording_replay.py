"""Replay: the recorded synergy reproduces the recorded targets; another one re-projects."""

from __future__ import annotations

import numpy as np
import pytest

from app.mcapfile.metadata import SessionInfo
from app.mcapfile.reader import load_recording
from app.mcapfile.schemas import GLOVE_RAW, HAND_TARGET
from app.recording.recorder import Recorder
from app.recording.reprojection import reproject
from app.streams.pipeline import Pipeline
from app.streams.registry import open_source
from app.streams.sources.recording import ReplaySource
from synergies.database import SynergyDatabase
from synergies.errors import FdmsError
from synergies.hand import HAND
from synergies.switching import SynergySwitcher


@pytest.fixture(scope="module")
def database() -> SynergyDatabase:
    return SynergyDatabase.build_default()


def _record_session(path, database, switches: bool):
    """A real synthetic glove through the real pipeline, switching synergies midway."""
    source = open_source("synthetic:switch?realtime=0&seed=3")
    switcher = SynergySwitcher(database, "grasp", 3, HAND.flat_posture())
    pipeline = Pipeline.for_source(source, switcher)
    recorder = Recorder()
    recorder.start(path, SessionInfo(name="test", source="synthetic:switch", database=database))
    plan = [(150, "fdms:MMFFF", 2), (300, "pcs", 1), (450, "fdms:MFFFF", None), (600, None, None)]
    done = 0
    try:
        while done < 800:
            outputs = recorder.process(pipeline, source, max_items=37)
            done += len(outputs)
            if switches and plan and done >= plan[0][0]:
                _, name, pcs = plan.pop(0)
                with pipeline.lock:  # as the dashboard GUI does
                    posture = pipeline.hold_posture
                    if name is None:
                        pass
                    elif name == "pcs":
                        switcher.set_pcs(pcs, posture, pipeline.last.t)
                    else:
                        switcher.activate(name, pcs, posture, pipeline.last.t)
    finally:
        source.close()
    status = recorder.stop()
    assert status.error is None
    return load_recording(path)


def test_replay_with_the_recorded_synergy_reproduces_the_recorded_targets(tmp_path, database):
    rec = _record_session(tmp_path / "switching.mcap", database, switches=True)
    recorded = rec[HAND_TARGET]
    assert set(recorded["synergy"]) == {"grasp", "fdms:MMFFF", "fdms:MFFFF"}
    assert {e["type"] for e in rec.events} >= {"synergy_switch", "unit_toggle", "pcs_change"}

    # The database is rebuilt from the embedded data and checked against the recorded hash.
    again = reproject(rec)
    assert again.accepted.sum() == len(recorded)
    np.testing.assert_allclose(
        again.targets[again.accepted], recorded["position"], rtol=0, atol=1e-9
    )

    # Another synergy on the same motion: different targets, F fingers held still.
    other = reproject(rec, database=database, synergy="fdms:MFFFF", pcs=1)
    assert np.abs(other.targets[other.accepted] - recorded["position"]).max() > 1e-3
    fixed = list(database.get("fdms:MFFFF").unit.fixed_joint_indices)
    held = other.targets[other.accepted][:, fixed]
    assert np.all(held == held[0])


def test_replay_source_streams_the_recording_through_a_live_pipeline(tmp_path, database):
    rec = _record_session(tmp_path / "plain.mcap", database, switches=False)
    source = open_source(f"recording:{tmp_path / 'plain.mcap'}?speed=4")
    assert isinstance(source, ReplaySource)
    switcher = SynergySwitcher(database, "grasp", 3, HAND.flat_posture())
    pipeline = Pipeline.for_source(source, switcher, retarget=source.retarget)
    outputs = []
    try:
        while source.playing or source.stats().queued:
            outputs += pipeline.run(source)
        outputs += pipeline.run(source)
        assert not source.lost  # an ended replay is not a lost stream
        frame = source.recorded_frame()
    finally:
        source.close()
    recorded = rec[HAND_TARGET]
    assert len(outputs) == len(rec[GLOVE_RAW]) == len(recorded)
    # Same synergy as recorded, recorded calibration: the very same targets.
    np.testing.assert_allclose(
        np.stack([o.target for o in outputs]), recorded["position"], rtol=0, atol=1e-9
    )
    assert frame is not None and frame.index == len(outputs) - 1
    assert np.array_equal(frame.target, recorded["position"][-1])
    assert frame.synergy == "grasp" and frame.pcs == 3


def test_timeline_controls(tmp_path, database):
    path = tmp_path / "timeline.mcap"
    rec = _record_session(path, database, switches=False)
    raw_t = rec[GLOVE_RAW]["t"]
    source = ReplaySource(path, playing=False).start()
    try:
        assert source.position == 0.0 and source.n_samples == len(raw_t)
        assert source.duration > 0
        source.step()
        source.step(2)
        got = source.drain()
        assert [s.t for s in got] == [raw_t[0], raw_t[2]]
        half = source.duration / 2
        source.seek(half)
        source.step(1)  # emit the sample at the new position
        middle = source.drain()[0]
        # The first sample at or after it on the timeline: the log times are the wall
        # clock of the recording's loop, where a loaded machine may leave a gap.
        offsets = (rec[GLOVE_RAW].log_time - rec[GLOVE_RAW].log_time[0]) / 1e9
        i = source.index
        assert i > 2 and offsets[i - 1] < half <= offsets[i]
        assert source.position == pytest.approx(offsets[i])
        source.step(-source.index)  # back to the first sample: the clock still increases
        first_again = source.drain()[0]
        assert first_again.t > middle.t > got[-1].t
        assert np.array_equal(first_again.values, got[0].values)
        for bad in (0.1, 5.0):
            with pytest.raises(FdmsError):
                source.speed = bad
        source.speed = 0.25
        source.play()
        assert source.playing
        while not source.drain():  # it plays: samples arrive
            pass
        source.pause()
        assert not source.playing
        events = source.timeline_events()
        assert events and events[0][1]["type"] == "recording_started"
    finally:
        source.close()


def test_replay_refuses_a_recording_without_glove_samples(tmp_path):
    recorder = Recorder()
    path = recorder.start(tmp_path / "empty.mcap")
    recorder.stop()
    with pytest.raises(FdmsError, match="no glove samples"):
        open_source(f"recording:{path}")


def test_the_sample_recording_loads_and_replays():
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap"
    assert path.stat().st_size < 400_000  # "a few hundred kB at most"
    rec = load_recording(path)
    assert not rec.recovered and len(rec[GLOVE_RAW]) >= 200
    assert len(rec["/sim/joint_state"]) > 0 and len(rec["/arm/pose"]) > 0
    source = ReplaySource(path, playing=False).start()
    try:
        source.step()
        assert len(source.drain()) == 1 and source.calibration is not None
    finally:
        source.close()

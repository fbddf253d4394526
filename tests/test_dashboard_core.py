"""The dashboard's shared state driven like the panels drive it, on a real simulation
and the real synthetic glove (no browser)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from core_fixtures import RING_PINKY, teleop_core

from app.dashboard.core import BY_PHASE, TeleopCore
from app.sim.simulation import Simulation
from app.streams.base import StreamUnavailableError
from synergies.database import SynergyDatabase
from synergies.errors import FdmsError
from synergies.hand import HAND


@pytest.fixture(scope="module")
def database() -> SynergyDatabase:
    return SynergyDatabase.build_default()


@pytest.fixture()
def core(database: SynergyDatabase) -> Iterator[TeleopCore]:
    with teleop_core("bare", database) as teleop:
        yield teleop


def stream_until(core: TeleopCore, n_targets: int) -> int:
    """Run the loop's control step until ``n_targets`` targets came out of the pipeline."""
    made = 0
    while made < n_targets:
        arrived = core.wait_for_sample(0.05)
        made += core.control_tick(first=arrived)
    return made


def test_finger_toggles_rebuild_fdms(core: TeleopCore) -> None:
    seen: list[str] = []
    core.on_change(seen.append)
    version = core.structure_version
    core.set_finger("ring", "F")
    core.set_finger("pinky", "F")
    view = core.synergy_view()
    assert view.active == "fdms:MMMFF"
    assert "MMMFF · 6 joints" in view.status
    assert view.max_pcs == 6 and len(view.coord_ranges) == view.pcs
    assert core.structure_version == version + 2
    assert seen == ["synergy", "synergy"]
    # A unit outside the paper's table is built on demand.
    core.set_finger("middle", "F")
    core.set_finger("thumb", "F")
    assert core.switcher.active.name == "fdms:FMFFF"


def test_sliders_drive_the_target_and_fixed_fingers_hold(core: TeleopCore) -> None:
    core.set_finger("ring", "F")
    core.set_finger("pinky", "F")
    core.control_tick()
    held = core.target[RING_PINKY].copy()
    limit = float(core.synergy_view().coord_ranges[0])
    core.set_coord(0, 0.9 * limit)
    moved = core.target.copy()
    core.set_coord(0, -0.9 * limit)
    assert np.abs(core.target - moved).max() > 0.1
    np.testing.assert_array_equal(core.target[RING_PINKY], held)
    np.testing.assert_array_equal(core.sim.snapshot().hand_target[RING_PINKY], held)
    core.reset_coords()
    np.testing.assert_array_equal(core.slider_coords, np.zeros(core.switcher.pcs))
    # A value from a slider of a synergy since re-ranged ends at the range of this one.
    core.set_coord(0, 10 * limit)
    assert core.slider_coords[0] == limit
    core.set_coord(0, -10 * limit)
    assert core.slider_coords[0] == -limit


def test_stream_projection_and_bumpless_toggle(core: TeleopCore) -> None:
    core.set_source("synthetic:grasps")
    assert core.source_spec.is_stream
    stream_until(core, 30)
    before_toggle = core.target.copy()
    toggled_at = core.traces.version
    core.set_finger("ring", "F")
    core.set_finger("pinky", "F")
    locked = core.target[RING_PINKY].copy()
    stream_until(core, 1)
    # Bumpless, as strictly as the core promises (tests/test_core_switching.py): the
    # first target after the switch moves no more than the input posture did.
    _, raw, projected = core.traces.snapshot()
    k = len(projected) - (core.traces.version - toggled_at)  # first target after the toggle
    step = np.linalg.norm(projected[k] - before_toggle)
    assert step <= np.linalg.norm(raw[k] - raw[k - 1]) + 1e-12
    version = core.traces.version
    stream_until(core, 50)
    t, raw, projected = core.traces.snapshot()
    new = projected[-(core.traces.version - version) :]
    # Fixed fingers stay bit-identical through the pipeline while the glove moves them.
    np.testing.assert_array_equal(new[:, RING_PINKY], np.tile(locked, (len(new), 1)))
    assert np.ptp(raw[-len(new) :, RING_PINKY], axis=0).max() > 0
    view = core.source_view()
    assert view.stats is not None and view.stats.received >= 80
    assert view.latency_ms["p50"] is not None


def test_pause_holds_the_hand(core: TeleopCore) -> None:
    core.set_source("synthetic:grasps")
    stream_until(core, 5)
    core.set_paused(True)
    core.control_tick()  # the samples due before the pause (queued by now, none to come)
    held = core.target.copy()
    for _ in range(5):
        assert core.wait_for_sample(0.02) is None
        assert core.control_tick() == 0
    np.testing.assert_array_equal(core.target, held)
    core.set_paused(False)
    stream_until(core, 3)


def test_unavailable_source_is_refused_and_nothing_changes(core: TeleopCore) -> None:
    with pytest.raises(StreamUnavailableError, match="serial"):  # a runtime failure
        core.set_source("serial:/dev/no-such-glove")
    assert str(core.source_spec) == "sliders"
    with pytest.raises(FdmsError, match="unknown source kind"):
        core.set_source("carrier-pigeon:1")


def test_task_phases(core: TeleopCore) -> None:
    core.select_synergy(BY_PHASE)
    view = core.synergy_view()
    assert view.phase_index == 0 and view.active == "grasp"
    assert view.phase_text is not None and "step 1/2" in view.phase_text
    core.advance_phase(1)
    assert core.synergy_view().active == "fdms:MFFFF"
    core.advance_phase(1)  # already last: stays
    assert core.synergy_view().phase_index == 1
    core.set_finger("index", "M")  # a manual toggle leaves the plan
    assert core.selection == "fdms:MMFFF"
    with pytest.raises(FdmsError):
        core.advance_phase(1)


def test_record_then_replay_with_another_synergy(core: TeleopCore, tmp_path) -> None:
    from app.mcapfile.reader import load_recording
    from app.mcapfile.schemas import GLOVE_RAW, HAND_TARGET
    from app.recording.recorder import Recorder

    recorder = Recorder()
    core.recorder = recorder
    core.set_source("synthetic:grasps")
    path = recorder.start(None, directory=tmp_path)
    made = stream_until(core, 40)
    recorder.stop()
    recording = load_recording(path)
    assert len(recording[GLOVE_RAW].log_time) >= made
    assert len(recording[HAND_TARGET].log_time) >= made

    # Replay it re-projected onto another synergy: fixed fingers locked, hand moving.
    core.set_finger("ring", "F")
    core.set_finger("pinky", "F")
    core.set_source(f"recording:{path}")
    assert core.replay is not None and core.replay.n_samples >= made
    locked = core.target[RING_PINKY].copy()
    stream_until(core, 20)
    _, _, projected = core.traces.snapshot()
    np.testing.assert_array_equal(projected[:, RING_PINKY], np.tile(locked, (len(projected), 1)))
    core.set_paused(True)
    # Mid-file, wherever a slow machine let the replay get to (its end has no next
    # sample); what it emitted before the pause is skipped.
    core.replay.seek(core.replay.duration / 2)
    core.replay.drain()
    index = core.replay.index
    core.replay.step(1)
    assert core.control_tick() == 1  # a paused replay can still be stepped
    assert core.replay.index == index + 1


def test_recording_with_the_sliders_keeps_targets_and_toggles(core: TeleopCore, tmp_path) -> None:
    from app.mcapfile.reader import load_recording
    from app.mcapfile.schemas import HAND_TARGET
    from app.recording.recorder import Recorder

    recorder = Recorder()
    core.recorder = recorder
    path = recorder.start(None, directory=tmp_path)
    core.control_tick()
    core.set_finger("thumb", "F")
    core.set_coord(0, 0.5)
    core.control_tick()
    recorder.stop()
    recording = load_recording(path)
    targets = recording[HAND_TARGET]
    assert len(targets.log_time) == 2
    np.testing.assert_allclose(targets.messages[-1]["position"], core.target)
    assert targets.messages[-1]["synergy"] == "fdms:FMMMM"
    kinds = [e.get("type") for e in recording.events]
    # The state at the start, then the thumb's toggle to F.
    assert kinds.count("synergy_switch") + kinds.count("mf_toggle") >= 2, kinds


def test_the_scene_frames_light_poses_record_like_a_snapshot() -> None:
    """The live loop records ``Simulation.poses()`` each frame: same payloads as a full
    ``snapshot()`` of the same step (the recorder never needed the contacts)."""
    from app.recording.messages import SimSnapshot, from_sim_state

    sim = Simulation("switch")
    sim.set_hand_target(HAND.lower + 0.7 * (HAND.upper - HAND.lower))
    sim.run_for(0.3)
    palm = sim.model.body("palm").id
    from_poses = from_sim_state(SimSnapshot(sim.poses(), palm))
    from_snapshot = from_sim_state(SimSnapshot(sim.snapshot(), palm))
    assert from_poses == from_snapshot

"""Replays that drive the scene, on the dashboard's core with a real simulation and the
real synthetic glove (no browser): changes wait for the replay's next start, Reset
scene restores the start in every mode, by task phase follows the demonstration, a
recorded session starts where its recording did.

The glove plays at 1000 Hz (``rate=1000``): the switch demonstration's 665 samples loop
in 0.67 s, so a test sees several starts without waiting for real seconds; the
physics is stepped by hand where a test needs it (the sim thread is not started).

A replay keeps pace with its physics, not with the wall clock (the last tests, which
start the physics' real-time loop): on a machine too slow for real time the physics
falls behind, and a demonstration played on the wall clock would run faster than its
physics (the scissors' cycles outrun the fingers and every run fails, which it does not
at real time). The physics stalls, the replay waits.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest
from core_fixtures import RING_PINKY, teleop_core

from app.dashboard.auto import AUTO
from app.dashboard.core import BY_PHASE, TeleopCore
from app.sim.hold import CAUSES
from app.sim.simulation import Simulation
from synergies.database import SynergyDatabase
from synergies.errors import FdmsError
from synergies.hand import HAND

DEMO = "synthetic:switch?rate=1000"

GUARD_TICKS = 5_000  # a hung stream only
PACED_DEMO = "synthetic:switch"  # at its own 100 Hz
GUARD_S = 60.0  # a hung stream only


@pytest.fixture(scope="module")
def database() -> SynergyDatabase:
    return SynergyDatabase.build_default()


@pytest.fixture()
def core(database: SynergyDatabase) -> Iterator[TeleopCore]:
    with teleop_core("switch", database) as teleop:
        yield teleop


def stream_until(core: TeleopCore, done: Callable[[], bool]) -> None:
    for _ in range(GUARD_TICKS):
        if done():
            return
        core.control_tick(first=core.wait_for_sample(0.05))
    raise AssertionError("condition not reached (hung stream guard)")


def object_position(sim: Simulation) -> np.ndarray:
    adr = sim.model.joint("switch_free").qposadr[0]
    return sim.data.qpos[adr : adr + 3].copy()


def keyframe_object(sim: Simulation) -> np.ndarray:
    adr = sim.model.joint("switch_free").qposadr[0]
    return sim.model.key_qpos[0][adr : adr + 3].copy()


def knock_object(sim: Simulation) -> None:
    adr = sim.model.joint("switch_free").qposadr[0]
    sim.data.qpos[adr] += 0.2


def test_a_change_during_the_replay_waits_for_its_next_start_and_says_so(core) -> None:
    core.set_source(DEMO)
    assert core.drives_scene()
    stream_until(core, lambda: core.demo_arm.phase == "reach")
    core.set_finger("ring", "F")
    core.set_finger("pinky", "F")
    view = core.synergy_view()
    # Nothing changed yet: the unit the hand uses is still the grasp synergy's...
    assert core.switcher.unit.code == "MMMMM" and view.unit == "MMMMM"
    # ...and the panel is told what waits, what it makes, and when.
    assert view.pending == "Ring → F, Pinky → F" and view.pending_unit == "MMMFF"
    assert view.pending_in_s is not None and 0 < view.pending_in_s <= 0.7
    starts = core.demo_arm.starts
    stream_until(core, lambda: core.demo_arm.starts > starts)  # the next start
    assert core.switcher.unit.code == "MMMFF" and not core.pending
    # Ring and pinky lock at the demonstration's start posture, not where they were.
    start = core.source.posture_at(0)
    np.testing.assert_allclose(core.switcher.lock_values[RING_PINKY], start[RING_PINKY])
    assert core.synergy_view().pending == ""


def test_a_bad_change_is_refused_at_once_even_during_a_replay(core) -> None:
    core.set_source(DEMO)
    with pytest.raises(FdmsError):
        core.set_finger("wrist", "F")
    with pytest.raises(FdmsError):
        core.select_synergy("fdms:MMX")
    with pytest.raises(FdmsError, match="by task phase"):
        core.advance_phase(1)
    assert not core.pending


def test_apply_now_applies_and_restarts_the_replay_with_the_scene_at_its_start(core) -> None:
    core.set_source(DEMO)
    stream_until(core, lambda: core.demo_arm.phase == "lift")
    core.select_synergy("fdms:MMMFF")
    knock_object(core.sim)
    core.apply_now()
    assert core.switcher.active.name == "fdms:MMMFF" and not core.pending
    np.testing.assert_allclose(object_position(core.sim), keyframe_object(core.sim))
    stream_until(core, lambda: core.demo_arm.phase is not None)
    assert core.demo_arm.phase == "reach"  # from its start, not from where it was


@pytest.mark.parametrize("mode", ["fdms:MMMFF", BY_PHASE, AUTO, "grasp"])
def test_reset_scene_restores_the_start_in_every_mode_with_the_sliders(core, mode) -> None:
    core.select_synergy(mode)
    core.set_coord(0, 1.0)  # a posture away from the start
    core.sim.run_for(0.2)
    knock_object(core.sim)
    core.reset_scene()
    np.testing.assert_allclose(object_position(core.sim), keyframe_object(core.sim))
    np.testing.assert_allclose(core.sim.snapshot().hand_q, core.start_posture, atol=1e-9)
    # F fingers lock at the start again; by task phase is back at its first step.
    code = core.switcher.unit.code
    fixed = [
        j for f, c in zip(HAND.fingers, code, strict=True) if c == "F"
        for j in HAND.finger_joint_indices(f)
    ]  # fmt: skip
    if fixed:
        np.testing.assert_allclose(
            core.switcher.lock_values[fixed], HAND.clamp(core.start_posture)[fixed]
        )
    if mode == BY_PHASE:
        assert core.switcher.phase_index == 0
    assert core.selection == mode


@pytest.mark.parametrize("mode", ["fdms:MMMFF", BY_PHASE, AUTO])
def test_reset_scene_during_the_replay_plays_it_again_from_its_start(core, mode) -> None:
    if mode != AUTO:
        core.select_synergy(mode)  # before the replay: at once
    core.set_source(DEMO)
    if mode == AUTO:
        core.select_synergy(AUTO)
        core.apply_now()
    stream_until(core, lambda: core.demo_arm.phase == "press")
    knock_object(core.sim)
    core.reset_scene()
    np.testing.assert_allclose(object_position(core.sim), keyframe_object(core.sim))
    assert core.selection == mode and core.demo_arm.phase is None
    stream_until(core, lambda: core.demo_arm.phase is not None)
    assert core.demo_arm.phase == "reach"
    if mode == BY_PHASE:
        assert core.switcher.phase_index == 0


def test_by_task_phase_follows_the_demonstration_until_stepped_by_hand(core) -> None:
    core.select_synergy(BY_PHASE)
    core.set_source(DEMO)
    seen = []
    for phase in ("grasp", "lift", "press", "hold"):
        stream_until(core, lambda p=phase: core.demo_arm.phase == p)
        seen.append((phase, core.switcher.phase_index))
    # One vocabulary: the plan step of each demonstration phase, as an evaluation applies it.
    assert seen == [("grasp", 0), ("lift", 0), ("press", 1), ("hold", 1)]
    text = core.synergy_view().phase_text or ""
    assert "Following the demonstration: **hold** → step 2/2 (press, hold)" in text
    core.advance_phase(-1)  # by hand: following ends, the step waits for the next start
    assert not core.follow_demo and core.pending
    assert core.switcher.phase_index == 1
    starts = core.demo_arm.starts
    stream_until(core, lambda: core.demo_arm.starts > starts)
    stream_until(core, lambda: core.demo_arm.phase == "press")
    assert core.switcher.phase_index == 0  # held at step 1 through the press
    core.set_follow_demo(True)
    stream_until(core, lambda: core.switcher.phase_index == 1)


def test_a_recorded_session_replays_from_where_its_recording_began(core, tmp_path) -> None:
    from app.mcapfile.metadata import SessionInfo
    from app.recording.recorder import Recorder

    sim = core.sim
    recorder = Recorder()
    core.recorder = recorder
    core.set_source("synthetic:grasps?rate=1000")
    # The scene when recording begins: the handle moved aside, the arm bent.
    knock_object(sim)
    arm = sim.snapshot().arm_q + 0.05
    sim.data.qpos[sim._arm_qadr] = arm
    sim.set_arm_target(arm)
    sim.run_for(0.01)
    start_object = object_position(sim)
    start_arm = sim.snapshot().arm_q
    path = recorder.start(None, SessionInfo(scene="switch"), directory=tmp_path)
    for _ in range(30):
        core.control_tick(first=core.wait_for_sample(0.05))
        sim.run_for(0.01)
        recorder.record_sim(sim.poses(), ee_body=sim.model.body("palm").id)
    recorder.stop()
    sim.reset()  # the scene elsewhere, then the replay is started
    np.testing.assert_allclose(object_position(sim), keyframe_object(sim))
    core.set_source(f"recording:{path}")
    assert core.drives_scene()
    np.testing.assert_allclose(object_position(sim), start_object, atol=2e-3)
    np.testing.assert_allclose(sim.snapshot().arm_q, start_arm, atol=2e-3)


def wait_until_controlling(app: object) -> None:
    from dashboard_fixtures import wait_until

    wait_until(lambda: any(s.controlling for s in app.sessions.all()))


def test_a_unit_made_with_the_toggles_joins_the_fdms_units_not_the_modes() -> None:
    """Seen from a real websocket tab: MMMFM is listed after the twelve FDMS units,
    before the task synergies and the two modes, which stay last."""
    from raw_tab import RawTab

    from app.dashboard.app import Dashboard
    from app.dashboard.config import DashboardConfig

    app = Dashboard(DashboardConfig(port=0, scene="bare", source="sliders"))
    app.start()
    try:
        with RawTab(f"ws://127.0.0.1:{app.server.get_port()}") as tab:  # type: ignore[union-attr]
            # The tab's panels are built and it holds control.
            wait_until_controlling(app)
            synergy = tab.widget("Synergy", "GuiDropdownMessage")["uuid"]
            start = tab.mark()
            tab.set_value("Ring", "F")
            update = tab.wait_for(
                lambda m: (
                    m["type"] == "GuiUpdateMessage"
                    and m["uuid"] == synergy
                    and "options" in m["updates"]
                ),
                start,
            )
            options = list(update["updates"]["options"])
            assert options[-2:] == ["By task phase (switching)", "Auto (Markov)"]
            made = options.index("FDMS MMMFM")
            assert options[made - 1].startswith("FDMS ") and not options[made + 1].startswith(
                "FDMS "
            )
    finally:
        app.stop()


def test_the_simulation_pauses_steps_and_changes_speed_with_its_replay(core) -> None:
    core.set_source(DEMO)
    stream_until(core, lambda: core.demo_arm.phase == "grasp")
    core.set_sim_paused(True)
    assert core.sim.paused and core.paused and not core.source.playing
    # What the glove made before the pause is skipped, a sample in flight too (at
    # 1000 Hz on a loaded machine the loop is several samples behind).
    while core.wait_for_sample(1.0) is not None:
        core.source.drain()
    glove = core.source
    following = glove._next % len(glove.motion)  # the glove's next sample
    t = core.sim.snapshot().time
    core.step_sim()  # one 10 ms slice of physics and the glove's next sample
    assert core.sim.snapshot().time == pytest.approx(t + 0.01)
    stepped = core.wait_for_sample(60.0)  # a hung stream guard only
    assert stepped is not None and glove.motion_index(stepped[1].t) == following
    if core.control_tick(first=stepped):  # followed (unless the glove made it invalid)
        assert core.demo_arm._last_index == following
    assert core.wait_for_sample(0.1) is None  # nothing more comes
    core.set_sim_speed(0.5)
    assert core.sim.speed == 0.5 and core.source.speed == 0.5  # the replay keeps pace
    with pytest.raises(FdmsError, match="0.25..2"):
        core.set_sim_speed(4.0)
    core.set_sim_paused(False)
    assert not core.sim.paused and core.source.playing
    with pytest.raises(FdmsError, match="pause the simulation first"):
        core.step_sim()


def test_each_looped_run_leaves_its_outcome(core) -> None:
    core.set_source(DEMO)
    stream_until(core, lambda: core.demo_arm.starts >= 3)  # two whole loops at least
    causes = core.demo_arm.run_causes
    assert len(causes) >= 1 and set(causes) <= set(CAUSES)
    core.set_source("sliders")  # another source: its runs are its own
    assert core.demo_arm.run_causes == []


def drain(core: TeleopCore) -> None:
    """Take what the glove has made (a sample in flight too)."""
    while core.wait_for_sample(0.2) is not None:
        core.source.drain()


def stalled(core: TeleopCore) -> None:
    """Pause the physics behind the replay's back, as an overloaded machine stalls it,
    and wait until it has stopped (a slice may be in flight)."""
    core.sim.set_paused(True)
    last = -1.0
    while core.sim.physics_seconds() != last:
        last = core.sim.physics_seconds()
        core.wait_for_sample(0.05)


def test_a_replay_waits_for_its_stalled_physics(core: TeleopCore) -> None:
    core.sim.start(realtime=True)
    try:
        core.set_source(PACED_DEMO)
        glove = core.source
        assert not glove.follows_wall_clock
        assert core.wait_for_sample(GUARD_S) is not None  # it plays
        stalled(core)
        drain(core)
        # At 100 Hz the wall clock would make ~50 samples meanwhile: none comes.
        assert core.wait_for_sample(0.5) is None
        # ...and the glove, still playing, waits for its physics: it is not lost.
        assert glove.playing and glove.waiting and not glove.lost
        core.sim.set_paused(False)
        assert core.wait_for_sample(GUARD_S) is not None  # and plays on with the physics
        # The physics' speed is the replay's: the glove's own speed stays 1.
        core.set_sim_speed(0.5)
        assert core.sim.speed == 0.5 and glove.speed == 1.0
    finally:
        core.sim.stop()


def test_without_a_real_time_loop_a_replay_stays_on_the_wall_clock(core: TeleopCore) -> None:
    # The negative control: physics stepped by hand (none here), the glove plays on.
    core.set_source(PACED_DEMO)
    assert core.source.follows_wall_clock
    assert core.wait_for_sample(GUARD_S) is not None
    core.source.drain()
    assert core.wait_for_sample(GUARD_S) is not None  # no physics stepped, samples come

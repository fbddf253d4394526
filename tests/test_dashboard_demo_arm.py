"""The default dashboard replays a demonstration's arm path with its hand postures."""

from __future__ import annotations

import numpy as np
import pytest

from app.dashboard.demo_arm import DemoArmFollower
from app.dashboard.panels.task import phase_from_object
from app.sim.arm_path import _solve, arm_joint_path
from app.sim.simulation import Simulation
from app.streams.sources.synthetic import SyntheticConfig, SyntheticGlove


def test_the_arm_follows_the_replayed_demonstration_and_the_scene_resets_on_each_loop() -> None:
    glove = SyntheticGlove(SyntheticConfig(scenario="switch"))
    sim = Simulation("switch")
    follower = DemoArmFollower(sim)
    assert glove.arm_path is not None and len(glove.arm_path) == len(glove.motion)
    path = arm_joint_path("switch", glove.arm_path)
    lift = int(np.argmax(glove.arm_path[:, 2]))
    follower.follow(glove, lift / glove.config.rate_hz)
    np.testing.assert_allclose(sim.snapshot().arm_target, path[lift], atol=1e-9)
    # Move the object, then loop back to the motion's start: the scene is reset.
    sim.data.qpos[sim.model.joint("switch_free").qposadr[0] + 2] += 0.2
    follower.follow(glove, 0.0)
    key = sim.model.key_qpos[0]
    adr = sim.model.joint("switch_free").qposadr[0]
    np.testing.assert_allclose(sim.data.qpos[adr : adr + 3], key[adr : adr + 3])
    np.testing.assert_allclose(sim.snapshot().arm_target, path[0], atol=1e-9)


def test_a_demonstration_of_another_task_does_not_move_the_arm() -> None:
    glove = SyntheticGlove(SyntheticConfig(scenario="scissors"))
    sim = Simulation("switch")
    start = sim.snapshot().arm_target.copy()
    DemoArmFollower(sim).follow(glove, 2.0)
    np.testing.assert_array_equal(sim.snapshot().arm_target, start)


def test_the_default_switch_replay_moves_the_arm_through_the_teleop_core() -> None:
    from app.dashboard.core import TeleopCore
    from synergies.database import SynergyDatabase
    from synergies.tasks import TaskPlan

    sim = Simulation("switch")
    core = TeleopCore(
        SynergyDatabase.build_default(),
        sim,
        TaskPlan.builtin("switch"),
        start_posture=sim.snapshot().hand_q,
    )
    try:
        start = sim.snapshot().arm_target.copy()
        _solve.cache_clear()
        core.set_source("synthetic:switch")
        # The arm path's IK (a second or more) ran as the source was installed ...
        assert _solve.cache_info().misses == 1
        made = 0
        while made < 60:  # 0.6 s of the demonstration: the reach has begun
            arrived = core.wait_for_sample(0.05)
            made += core.control_tick(first=arrived)
        assert np.abs(sim.snapshot().arm_target - start).max() > 1e-3
        assert _solve.cache_info().misses == 1  # ... not in the control loop's ticks
    finally:
        core.close()


def test_the_follower_reports_the_demonstrations_phase_and_marks_the_end_of_its_grasp() -> None:
    glove = SyntheticGlove(SyntheticConfig(scenario="switch"))
    sim = Simulation("switch")
    follower = DemoArmFollower(sim)
    rate = glove.config.rate_hz
    starts = dict(_phases("switch"))
    assert list(starts) == ["reach", "grasp", "lift", "press", "hold"]
    hold = sim.detector.hold
    assert hold is not None
    follower.follow(glove, (starts["grasp"] + 1) / rate)
    assert follower.phase == "grasp" and hold._reference is None
    follower.follow(glove, (starts["lift"] + 1) / rate)
    assert follower.phase == "lift" and hold._reference is not None
    follower.follow(glove, (len(glove.motion) - 2) / rate)
    assert follower.phase == "return"
    # Another source (or none) has no demonstration phase here.
    assert follower.phase_of(glove) == "return"
    assert follower.phase_of(None) is None
    assert follower.phase_of(SyntheticGlove(SyntheticConfig(scenario="switch"))) is None


def _phases(scenario: str) -> tuple[tuple[str, int], ...]:
    from app.streams.sources.motions import scenario_phases

    return scenario_phases(scenario)


@pytest.mark.parametrize(
    ("detail", "phase"),
    [
        ({"hold": "resting", "cause": "not_grasped"}, "reach / grasp"),
        ({"hold": "held", "cause": "not_actuated"}, "lift / press"),
        ({"hold": "held", "cause": "ok"}, "hold"),
        ({"hold": "slipped", "cause": "slipped"}, "grip lost (slipped)"),
        ({"hold": "dropped", "cause": "dropped"}, "grip lost (dropped)"),
    ],
)
def test_without_a_demonstration_the_phase_is_read_off_the_object(
    detail: dict[str, object], phase: str
) -> None:
    """In the demonstration's words (the same as the Synergy panel's plan steps)."""
    from app.dashboard.phases import PhaseMap
    from synergies.tasks import TaskPlan

    assert phase_from_object(detail, PhaseMap.build(TaskPlan.builtin("switch"), "switch")) == phase


def test_the_task_panel_of_the_default_dashboard_shows_the_demonstrations_phases_live() -> None:
    """The default ``fdms serve`` (switch scene, synthetic glove replaying the switch
    demonstration), seen from a real websocket tab: the Task panel walks through the
    phases as the demonstration plays, with the object's state."""
    from raw_tab import RawTab

    from app.dashboard.app import Dashboard
    from app.dashboard.config import DashboardConfig

    app = Dashboard(DashboardConfig(port=0, scene="switch", source="synthetic:switch"))
    app.start()
    try:
        port = app.server.get_port()  # type: ignore[union-attr]
        with RawTab(f"ws://127.0.0.1:{port}") as tab:
            # In order: each phase is looked for only after the previous one was shown.
            start = 0
            for phase in ("grasp", "lift", "press"):
                message = tab.wait_for(
                    lambda m, p=phase: _task_text_has(m, f"Phase: **{p}**"), start
                )
                start = tab.messages.index(message) + 1
            text = _markdown(message)
            assert "Object: **held**" in text, text
    finally:
        app.stop()


def _markdown(message: dict[str, object]) -> str:
    updates = message.get("updates") or message.get("props") or {}
    return str(updates.get("_markdown", ""))  # type: ignore[union-attr]


def _task_text_has(message: dict[str, object], text: str) -> bool:
    return str(message.get("type", "")).startswith("Gui") and text in _markdown(message)

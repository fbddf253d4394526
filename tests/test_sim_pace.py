"""The simulation's real-time loop: pause, a 10 ms step, speed; a reset does not make
it race to catch up with the time it had before."""

from __future__ import annotations

import threading

import pytest

from app.sim.simulation import SceneStart, Simulation
from synergies.errors import FdmsError

GUARD_S = 60.0


def wait_until(condition) -> None:
    pause = threading.Event()
    for _ in range(int(GUARD_S / 0.01)):
        if condition():
            return
        pause.wait(0.01)
    raise AssertionError("condition not reached (hung simulation guard)")


def test_pause_step_and_speed() -> None:
    with Simulation("bare") as sim:
        sim.start(realtime=True)
        wait_until(lambda: sim.snapshot().time > 0.05)
        with pytest.raises(FdmsError, match="pause the simulation first"):
            sim.step_slice()
        sim.set_paused(True)
        wait_until(lambda: sim.snapshot().realtime_factor == 0.0)
        t = sim.snapshot().time
        threading.Event().wait(0.1)
        assert sim.snapshot().time == t  # paused: no physics
        sim.step_slice()
        assert sim.snapshot().time == pytest.approx(t + 0.01)
        with pytest.raises(FdmsError, match="0.25..2"):
            sim.set_speed(3.0)
        sim.set_speed(0.5)
        sim.set_paused(False)
        wait_until(lambda: sim.snapshot().time > t + 0.2)
        assert sim.speed == 0.5


def test_after_a_reset_the_loop_keeps_real_time() -> None:
    """The keyframe's time is 0: a loop anchored to the old time would run flat out
    until it caught up; re-anchored, simulated time grows at the wall clock's pace."""
    with Simulation("bare") as sim:
        sim.start(realtime=True)
        wait_until(lambda: sim.snapshot().time > 1.0)
        sim.reset()
        wait_until(lambda: sim.snapshot().realtime_factor is not None)
        wall = threading.Event()
        wall.wait(0.5)
        # Far below the 1+ s a free-running loop would have simulated meanwhile.
        assert sim.snapshot().time < 0.9


def test_reset_to_a_recorded_start_places_joints_and_free_bodies() -> None:
    sim = Simulation("switch")
    hand = sim.snapshot().hand_q + 0.1
    arm = sim.snapshot().arm_q + 0.05
    body = sim.model.body("switch").id
    moved = sim.data.xpos[body] + [0.05, 0.0, 0.0]
    sim.reset(SceneStart(hand, arm, {"switch": (moved, [1.0, 0.0, 0.0, 0.0])}))
    state = sim.snapshot()
    assert state.xpos[body] == pytest.approx(moved)
    assert state.hand_q == pytest.approx(hand)
    assert state.arm_q == pytest.approx(arm) and state.arm_target == pytest.approx(arm)
    assert "switch" in sim.free_bodies

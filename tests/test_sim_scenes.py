"""app.sim: every scene steps cleanly; servos track targets; the physics thread stops."""

from __future__ import annotations

import threading

import mujoco
import numpy as np
import pytest

from app.sim.model import SCENES, load_model, scene_path
from app.sim.simulation import Simulation
from synergies.errors import FdmsError, UnknownNameError
from synergies.hand import HAND

# Joint tracking tolerance, hand servos, free hand (bare scene), after 0.5 s.
HAND_TOLERANCE = 0.03  # rad
ARM_TOLERANCE = 0.005  # rad


@pytest.mark.parametrize("scene", list(SCENES))
def test_scene_steps_one_second_under_random_bounded_controls_without_warnings(scene: str) -> None:
    model = load_model(scene)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(7)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    key_ctrl = model.key_ctrl[0]
    steps = int(round(1.0 / model.opt.timestep))
    for k in range(steps):
        if k % 50 == 0:
            ctrl = key_ctrl.copy()
            ctrl[:10] = rng.uniform(lo[:10], hi[:10])
            # Arm: within 0.2 rad of the start pose, so it stays above the table.
            ctrl[10:] = key_ctrl[10:] + rng.uniform(-0.2, 0.2, 6)
            data.ctrl[:] = np.clip(ctrl, lo, hi)
        mujoco.mj_step(model, data)
    warnings = {mujoco.mjtWarning(i).name: w.number for i, w in enumerate(data.warning) if w.number}
    assert warnings == {}
    assert np.all(np.isfinite(data.qpos))
    assert np.all(np.abs(data.qvel) < 100)


@pytest.mark.parametrize("fraction", [0.1, 0.5, 0.9])
def test_hand_targets_across_the_range_are_reached_within_three_seconds(fraction: float) -> None:
    # A finger servo's 0.1 N·m against the joint damping (PIP and its coupled DIP) moves
    # a PIP at ~0.7 rad/s at most (hand_assets/README.md, "Servo force").
    sim = Simulation("bare")
    target = HAND.lower + fraction * (HAND.upper - HAND.lower)
    sim.set_hand_target(target)
    sim.run_for(3.0)
    state = sim.snapshot()
    np.testing.assert_allclose(state.hand_q, target, atol=HAND_TOLERANCE)


def test_arm_joint_target_is_reached_within_half_a_second() -> None:
    sim = Simulation("bare")
    start = sim.snapshot().arm_q
    target = start + np.array([0.1, -0.1, 0.1, -0.1, 0.1, -0.1])
    sim.set_arm_target(target)
    sim.run_for(0.5)
    np.testing.assert_allclose(sim.snapshot().arm_q, target, atol=ARM_TOLERANCE)


def test_end_effector_target_is_solved_with_mink_and_reached() -> None:
    sim = Simulation("bare")
    palm = sim.data.body("palm")
    goal = palm.xpos.copy() + np.array([0.03, -0.02, 0.04])
    quat = palm.xquat.copy()
    result = sim.set_ee_target(goal, quat)
    assert result.converged, result
    sim.run_for(1.0)
    assert np.linalg.norm(sim.data.body("palm").xpos - goal) < 0.003
    # Only the arm moved: the hand kept its start targets.
    np.testing.assert_allclose(sim.snapshot().hand_target, sim.model.key_ctrl[0][:10])


def test_physics_thread_runs_headless_and_is_joined_on_stop() -> None:
    sim = Simulation("switch")
    sim.start(realtime=False)
    try:
        for _ in range(10_000):
            if sim.snapshot().time > 0.2:
                break
            sim._stop.wait(0.001)
    finally:
        sim.stop()
    assert not sim.running
    frozen = sim.snapshot().time
    assert frozen > 0.2
    assert sim.snapshot().time == frozen
    assert sim.snapshot().realtime_factor is not None


def test_snapshot_exposes_state_the_rest_needs() -> None:
    sim = Simulation("switch")
    state = sim.snapshot()
    assert state.hand_q.shape == (10,) and state.arm_q.shape == (6,)
    assert state.xpos.shape == (sim.model.nbody, 3) and state.xquat.shape == (sim.model.nbody, 4)
    assert state.task.name == "switch" and state.task.success is False
    np.testing.assert_allclose(state.hand_q, sim.model.key_ctrl[0][:10], atol=1e-6)


def test_poses_match_the_snapshot_of_the_same_step() -> None:
    sim = Simulation("switch")
    sim.set_hand_target(HAND.lower + 0.6 * (HAND.upper - HAND.lower))
    sim.run_for(0.3)
    poses, state = sim.poses(), sim.snapshot()
    assert poses.time == state.time
    np.testing.assert_array_equal(poses.xpos, state.xpos)
    np.testing.assert_array_equal(poses.xquat, state.xquat)
    np.testing.assert_array_equal(poses.hand_q, state.hand_q)
    np.testing.assert_array_equal(poses.arm_q, state.arm_q)
    assert poses.task == state.task
    # Copies: stepping on does not change what the caller holds.
    held = poses.xpos.copy(), poses.arm_q.copy()
    sim.set_arm_target(state.arm_q + 0.05)
    sim.run_for(0.1)
    np.testing.assert_array_equal(poses.xpos, held[0])
    np.testing.assert_array_equal(poses.arm_q, held[1])
    assert not np.array_equal(sim.poses().xpos, held[0])


def test_targets_and_poses_never_wait_for_a_running_physics_slice() -> None:
    """The dashboard's live loop sets targets and reads poses while the physics thread
    steps; it must not wait for the slice (issue 21's 0.2-0.7 s loop stalls). Here
    another thread holds the physics lock throughout: the calls return at once with
    the last published poses, and the next step applies the newest target."""
    sim = Simulation("switch")
    before = sim.poses()
    held, release = threading.Event(), threading.Event()

    def hold_the_lock() -> None:
        with sim._lock:
            held.set()
            release.wait()

    holder = threading.Thread(target=hold_the_lock)
    holder.start()
    held.wait()
    span = HAND.upper - HAND.lower
    first, newest = HAND.lower + 0.3 * span, HAND.lower + 0.6 * span
    seen: list[object] = []

    def live_loop_calls() -> None:
        sim.set_hand_target(first)
        sim.set_hand_target(newest)
        sim.set_arm_target(before.arm_q + 0.05)
        sim.mark_grasped()
        seen.extend([sim.poses(), sim.task])

    caller = threading.Thread(target=live_loop_calls, daemon=True)
    caller.start()
    caller.join(60.0)  # hung-test guard only: a waiting call never returns here
    returned = not caller.is_alive()
    release.set()
    holder.join()
    caller.join()
    assert returned, "a target or pose call waited for the physics lock"
    assert seen[0] is before and seen[1] == before.task  # the last published state
    sim.step(1)
    state = sim.snapshot()
    np.testing.assert_allclose(state.hand_target, HAND.clamp(newest))
    np.testing.assert_allclose(state.arm_target, before.arm_q + 0.05)
    assert sim.poses().time == state.time  # published by the step


def test_bad_targets_and_names_raise_fdms_errors() -> None:
    sim = Simulation("bare")
    with pytest.raises(FdmsError):
        sim.set_hand_target(np.zeros(9))
    with pytest.raises(FdmsError):
        sim.set_arm_target(np.full(6, np.nan))
    with pytest.raises(UnknownNameError, match="switch"):
        scene_path("nope")

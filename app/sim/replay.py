"""A replay, resolved, and the step loop that runs it.

``prepare_replay`` checks a replay's arguments once and resolves them into a
:class:`Replay` (clamped targets per sample, the step at which each takes over, the
samples where something happens); ``step_loop`` runs it the way the live simulation
steps: targets set at each sample, physics stepped to the next, the detectors (and
observers) after every detector period. ``app.sim.rollout_replay`` gives the same
result with ``mujoco.rollout``; ``app.sim.posture_sequence`` chooses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.sim.grip import GripForce
from app.sim.simulation import Simulation
from app.sim.tasks import TaskStatus
from synergies.errors import FdmsError

# After the last posture, physics runs this much longer so a final press or close
# has time to take effect.
SETTLE_SECONDS = 0.3


@dataclass(frozen=True)
class ReplayResult:
    status: TaskStatus
    sim_seconds: float
    warnings: dict[str, int]
    # Hand–object normal force at the sample ``probe_at`` (mid-hold for a demo).
    grip: GripForce | None = None
    # Simulation time at which ``release`` took the servos' force away (None: never).
    released_at: float | None = None


@dataclass(frozen=True)
class ServoRelease:
    """From sample ``start`` on (None: from the first sample at which the object is
    lifted), these hand servos (indices into the simulation's hand joints) have no
    force."""

    start: int | None
    joints: tuple[int, ...]


@dataclass(frozen=True)
class Replay:
    """A replay, checked and resolved: the targets of each sample and the step at
    which each sample's targets take over (``change_steps``, from the replay's start),
    ``total`` steps in all, and the samples where something happens."""

    hand: np.ndarray  # (n, the hand's joints), clamped
    arm: np.ndarray | None  # (n, 6), clamped
    change_steps: np.ndarray  # (n,) int
    total: int
    grasp_end: int | None = None
    manipulation_end: int | None = None
    probe_at: int | None = None
    release: ServoRelease | None = None


def prepare_replay(
    sim: Simulation,
    t: np.ndarray,
    postures: np.ndarray,
    *,
    settle: float = SETTLE_SECONDS,
    seconds: float | None = None,
    palm_offset: np.ndarray | None = None,
    grasp_end: int | None = None,
    manipulation_end: int | None = None,
    probe_at: int | None = None,
    release: ServoRelease | None = None,
) -> Replay:
    """Check and resolve the arguments of :func:`replay_postures`."""
    arm = None
    if palm_offset is not None and np.any(palm_offset):
        from app.sim.arm_path import arm_joint_path

        arm = arm_joint_path(sim.scene, palm_offset)
        if len(arm) != len(t):
            raise FdmsError(f"palm path has {len(arm)} samples for {len(t)} postures")
    t = np.asarray(t, dtype=float)
    postures = np.asarray(postures, dtype=float)
    # The simulation's hand, not the paper's: a 16-joint hand replays 16-joint postures.
    n_joints = sim.hand.n_joints
    if postures.ndim != 2 or postures.shape[1] != n_joints or len(t) != len(postures):
        raise FdmsError(
            f"postures must be (n, {n_joints}) for hand {sim.hand.name!r} with n times; "
            f"got {postures.shape} and {t.shape}"
        )
    if len(t) == 0 or np.any(np.diff(t) <= 0):
        raise FdmsError("posture times must be non-empty and increasing")
    dt = sim.model.opt.timestep
    end = float(t[-1] - t[0]) + settle if seconds is None else float(seconds)
    total = int(round(end / dt))
    # Step of each sample's start (relative to t[0]); targets change only there, so
    # physics runs in chunks between them.
    change_steps = np.ceil((t - t[0]) / dt - 1e-9).astype(int)
    hand_targets, arm_targets = sim.checked_targets(postures, arm)
    return Replay(
        hand_targets,
        arm_targets,
        change_steps,
        total,
        grasp_end,
        manipulation_end,
        probe_at,
        release,
    )


def step_loop(sim: Simulation, replay: Replay) -> ReplayResult:
    """The replay in the step loop: targets set at each sample, physics stepped to
    the next, the detectors (and observers) after every detector period."""
    total = replay.total
    change_steps = replay.change_steps
    hand_targets, arm_targets = replay.hand, replay.arm
    grasp_end, manipulation_end = replay.grasp_end, replay.manipulation_end
    probe_at, release = replay.probe_at, replay.release
    start_time = sim.data.time
    done = 0
    grip = released_at = None
    for i, begin in enumerate(change_steps):
        if begin >= total:
            break
        stop = total if i + 1 == len(change_steps) else min(total, int(change_steps[i + 1]))
        if grasp_end is not None and i == grasp_end:
            sim.mark_grasped()
        if manipulation_end is not None and i == manipulation_end:
            sim.mark_manipulated()
        if release is not None and (
            i == release.start if release.start is not None else sim.object_lifted()
        ):
            sim.release_hand(release.joints)
            released_at = float(sim.data.time)
            release = None
        if probe_at is not None and i == probe_at:
            grip = sim.grip_force()
        sim.step_to(
            hand_targets[i],
            None if arm_targets is None else arm_targets[i],
            stop - max(begin, done),
        )
        done = stop
    if done < total:
        sim.step(total - done)
    return ReplayResult(
        sim.task, float(sim.data.time - start_time), sim.warnings(), grip, released_at
    )

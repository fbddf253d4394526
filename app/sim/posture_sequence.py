"""Replay a hand posture sequence in a scene and report the task outcome.

This is what the success-rate evaluation uses: the (possibly synergy-approximated)
postures of a demonstration become the hand's servo targets at their own times, from
the scene's start keyframe, while the arm follows the demonstration's palm path (the
same for every condition); physics runs headless, and the scene's detector says
whether the task succeeded and, if not, why (``TaskStatus.cause``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import mujoco
import numpy as np

from app.sim.engine import replay_engine
from app.sim.replay import SETTLE_SECONDS as SETTLE_SECONDS
from app.sim.replay import Replay as Replay
from app.sim.replay import ReplayResult as ReplayResult
from app.sim.replay import ServoRelease as ServoRelease
from app.sim.replay import prepare_replay as prepare_replay
from app.sim.replay import step_loop as step_loop
from app.sim.replay_tree import replay_tree
from app.sim.rollout_replay import replay_rollout
from app.sim.simulation import Simulation
from app.sim.tasks import TaskStatus
from synergies.datasets.demos import Demo, manipulate_span


def replay_postures(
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
    engine: str | None = None,
) -> ReplayResult:
    """Drive ``sim`` (already at its start) through ``postures`` sampled at ``t``.

    Targets are held piecewise constant between samples (a 100 Hz glove stream is
    like this). ``seconds`` caps the simulated time. ``palm_offset`` (n, 3) moves the
    arm along the demonstration's palm path (IK, see ``arm_path``); ``grasp_end`` is
    the sample where the grasp phase ends, from which the object's drift counts;
    ``manipulation_end`` where the final hold begins (success needs 1 s of it);
    ``probe_at`` the sample at whose start the grip force is measured; ``release``
    takes the force away from hand servos (``app.sim.perturb``).

    ``engine``: ``rollout`` (the default: ``mujoco.rollout`` steps the whole control
    sequence in C, the detectors run on the recorded states; ``app.sim.rollout_replay``)
    or ``loop`` (the step loop); None reads ``FDMS_REPLAY``. Both give the same result.
    A simulation with observers always replays in the step loop.
    """
    replay = prepare_replay(
        sim,
        t,
        postures,
        settle=settle,
        seconds=seconds,
        palm_offset=palm_offset,
        grasp_end=grasp_end,
        manipulation_end=manipulation_end,
        probe_at=probe_at,
        release=release,
    )
    return run_replay(sim, replay, engine)


def run_replay(sim: Simulation, replay: Replay, engine: str | None = None) -> ReplayResult:
    """``replay`` on ``sim`` by ``engine`` (see :func:`replay_postures`)."""
    if replay_engine(engine) == "rollout" and not sim.observers:
        return replay_rollout(sim, replay)
    return step_loop(sim, replay)


def phase_start(phases: tuple[tuple[str, int], ...], name: str) -> int | None:
    for phase, start in phases:
        if phase == name:
            return int(start)
    return None


def grasp_end_index(phases: tuple[tuple[str, int], ...]) -> int | None:
    """First sample after the grasp phase (the phase after ``grasp``), if any."""
    names = [name for name, _ in phases]
    if "grasp" not in names or names.index("grasp") + 1 >= len(names):
        return None
    return int(phases[names.index("grasp") + 1][1])


def manipulation_end_index(demo: Demo) -> int | None:
    """First sample of the final hold (one past the manipulation), if the demo has one."""
    try:
        _, end = manipulate_span(demo)
    except (KeyError, ValueError):
        return None
    return end if end < len(demo.t) else None


def mid_hold_index(demo: Demo) -> int | None:
    """The middle sample of the final hold, where the grip force is reported."""
    end = manipulation_end_index(demo)
    return None if end is None else (end + len(demo.t)) // 2


def prepare_demo(
    sim: Simulation, demo: Demo, postures: np.ndarray | None = None, **kwargs: Any
) -> Replay:
    """A demonstration's replay, resolved: its arm path, its (or the given) hand
    postures, the grasp's and the manipulation's end from its phases; ``kwargs`` as
    :func:`prepare_replay` takes them."""
    return prepare_replay(
        sim,
        demo.t,
        demo.postures if postures is None else postures,
        palm_offset=demo.palm_offset,
        grasp_end=grasp_end_index(demo.phases),
        manipulation_end=manipulation_end_index(demo),
        **kwargs,
    )


def replay_demo(
    sim: Simulation,
    demo: Demo,
    postures: np.ndarray | None = None,
    *,
    engine: str | None = None,
    **kwargs: Any,
) -> ReplayResult:
    """Replay a demonstration (:func:`prepare_demo`), with the mid-hold grip probe
    unless ``probe_at`` says otherwise."""
    kwargs.setdefault("probe_at", mid_hold_index(demo))
    return run_replay(sim, prepare_demo(sim, demo, postures, **kwargs), engine)


# Changes a simulation's model in memory, given it and its hand's actuator ids (in the
# hand's joint order): a sensitivity variant (``app.evaluation.sensitivity``).
ModelAdjust = Callable[[mujoco.MjModel, np.ndarray], None]


def run_demo(
    scene: str,
    demo: Demo,
    postures: np.ndarray | None = None,
    adjust: ModelAdjust | None = None,
) -> TaskStatus:
    """Fresh ``scene`` from its keyframe, replay ``demo`` (its arm path, ``postures`` or its
    own hand postures), return the status. ``adjust`` changes the model first (in memory:
    a sensitivity variant, ``app.evaluation.sensitivity``)."""
    with Simulation(scene, visuals=False) as sim:
        if adjust is not None:
            adjust(sim.model, sim.hand_actuators)
        # No grip probe: only the status is returned.
        return replay_demo(sim, demo, postures, probe_at=None).status


def run_demos(
    scene: str,
    demo: Demo,
    postures: Sequence[np.ndarray | None],
    adjust: ModelAdjust | None = None,
    threads: int = 1,
) -> list[TaskStatus]:
    """``run_demo`` for each of several hand posture sequences of one demo (None: its
    own), in one simulation: the replays share the physics of their common first
    part (``app.sim.replay_tree``; ``threads`` step its branches). The step loop
    engine (``FDMS_REPLAY=loop``) replays them one by one."""
    if replay_engine() == "loop":
        return [run_demo(scene, demo, p, adjust) for p in postures]
    with Simulation(scene, visuals=False) as sim:
        if adjust is not None:
            adjust(sim.model, sim.hand_actuators)
        replays = [prepare_demo(sim, demo, p) for p in postures]
        return [r.status for r in replay_tree(sim, replays, threads)]

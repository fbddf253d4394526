"""Which replay engine runs: ``rollout`` (the default) or ``loop`` (the baseline).

``rollout``: a replay's control sequence is stepped by ``mujoco.rollout`` and the task
detectors run on the recorded states (``app.sim.rollout_replay``); an evaluation
replays each demonstration's schedules as one tree (``app.sim.replay_tree``), models
are compiled once per process (``app.sim.model``) and arm paths come from the disk
cache (``app.sim.arm_path``).

``FDMS_REPLAY=loop`` replays as the project did before the rollout path: the step loop,
one replay per evaluation job, every model compiled from its MJCF, the arm path's IK
solved in every process. It gives the same results; bench/evaluate.py runs both in one
run to measure what the rollout path gains.
"""

from __future__ import annotations

import os

from synergies.errors import UnknownNameError

ENGINES = ("rollout", "loop")
ENGINE_ENV = "FDMS_REPLAY"


def replay_engine(engine: str | None = None) -> str:
    """``engine``, else ``$FDMS_REPLAY``, else ``rollout``; an unknown name is an error."""
    name = engine if engine is not None else os.environ.get(ENGINE_ENV, "") or "rollout"
    if name not in ENGINES:
        raise UnknownNameError(f"replay engine (${ENGINE_ENV})", name, ENGINES)
    return name


def legacy() -> bool:
    """Is the baseline (``FDMS_REPLAY=loop``) asked for?"""
    return replay_engine() == "loop"

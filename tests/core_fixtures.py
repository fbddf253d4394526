"""The dashboard's core on a real simulation, as several test modules build it."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from app.dashboard.core import TeleopCore
from app.sim.simulation import Simulation
from synergies.database import SynergyDatabase
from synergies.hand import HAND
from synergies.tasks import TaskPlan

RING_PINKY = [HAND.joint_index(j) for j in ("ring_mcp", "ring_pip", "pinky_mcp", "pinky_pip")]


@contextmanager
def teleop_core(
    scene: str, database: SynergyDatabase | None = None, plan: TaskPlan | None = None
) -> Iterator[TeleopCore]:
    """A core on ``scene`` with ``plan`` (default: the switch task's), starting at the
    scene's posture."""
    sim = Simulation(scene)
    core = TeleopCore(
        database or SynergyDatabase.build_default(),
        sim,
        plan or TaskPlan.builtin("switch"),
        start_posture=sim.snapshot().hand_q,
    )
    try:
        yield core
    finally:
        core.close()

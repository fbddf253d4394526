"""What a simulation reports: its whole state (``Simulation.snapshot``) and the light
per-frame poses a viewer draws and a recorder writes (``Simulation.poses``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.sim.tasks import TaskStatus
from synergies.hand import HAND


@dataclass(frozen=True)
class SimState:
    time: float
    hand_q: np.ndarray  # (n,) the hand's joints (10 on the paper's hand)
    arm_q: np.ndarray  # (6,)
    hand_target: np.ndarray  # (n,) the hand's joints
    arm_target: np.ndarray  # (6,)
    xpos: np.ndarray  # (nbody, 3)
    xquat: np.ndarray  # (nbody, 4) w x y z
    contacts: tuple[tuple[str, str], ...]  # body-name pairs in contact
    task: TaskStatus
    realtime_factor: float | None
    hand_joints: tuple[str, ...] = HAND.joints  # the names of hand_q (a hand file's)


@dataclass(frozen=True)
class SimPoses:
    """What a viewer draws (and records) each frame: body poses, the joint angles (the
    dashboard's ghost hand rides on the simulated arm) and the task status. A subset of
    ``SimState``; above all it leaves out the contacts' body names, which cost more
    than the rest together and are neither drawn nor recorded."""

    time: float
    hand_q: np.ndarray  # (n,) the hand's joints (10 on the paper's hand)
    arm_q: np.ndarray  # (6,)
    xpos: np.ndarray  # (nbody, 3)
    xquat: np.ndarray  # (nbody, 4) w x y z
    task: TaskStatus
    hand_joints: tuple[str, ...] = HAND.joints  # the names of hand_q (a hand file's)

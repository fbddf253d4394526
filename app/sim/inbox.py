"""The simulation's inbox: servo targets and task marks that must not wait for the physics.

The dashboard's live loop must never wait for the simulation's lock: a physics thread
that is behind real time steps back to back, releasing the lock only between slices,
and a waiting thread rarely wins it (0.2-0.7 s waits with eight tabs, bench/load.py).
So targets and the grasp and manipulation marks are put here, under a lock of their
own that is never held across anything but an assignment, and the simulation takes
them all at once while it holds its lock: at once when that is free, otherwise at the
start of the next step (``Simulation._apply_pending``).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class Pending:
    """What was put in since the last take: the newest targets (None: none) and
    whether the grasp and the manipulation's end were marked."""

    hand: np.ndarray | None = None
    arm: np.ndarray | None = None
    grasp_mark: bool = False
    manipulated_mark: bool = False


NOTHING = Pending()


class Inbox:
    """Newest-wins slots for the hand and arm targets, and the two marks."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pending = NOTHING

    def put_hand(self, q: np.ndarray) -> None:
        with self._lock:
            self._pending = replace(self._pending, hand=q)

    def put_arm(self, q: np.ndarray) -> None:
        with self._lock:
            self._pending = replace(self._pending, arm=q)

    def mark_grasped(self) -> None:
        with self._lock:
            self._pending = replace(self._pending, grasp_mark=True)

    def mark_manipulated(self) -> None:
        with self._lock:
            self._pending = replace(self._pending, manipulated_mark=True)

    def take(self) -> Pending:
        """Everything put in since the last take (or clear), and empty the inbox."""
        with self._lock:
            pending, self._pending = self._pending, NOTHING
        return pending

    def clear(self) -> None:
        with self._lock:
            self._pending = NOTHING

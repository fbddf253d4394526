"""Embedded default data (synthetic; see docs/data.md).

* :data:`FEIX_GRASPS` -- the 33 Feix grasps as authored 10-joint target postures;
* :func:`grasp_trajectories` -- one 100 Hz flat-to-grasp trajectory per grasp, seeded;
* :func:`grasp_set` -- the grasp posture set X^g: all trajectory frames with
  overlapping postures removed (what the grasp synergy and every FDMS are fitted on);
* :mod:`synergies.datasets.demos` -- task demonstrations (scissors, switch, spray, pen).
* :mod:`synergies.datasets.controls` -- their negative controls (broken, loosened, grasp-only).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from synergies.datasets.feix import FEIX_GRASPS, Grasp, grasp_targets
from synergies.datasets.trajectories import RATE_HZ, reach_trajectory
from synergies.hand import HAND, HandDescription

GRASP_SEED = 20240601
# Postures closer than this (max-abs, radians) to one already kept are "overlapping":
# mostly the shared flat start and the holds, which would otherwise dominate the PCA.
OVERLAP_TOLERANCE_RAD = 0.02

__all__ = [
    "FEIX_GRASPS",
    "Grasp",
    "RATE_HZ",
    "grasp_targets",
    "grasp_trajectories",
    "grasp_set",
    "hand_grasp_set",
    "default_task_training_sets",
]


@lru_cache(maxsize=4)
def _trajectories(seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    start = HAND.flat_posture()
    out = []
    for grasp in FEIX_GRASPS:
        trajectory = reach_trajectory(start, grasp.posture, rng)
        trajectory.setflags(write=False)
        out.append(trajectory)
    return tuple(out)


def grasp_trajectories(seed: int = GRASP_SEED) -> tuple[np.ndarray, ...]:
    """One (n_i, 10) trajectory per Feix grasp, in taxonomy order, at 100 Hz."""
    return _trajectories(seed)


def remove_overlapping(
    postures: np.ndarray, tolerance: float = OVERLAP_TOLERANCE_RAD
) -> np.ndarray:
    """Keep a posture only if it differs by more than ``tolerance`` from every kept one."""
    # Bucket on a grid of the tolerance so each posture is compared with few others.
    kept: list[np.ndarray] = []
    buckets: dict[tuple[int, ...], list[int]] = {}
    for posture in postures:
        key = tuple(np.floor(posture / tolerance).astype(int))
        neighbours = [
            index
            for offset in ((0,), (-1,), (1,))
            for index in buckets.get(tuple(k + offset[0] for k in key), [])
        ]
        if any(np.max(np.abs(kept[i] - posture)) <= tolerance for i in neighbours):
            continue
        buckets.setdefault(key, []).append(len(kept))
        kept.append(posture)
    return np.array(kept)


@lru_cache(maxsize=4)
def _grasp_set(seed: int) -> np.ndarray:
    data = remove_overlapping(np.vstack(_trajectories(seed)))
    data.setflags(write=False)
    return data


def grasp_set(seed: int = GRASP_SEED) -> np.ndarray:
    """X^g: the grasp posture set, (n, 10)."""
    return _grasp_set(seed)


def hand_grasp_set(hand: HandDescription = HAND, seed: int = GRASP_SEED) -> np.ndarray:
    """The grasp posture set of ``hand``: X^g mapped through its hand mapping (the
    joint-space map), with postures that the map made overlap removed again. For the
    paper's hand (no mapping) it is :func:`grasp_set` itself."""
    human = grasp_set(seed)
    if hand.mapping is None:
        return human
    return remove_overlapping(hand.from_human(human))


def default_task_training_sets() -> dict[str, list[np.ndarray]]:
    """Training demonstrations per task (``<task>-train-*``) from the embedded demos."""
    from synergies.datasets import demos

    sets: dict[str, list[np.ndarray]] = {}
    for name in demos.demo_names():
        task, split, _ = name.rsplit("-", 2)
        if split == "train":
            sets.setdefault(task, []).append(demos.load_demo(name).postures)
    return sets

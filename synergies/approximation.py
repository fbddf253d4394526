"""Approximating a recorded posture sequence by a synergy schedule.

The paper evaluates a synergy by replaying evaluation sequences X^E "approximated
by the synergy" on the hand and counting task successes. A *schedule* says which
synergy and how many PCs to use from which sample on -- one entry for a single
synergy, two for the switch task (grasp synergy, then FDMS ``MFFFF`` from the
press phase on). Every frame is projected the way the live pipeline does it, through
a :class:`~synergies.switching.SynergySwitcher`, so F fingers lock at the
approximated posture of the switch and the switch is bumpless.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synergies.database import SynergyDatabase
from synergies.errors import FdmsError
from synergies.switching import DEFAULT_BLEND_SECONDS, SynergySwitcher


@dataclass(frozen=True)
class ScheduleEntry:
    start_index: int  # first sample this synergy is used for
    synergy: str
    pcs: int


def approximate_sequence(
    database: SynergyDatabase,
    t: np.ndarray,
    postures: np.ndarray,
    schedule: tuple[ScheduleEntry, ...],
    *,
    lock_posture: np.ndarray | None = None,
    blend_seconds: float = DEFAULT_BLEND_SECONDS,
) -> np.ndarray:
    """(n, 10) approximated postures; ``lock_posture`` defaults to the first frame."""
    data = np.asarray(postures, dtype=float)
    times = np.asarray(t, dtype=float)
    if data.ndim != 2 or times.shape != (data.shape[0],):
        raise FdmsError(f"need t (n,) and postures (n, 10), got {times.shape} and {data.shape}")
    if not schedule or schedule[0].start_index != 0:
        raise FdmsError("schedule must start at sample 0")
    starts = [entry.start_index for entry in schedule]
    if starts != sorted(starts) or len(set(starts)) != len(starts):
        raise FdmsError(f"schedule start indices must increase, got {starts}")
    first = schedule[0]
    lock = data[0] if lock_posture is None else np.asarray(lock_posture, dtype=float)
    switcher = SynergySwitcher(
        database, first.synergy, first.pcs, lock, t=float(times[0]), blend_seconds=blend_seconds
    )
    out = np.empty_like(data)
    upcoming = list(schedule[1:])
    for index in range(data.shape[0]):
        if upcoming and index == upcoming[0].start_index:
            entry = upcoming.pop(0)
            switcher.activate(entry.synergy, entry.pcs, switcher.last_target, float(times[index]))
        out[index] = switcher.project(data[index], float(times[index])).target
    return out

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


def _inputs(
    t: np.ndarray, postures: np.ndarray, lock_posture: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    data = np.asarray(postures, dtype=float)
    times = np.asarray(t, dtype=float)
    if data.ndim != 2 or times.shape != (data.shape[0],):
        raise FdmsError(f"need t (n,) and postures (n, 10), got {times.shape} and {data.shape}")
    lock = data[0] if lock_posture is None else np.asarray(lock_posture, dtype=float)
    return data, times, lock


def _check(schedule: tuple[ScheduleEntry, ...]) -> None:
    if not schedule or schedule[0].start_index != 0:
        raise FdmsError("schedule must start at sample 0")
    starts = [entry.start_index for entry in schedule]
    if starts != sorted(starts) or len(set(starts)) != len(starts):
        raise FdmsError(f"schedule start indices must increase, got {starts}")


def _project(
    switcher: SynergySwitcher,
    data: np.ndarray,
    times: np.ndarray,
    upcoming: list[ScheduleEntry],
    out: np.ndarray,
    start: int,
    stop: int,
    *,
    together: bool = False,
) -> None:
    """Samples ``start..stop-1`` through ``switcher``, switching as ``upcoming`` says:
    one target after another as a live stream meets them, or (``together``) each
    stretch between switches in one ``SynergySwitcher.targets`` call, the same bits."""
    index = start
    while index < stop:
        if upcoming and index == upcoming[0].start_index:
            entry = upcoming.pop(0)
            switcher.activate(entry.synergy, entry.pcs, switcher.last_target, float(times[index]))
        if not together:
            out[index] = switcher.target(data[index], float(times[index]))
            index += 1
            continue
        end = stop
        if upcoming and index < upcoming[0].start_index < stop:
            end = upcoming[0].start_index
        out[index:end] = switcher.targets(data[index:end], times[index:end])
        index = end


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
    data, times, lock = _inputs(t, postures, lock_posture)
    _check(schedule)
    first = schedule[0]
    switcher = SynergySwitcher(
        database, first.synergy, first.pcs, lock, t=float(times[0]), blend_seconds=blend_seconds
    )
    out = np.empty_like(data)
    _project(switcher, data, times, list(schedule[1:]), out, 0, data.shape[0])
    return out


def approximate_sequences(
    database: SynergyDatabase,
    t: np.ndarray,
    postures: np.ndarray,
    schedules: list[tuple[ScheduleEntry, ...]],
    *,
    lock_posture: np.ndarray | None = None,
    blend_seconds: float = DEFAULT_BLEND_SECONDS,
) -> list[np.ndarray]:
    """``approximate_sequence`` of each schedule, the same to the bit. Schedules with
    the same first entry project every sample alike until they switch: that stretch
    is projected once, and the switcher's state is forked where each one switches.
    Between switches the samples are projected together (``_project``);
    ``approximate_sequence`` takes them one by one, as the baseline engine did."""
    data, times, lock = _inputs(t, postures, lock_posture)
    for schedule in schedules:
        _check(schedule)
    n = data.shape[0]
    out: list[np.ndarray | None] = [None] * len(schedules)
    groups: dict[ScheduleEntry, list[int]] = {}
    for i, schedule in enumerate(schedules):
        groups.setdefault(schedule[0], []).append(i)

    def switch_at(i: int) -> int:
        return min(schedules[i][1].start_index, n) if len(schedules[i]) > 1 else n

    for first, members in groups.items():
        base = SynergySwitcher(
            database, first.synergy, first.pcs, lock, t=float(times[0]), blend_seconds=blend_seconds
        )
        shared = np.empty_like(data)
        done = 0
        for i in sorted(members, key=switch_at):
            at = switch_at(i)
            _project(base, data, times, [], shared, done, at, together=True)
            done = at
            result = np.empty_like(data)
            result[:at] = shared[:at]
            _project(base.fork(), data, times, list(schedules[i][1:]), result, at, n, together=True)
            out[i] = result
    return [r for r in out if r is not None]

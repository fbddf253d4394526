"""Why a sample was dropped, and a thread-safe tally of drops by reason.

Every stage that refuses input (a parser, the sample gate, the queue, the pipeline)
counts into a :class:`DropCounter` instead of raising: bad input from the outside
world must never stop the stream, and the counts are what the dashboard and the
``fdms project`` summary show.
"""

from __future__ import annotations

import threading
from enum import Enum


class DropReason(str, Enum):
    NAN = "nan"
    INF = "inf"
    WRONG_LENGTH = "wrong_length"
    OUT_OF_RANGE = "out_of_range"
    INVALID_BYTE = "invalid_byte"
    TRUNCATED = "truncated"
    GARBAGE = "garbage"
    BACKWARD_TIMESTAMP = "backward_timestamp"
    DUPLICATE_TIMESTAMP = "duplicate_timestamp"
    MISSING_STAMP = "missing_stamp"  # no timestamp, from a sender that stamps its samples
    UNKNOWN_JOINT_NAMES = "unknown_joint_names"
    BURST_OVERFLOW = "burst_overflow"
    NO_HAND = "no_hand"  # a camera frame with no hand in it: the hand holds its posture


class DropCounter:
    """Counts of dropped samples by reason; safe to bump from a reader thread."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._counts: dict[DropReason, int] = {}

    def add(self, reason: DropReason, n: int = 1) -> None:
        with self._lock:
            self._counts[reason] = self._counts.get(reason, 0) + n

    def total(self) -> int:
        with self._lock:
            return sum(self._counts.values())

    def snapshot(self) -> dict[str, int]:
        """Reason name -> count, only reasons seen, in the enum's order."""
        with self._lock:
            return {r.value: self._counts[r] for r in DropReason if r in self._counts}


def merge_drops(*parts: dict[str, int]) -> dict[str, int]:
    merged: dict[str, int] = {}
    for part in parts:
        for reason, n in part.items():
            merged[reason] = merged.get(reason, 0) + n
    order = [r.value for r in DropReason]
    return {
        r: merged[r] for r in sorted(merged, key=lambda r: order.index(r) if r in order else 99)
    }

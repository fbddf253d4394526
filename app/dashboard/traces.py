"""A fixed-size history of input vs projected hand postures for the live plots."""

from __future__ import annotations

import threading

import numpy as np

from synergies.hand import HAND

DEFAULT_TRACE_SECONDS = 5.0
DEFAULT_TRACE_CAPACITY = 500  # 5 s at 100 Hz


class TraceBuffer:
    """Ring buffer of ``(t, input posture, projected target)``; thread-safe.

    The stream loop appends at the sample rate; the plots read a copy at ~10 Hz.
    ``version`` increases with every append so a reader can tell whether anything new
    arrived since it last drew.
    """

    def __init__(
        self, capacity: int = DEFAULT_TRACE_CAPACITY, *, n_joints: int = HAND.n_joints
    ) -> None:
        self._lock = threading.Lock()
        self._t = np.zeros(capacity)
        self._raw = np.zeros((capacity, n_joints))
        self._projected = np.zeros((capacity, n_joints))
        self._count = 0
        self._next = 0
        self.version = 0

    @property
    def capacity(self) -> int:
        return len(self._t)

    def append(self, t: float, raw: np.ndarray, projected: np.ndarray) -> None:
        with self._lock:
            i = self._next
            self._t[i] = t
            self._raw[i] = raw
            self._projected[i] = projected
            self._next = (i + 1) % self.capacity
            self._count = min(self._count + 1, self.capacity)
            self.version += 1

    def clear(self) -> None:
        with self._lock:
            self._count = 0
            self._next = 0
            self.version += 1

    def snapshot(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t (n,), raw (n, 10), projected (n, 10))`` oldest first."""
        with self._lock:
            n = self._count
            order = (np.arange(n) + self._next - n) % self.capacity
            return self._t[order].copy(), self._raw[order].copy(), self._projected[order].copy()

    def __len__(self) -> int:
        return self._count


def rms_error(raw: np.ndarray, projected: np.ndarray) -> np.ndarray:
    """Per-sample RMS over the 10 joints of input minus projection (rad)."""
    diff = np.atleast_2d(raw) - np.atleast_2d(projected)
    return np.sqrt(np.mean(diff * diff, axis=1))

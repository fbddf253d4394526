"""Sample-to-target latency: a ring of the most recent measurements, percentiles on demand."""

from __future__ import annotations

import numpy as np

WINDOW = 10_000


class LatencyStats:
    def __init__(self, window: int = WINDOW) -> None:
        self._ring = np.zeros(window)
        self._n = 0

    def add(self, seconds: float) -> None:
        self._ring[self._n % self._ring.shape[0]] = seconds
        self._n += 1

    @property
    def count(self) -> int:
        return self._n

    def percentiles_ms(self) -> dict[str, float | None]:
        """``{"p50": ms, "p99": ms}`` over the window; None before the first sample."""
        if self._n == 0:
            return {"p50": None, "p99": None}
        data = self._ring[: min(self._n, self._ring.shape[0])] * 1e3
        p50, p99 = np.percentile(data, [50, 99])
        return {"p50": round(float(p50), 4), "p99": round(float(p99), 4)}

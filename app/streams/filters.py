"""Optional low-pass filter on the retargeted posture (first-order, per joint).

A one-pole IIR whose coefficient follows the real interval between samples, so a
stream that jitters or skips still gets the same cutoff: ``a = 1 - exp(-2 pi fc dt)``.
"""

from __future__ import annotations

import math

import numpy as np


class LowPass:
    def __init__(self, cutoff_hz: float) -> None:
        if not cutoff_hz > 0:
            raise ValueError("cutoff must be positive")
        self.cutoff_hz = cutoff_hz
        self._state: np.ndarray | None = None
        self._last_t: float | None = None

    def reset(self) -> None:
        self._state, self._last_t = None, None

    def __call__(self, x: np.ndarray, t: float) -> np.ndarray:
        if self._state is None or self._last_t is None:
            self._state, self._last_t = x.copy(), t
            return self._state.copy()
        dt = max(t - self._last_t, 0.0)
        self._last_t = t
        a = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * dt)
        self._state = self._state + a * (x - self._state)
        return self._state.copy()

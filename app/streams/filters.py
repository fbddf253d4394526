"""Optional low-pass filter on the retargeted posture (first-order, per joint).

A one-pole IIR whose coefficient follows the real interval between samples, so a
stream that jitters or skips still gets the same cutoff: ``a = 1 - exp(-2 pi fc dt)``.

The cutoff must be a finite number of Hz above 0 and, when the stream's sample rate
is known, below its Nyquist frequency (half the rate): a cutoff there filters nothing,
so asking for it is a mistake, refused with :class:`FilterError` (exit 2 in the CLI).
"""

from __future__ import annotations

import math

import numpy as np

from synergies.errors import FdmsError


class FilterError(FdmsError):
    """A low-pass cutoff that is not a frequency the stream can be filtered at."""


def check_cutoff(cutoff_hz: float, rate_hz: float | None = None, what: str = "low-pass") -> float:
    """``cutoff_hz`` as a float, or :class:`FilterError` naming the valid range."""
    if isinstance(cutoff_hz, bool) or not isinstance(cutoff_hz, (int, float)):
        raise FilterError(f"{what} cutoff must be a number of Hz, got {cutoff_hz!r}")
    cutoff = float(cutoff_hz)
    if not (math.isfinite(cutoff) and cutoff > 0):
        raise FilterError(f"{what} cutoff must be a positive number of Hz, got {cutoff:g}")
    if rate_hz is not None and rate_hz > 0 and cutoff >= rate_hz / 2:
        raise FilterError(
            f"{what} cutoff {cutoff:g} Hz is at or above the Nyquist frequency "
            f"({rate_hz / 2:.4g} Hz) of a {rate_hz:.4g} Hz stream; use a cutoff below "
            f"{rate_hz / 2:.4g} Hz"
        )
    return cutoff


class LowPass:
    def __init__(self, cutoff_hz: float, rate_hz: float | None = None) -> None:
        self.cutoff_hz = check_cutoff(cutoff_hz, rate_hz)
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

"""Filters on the retargeted posture: an optional first-order low-pass (gloves) and a
One-Euro filter (the camera's keypoints), both per joint.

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


class OneEuro:
    """One-Euro filter (Casiez, Roussel and Vogel, CHI 2012), per joint.

    A low-pass whose cutoff rises with the speed of the signal: ``fc = min_cutoff +
    beta * |dx/dt|`` (the derivative itself low-passed at ``d_cutoff``). A held hand
    gets a low cutoff, so the camera's frame-to-frame jitter is smoothed away; a moving
    one a high cutoff, so it lags little. Like :class:`LowPass` the coefficients follow
    the real interval between samples, so a stream that skips frames is filtered the
    same; ``reset`` forgets the state (after a dropout the hand starts where it is).
    """

    def __init__(self, min_cutoff_hz: float = 1.5, beta: float = 0.5, d_cutoff_hz: float = 1.0):
        self.min_cutoff_hz = check_cutoff(min_cutoff_hz, what="One-Euro min")
        self.d_cutoff_hz = check_cutoff(d_cutoff_hz, what="One-Euro derivative")
        if not (math.isfinite(beta) and beta >= 0):
            raise FilterError(f"One-Euro beta must be a number >= 0, got {beta!r}")
        self.beta = float(beta)
        self._x: np.ndarray | None = None
        self._dx: np.ndarray | None = None
        self._last_t: float | None = None

    def reset(self) -> None:
        self._x, self._dx, self._last_t = None, None, None

    @staticmethod
    def _alpha(cutoff: np.ndarray | float, dt: float) -> np.ndarray | float:
        tau = 1.0 / (2.0 * math.pi * cutoff)
        return 1.0 / (1.0 + tau / dt)

    def __call__(self, x: np.ndarray, t: float) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self._x is None or self._dx is None or self._last_t is None:
            self._x, self._dx, self._last_t = x.copy(), np.zeros_like(x), t
            return x.copy()
        dt = t - self._last_t
        if dt <= 0:
            return self._x.copy()  # a repeated timestamp: nothing new to filter
        self._last_t = t
        dx = (x - self._x) / dt
        self._dx = self._dx + self._alpha(self.d_cutoff_hz, dt) * (dx - self._dx)
        cutoff = self.min_cutoff_hz + self.beta * np.abs(self._dx)
        self._x = self._x + self._alpha(cutoff, dt) * (x - self._x)
        return self._x.copy()

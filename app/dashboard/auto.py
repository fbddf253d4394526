"""Automatic FDMS selection in the dashboard: the selector on the live pipeline.

:class:`AutoMode` owns the :class:`~synergies.auto.AutoSwitcher` the core attaches to
its pipeline (every glove sample goes through the selector, its switches go to the
core's switcher, bumplessly) and a short history of the posterior for the panel's
plot. With the sliders there is no motion to observe: the unit stays where it is.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from app.streams.pipeline import Pipeline, PipelineOutput
from synergies.auto import AutoSwitcher
from synergies.selection import SelectorModel
from synergies.switching import SynergySwitcher

AUTO = "auto"  # the synergy selection "Auto (Markov)"
HISTORY_SAMPLES = 400  # 4 s of a 100 Hz glove in the posterior plot
TOP_UNITS = 3


@dataclass(frozen=True)
class AutoView:
    unit: str
    p: float
    hold: bool
    top: tuple[tuple[str, float], ...]  # the most probable units, best first


class AutoMode:
    def __init__(
        self,
        switcher: SynergySwitcher,
        model: SelectorModel,
        t: float,
        pcs: int | Mapping[str, int] | None = None,
    ) -> None:
        self.auto = AutoSwitcher(switcher, model, pcs, t=t)
        self._t: deque[float] = deque(maxlen=HISTORY_SAMPLES)
        self._p: deque[np.ndarray] = deque(maxlen=HISTORY_SAMPLES)
        self.version = 0
        self._last_unit = self.auto.selector.unit

    def restarted(self, t: float) -> AutoMode:
        """A fresh selector (a new source: a new time base and window), same PCs and hold."""
        mode = AutoMode(self.auto.switcher, self.auto.selector.model, t, self.auto.pcs_setting)
        mode.set_hold(self.hold)
        return mode

    def attach(self, pipeline: Pipeline | None) -> None:
        if pipeline is not None:
            pipeline.auto = self.auto

    @staticmethod
    def detach(pipeline: Pipeline | None) -> None:
        if pipeline is not None:
            pipeline.auto = None

    @property
    def hold(self) -> bool:
        return self.auto.selector.hold

    def set_hold(self, hold: bool) -> None:
        self.auto.selector.hold = bool(hold)

    def set_pcs(self, pcs: int) -> None:
        self.auto.set_pcs(pcs)

    def observe(self, out: PipelineOutput) -> bool:
        """Keep the posterior of a projected sample; True when the unit changed."""
        selector = self.auto.selector
        self._t.append(out.t)
        self._p.append(selector.posterior)
        self.version += 1
        changed = selector.unit != self._last_unit
        self._last_unit = selector.unit
        return changed

    def view(self) -> AutoView:
        selector = self.auto.selector
        return AutoView(selector.unit, selector.p, selector.hold, tuple(selector.top(TOP_UNITS)))

    def leading(self, k: int) -> tuple[np.ndarray, list[tuple[str, np.ndarray]]]:
        """Seconds before now and the posterior history of the ``k`` units that led the
        most over the shown window (highest peak; a plot's lines then keep their units
        while the instantaneous ranking flickers), best now first."""
        units = self.auto.selector.units
        if len(self._t) < 2:
            return np.zeros(2), [(u, np.zeros(2)) for u, _ in self.view().top[:k]]
        t = np.array(self._t)
        p = np.array(self._p)
        peak = np.argsort(-p.max(axis=0), kind="stable")[:k]
        chosen = sorted(peak, key=lambda j: -p[-1, j])
        return t - t[-1], [(units[j], p[:, j]) for j in chosen]

    def series(self) -> tuple[np.ndarray, list[tuple[str, np.ndarray]]]:
        """Seconds before now, and the posterior history of the currently top units."""
        units = self.auto.selector.units
        if len(self._t) < 2:
            return np.zeros(2), [(u, np.zeros(2)) for u, _ in self.view().top]
        t = np.array(self._t)
        p = np.array(self._p)
        return t - t[-1], [(u, p[:, units.index(u)]) for u, _ in self.view().top]

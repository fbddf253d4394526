"""Automatic FDMS selection driving the Switching Synergy Framework.

:class:`AutoSwitcher` feeds every posture to a :class:`~synergies.selection.UnitSelector`
and, when it switches, activates the unit's synergy on the
:class:`~synergies.switching.SynergySwitcher` -- so each automatic switch is bumpless
like a manual one (F fingers lock at the current target, the blend hides the rest).

PCs per unit: a number K (each unit gets ``min(K, its PCs)``), or by default the
paper's choices (:data:`PAPER_PCS`: the PCs each unit has in the built-in task plans;
2 for a unit no plan uses); a dashboard gives those of its plan (:func:`plan_pcs`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from synergies.errors import FdmsError
from synergies.selection import Selection, SelectorModel, UnitSelector, synergy_for_unit
from synergies.selection_fit import phase_unit
from synergies.switching import Projection, SynergySwitcher
from synergies.tasks import BUILTIN_PLANS, TaskPlan

DEFAULT_UNIT_PCS = 2


def _paper_pcs() -> dict[str, int]:
    pcs: dict[str, int] = {}
    for task in BUILTIN_PLANS:
        for phase in TaskPlan.builtin(task).phases:
            unit = phase_unit(phase.synergy)
            pcs[unit] = max(pcs.get(unit, 0), phase.pcs)
    return pcs


# MMMMM 2 (the grasp phases), MFFFF 2 (switch, pen), MMMFF 4 (scissors), FMFFF 1 (spray).
PAPER_PCS: dict[str, int] = _paper_pcs()


def plan_pcs(plan: TaskPlan) -> dict[str, int]:
    """PCs per unit for automatic selection beside ``plan``: the plan's own for the units
    it uses (a scene's plan may grasp with more PCs than the paper's, see
    ``TaskPlan.for_scene``), the paper's choices for the rest."""
    return {**PAPER_PCS, **{phase_unit(phase.synergy): phase.pcs for phase in plan.phases}}


class AutoSwitcher:
    def __init__(
        self,
        switcher: SynergySwitcher,
        model: SelectorModel,
        pcs: int | Mapping[str, int] | None = None,
        *,
        t: float = 0.0,
    ) -> None:
        if isinstance(pcs, int) and (isinstance(pcs, bool) or pcs < 1):
            raise FdmsError(f"automatic selection needs PCs >= 1, got {pcs}")
        self.switcher = switcher
        self.selector = UnitSelector(model, t=t)
        self._pcs = PAPER_PCS if pcs is None else pcs
        self.last: Selection | None = None
        self._activate(self.selector.unit, t)

    @property
    def pcs_setting(self) -> int | Mapping[str, int]:
        """What PCs were asked for: one number for every unit, or a count per unit."""
        return self._pcs

    def set_pcs(self, pcs: int) -> None:
        """From now on every unit gets ``min(pcs, its PCs)`` (the operator's PC choice)."""
        if isinstance(pcs, bool) or pcs < 1:
            raise FdmsError(f"automatic selection needs PCs >= 1, got {pcs}")
        self._pcs = int(pcs)

    def pcs_for(self, unit: str) -> int:
        synergy = self.switcher.database.get(synergy_for_unit(unit))
        wanted = self._pcs if isinstance(self._pcs, int) else self._pcs.get(unit, DEFAULT_UNIT_PCS)
        return max(1, min(wanted, synergy.max_pcs))

    def _activate(self, unit: str, t: float) -> None:
        synergy = synergy_for_unit(unit)
        self.switcher.activate(synergy, self.pcs_for(unit), self.switcher.last_target, t)

    def project(self, posture: np.ndarray, t: float) -> tuple[Projection, Selection]:
        selection = self.selector.update(posture, t)
        if selection.switched:
            self._activate(selection.unit, t)
        self.last = selection
        return self.switcher.project(posture, t), selection

    def resync(self, t: float) -> None:
        """After the operator changed the switcher by hand: the selector follows it."""
        unit = self.switcher.unit.code
        if unit in self.selector.units:
            self.selector.force(unit, t)


def approximate_with_selector(
    switcher: SynergySwitcher,
    model: SelectorModel,
    t: np.ndarray,
    postures: np.ndarray,
    pcs: int | Mapping[str, int] | None = None,
) -> tuple[np.ndarray, list[str]]:
    """(n, 10) targets of a sequence under automatic selection, and the unit per sample."""
    auto = AutoSwitcher(switcher, model, pcs, t=float(t[0]))
    out = np.empty_like(np.asarray(postures, dtype=float))
    units = []
    for i, (ti, qi) in enumerate(zip(t, postures, strict=True)):
        projection, selection = auto.project(qi, float(ti))
        out[i] = projection.target
        units.append(selection.unit)
    return out, units

"""Synergy changes asked for while a replay drives the scene, kept for its next start.

A switch is bumpless for the *hand* (F fingers lock where they are, the rest blends in
0.25 s), but not for the *task*: Ring and Pinky set to F during the reach lock them
open, and the hand that arrives at the handle with them sticking out knocks it off its
pedestal; a phase stepped ahead during the reach does the same with four fingers. So
while a demonstration or a recorded session drives the arm through a scene with a
task object, a change of synergy, unit, PC count or phase is *deferred*: it waits here,
the Synergy panel says so (what, and in how many seconds), and it is applied the
moment the replay starts over — its next loop, a jump back to its start, Reset scene,
or the panel's *Apply now* (which restarts the replay) — with the scene back at its
start, so the whole run is made with the new choice.

The changes are kept as the operations asked for, in order, and applied in order;
:func:`predicted_unit` says which unit they lead to, for the M/F controls.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.dashboard.auto import AUTO

SELECT, FINGER, PCS, PHASE = "synergy", "finger", "pcs", "phase"
MAX_PENDING = 64  # a tab clicking for minutes keeps the last changes, not all of them


@dataclass(frozen=True)
class Change:
    kind: str  # SELECT, FINGER, PCS or PHASE
    # The selection; (finger, "M"/"F"[, the whole unit it makes]); the PC count; the
    # phase step (+1 / -1).
    value: object

    def describe(self, label: dict[str, str]) -> str:
        if self.kind == SELECT:
            return label.get(str(self.value), str(self.value))
        if self.kind == FINGER:
            finger, role, *_ = self.value  # type: ignore[misc]
            return f"{str(finger).capitalize()} → {role}"
        if self.kind == PCS:
            return f"{self.value} PCs"
        step = int(self.value)  # type: ignore[call-overload]
        return "previous phase" if step < 0 else "next phase"


class PendingChanges:
    def __init__(self) -> None:
        self._changes: list[Change] = []

    def __bool__(self) -> bool:
        return bool(self._changes)

    def add(self, kind: str, value: object) -> None:
        if kind == PCS:  # only the last PC count counts
            self._changes = [c for c in self._changes if c.kind != PCS]
        self._changes.append(Change(kind, value))
        del self._changes[:-MAX_PENDING]

    def take(self) -> list[Change]:
        changes, self._changes = self._changes, []
        return changes

    def clear(self) -> None:
        self._changes = []

    def describe(self, label: dict[str, str]) -> str:
        return ", ".join(c.describe(label) for c in self._changes)

    def predicted_unit(self, unit: str, unit_of: dict[str, str], fingers: tuple[str, ...]) -> str:
        """The M/F code the pending changes lead to from ``unit`` (``unit_of``: the unit
        of each selection, automatic selection keeps the current one; ``fingers``: the
        hand's fingers in the code's order)."""
        for change in self._changes:
            if change.kind == SELECT and change.value != AUTO:
                unit = unit_of.get(str(change.value), unit)
            elif change.kind == FINGER:
                finger, role, *whole = change.value  # type: ignore[misc]
                if whole:
                    unit = str(whole[0])
                elif finger in fingers and len(unit) == len(fingers):
                    i = fingers.index(finger)
                    unit = unit[:i] + str(role) + unit[i + 1 :]
        return unit

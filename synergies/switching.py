"""The Switching Synergy Framework at run time: one active synergy, switched bumplessly.

The switcher holds the active synergy, its number of PCs, and the lock values of the
F fingers. Every switch -- another synergy, another unit, another PC count, the
next task phase -- is bumpless:

* the F fingers lock at the current hand posture, so they do not move;
* the new coordinates start at the projection of the current posture;
* the first target the new synergy produces (from the next input posture, or from
  the coordinates) is compared with the last target of the old one; that
  difference -- what the new synergy expresses differently -- is kept as an offset
  and blended out linearly over ``blend_seconds``, so no M joint jumps either.

Time ``t`` (seconds, any monotonic clock -- sample timestamps in replays) drives the
blend, which keeps a replay deterministic.
"""

from __future__ import annotations

import copy
from collections import deque
from dataclasses import dataclass

import numpy as np

from synergies.database import SynergyDatabase
from synergies.errors import FdmsError
from synergies.synergy import Synergy
from synergies.tasks import Phase, TaskPlan
from synergies.units import FunctionUnit, parse_unit

DEFAULT_BLEND_SECONDS = 0.25
# The switches a switcher remembers (``events``): its consumer, the live recorder,
# reads them as they come, and a sender can force a switch every few samples (the
# automatic selection's dwell is in the sender's own time), so the history is bounded.
EVENTS_KEPT = 256


@dataclass(frozen=True)
class Projection:
    target: (
        np.ndarray
    )  # (n,) hand target (10 on the paper's hand), clamped, F joints exactly the lock values
    coords: np.ndarray  # (k,) synergy coordinates of the input, before clamping


@dataclass(frozen=True)
class SwitchEvent:
    t: float
    synergy: str
    unit: str
    pcs: int
    phase: str | None


class SynergySwitcher:
    def __init__(
        self,
        database: SynergyDatabase,
        synergy: str = "grasp",
        pcs: int | None = None,
        posture: np.ndarray | None = None,
        *,
        t: float = 0.0,
        blend_seconds: float = DEFAULT_BLEND_SECONDS,
    ) -> None:
        if blend_seconds < 0:
            raise FdmsError(f"blend_seconds {blend_seconds} must be >= 0")
        self.database = database
        self.hand = database.hand
        self.blend_seconds = float(blend_seconds)
        self.plan: TaskPlan | None = None
        self.phase_index: int | None = None
        self.events: deque[SwitchEvent] = deque(maxlen=EVENTS_KEPT)  # the last ones
        self.events_total = 0  # every switch ever made, kept or not
        self._active: Synergy = database.get(synergy)
        self._pcs = self._active.check_pcs(self._default_pcs(self._active) if pcs is None else pcs)
        start = self.hand.flat_posture() if posture is None else np.asarray(posture, dtype=float)
        if start.shape != (self.hand.n_joints,):
            raise FdmsError(
                f"start posture must be {self.hand.n_joints} angles (hand "
                f"{self.hand.name!r}), got shape {start.shape}"
            )
        self._lock = start.copy()
        self._last_target = start.copy()
        self._offset = np.zeros(self.hand.n_joints)
        self._offset_pending = False
        self._switch_t = float(t)
        # None: not computed yet (``target``); then they are those of ``_coords_of``.
        self._coords: np.ndarray | None = self._active.coords(start, self._pcs)
        self._coords_of = start
        self._record(t)

    def fork(self) -> SynergySwitcher:
        """An independent copy of this switcher's state (database and synergies shared):
        projecting with one does not change the other."""
        other = copy.copy(self)
        other.events = deque(self.events, maxlen=EVENTS_KEPT)
        other._lock = self._lock.copy()
        other._last_target = self._last_target.copy()
        other._offset = self._offset.copy()
        other._coords = None if self._coords is None else self._coords.copy()
        return other

    # -- state ---------------------------------------------------------------
    @property
    def active(self) -> Synergy:
        return self._active

    @property
    def pcs(self) -> int:
        return self._pcs

    @property
    def unit(self) -> FunctionUnit:
        return self._active.unit

    @property
    def lock_values(self) -> np.ndarray:
        return self._lock.copy()

    @property
    def coords(self) -> np.ndarray:
        """The current coordinates (the last projected or set ones)."""
        if self._coords is None:  # ``target`` left them to be computed on demand
            self._coords = self._active.coords(self._coords_of, self._pcs)
        return self._coords.copy()

    @property
    def last_target(self) -> np.ndarray:
        return self._last_target.copy()

    @property
    def phase(self) -> Phase | None:
        if self.plan is None or self.phase_index is None:
            return None
        return self.plan.phases[self.phase_index]

    def status_line(self) -> str:
        """E.g. ``FDMS MMFFF · 4 joints · 2 PCs``."""
        syn = self._active
        label = {"grasp": "Grasp synergy", "fdms": "FDMS", "task": "Task synergy"}[syn.kind]
        name = syn.unit.code if syn.kind != "task" else f"{syn.name[5:]} {syn.unit.code}"
        return f"{label} {name} · {syn.unit.n_joints} joints · {self._pcs} PCs"

    # -- switching -----------------------------------------------------------
    @staticmethod
    def _default_pcs(synergy: Synergy) -> int:
        return min(2, synergy.max_pcs)

    def activate(
        self, synergy: str | Synergy, pcs: int | None, posture: np.ndarray, t: float
    ) -> None:
        """Switch to ``synergy`` with ``pcs`` PCs (None: keep the count, capped)."""
        new = self.database.get(synergy) if isinstance(synergy, str) else synergy
        if pcs is None:
            pcs = min(self._pcs, new.max_pcs) if self._pcs else self._default_pcs(new)
        new_pcs = new.check_pcs(pcs)
        current = np.asarray(posture, dtype=float)
        if current.shape != (self.hand.n_joints,) or not np.all(np.isfinite(current)):
            raise FdmsError(f"current posture must be {self.hand.n_joints} finite angles")
        self._active, self._pcs = new, new_pcs
        self._lock = current.copy()
        self._coords = new.coords(current, new_pcs)
        self._offset_pending = True
        self._switch_t = float(t)
        self._last_target = self.hand.clamp(current)
        self._record(t)

    def set_pcs(self, pcs: int, posture: np.ndarray, t: float) -> None:
        self.activate(self._active, pcs, posture, t)

    def set_unit(self, unit: str | FunctionUnit, posture: np.ndarray, t: float) -> None:
        """Switch to the FDMS of ``unit`` (rebuilt from the grasp set if not cached)."""
        self.activate(self.database.fdms(parse_unit(unit, self.hand)), None, posture, t)

    def start_plan(self, plan: TaskPlan, posture: np.ndarray, t: float) -> None:
        self.plan = plan
        self.phase_index = 0
        self._enter_phase(posture, t)

    def advance(self, posture: np.ndarray, t: float) -> bool:
        """Go to the next phase; False when already in the last one (or no plan)."""
        if self.plan is None or self.phase_index is None:
            return False
        if self.phase_index + 1 >= len(self.plan.phases):
            return False
        self.phase_index += 1
        self._enter_phase(posture, t)
        return True

    def go_to_phase(self, index: int, posture: np.ndarray, t: float) -> None:
        if self.plan is None:
            raise FdmsError("no task plan is active")
        if not 0 <= index < len(self.plan.phases):
            raise FdmsError(f"phase index {index} out of range 0..{len(self.plan.phases) - 1}")
        self.phase_index = index
        self._enter_phase(posture, t)

    def stop_plan(self) -> None:
        self.plan = None
        self.phase_index = None

    def _enter_phase(self, posture: np.ndarray, t: float) -> None:
        phase = self.phase
        assert phase is not None
        self.activate(phase.synergy, phase.pcs, posture, t)

    def _record(self, t: float) -> None:
        phase = self.phase
        self.events_total += 1
        self.events.append(
            SwitchEvent(
                float(t),
                self._active.name,
                self._active.unit.code,
                self._pcs,
                phase.name if phase else None,
            )
        )

    # -- producing targets ---------------------------------------------------
    def _blend(self, target: np.ndarray, t: float) -> np.ndarray:
        if self._offset_pending:
            self._offset_pending = False
            self._offset = self._last_target - target
            self._switch_t = float(t)
        if not self._offset.any():
            return target
        elapsed = float(t) - self._switch_t
        if self.blend_seconds <= 0.0 or elapsed >= self.blend_seconds:
            self._offset = np.zeros(self.hand.n_joints)
            return target
        weight = 1.0 - max(elapsed, 0.0) / self.blend_seconds
        return self.hand.clamp(target + weight * self._offset)

    def project(self, posture: np.ndarray, t: float) -> Projection:
        """Stream mode: project an input posture onto the active synergy."""
        p = np.asarray(posture, dtype=float)
        target = self.target(p, t)
        self._coords = self._active.coords(p, self._pcs)
        return Projection(target, self._coords.copy())

    def target(self, posture: np.ndarray, t: float) -> np.ndarray:
        """``project(posture, t).target``, the same to the bit, without computing the
        coordinates (an approximation of a whole sequence needs the targets only; the
        ``coords`` property computes them when asked)."""
        p = np.asarray(posture, dtype=float)
        self._coords, self._coords_of = None, p.copy()
        target = self._blend(self._active.project(p, self._pcs, self._lock), t)
        self._last_target = target
        return target

    def targets(self, postures: np.ndarray, times: np.ndarray) -> np.ndarray:
        """``target`` of each posture (n, joints) at its time, in turn: the same to the
        bit, and the same state after. While a switch's offset blends out the targets
        are taken one by one; after it each is a plain projection, and those are
        projected together (``Synergy.project_each``)."""
        p = np.asarray(postures, dtype=float)
        out = np.empty_like(p)
        n = len(p)
        i = 0
        while i < n and (self._offset_pending or self._offset.any()):
            out[i] = self.target(p[i], float(times[i]))
            i += 1
        if i < n:
            out[i:] = self._active.project_each(p[i:], self._pcs, self._lock)
            self._coords, self._coords_of = None, p[-1].copy()
            self._last_target = out[-1].copy()
        return out

    def from_coords(self, coords: np.ndarray, t: float) -> np.ndarray:
        """Slider mode: the hand target for coordinates z of the active synergy."""
        z = np.asarray(coords, dtype=float)
        if z.shape != (self._pcs,):
            raise FdmsError(f"expected {self._pcs} coordinates, got shape {z.shape}")
        self._coords = z.copy()
        target = self._blend(self._active.posture_from_coords(z, self._lock), t)
        self._last_target = target
        return target

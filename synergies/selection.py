"""Automatic FDMS selection: a hidden Markov model over the units, filtered online.

The paper's future work: "construct a Markov process with these 12 FDMSs as states
... selects an appropriate FDMS from observation information". Here

* **states** are the units of the synergy database (the paper's 12 by default);
* **observations** are per-finger motion over a short causal window: the Euclidean
  displacement of each finger's joints between now and ``window_s`` ago
  (:func:`motion_features`). A manipulating finger moves, a fixed one holds;
* **emissions** are per-state, per-finger Student-t densities (4 degrees of freedom:
  heavy tails, so a glitch is not decisive) on ``log(displacement + eps)``,
  fitted on labelled demonstrations (:mod:`synergies.selection_fit`); a unit the
  demonstrations never use gets the pooled "manipulating" / "fixed" distribution of
  each finger and a fitted log-likelihood penalty (its pooled density is narrower than
  a fitted one and would otherwise win on partial motion that the labels call MMMMM);
* **transitions**: stay with probability ``stay`` (per 10 ms, so the hysteresis does
  not depend on the sample rate), else jump to unit j with Kamakura's frequency of j
  (:func:`kamakura_prior`). That matrix is ``stay I + (1 - stay) 1 prior^T``, so one
  prediction step is O(units) instead of a mat-vec.

A window in which no finger moves more than ``activity_rad`` carries no evidence (the
hand holds; which fingers *would* move is unknown), so the posterior is left as it
is -- holding still never switches. A unit is switched to when it leads the
posterior with at least ``switch_p`` and the active unit has been active for
``dwell_s``. NaN postures, times that do not increase and gaps longer than the
window restart the window instead of producing evidence.

Fitted on data: emissions, ``stay``, ``temperature`` (how much one overlapping window
counts) and ``unfitted_penalty``. Design constants: the window (150 ms), the activity
threshold (0.04 rad: five times the median finger displacement of the embedded
tremor, twice its 99th percentile), the dwell (300 ms) and the switching posterior
(0.6).

A model read from a database file (:meth:`SelectorModel.from_document`) is checked
whole before it streams: fields present and of their type (a unit code, a true/false
flag, a number -- not a string of one, nor an int past a float's range), emission
arrays (units, fingers) of finite numbers, and every number within what the filter
can compute with (see ``__post_init__``). Each failure is one line naming the field.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from synergies.errors import FdmsError
from synergies.hand import HAND
from synergies.kamakura import derive_units
from synergies.selector_fields import (
    N_FINGERS,
    PARAMETERS,
    canonical_unit,
    check_unit,
    emission_array,
)
from synergies.textfile import finite_number, shown
from synergies.units import ALL_MANIPULATING, STANDARD_UNITS, parse_unit

DEFAULT_WINDOW_S = 0.15
DEFAULT_ACTIVITY_RAD = 0.04
DEFAULT_DWELL_S = 0.3
DEFAULT_SWITCH_P = 0.6
FEATURE_EPS_RAD = 0.01
# Emissions are Student-t, not Gaussian: one glitchy sensor reading (a quantisation
# step, cross-talk) then moves the posterior by a bounded amount instead of flipping it.
STUDENT_NU = 4.0
STUDENT_HALF_NU1 = 0.5 * (STUDENT_NU + 1.0)
# A unit Kamakura's table never yields still gets this share (%) as a switch target.
UNLISTED_FREQUENCY = 0.5
REFERENCE_DT = 0.01  # stay and temperature are per 10 ms (the embedded data's rate)

# (10, 5) indicator: squared joint steps @ FINGER_MATRIX = squared finger displacement.
FINGER_MATRIX = np.array(
    [[1.0 if f == finger else 0.0 for finger in HAND.fingers] for f in HAND.finger_of_joint]
)


def kamakura_prior(units: tuple[str, ...]) -> np.ndarray:
    """Switch-target probabilities over ``units``: Kamakura's derived frequencies, normalised."""
    frequency = {d.unit.code: d.frequency for d in derive_units()}
    raw = np.array([frequency.get(u, UNLISTED_FREQUENCY) for u in units], dtype=float)
    return raw / raw.sum()


def synergy_for_unit(unit: str) -> str:
    """The database synergy a selected unit activates: all-M is the grasp synergy."""
    return "grasp" if unit == ALL_MANIPULATING.code else f"fdms:{unit}"


@dataclass(frozen=True)
class SelectorModel:
    units: tuple[str, ...]
    mean: np.ndarray  # (U, 5) mean of log(displacement + eps) per unit and finger
    std: np.ndarray  # (U, 5)
    fitted: tuple[bool, ...]  # per unit: emission from its own samples (else pooled roles)
    stay: float = 0.99  # per 10 ms
    temperature: float = 0.3  # log-likelihood scale per 10 ms (window samples overlap)
    window_s: float = DEFAULT_WINDOW_S
    activity_rad: float = DEFAULT_ACTIVITY_RAD
    dwell_s: float = DEFAULT_DWELL_S
    switch_p: float = DEFAULT_SWITCH_P
    initial: str = ALL_MANIPULATING.code
    # Log-likelihood handicap of a unit with no training samples of its own: its pooled
    # emission is narrower than a fitted one, and would otherwise win on partial motion.
    unfitted_penalty: float = 0.0

    def __post_init__(self) -> None:
        # Checked here, not only when read from a file: every model the filter runs has
        # passed, and the fit's grid search (with_params) cannot build a broken one.
        if not isinstance(self.units, tuple) or not self.units:
            raise FdmsError(f"selector: units must be a non-empty list, got {shown(self.units)}")
        for i, unit in enumerate(self.units):
            check_unit(unit, f"units[{i}]")
        n = len(self.units)
        if len(set(self.units)) != n:
            raise FdmsError(f"selector: units must be distinct, got {shown(list(self.units))}")
        for name in ("mean", "std"):
            object.__setattr__(self, name, emission_array(getattr(self, name), name, name, n))
        if len(self.fitted) != n or not all(isinstance(f, (bool, np.bool_)) for f in self.fitted):
            raise FdmsError(
                f"selector: fitted must be {n} true/false flags (one per unit), "
                f"got {shown(self.fitted)}"
            )
        for name, (valid, what) in PARAMETERS.items():
            value = getattr(self, name)
            number = finite_number(value.item() if isinstance(value, np.generic) else value)
            if number is None or not valid(number):
                raise FdmsError(f"selector: {name} must be a number {what}, got {shown(value)}")
        if self.initial not in self.units:
            raise FdmsError(f"selector: initial unit {shown(self.initial)} is not one of its units")

    @property
    def prior(self) -> np.ndarray:
        return kamakura_prior(self.units)

    def with_params(self, **changes: float) -> SelectorModel:
        return replace(self, **changes)  # type: ignore[arg-type]

    def log_likelihood(self, log_motion: np.ndarray) -> np.ndarray:
        """(..., 5) log-displacements -> (..., U) emission log-likelihoods."""
        z = (log_motion[..., None, :] - self.mean) / self.std
        return -STUDENT_HALF_NU1 * np.sum(np.log1p(z * z / STUDENT_NU), axis=-1) - self.log_norm

    @property
    def log_norm(self) -> np.ndarray:
        """(U,) per-unit constant of the emission: sum of log std, plus the handicap."""
        handicap = np.array([0.0 if f else self.unfitted_penalty for f in self.fitted])
        return np.sum(np.log(self.std), axis=-1) + handicap

    # -- persistence (a section of the synergy database) ---------------------------
    def to_document(self, arrays_prefix: str) -> dict[str, object]:
        return {
            "units": list(self.units),
            "fitted": [bool(f) for f in self.fitted],
            "stay": float(self.stay),
            "temperature": float(self.temperature),
            "window_s": float(self.window_s),
            "activity_rad": float(self.activity_rad),
            "dwell_s": float(self.dwell_s),
            "switch_p": float(self.switch_p),
            "initial": self.initial,
            "unfitted_penalty": float(self.unfitted_penalty),
            "arrays": arrays_prefix,
        }

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}_mean": self.mean, f"{prefix}_std": self.std}

    @classmethod
    def from_document(cls, document: object, arrays: Mapping[str, object]) -> SelectorModel:
        """The selector section of a synergy database file and the file's arrays, checked
        whole (a file can hold anything): FdmsError, one line naming the field."""
        if not isinstance(document, dict):
            raise FdmsError(f"selector: must be a mapping of fields, got {shown(document)}")

        def field(name: str) -> object:
            if name not in document:
                raise FdmsError(f"selector: field {name!r} is missing")
            return document[name]

        units = field("units")
        if not isinstance(units, list) or not units:
            raise FdmsError(f"selector: units must be a non-empty list, got {shown(units)}")
        # Canonical codes: the unit names the synergy it activates and is compared with
        # the switcher's unit, so 'mmmmm' must become MMMMM (the grasp), not stay apart.
        codes = tuple(canonical_unit(unit) for unit in units)
        fitted = field("fitted")
        if not isinstance(fitted, list):
            raise FdmsError(f"selector: fitted must be a list of true/false, got {shown(fitted)}")
        numbers: dict[str, float] = {}
        for name, (_, what) in PARAMETERS.items():
            number = finite_number(field(name))
            if number is None:
                raise FdmsError(
                    f"selector: {name} must be a number {what}, got {shown(document[name])}"
                )
            numbers[name] = number
        prefix = field("arrays")
        if not isinstance(prefix, str) or not prefix:
            raise FdmsError(f"selector: arrays must be a key prefix, got {shown(prefix)}")
        emissions = {}
        for part in ("mean", "std"):
            key = f"{prefix}_{part}"
            if key not in arrays:
                raise FdmsError(f"selector: array {key!r} is missing from the database arrays")
            emissions[part] = emission_array(arrays[key], key, part, len(codes))
        return cls(
            codes,  # type: ignore[arg-type]
            emissions["mean"],
            emissions["std"],
            tuple(fitted),
            initial=canonical_unit(field("initial")),  # type: ignore[arg-type]
            **numbers,
        )


def window_start_indices(t: np.ndarray, window_s: float) -> np.ndarray:
    """Per sample i the last j with t[j] <= t[i] - window_s, or -1 (window not full)."""
    return np.searchsorted(t, t - window_s + 1e-9, side="right") - 1


def motion_features(t: np.ndarray, postures: np.ndarray, window_s: float) -> np.ndarray:
    """(n, 5) displacement of each finger over the causal window (NaN: window not full).

    The same quantity the online :class:`UnitSelector` computes, for whole sequences."""
    times = np.asarray(t, dtype=float)
    data = np.asarray(postures, dtype=float)
    start = window_start_indices(times, window_s)
    out = np.full((len(times), N_FINGERS), np.nan)
    ok = start >= 0
    step = data[ok] - data[start[ok]]
    out[ok] = np.sqrt((step * step) @ FINGER_MATRIX)
    return out


class Selection(NamedTuple):  # a NamedTuple: built once per sample, cheaply
    unit: str  # the active unit after this sample
    p: float  # its posterior
    switched: bool  # this sample switched units
    evidence: bool  # this sample moved the posterior


class UnitSelector:
    """Online forward filter and switching rule; one :meth:`update` per sample."""

    def __init__(self, model: SelectorModel, *, t: float = 0.0) -> None:
        self.model = model
        self.units = model.units
        self.hold = False  # True: keep filtering, never switch (the dashboard's toggle)
        self._prior = model.prior
        self._log_norm = model.log_norm
        root_nu = math.sqrt(STUDENT_NU)
        self._a = 1.0 / (model.std * root_nu)
        self._b = model.mean * self._a
        self._minus_half_nu1 = np.full(N_FINGERS, -STUDENT_HALF_NU1)
        self._cached_dt = math.nan
        self._cached_stay = self._cached_weight = 0.0
        self._cached_jump = np.zeros(len(self.units))
        self._active = self.units.index(model.initial)
        self._posterior = (1.0 - model.stay) * self._prior
        self._posterior[self._active] += model.stay
        self._switch_t = float(t)
        self._window: deque[tuple[float, np.ndarray]] = deque()
        self._last_t: float | None = None
        self.switches = 0

    @property
    def unit(self) -> str:
        return self.units[self._active]

    @property
    def posterior(self) -> np.ndarray:
        return self._posterior.copy()

    @property
    def p(self) -> float:
        return float(self._posterior[self._active])

    def top(self, n: int) -> list[tuple[str, float]]:
        order = np.argsort(-self._posterior)[:n]
        return [(self.units[i], float(self._posterior[i])) for i in order]

    def force(self, unit: str, t: float) -> None:
        """Make ``unit`` active (e.g. the operator chose it); the posterior follows."""
        index = self.units.index(parse_unit(unit).code)
        self._active = index
        self._posterior = (1.0 - self.model.stay) * self._prior
        self._posterior[index] += self.model.stay
        self._switch_t = float(t)

    def _result(self, switched: bool, evidence: bool) -> Selection:
        active = self._active
        return Selection(self.units[active], float(self._posterior[active]), switched, evidence)

    def update(self, posture: np.ndarray, t: float) -> Selection:
        # Written for speed (one call per glove sample): about 20 small numpy operations,
        # constants folded in __init__, the stay factor cached for the usual sample step.
        q = np.asarray(posture, dtype=float)
        t = float(t)
        if q.shape != (HAND.n_joints,) or not math.isfinite(t) or not np.isfinite(q).all():
            return self._result(False, False)  # unusable sample: no evidence, no switch
        model = self.model
        window = self._window
        last = self._last_t
        if last is not None and (t <= last or t - last > model.window_s):
            window.clear()  # time went back, or a gap longer than the window: start afresh
        dt = 0.0 if last is None or not window else t - last
        self._last_t = t
        window.append((t, q))
        horizon = t - model.window_s + 1e-9
        while len(window) > 1 and window[1][0] <= horizon:
            window.popleft()
        if window[0][0] > horizon:
            return self._result(False, False)  # window not full yet
        step = q - window[0][1]
        motion = np.sqrt(np.dot(step * step, FINGER_MATRIX))
        if motion.max() < model.activity_rad:
            return self._result(False, False)  # the hand holds: nothing to learn from
        # Student-t log-likelihood per unit: -(nu+1)/2 sum_f log1p(z^2 / nu) - log_norm,
        # with z / sqrt(nu) = x * a - b.
        z = np.log(motion + FEATURE_EPS_RAD) * self._a - self._b
        log_lik = np.dot(np.log1p(z * z), self._minus_half_nu1) - self._log_norm
        if dt != self._cached_dt:
            self._cached_dt = dt
            scale = dt / REFERENCE_DT
            stay = model.stay**scale
            self._cached_stay, self._cached_jump = stay, (1.0 - stay) * self._prior
            self._cached_weight = model.temperature * scale
        weight = self._cached_weight
        predicted = self._posterior * self._cached_stay + self._cached_jump
        weighted = predicted * np.exp(log_lik * weight - log_lik.max() * weight)
        total = weighted.sum()
        if not (math.isfinite(total) and total > 0.0):
            return self._result(False, False)
        posterior = self._posterior = weighted / total
        best = int(posterior.argmax())
        if (
            best != self._active
            and not self.hold
            and posterior[best] >= model.switch_p
            and t - self._switch_t >= model.dwell_s
        ):
            self._active = best
            self._switch_t = t
            self.switches += 1
            return self._result(True, True)
        return self._result(False, True)


def default_units() -> tuple[str, ...]:
    return tuple(u.code for u in STANDARD_UNITS)

"""Fitting and scoring the automatic FDMS selector on labelled demonstrations.

A demonstration's phase labels give its true unit per sample through the task's
plan (:func:`unit_labels`, through :meth:`TaskPlan.phases_for`): the switch task's
``reach, grasp, lift`` are the grasp synergy's, ``press, hold`` FDMS ``MFFFF``'s. The
grasp synergy and task synergies span all fingers: ``MMMMM``.

:func:`fit_selector` fits the emissions in closed form (per unit and finger, mean and
standard deviation of the log-displacement over the moving samples labelled with the
unit), then the stay probability and the emission temperature by a small grid search
on the same training demonstrations (frame accuracy, fewer false switches breaking
ties). :func:`selection_metrics` scores a decided unit sequence against the labels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from synergies.datasets import demos as demo_data
from synergies.selection import (
    DEFAULT_ACTIVITY_RAD,
    DEFAULT_WINDOW_S,
    FEATURE_EPS_RAD,
    N_FINGERS,
    REFERENCE_DT,
    SelectorModel,
    UnitSelector,
    default_units,
    motion_features,
)
from synergies.tasks import TaskPlan
from synergies.units import ALL_MANIPULATING, parse_unit

MIN_FIT_SAMPLES = 30
STD_FLOOR = 0.15
STAY_GRID = (0.98, 0.995, 0.998, 0.999, 0.9995)
TEMPERATURE_GRID = (0.02, 0.05, 0.1, 0.2)
PENALTY_GRID = (0.0, 1.0, 2.0, 4.0)


@dataclass(frozen=True)
class LabelledDemo:
    name: str
    t: np.ndarray
    postures: np.ndarray
    labels: tuple[str, ...]  # true unit per sample


def phase_unit(synergy: str) -> str:
    """The unit a plan phase's synergy spans."""
    return (
        parse_unit(synergy.split(":", 1)[1]).code
        if synergy.startswith("fdms:")
        else (ALL_MANIPULATING.code)
    )


def phase_units(phase_names: Sequence[str], plan: TaskPlan) -> dict[str, str]:
    """Demo phase name -> true unit, through the plan (see the module's docstring)."""
    return {
        name: phase_unit(phase.synergy)
        for name, phase in zip(phase_names, plan.phases_for(phase_names), strict=True)
    }


def unit_labels(demo: demo_data.Demo, plan: TaskPlan) -> tuple[str, ...]:
    units = phase_units([name for name, _ in demo.phases], plan)
    labels: list[str] = []
    bounds = [start for _, start in demo.phases] + [len(demo.t)]
    for position, (name, start) in enumerate(demo.phases):
        labels += [units[name]] * (bounds[position + 1] - start)
    return tuple(labels)


def labelled(demo: demo_data.Demo) -> LabelledDemo:
    labels = unit_labels(demo, TaskPlan.builtin(demo.task))
    return LabelledDemo(demo.name, demo.t, demo.postures, labels)


def labelled_demo(name: str) -> LabelledDemo:
    return labelled(demo_data.load_demo(name))


def embedded_demos(split: str) -> list[LabelledDemo]:
    """The embedded ``train`` or ``eval`` demonstrations of every task, labelled."""
    return [labelled_demo(n) for n in demo_data.demo_names() if f"-{split}-" in n]


# -- running the filter over whole sequences ------------------------------------------
def run_selector(model: SelectorModel, demo: LabelledDemo) -> tuple[list[str], np.ndarray]:
    """The online selector over a demonstration: active unit and its posterior per sample."""
    selector = UnitSelector(model, t=float(demo.t[0]))
    units, p = [], np.empty(len(demo.t))
    for i, (ti, qi) in enumerate(zip(demo.t, demo.postures, strict=True)):
        result = selector.update(qi, float(ti))
        units.append(result.unit)
        p[i] = result.p
    return units, p


def _batch_decisions(model: SelectorModel, sequences: Sequence[LabelledDemo]) -> list[np.ndarray]:
    """The same rule as :class:`UnitSelector`, vectorised across demonstrations of
    uniformly sampled time; returns unit indices per sample."""
    return _grid_decisions([model], sequences)[0]


def _grid_decisions(
    models: Sequence[SelectorModel], sequences: Sequence[LabelledDemo]
) -> list[list[np.ndarray]]:
    """:func:`_batch_decisions` for several models at once that differ only in stay,
    temperature and the penalty of unfitted units (what the grid search runs): every
    (model, demonstration) pair is one row of the same arrays."""
    base = models[0]
    n_conf, n_demo = len(models), len(sequences)
    n_max = max(len(d.t) for d in sequences)
    n_units = len(base.units)
    unpenalised = base.with_params(unfitted_penalty=0.0)
    log_lik = np.zeros((n_max, n_demo, n_units))
    evidence = np.zeros((n_max, n_demo), dtype=bool)
    scale = np.zeros((n_max, n_demo))
    times = np.full((n_max, n_demo), np.inf)
    for d, demo in enumerate(sequences):
        n = len(demo.t)
        motion = motion_features(demo.t, demo.postures, base.window_s)
        known = np.isfinite(motion[:, 0])
        safe = np.where(known[:, None], motion, 0.0)
        evidence[:n, d] = known & (safe.max(axis=1) >= base.activity_rad)
        log_lik[:n, d] = unpenalised.log_likelihood(np.log(safe + FEATURE_EPS_RAD))
        scale[1:n, d] = np.diff(demo.t) / REFERENCE_DT
        times[:n, d] = demo.t
    unfitted = np.array([0.0 if f else 1.0 for f in base.fitted])
    penalty = np.array([m.unfitted_penalty for m in models])[:, None, None] * unfitted
    stay = np.array([m.stay for m in models])[:, None]
    temperature = np.array([m.temperature for m in models])[:, None]
    prior = base.prior
    rows = n_conf * n_demo
    active = np.full(rows, base.units.index(base.initial))
    posterior = np.repeat((1.0 - stay.ravel())[:, None] * prior, n_demo, axis=0)
    posterior[np.arange(rows), active] += np.repeat(stay.ravel(), n_demo)
    switch_t = np.tile(times[0], n_conf)
    decided = np.empty((n_max, rows), dtype=int)
    index = np.arange(rows)
    for i in range(n_max):
        ev = np.tile(evidence[i], n_conf)
        if ev.any():
            step_stay = (stay ** scale[i]).reshape(rows, 1)
            weight = (temperature * scale[i]).reshape(rows, 1)
            ll = (log_lik[i] - penalty).reshape(rows, n_units)
            weighted = (posterior * step_stay + (1.0 - step_stay) * prior) * np.exp(
                weight * (ll - ll.max(axis=1, keepdims=True))
            )
            updated = weighted / weighted.sum(axis=1, keepdims=True)
            posterior = np.where(ev[:, None], updated, posterior)
            best = posterior.argmax(axis=1)
            now = np.tile(times[i], n_conf)
            switch = (
                ev
                & (best != active)
                & (posterior[index, best] >= base.switch_p)
                & (now - switch_t >= base.dwell_s)
            )
            active = np.where(switch, best, active)
            switch_t = np.where(switch, now, switch_t)
        decided[i] = active
    return [
        [decided[: len(demo.t), c * n_demo + d] for d, demo in enumerate(sequences)]
        for c in range(n_conf)
    ]


# -- scoring --------------------------------------------------------------------------
@dataclass(frozen=True)
class SelectionScore:
    frames: int
    correct: int
    latencies_s: tuple[float, ...]  # labelled change -> the selector first has that unit
    missed_changes: int  # labelled changes the selector never followed within the phase
    false_switches: int  # switches to a unit other than the label at that sample
    seconds: float

    @property
    def accuracy(self) -> float:
        return self.correct / self.frames if self.frames else 0.0

    @property
    def false_per_minute(self) -> float:
        return 60.0 * self.false_switches / self.seconds if self.seconds else 0.0

    @property
    def median_latency_ms(self) -> float | None:
        return 1000.0 * float(np.median(self.latencies_s)) if self.latencies_s else None

    def __add__(self, other: SelectionScore) -> SelectionScore:
        return SelectionScore(
            self.frames + other.frames,
            self.correct + other.correct,
            self.latencies_s + other.latencies_s,
            self.missed_changes + other.missed_changes,
            self.false_switches + other.false_switches,
            self.seconds + other.seconds,
        )


EMPTY_SCORE = SelectionScore(0, 0, (), 0, 0, 0.0)


def selection_metrics(
    t: np.ndarray, labels: Sequence[str], decided: Sequence[str]
) -> SelectionScore:
    n = len(labels)
    correct = sum(1 for a, b in zip(labels, decided, strict=True) if a == b)
    changes = [i for i in range(1, n) if labels[i] != labels[i - 1]]
    switches = [i for i in range(1, n) if decided[i] != decided[i - 1]]
    false = sum(1 for i in switches if decided[i] != labels[i])
    latencies, missed = [], 0
    for k, start in enumerate(changes):
        end = changes[k + 1] if k + 1 < len(changes) else n
        # The first sample from the change on where the selector has the new unit (0 ms
        # when it already had it: the hand showed that motion before the label said so).
        hit = next((i for i in range(start, end) if decided[i] == labels[start]), None)
        if hit is None:
            missed += 1
        else:
            latencies.append(float(t[hit] - t[start]))
    seconds = float(t[-1] - t[0]) + (float(t[1] - t[0]) if n > 1 else 0.0)
    return SelectionScore(n, correct, tuple(latencies), missed, false, seconds)


def score_model(model: SelectorModel, sequences: Sequence[LabelledDemo]) -> SelectionScore:
    return score_models([model], sequences)[0]


def score_models(
    models: Sequence[SelectorModel], sequences: Sequence[LabelledDemo]
) -> list[SelectionScore]:
    scores = []
    for model, decisions in zip(models, _grid_decisions(models, sequences), strict=True):
        total = EMPTY_SCORE
        for demo, decided in zip(sequences, decisions, strict=True):
            units = [model.units[i] for i in decided]
            total = total + selection_metrics(demo.t, demo.labels, units)
        scores.append(total)
    return scores


# -- fitting --------------------------------------------------------------------------
def fit_emissions(
    units: Sequence[str], sequences: Sequence[LabelledDemo], base: SelectorModel | None = None
) -> SelectorModel:
    """Per-unit emission Gaussians from the moving samples of each labelled unit."""
    units = tuple(parse_unit(u).code for u in units)
    window = base.window_s if base else DEFAULT_WINDOW_S
    activity = base.activity_rad if base else DEFAULT_ACTIVITY_RAD
    samples: dict[str, list[np.ndarray]] = {}
    for demo in sequences:
        motion = motion_features(demo.t, demo.postures, window)
        for i in np.flatnonzero(
            np.isfinite(motion[:, 0]) & (np.nan_to_num(motion).max(axis=1) >= activity)
        ):
            samples.setdefault(demo.labels[i], []).append(np.log(motion[i] + FEATURE_EPS_RAD))
    stacked = {u: np.array(rows) for u, rows in samples.items()}
    if not stacked:
        raise ValueError("no moving samples in the training demonstrations")
    # Pooled per-finger roles for units without enough samples of their own.
    role: dict[tuple[int, str], list[np.ndarray]] = {}
    for unit, x in stacked.items():
        for f in range(N_FINGERS):
            role.setdefault((f, unit[f]), []).append(x[:, f])
    mean = np.zeros((len(units), N_FINGERS))
    std = np.zeros((len(units), N_FINGERS))
    fitted = []
    for u, unit in enumerate(units):
        own = stacked.get(unit)
        use_own = own is not None and len(own) >= MIN_FIT_SAMPLES
        fitted.append(use_own)
        for f in range(N_FINGERS):
            column = (
                own[:, f]
                if use_own and own is not None
                else np.concatenate(role.get((f, unit[f]), [np.zeros(1)]))
            )
            mean[u, f] = float(np.mean(column))
            std[u, f] = max(float(np.std(column)), STD_FLOOR)
    initial = ALL_MANIPULATING.code if ALL_MANIPULATING.code in units else units[0]
    kwargs = {} if base is None else {
        "stay": base.stay, "temperature": base.temperature, "window_s": base.window_s,
        "activity_rad": base.activity_rad, "dwell_s": base.dwell_s, "switch_p": base.switch_p,
        "unfitted_penalty": base.unfitted_penalty,
    }  # fmt: skip
    return SelectorModel(units, mean, std, tuple(fitted), initial=initial, **kwargs)


def fit_selector(units: Sequence[str], sequences: Sequence[LabelledDemo]) -> SelectorModel:
    model = fit_emissions(units, sequences)
    candidates = [
        model.with_params(stay=stay, temperature=temperature, unfitted_penalty=penalty)
        for stay in STAY_GRID
        for temperature in TEMPERATURE_GRID
        for penalty in PENALTY_GRID
    ]
    scores = score_models(candidates, sequences)
    # Highest frame accuracy; fewer false switches break ties; then the first in the grid.
    best = max(
        range(len(candidates)),
        key=lambda c: (scores[c].accuracy, -scores[c].false_switches, -c),
    )
    return candidates[best]


def default_selector(units: Sequence[str] | None = None) -> SelectorModel:
    """The selector over ``units`` (default: the paper's 12) fitted on the embedded
    training demonstrations; cached per process and set of units."""
    return _fitted_on_embedded(tuple(parse_unit(u).code for u in (units or default_units())))


@lru_cache(maxsize=8)
def _fitted_on_embedded(units: tuple[str, ...]) -> SelectorModel:
    return fit_selector(units, embedded_demos("train"))

"""Does manipulating with the grasp synergy weaken the grasp more than with the FDMS?

The quantitative form of the paper's claim: for each task, the paper's key lines at
its k (``sensitivity.KEY_LINES``: the raw demonstration, the grasp synergy alone, and
the grasp synergy then the task's FDMS) replay every evaluation demonstration with a
``GraspObserver`` (``app.sim.grasp``) sampling at 100 Hz during the manipulation
(``MANIPULATE_PHASES``: the press, the three scissor cycles, the pull, the click).
Each trial gives the median Ferrari–Canny epsilon over that span, the share of it in
force closure and the median slip margin (the contacts' minimum, and weighted by normal
force); each cell is the median and the 10th percentile of those over the trials
(``fdms evaluate --analysis``; ``app.evaluation.grasp_report`` writes the report).
A trial whose object is not in the hand any more scores what it scores: epsilon 0.
"""

from __future__ import annotations

import json
import statistics
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.evaluation.sensitivity import KEY_LINES
from synergies.datasets.demos import Demo, manipulate_span

ANALYSIS_HZ = 100.0
CURVE_BINS = 20  # the figures' time axis: the manipulation in 20 equal parts
TRIAL_KEYS = (
    "epsilon_median",
    "force_closure_share",
    "slip_margin_median",
    "slip_margin_weighted_median",
    "grip_force_median_n",
)

Job = tuple[str, str, int]  # task, demo name, index into KEY_LINES[task]


def manipulation_window(demo: Demo) -> tuple[float, float]:
    """The manipulation's start and end in replay time (s from the first sample)."""
    first, end = manipulate_span(demo)
    t0 = float(demo.t[0])
    stop = float(demo.t[end]) - t0 if end < len(demo.t) else float(demo.t[-1]) - t0
    return float(demo.t[first]) - t0, stop


def _curve(times: np.ndarray, values: np.ndarray, start: float, stop: float) -> list[float]:
    """Median of ``values`` in each of CURVE_BINS equal parts of [start, stop)."""
    edges = np.linspace(start, stop, CURVE_BINS + 1)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        inside = values[(times >= lo) & (times < hi)]
        out.append(float(np.median(inside)) if inside.size else float("nan"))
    return out


def grasp_trial(job: Job) -> dict[str, Any]:
    """One replay of ``job`` with the grasp observed during the manipulation."""
    from app.evaluation.success import worker_database
    from app.sim.grasp import analyzer_for
    from app.sim.grasp_series import GraspSeries
    from app.sim.posture_sequence import replay_demo
    from app.sim.simulation import Simulation
    from synergies.approximation import approximate_sequence
    from synergies.datasets.demos import load_demo

    task, demo_name, line_index = job
    demo = load_demo(demo_name)
    line = KEY_LINES[task][line_index]
    postures = None
    if line.schedule is not None:
        postures = approximate_sequence(
            worker_database(), demo.t, demo.postures, line.schedule(demo)
        )
    start, stop = manipulation_window(demo)
    with Simulation(task, visuals=False) as sim:
        analyzer = analyzer_for(sim)
        assert analyzer is not None, f"{task} has no held object"
        series = GraspSeries(analyzer, start=float(sim.data.time))

        def during() -> bool:  # only the manipulation is analysed: a third of the cost
            return start <= float(sim.data.time) - series.start < stop + 0.01

        sim.observers.append(series.observer(ANALYSIS_HZ, active=during))
        result = replay_demo(sim, demo, postures)
    samples = series.between(start, stop)
    times = np.array([s.time - series.start for s in samples])
    eps = np.array([s.epsilon for s in samples])
    weighted = np.array([s.slip_margin_weighted for s in samples])

    def median(values: Sequence[float]) -> float:
        return float(statistics.median(values)) if len(values) else 0.0

    return {
        "task": task,
        "demo": demo_name,
        "line": line.label,
        "cause": result.status.cause,
        "samples": len(samples),
        "epsilon_median": median(eps.tolist()),
        "force_closure_share": float(np.mean([s.force_closure for s in samples]))
        if samples
        else 0.0,
        "slip_margin_median": median([s.slip_margin for s in samples]),
        "slip_margin_weighted_median": median(weighted.tolist()),
        "grip_force_median_n": median([s.grip_force_n for s in samples]),
        "epsilon_curve": _curve(times, eps, start, stop),
        "slip_margin_weighted_curve": _curve(times, weighted, start, stop),
    }


def grasp_trial_text(job: Job) -> str:
    """``grasp_trial`` as JSON: ``success.run_jobs`` hands back strings."""
    return json.dumps(grasp_trial(job))


def _p10(values: Sequence[float]) -> float:
    return float(np.percentile(values, 10)) if len(values) else 0.0


@dataclass
class GraspCell:
    """One task and key line over its trials."""

    task: str
    line: str
    trials: list[dict[str, Any]] = field(default_factory=list)

    def stat(self, key: str) -> tuple[float, float]:
        """Median and 10th percentile over the trials of a per-trial value."""
        values = [float(t[key]) for t in self.trials]
        return (float(statistics.median(values)) if values else 0.0), _p10(values)

    def curve(self, key: str) -> list[float]:
        """Per time bin, the median over the trials (NaN bins left out)."""
        rows = np.array([t[key] for t in self.trials], dtype=float)
        if rows.size == 0:
            return []
        with np.errstate(all="ignore"):
            return [
                float(np.nanmedian(col)) if np.isfinite(col).any() else float("nan")
                for col in rows.T
            ]

    def to_dict(self) -> dict[str, Any]:
        causes = Counter(t["cause"] for t in self.trials)
        out: dict[str, Any] = {"task": self.task, "line": self.line, "trials": len(self.trials)}
        for key in TRIAL_KEYS:
            med, p10 = self.stat(key)
            out[key.removesuffix("_median").removesuffix("_share")] = {
                "median": round(med, 6),
                "p10": round(p10, 6),
            }
        out["causes"] = dict(causes)
        out["epsilon_curve"] = [round(v, 6) for v in self.curve("epsilon_curve")]
        out["slip_margin_weighted_curve"] = [
            round(v, 6) for v in self.curve("slip_margin_weighted_curve")
        ]
        return out


def collect(results: list[dict[str, Any]]) -> list[GraspCell]:
    """Cells in first-seen (task, line) order."""
    cells: dict[tuple[str, str], GraspCell] = {}
    for trial in results:
        key = (trial["task"], trial["line"])
        cells.setdefault(key, GraspCell(*key)).trials.append(trial)
    return list(cells.values())


def run_grasp_quality(
    tasks: Sequence[str],
    *,
    n_demos: int,
    workers: int,
    progress: Callable[[int, int], None] | None = None,
) -> list[GraspCell]:
    """Every key line of ``tasks`` on the first ``n_demos`` evaluation demos."""
    from app.evaluation.success import run_jobs

    jobs: list[Job] = [
        (task, f"{task}-eval-{i}", index)
        for task in tasks
        for index in range(len(KEY_LINES[task]))
        for i in range(n_demos)
    ]
    texts = run_jobs(jobs, workers, progress, grasp_trial_text)
    return collect([json.loads(text) for text in texts])

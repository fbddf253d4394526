"""A run's grasp samples over time, and their summary per phase of a demonstration.

``fdms sim --analysis`` and the evaluation's grasp-quality mode both collect
``GraspSample``s with a ``GraspObserver`` into a ``GraspSeries`` and summarise the
samples of a time span (a phase of the replayed demonstration) the same way.
"""

from __future__ import annotations

import csv
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import IO, Any

import numpy as np

from app.sim.grasp import (
    ANALYSIS_HZ,
    SAMPLE_FIELDS,
    GraspAnalyzer,
    GraspObserver,
    GraspSample,
)
from synergies.datasets.demos import Demo

CSV_COLUMNS = ("t", "phase", *SAMPLE_FIELDS[1:], "volume")


@dataclass(frozen=True)
class PhaseSpan:
    name: str
    start: float  # simulated seconds from the replay's start
    end: float  # exclusive; inf for the last phase (it runs on while physics settles)


def demo_phases(demo: Demo | None) -> tuple[PhaseSpan, ...]:
    """The demonstration's phases as spans of replay time (one ``run`` span without a
    demonstration)."""
    if demo is None or not demo.phases:
        return (PhaseSpan("run", 0.0, float("inf")),)
    t0 = float(demo.t[0])
    starts = [(name, float(demo.t[index]) - t0) for name, index in demo.phases]
    ends = [start for _, start in starts[1:]] + [float("inf")]
    return tuple(
        PhaseSpan(name, start, end) for (name, start), end in zip(starts, ends, strict=True)
    )


def span_of(spans: Sequence[PhaseSpan], t: float) -> str:
    for span in spans:
        if span.start <= t < span.end:
            return span.name
    return spans[0].name if spans and t < spans[0].start else ""


@dataclass
class GraspSeries:
    """Collects an observer's samples; ``start`` is the replay's start in sim time."""

    analyzer: GraspAnalyzer
    start: float = 0.0
    samples: list[GraspSample] = field(default_factory=list)

    def observer(
        self, rate_hz: float = ANALYSIS_HZ, active: Callable[[], bool] | None = None
    ) -> GraspObserver:
        return GraspObserver(self.analyzer, self.samples.append, rate_hz, active=active)

    def between(self, start: float, end: float) -> list[GraspSample]:
        """Samples with ``start <= t - self.start < end``."""
        return [s for s in self.samples if start <= s.time - self.start < end]


def summary(samples: Sequence[GraspSample]) -> dict[str, Any]:
    """Min / median epsilon, slip margin, contact count and grip force of samples."""
    if not samples:
        return {"samples": 0}
    eps = [s.epsilon for s in samples]
    slip = [s.slip_margin for s in samples]
    weighted = [s.slip_margin_weighted for s in samples]
    return {
        "samples": len(samples),
        "epsilon_min": _round(min(eps), 6),
        "epsilon_median": _round(statistics.median(eps), 6),
        "force_closure_share": _round(float(np.mean([s.force_closure for s in samples])), 4),
        "slip_margin_min": _round(min(slip), 4),
        "slip_margin_median": _round(statistics.median(slip), 4),
        "slip_margin_weighted_median": _round(statistics.median(weighted), 4),
        "contacts_median": statistics.median(s.contacts for s in samples),
        "contacts_max": max(s.contacts for s in samples),
        "grip_force_median_n": _round(statistics.median(s.grip_force_n for s in samples), 4),
    }


def _round(value: float, digits: int) -> float:
    return round(float(value), digits) + 0.0  # + 0.0: no "-0.0" in the JSON


def analysis_report(series: GraspSeries, spans: Sequence[PhaseSpan], rate_hz: float) -> dict:
    """What ``fdms sim --analysis`` adds to its JSON: the settings, a summary per phase,
    and the last sample (after ``--perturb release`` it shows the grasp lost)."""
    analyzer = series.analyzer
    return {
        "rate_hz": rate_hz,
        "friction_cone_edges": analyzer.edges,
        "torque_scale_m": round(analyzer.torque_scale_m, 6),
        "object_weight_n": round(analyzer.weight_n, 4),
        "phases": {
            span.name: {
                "start_s": round(span.start, 4),
                **summary(series.between(span.start, span.end)),
            }
            for span in spans
        },
        "end": series.samples[-1].to_row() if series.samples else None,
    }


def write_csv(stream: IO[str], series: GraspSeries, spans: Sequence[PhaseSpan]) -> int:
    """The series as CSV (``CSV_COLUMNS``); returns the number of rows."""
    writer = csv.DictWriter(stream, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for sample in series.samples:
        row = sample.to_row()
        row["phase"] = span_of(spans, sample.time - series.start)  # type: ignore[assignment]
        row["force_closure"] = int(bool(row["force_closure"]))
        writer.writerow({k: "" if row.get(k) is None else row[k] for k in CSV_COLUMNS})
    return len(series.samples)

"""Evaluation of automatic FDMS selection (``fdms evaluate --auto``).

* **Selection** on the evaluation demonstrations of every task (never used for
  fitting): frame accuracy of the active unit against the labels, switch latency
  (labelled phase change -> the selector's switch to that unit), false switches per
  minute. The online :class:`~synergies.selection.UnitSelector` runs sample by sample,
  exactly as in the pipe and the dashboard. The same on the evaluation demos performed
  in other operator styles (:mod:`synergies.datasets.styles`: timing, amplitude,
  tremor, finger coupling, calibration offsets), which the generator of the training
  demos never produced: the held-out figure that can show (or fail to show)
  generalisation.
* **Task success** in simulation, at the paper's PCs, for three ways of choosing the
  synergy: automatic selection, the hand-scripted task plan (switching at the labelled
  phase starts), and the grasp synergy alone. Every trial goes through
  :func:`simulate_successes`, the one call into the simulation (a demo's trials
  together).
* **Goals** next to their targets.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from app.sim.engine import legacy
from synergies.approximation import ScheduleEntry, approximate_sequence
from synergies.auto import PAPER_PCS, approximate_with_selector
from synergies.database import SynergyDatabase
from synergies.datasets.demos import Demo, load_demo
from synergies.datasets.styles import STYLES, style_demos
from synergies.selection import SelectorModel, UnitSelector
from synergies.selection_fit import (
    EMPTY_SCORE,
    LabelledDemo,
    SelectionScore,
    labelled,
    labelled_demo,
    phase_unit,
    run_selector,
    selection_metrics,
)
from synergies.switching import DEFAULT_BLEND_SECONDS, SynergySwitcher
from synergies.tasks import TaskPlan

TASKS = ("switch", "scissors", "spray", "pen")
CONDITIONS = ("automatic selection", "scripted task plan", "grasp synergy alone")

# The goals.
GOAL_ACCURACY = 0.90
GOAL_LATENCY_MS = 200.0
GOAL_FALSE_PER_MIN = 1.0
GOAL_SUCCESS_POINTS = 10.0


def simulate_success(scene: str, demo: Demo, postures: np.ndarray) -> bool:
    """One trial: the whole task (the demo's arm path, ``postures`` for the hand) from the
    scene's start keyframe; did the task succeed with the object still held?"""
    return simulate_successes(scene, demo, [postures])[0]


def simulate_successes(
    scene: str, demo: Demo, postures: Sequence[np.ndarray], threads: int = 1
) -> list[bool]:
    """``simulate_success`` of each hand posture sequence of one demo, the trials
    sharing the physics of their common first part (``run_demos``).

    The only call into the simulation."""
    from app.sim.posture_sequence import run_demos

    return [bool(s.success) for s in run_demos(scene, demo, list(postures), threads=threads)]


# -- selection ------------------------------------------------------------------------
def score_dict(score: SelectionScore) -> dict[str, object]:
    return {
        "frames": score.frames,
        "frame_accuracy": score.accuracy,
        "median_latency_ms": score.median_latency_ms,
        "latencies_ms": [round(1000 * s, 1) for s in score.latencies_s],
        "missed_changes": score.missed_changes,
        "false_switches": score.false_switches,
        "false_switches_per_min": score.false_per_minute,
        "seconds": score.seconds,
    }


def scores_by_task(model: SelectorModel, demos: dict[str, Sequence[LabelledDemo]]) -> dict:
    """The online selector over each task's demos: scores per task and over all."""
    per_task: dict[str, dict[str, object]] = {}
    total = EMPTY_SCORE
    for task, sequences in demos.items():
        score = EMPTY_SCORE
        for demo in sequences:
            decided, _ = run_selector(model, demo)
            score = score + selection_metrics(demo.t, demo.labels, decided)
        per_task[task] = score_dict(score)
        total = total + score
    return {"tasks": per_task, "all": score_dict(total)}


def selection_results(
    model: SelectorModel, n_demos: int, tasks: Sequence[str] = TASKS, split: str = "eval"
) -> dict:
    """Selection scores per task on ``split`` ("eval": held out; "train": the fit's data)."""
    demos = {t: [labelled_demo(f"{t}-{split}-{i}") for i in range(n_demos)] for t in tasks}
    return scores_by_task(model, demos)


def style_selection_results(
    model: SelectorModel, n_demos: int, tasks: Sequence[str] = TASKS
) -> dict[str, dict]:
    """Per operator style: what differs, and the scores on the first ``n_demos``
    evaluation demos of each task performed in that style."""
    return {
        name: {
            "description": style.description,
            **scores_by_task(
                model, {t: [labelled(d) for d in style_demos(t, name, n_demos)] for t in tasks}
            ),
        }
        for name, style in STYLES.items()
    }


def segments(t: np.ndarray, units: Sequence[str], p: np.ndarray) -> list[dict[str, object]]:
    """Runs of one active unit: start and end time, the unit, its mean posterior."""
    out: list[dict[str, object]] = []
    start = 0
    for i in range(1, len(units) + 1):
        if i == len(units) or units[i] != units[start]:
            out.append({"from_s": round(float(t[start] - t[0]), 3),
                        "to_s": round(float(t[i - 1] - t[0]), 3), "unit": units[start],
                        "mean_p": round(float(np.mean(p[start:i])), 3)})  # fmt: skip
            start = i
    return out


def sequence_choices(model: SelectorModel, t: np.ndarray, postures: np.ndarray) -> list[dict]:
    """What the selector chose over a recorded posture stream."""
    selector = UnitSelector(model, t=float(t[0]))
    units, p = [], np.empty(len(t))
    for i, (ti, qi) in enumerate(zip(t, postures, strict=True)):
        result = selector.update(qi, float(ti))
        units.append(result.unit)
        p[i] = result.p
    return segments(np.asarray(t, dtype=float), units, p)


# -- task success in simulation --------------------------------------------------------
def plan_schedule(plan: TaskPlan, pcs: int | None) -> Callable[[str], tuple[ScheduleEntry, ...]]:
    """The hand-scripted plan as a schedule: each plan phase from its demo phase's start
    (with ``pcs``, every phase at that many)."""

    def schedule(demo_name: str) -> tuple[ScheduleEntry, ...]:
        demo = load_demo(demo_name)
        entries: list[ScheduleEntry] = []
        plan_phases = plan.phases_for([name for name, _ in demo.phases])
        for (_, start), phase in zip(demo.phases, plan_phases, strict=True):
            k = phase.pcs if pcs is None else pcs
            if not entries or (entries[-1].synergy, entries[-1].pcs) != (phase.synergy, k):
                entries.append(ScheduleEntry(int(start) if entries else 0, phase.synergy, k))
        return tuple(entries)

    return schedule


def _capped(db: SynergyDatabase, synergy: str, k: int) -> int:
    return max(1, min(k, db.get(synergy).max_pcs))


Job = tuple[str, str, str, int | None, SelectorModel, float]


def _targets(job: Job) -> np.ndarray:
    """The hand targets of a trial: the demo approximated as its condition chooses."""
    task, demo_name, condition, pcs, model, blend = job
    from app.evaluation.success import worker_database  # the simulation only when replaying

    db = worker_database()
    demo = load_demo(demo_name)
    grasp_pcs = PAPER_PCS[phase_unit("grasp")] if pcs is None else pcs
    start = SynergySwitcher(db, "grasp", _capped(db, "grasp", grasp_pcs), demo.postures[0],
                            t=float(demo.t[0]), blend_seconds=blend)  # fmt: skip
    if condition == "automatic selection":
        targets, _ = approximate_with_selector(start, model, demo.t, demo.postures, pcs)
        return targets
    if condition == "scripted task plan":
        schedule = tuple(
            ScheduleEntry(e.start_index, e.synergy, _capped(db, e.synergy, e.pcs))
            for e in plan_schedule(TaskPlan.builtin(task), pcs)(demo_name)
        )
        return approximate_sequence(db, demo.t, demo.postures, schedule, blend_seconds=blend)
    schedule = (ScheduleEntry(0, "grasp", _capped(db, "grasp", grasp_pcs)),)
    return approximate_sequence(db, demo.t, demo.postures, schedule)


def _demo_trials(jobs: list[Job], threads: int) -> list[bool]:
    """The conditions' trials of one demo, together (one ``simulate_successes`` call)."""
    task, demo_name = jobs[0][0], jobs[0][1]
    scene = TaskPlan.builtin(task).scene or task
    return simulate_successes(scene, load_demo(demo_name), [_targets(j) for j in jobs], threads)


def _trial(job: Job) -> bool:
    return _demo_trials([job], 1)[0]


@dataclass(frozen=True)
class SuccessTable:
    demos: int
    successes: dict[str, dict[str, int]]  # task -> condition -> successes

    def rate(self, task: str, condition: str) -> float:
        return self.successes[task][condition] / self.demos

    def overall(self, condition: str) -> float:
        return sum(self.successes[t][condition] for t in self.successes) / (
            self.demos * len(self.successes)
        )


def success_results(
    model: SelectorModel,
    n_demos: int,
    *,
    tasks: Sequence[str] = TASKS,
    pcs: int | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    conditions: Sequence[str] = CONDITIONS,
    blend_seconds: float = DEFAULT_BLEND_SECONDS,
) -> SuccessTable:
    """Successes per task and way of choosing the synergy; ``blend_seconds`` is the
    switcher's bumpless blend (the default everywhere else; an ablation may change it)."""
    jobs: list[Job] = [
        (task, f"{task}-eval-{i}", condition, pcs, model, blend_seconds)
        for task in tasks
        for condition in conditions
        for i in range(n_demos)
    ]
    n_workers = workers or min(len(jobs), os.cpu_count() or 1) or 1
    from app.evaluation.success import run_grouped, run_jobs  # the simulation on demand

    if legacy():
        outcomes: list[bool] = run_jobs(jobs, n_workers, progress, _trial)
    else:
        outcomes = run_grouped(jobs, lambda j: (j[0], j[1]), _demo_trials, n_workers, progress)
    table: dict[str, dict[str, int]] = {task: dict.fromkeys(conditions, 0) for task in tasks}
    for (task, _, condition, _, _, _), ok in zip(jobs, outcomes, strict=True):
        table[task][condition] += int(ok)
    return SuccessTable(n_demos, table)


# -- goals ----------------------------------------------------------------------------
def goals(selection: dict, success: SuccessTable | None) -> list[dict[str, object]]:
    overall = selection["all"]
    latency = overall["median_latency_ms"]
    rows: list[dict[str, object]] = [
        {"goal": "frame accuracy (evaluation demos)", "target": ">= 90 %",
         "measured": f"{100 * overall['frame_accuracy']:.1f} %",
         "met": overall["frame_accuracy"] >= GOAL_ACCURACY},
        {"goal": "median switch latency", "target": "<= 200 ms",
         "measured": "no switch" if latency is None else f"{latency:.0f} ms"
         + f" ({overall['missed_changes']} labelled changes missed)",
         "met": latency is not None and latency <= GOAL_LATENCY_MS
         and overall["missed_changes"] == 0},
        {"goal": "false switches per minute", "target": "<= 1 /min",
         "measured": f"{overall['false_switches_per_min']:.2f} /min "
         f"({overall['false_switches']} in {overall['seconds']:.0f} s)",
         "met": overall["false_switches_per_min"] <= GOAL_FALSE_PER_MIN},
    ]  # fmt: skip
    if success is not None:
        auto = 100 * success.overall(CONDITIONS[0])
        plan = 100 * success.overall(CONDITIONS[1])
        worst = max(
            100 * (success.rate(t, CONDITIONS[1]) - success.rate(t, CONDITIONS[0]))
            for t in success.successes
        )
        rows.append({"goal": "task success vs scripted plan (all tasks)",
                     "target": "within 10 points",
                     "measured": f"{auto:.0f} % vs {plan:.0f} % (the worst task {worst:.0f} points"
                     " below it)",
                     "met": plan - auto <= GOAL_SUCCESS_POINTS
                     and worst <= GOAL_SUCCESS_POINTS})  # fmt: skip
    else:
        rows.append({"goal": "task success vs scripted plan", "target": "within 10 points",
                     "measured": "not run (--no-sim)", "met": None})  # fmt: skip
    return rows

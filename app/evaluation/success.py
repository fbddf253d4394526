"""Success rate of approximated evaluation demonstrations, per synergy and number of PCs.

Every trial replays an evaluation demonstration as a whole task (reach, grasp, lift,
manipulate, hold): the demonstration's arm path, and its hand postures approximated by
a synergy schedule. Success is the task signal with the object still held; each trial
reports one cause (``ok``, ``not_grasped``, ``dropped``, ``slipped``, ``not_actuated``,
``not_held``)
and each cell of a figure counts them.

The experiments follow the paper's figures, plus its own comparison "grasp synergy with
k PCs against the task's FDMS with the same k" (``grasp k -> FDMS (same k)``):

* scissors -- grasp synergy (1..10 PCs), the grasp synergy with k PCs through the grasp
  then FDMS ``MMMFF`` with the same k from the first cycle on (1..6; ring and little
  finger, which hold the handle, locked where they are), and the task-specific synergy;
* switch -- the Switching Synergy Framework: grasp synergy with k PCs in the grasp,
  then FDMS ``MFFFF`` with 1 or 2 PCs from the press on, the same-k line (1, 2), and
  the grasp synergy alone and the task-specific synergy alone (1..10 PCs);
* spray -- grasp synergy with k PCs, then FDMS ``FMFFF`` with 1 PC for the pull, the
  same-k line (1, 2), against the grasp synergy alone and the task-specific synergy;
* pen -- the paper's opening example (grasp synergy to pick the pen up, then FDMS
  ``MFFFF`` for the thumb to click it): grasp synergy with k PCs, then ``MFFFF`` with 1
  or 2 PCs from the click on, the same-k line (1, 2), the grasp synergy alone and the
  task-specific synergy. The paper reports no figure for it, so it has no paper
  numbers to compare with.
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import signal
from collections import Counter
from collections.abc import Callable, Hashable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any

from app.sim.engine import legacy
from app.sim.hold import CAUSES
from synergies.approximation import ScheduleEntry, approximate_sequence, approximate_sequences
from synergies.database import SynergyDatabase
from synergies.datasets.demos import Demo, load_demo
from synergies.errors import UnknownNameError

N_EVAL_DEMOS = 10


@dataclass(frozen=True)
class Line:
    """One curve of a figure: a synergy schedule as a function of k."""

    label: str
    pcs: tuple[int, ...]
    schedule: Callable[[Demo, int], tuple[ScheduleEntry, ...]]


def _phase_start(demo: Demo, phase: str) -> int:
    for name, start in demo.phases:
        if name == phase:
            return int(start)
    raise UnknownNameError(f"phase of {demo.name}", phase, [name for name, _ in demo.phases])


def _single(synergy: str) -> Callable[[Demo, int], tuple[ScheduleEntry, ...]]:
    def schedule(demo: Demo, k: int) -> tuple[ScheduleEntry, ...]:
        return (ScheduleEntry(0, synergy, k),)

    return schedule


def _switch_to(
    fdms: str, fdms_pcs: int | None, phase: str
) -> Callable[[Demo, int], tuple[ScheduleEntry, ...]]:
    """Grasp synergy with k PCs, then ``fdms`` with ``fdms_pcs`` (None: the same k) from
    ``phase`` on."""

    def schedule(demo: Demo, k: int) -> tuple[ScheduleEntry, ...]:
        return (
            ScheduleEntry(0, "grasp", k),
            ScheduleEntry(_phase_start(demo, phase), fdms, k if fdms_pcs is None else fdms_pcs),
        )

    return schedule


@dataclass(frozen=True)
class Experiment:
    task: str
    scene: str
    lines: tuple[Line, ...]
    max_pcs: int = 10


ALL_PCS = tuple(range(1, 11))
SAME_K = "grasp k -> FDMS {} (same k)"


def _grasp_then_thumb(task: str, manipulation: str) -> Experiment:
    """The switch and the pen: the grasp synergy grasps, then FDMS MFFFF moves the thumb
    alone from the manipulation phase on (1 or 2 PCs, or the grasp's own k)."""
    return Experiment(
        task,
        task,
        (
            Line("grasp synergy", ALL_PCS, _single("grasp")),
            Line("grasp -> FDMS MFFFF (1 PC)", ALL_PCS, _switch_to("fdms:MFFFF", 1, manipulation)),
            Line("grasp -> FDMS MFFFF (2 PCs)", ALL_PCS, _switch_to("fdms:MFFFF", 2, manipulation)),
            Line(SAME_K.format("MFFFF"), (1, 2), _switch_to("fdms:MFFFF", None, manipulation)),
            Line("task-specific synergy", ALL_PCS, _single(f"task:{task}")),
        ),
    )  # fmt: skip


EXPERIMENTS: dict[str, Experiment] = {
    "scissors": Experiment(
        "scissors",
        "scissors",
        (
            Line("grasp synergy", ALL_PCS, _single("grasp")),
            Line(SAME_K.format("MMMFF"), tuple(range(1, 7)), _switch_to("fdms:MMMFF", None, "cycle1")),
            Line("task-specific synergy", ALL_PCS, _single("task:scissors")),
        ),
    ),
    "switch": _grasp_then_thumb("switch", "press"),
    "spray": Experiment(
        "spray",
        "spray",
        (
            Line("grasp synergy", ALL_PCS, _single("grasp")),
            Line("grasp -> FDMS FMFFF (1 PC)", ALL_PCS, _switch_to("fdms:FMFFF", 1, "pull")),
            Line(SAME_K.format("FMFFF"), (1, 2), _switch_to("fdms:FMFFF", None, "pull")),
            Line("task-specific synergy", ALL_PCS, _single("task:spray")),
        ),
    ),
    "pen": _grasp_then_thumb("pen", "click"),
}  # fmt: skip


@dataclass
class LineResult:
    label: str
    pcs: list[int]
    successes: list[int]
    trials: int
    # Per k (same order as pcs): trials per cause.
    causes: list[dict[str, int]] = field(default_factory=list)

    @property
    def success_rate(self) -> list[float]:
        return [s / self.trials for s in self.successes]


@dataclass
class ExperimentResult:
    task: str
    scene: str
    demos: list[str]
    lines: list[LineResult] = field(default_factory=list)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ExperimentResult:
        """The inverse of :meth:`to_dict` (a results.json experiment)."""
        result = cls(str(data["task"]), str(data["scene"]), list(data["demos"]))
        result.lines = [
            LineResult(
                str(line["label"]),
                list(line["pcs"]),
                list(line["successes"]),
                int(line["trials"]),
                [dict(c) for c in line["causes"]],
            )
            for line in data["lines"]
        ]
        return result

    def to_dict(self) -> dict[str, object]:
        return {
            "task": self.task,
            "scene": self.scene,
            "demos": self.demos,
            "lines": [
                {
                    "label": line.label,
                    "pcs": line.pcs,
                    "successes": line.successes,
                    "trials": line.trials,
                    "success_rate": line.success_rate,
                    "causes": line.causes,
                }
                for line in self.lines
            ],
        }


@functools.cache
def worker_database() -> SynergyDatabase:
    """The embedded default database, built once per process (each pool worker, and the
    driver when it replays serially) for every replay of the evaluation's kinds."""
    return SynergyDatabase.build_default()


@functools.cache
def _group_demo(name: str) -> Demo:
    """A demonstration, loaded once per process for the replay groups that share it
    (a demo has one group per first schedule entry); its arrays are made read-only,
    so no group can change what the next one reads."""
    demo = load_demo(name)
    for array in (demo.t, demo.postures, demo.palm_offset):
        if array is not None:
            array.flags.writeable = False
    return demo


def _trial(job: tuple[str, str, tuple[ScheduleEntry, ...]]) -> str:
    """One replay; returns its cause (``ok`` is a success)."""
    from app.sim.posture_sequence import run_demo

    scene, demo_name, schedule = job
    demo = load_demo(demo_name)
    approximated = approximate_sequence(worker_database(), demo.t, demo.postures, schedule)
    return run_demo(scene, demo, approximated).cause


def _demo_group(jobs: list[tuple[str, str, tuple[ScheduleEntry, ...]]], threads: int) -> list[str]:
    """The replays of one demo (and scene) under several schedules, in one tree of
    rollouts (``run_demos``): schedules with the same first entry project and step
    their common first part once. The causes, in job order."""
    from app.sim.posture_sequence import run_demos

    scene, demo_name, _ = jobs[0]
    demo = _group_demo(demo_name)
    schedules = [job[2] for job in jobs]
    postures = approximate_sequences(worker_database(), demo.t, demo.postures, schedules)
    return [status.cause for status in run_demos(scene, demo, postures, threads=threads)]


def _ignore_sigint() -> None:
    # Workers leave Ctrl-C to the parent, which ends them (no tracebacks from each).
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _pool_map(
    jobs: Sequence[Any],
    n_workers: int,
    progress: Callable[[int, int], None] | None,
    fn: Callable[[Any], Any],
    sizes: Sequence[int] | None = None,
) -> list[Any]:
    """``fn`` of each job on a process pool, results in job order; progress counts
    ``sizes[i]`` replays for job i (default 1). On any interruption
    (KeyboardInterrupt, the SIGTERM the command turns into an exception) pending jobs
    are cancelled and every worker is terminated and joined before the exception
    goes on: no orphan processes."""
    weights = list(sizes) if sizes is not None else [1] * len(jobs)
    outcomes: list[Any] = [None] * len(jobs)
    pool = ProcessPoolExecutor(max_workers=n_workers, initializer=_ignore_sigint)
    try:
        # The largest jobs first (a replay group can be many replays): the last ones to
        # finish are short, so no worker waits long on one straggler at the end.
        order = sorted(range(len(jobs)), key=lambda i: -weights[i])
        futures: dict[Future[Any], int] = {pool.submit(fn, jobs[i]): i for i in order}
        pending = set(futures)
        done_count = 0
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                outcomes[futures[future]] = future.result()
                done_count += weights[futures[future]]
            if progress:
                progress(done_count, sum(weights))
    except BaseException:
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        for process in processes:
            process.join()
        raise
    pool.shutdown(wait=True)
    return outcomes


def run_jobs(
    jobs: Sequence[Any],
    n_workers: int,
    progress: Callable[[int, int], None] | None,
    trial: Callable[[Any], Any] | None = None,
    sizes: Sequence[int] | None = None,
) -> list[Any]:
    """``trial`` (default: a success-rate replay) of every job, results in job order:
    in ``n_workers`` processes (``_pool_map``), or in this one when it is 1. The one
    job runner of the evaluations; progress counts ``sizes[i]`` replays for job i."""
    fn = trial or _trial
    if n_workers > 1:
        return _pool_map(jobs, n_workers, progress, fn, sizes)
    weights = list(sizes) if sizes is not None else [1] * len(jobs)
    outcomes: list[Any] = []
    done = 0
    for job, weight in zip(jobs, weights, strict=True):
        outcomes.append(fn(job))
        done += weight
        if progress:
            progress(done, sum(weights))
    return outcomes


def _call_group(task: tuple[Callable[[list[Any], int], list[Any]], list[Any], int]) -> list[Any]:
    run_group, jobs, threads = task
    return run_group(jobs, threads)


def run_grouped(
    jobs: Sequence[Any],
    key: Callable[[Any], Hashable],
    run_group: Callable[[list[Any], int], list[Any]],
    n_workers: int,
    progress: Callable[[int, int], None] | None = None,
) -> list[Any]:
    """Outcomes in job order, the jobs of one ``key`` run together by
    ``run_group(jobs, threads)`` (one :func:`run_jobs` task each; ``threads`` = this
    worker's share of the cores, for the rollouts). The fast path of the evaluations."""
    groups: dict[Hashable, list[int]] = {}
    for i, job in enumerate(jobs):
        groups.setdefault(key(job), []).append(i)
    members = list(groups.values())
    threads = max(1, (os.cpu_count() or 1) // max(1, n_workers))
    tasks = [(run_group, [jobs[i] for i in m], threads) for m in members]
    if n_workers > 1 and multiprocessing.get_start_method() == "fork":
        worker_database()  # built here once: the forked workers inherit it
    results = run_jobs(tasks, n_workers, progress, _call_group, [len(m) for m in members])
    outcomes: list[Any] = [None] * len(jobs)
    for m, got in zip(members, results, strict=True):
        if len(got) != len(m):
            raise RuntimeError(f"a group of {len(m)} replays returned {len(got)} outcomes")
        for i, outcome in zip(m, got, strict=True):
            outcomes[i] = outcome
    return outcomes


def run_experiment(
    task: str,
    *,
    n_demos: int = N_EVAL_DEMOS,
    pcs: Sequence[int] | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ExperimentResult:
    try:
        experiment = EXPERIMENTS[task]
    except KeyError:
        raise UnknownNameError("evaluation task", task, EXPERIMENTS) from None
    demos = [f"{task}-eval-{i}" for i in range(n_demos)]
    loaded = {name: load_demo(name) for name in demos}
    jobs: list[tuple[str, str, tuple[ScheduleEntry, ...]]] = []
    layout: list[tuple[int, int]] = []  # (line index, k) per job block
    for line_index, line in enumerate(experiment.lines):
        for k in line.pcs:
            if pcs is not None and k not in pcs:
                continue
            layout.append((line_index, k))
            jobs.extend((experiment.scene, name, line.schedule(loaded[name], k)) for name in demos)
    n_workers = workers or min(len(jobs), os.cpu_count() or 1) or 1
    if legacy():
        outcomes: list[str] = run_jobs(jobs, n_workers, progress)
    else:
        # The replays of a demo whose schedules begin alike share their first part.
        outcomes = run_grouped(jobs, lambda job: (job[0], job[1], job[2][0]), _demo_group,
                               n_workers, progress)  # fmt: skip
    result = ExperimentResult(task, experiment.scene, demos)
    by_line: dict[int, LineResult] = {}
    for block, (line_index, k) in enumerate(layout):
        causes = Counter(outcomes[block * len(demos) : (block + 1) * len(demos)])
        line_result = by_line.setdefault(
            line_index, LineResult(experiment.lines[line_index].label, [], [], len(demos))
        )
        line_result.pcs.append(k)
        line_result.successes.append(causes.get("ok", 0))
        line_result.causes.append({cause: causes.get(cause, 0) for cause in CAUSES})
    result.lines = [by_line[i] for i in sorted(by_line)]
    return result

"""A sweep: every condition of the chosen tasks times N randomized trials, into a store.

The jobs are ordered trial index first (trial 0 of every condition, then trial 1, ...),
so a sweep stopped half-way has about as many trials of each condition, and its
partial report is already a fair one. Records are stored by the driver as they
arrive, whichever backend ran them.
"""

from __future__ import annotations

import hashlib
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from app.evaluation.backends import Backend, Job
from app.evaluation.store import ResultStore, SweepSettings
from app.evaluation.success import EXPERIMENTS
from app.evaluation.trials import Condition, TrialSeed
from synergies.errors import FdmsError, UnknownNameError

MAX_TRIALS = 100_000


def scene_fingerprint(tasks: tuple[str, ...]) -> str:
    """A digest of what the tasks' trials run on: each scene's MJCF (the scene and the
    hand and arm it includes, all generated), and the task's demonstrations, the
    evaluation ones replayed and the training ones its task synergy is fitted on
    (samples, arm path and phases). Not in it: the success thresholds and the Feix
    grasp set, which are code and embedded data that a scene change does not touch.

    The demonstrations' numbers go in rounded to 1e-6 (radians, metres, seconds), so a
    sweep resumes on a machine whose CPU rounds them otherwise in the last bits
    (docs/data.md): they differ by one unit in the last place there (2.2e-16 at most
    between two OpenBLAS kernels, in 1.6 % of the values), which crosses a rounding
    boundary of 1e-6 with odds of ~1e-10 a value; a change of a demonstration moves
    them by far more."""
    from synergies.datasets.demos import demo_names, load_demo

    digest = hashlib.sha256()
    for task in tasks:
        if task not in EXPERIMENTS:
            raise UnknownNameError("evaluation task", task, EXPERIMENTS)
        for path in _scene_files(EXPERIMENTS[task].scene):
            digest.update(path.read_bytes())
        for name in (n for n in demo_names() if n.startswith(f"{task}-")):
            demo = load_demo(name)
            for array in (demo.t, demo.postures, demo.arm_path):
                digest.update((np.round(array, 6) + 0.0).tobytes())  # + 0.0: no -0.0
            digest.update(repr(demo.phases).encode())
    return digest.hexdigest()[:16]


def _scene_files(scene: str) -> list[Path]:
    """The scene's MJCF file and the files it includes."""
    from app.sim.model import scene_path

    path = scene_path(scene)
    included = re.findall(r'<include\s+file="([^"]+)"', path.read_text())
    return [path, *(path.parent / name for name in included)]


def conditions(settings: SweepSettings) -> list[Condition]:
    out = []
    for task in settings.tasks:
        if task not in EXPERIMENTS:
            raise UnknownNameError("evaluation task", task, EXPERIMENTS)
        for line in EXPERIMENTS[task].lines:
            out += [
                Condition(task, line.label, k)
                for k in line.pcs
                if settings.pcs is None or k in settings.pcs
            ]
    return out


def plan(settings: SweepSettings) -> list[Job]:
    if not 1 <= settings.trials <= MAX_TRIALS:
        raise FdmsError(f"--trials {settings.trials}: must be in 1..{MAX_TRIALS}")
    if settings.seed < 0:
        raise FdmsError(f"--seed {settings.seed}: must be >= 0")
    points = conditions(settings)
    return [
        (condition, TrialSeed(settings.seed, index))
        for index in range(settings.trials)
        for condition in points
    ]


class Progress:
    """Trials done, rate and ETA on one stderr line (redrawn on a terminal; on a log,
    a line every 5 % of the sweep or 30 s, whichever comes first). Called as
    ``progress(done, total)``; the first call's ``done`` is what a resume found."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.total = 0
        self.already: int | None = None
        self.done = 0
        self.t0 = 0.0
        self._last_line = 0.0
        self._last_done = 0

    def line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        ran = self.done - (self.already or 0)
        rate = ran / elapsed if elapsed > 0 else 0.0
        left = self.total - self.done
        eta = f"{left / rate:.0f} s" if rate > 0 else "?"
        return f"{self.done}/{self.total} trials  {rate:.2f} trials/s  ETA {eta}"

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if self.already is None:
            self.already, self._last_done, self.t0, self._last_line = done, done, now, now
        self.done, self.total = done, total
        if self.tty:
            print(f"\r  {self.line()}   ", end="", file=self.stream, flush=True)
            return
        step = max(1, total // 20)
        first = done == self.already
        if first or done == total or done - self._last_done >= step or now - self._last_line >= 30:
            print(f"  {self.line()}", file=self.stream, flush=True)
            self._last_line, self._last_done = now, done

    def finish(self) -> None:
        if self.tty:
            print(file=self.stream, flush=True)


@dataclass(frozen=True)
class SweepRun:
    planned: int
    already: int  # found in the store (resume)
    ran: int
    seconds: float


def run_sweep(
    store: ResultStore,
    settings: SweepSettings,
    backend: Backend,
    *,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> SweepRun:
    """Run the trials of ``settings`` that ``store`` does not hold yet, storing each."""
    jobs = plan(settings)
    if hasattr(backend, "start"):
        # e.g. Ray's connection: before the store takes the sweep (a cluster that is not
        # there leaves no sweep behind) and before progress starts (it would skew rates).
        backend.start()
    store.start(settings, resume=resume)
    done = store.done_keys()
    todo = [(c, t) for c, t in jobs if (c.task, c.line, c.k, t.seed, t.index) not in done]
    already = len(jobs) - len(todo)
    t0 = time.perf_counter()
    ran = 0
    if progress:
        progress(already, len(jobs))
    for record in backend.run(todo):
        store.append(record)
        ran += 1
        if progress:
            progress(already + ran, len(jobs))
    return SweepRun(len(jobs), already, ran, time.perf_counter() - t0)

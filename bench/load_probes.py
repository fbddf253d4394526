"""The probes of ``bench/load.py`` (imported by it, not run by hand).

- ``Timeline``: wall and CPU time of each section of the dashboard's two loops,
  wrapped from outside: on the control loop the source read (its wait for the next
  sample), the core lock, the pipeline, the simulation targets and the whole tick; on
  the view loop the scene send and the tabs' panel refreshes.
- ``AttributingLatency``: the pipeline's latency counter that, for every sample that
  waited more than ``SLOW_S`` from its arrival to its target, names where that time
  went: the control-loop section that overlapped most of the wait (a sample that
  arrived while the loop was still in its source read waited for the loop to *wake*:
  the GIL or the OS), with that section's CPU share (little CPU: waiting; most:
  computing).
- ``GilProbe`` (a thread of the server process sleeping 2 ms in a loop, how late it
  wakes), ``GcTimer`` (each cyclic-GC collection), ``os_window`` (the OS probe, the
  same sleep loop in another process).
"""

from __future__ import annotations

import collections
import gc
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.streams.latency import LatencyStats

SLOW_S = 0.020  # a sample that waited longer is attributed to a cause
CONTROL_SECTIONS = ("source_read", "lock", "pipeline", "sim_target", "tick")
VIEW_SECTIONS = ("scene_send", "panels")
WAKE = "source_read"  # arrived while the loop sat in its read: the wait was its wake-up
READER = "source_thread"  # stamped on arrival, not yet queued by the source's reader thread


def late_ms(lateness: list[float]) -> dict[str, float]:
    data = np.array(lateness) * 1e3 if lateness else np.zeros(1)
    return {
        "p50_ms": round(float(np.percentile(data, 50)), 2),
        "p99_ms": round(float(np.percentile(data, 99)), 2),
        "max_ms": round(float(data.max()), 2),
    }


def os_window(samples: list[list[float]], start: float, end: float) -> dict[str, float]:
    return late_ms([late for t, late in samples if start <= t < end])


class Timeline:
    """Sections of the loops: (name, start, end, cpu) per thread, the recent ones kept
    for the attribution, all of them summarised per name."""

    def __init__(self, app: Any) -> None:
        core, sim = app.core, app.sim
        self._recent: dict[int, collections.deque[tuple[str, float, float, float]]] = (
            collections.defaultdict(lambda: collections.deque(maxlen=400))
        )
        self._open: dict[int, list[tuple[str, float, float]]] = collections.defaultdict(list)
        self.samples: dict[str, list[tuple[float, float]]] = collections.defaultdict(list)
        self.control_ident = app._threads["control"].ident
        for owner, name, section in (
            (core, "wait_for_sample", "source_read"),
            (core, "control_tick", "tick"),
            (sim, "set_hand_target", "sim_target"),
            (sim, "set_arm_target", "sim_target"),
            (sim, "mark_grasped", "sim_target"),
            (app, "_send_scene", "scene_send"),
        ):
            setattr(owner, name, self.timed(section, getattr(owner, name)))
        # When each sample was queued by the source's reader thread: a sample stamped
        # on arrival but queued late waited for that thread, not for the loop.
        self._queued: collections.deque[tuple[float, float]] = collections.deque(maxlen=2000)
        emit = core.source._emit

        def queued(sample: Any) -> Any:
            try:
                return emit(sample)
            finally:
                self._queued.append((sample.received_at, time.perf_counter()))

        core.source._emit = queued
        runner = core.recorder if core.recorder is not None else core.pipeline
        attribute = "process" if core.recorder is not None else "run"
        setattr(runner, attribute, self.timed("pipeline", getattr(runner, attribute)))
        core.lock = _TimedLock(core.lock, self)
        self.app = app

    def watch_sessions(self) -> None:
        """Time the tabs' panel refreshes too (each tab once)."""
        for session in list(self.app.sessions.values()):
            if not getattr(session.refresh_live, "_bench_timed", False):
                session.refresh_live = self.timed("panels", session.refresh_live)

    def timed(self, section: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def run(*args: Any, **kwargs: Any) -> Any:
            token = self.enter(section)
            try:
                return function(*args, **kwargs)
            finally:
                self.leave(section, *token)

        run._bench_timed = True  # type: ignore[attr-defined]
        return run

    def enter(self, section: str) -> tuple[float, float]:
        start, cpu = time.perf_counter(), time.thread_time()
        self._open[threading.get_ident()].append((section, start, cpu))
        return start, cpu

    def leave(self, section: str, start: float, cpu_start: float) -> None:
        end, cpu = time.perf_counter(), time.thread_time() - cpu_start
        ident = threading.get_ident()
        self._open[ident].pop()
        self._recent[ident].append((section, start, end, cpu))
        self.samples[section].append((end - start, cpu))

    def clear(self) -> None:
        self.samples.clear()

    def summary(self) -> dict[str, dict[str, float]]:
        """Per section: calls, wall p99 / max, and the CPU of the slowest call (small
        against its wall time: that call was waiting, not working)."""
        out = {}
        for section in (*CONTROL_SECTIONS, *VIEW_SECTIONS):
            taken = self.samples.get(section)
            if not taken:
                continue
            wall, cpu = (np.array(x) * 1e3 for x in zip(*taken, strict=True))
            slowest = int(wall.argmax())
            out[section] = {
                "n": len(taken),
                "wall_p99_ms": round(float(np.percentile(wall, 99)), 2),
                "wall_max_ms": round(float(wall[slowest]), 2),
                "cpu_of_slowest_ms": round(float(cpu[slowest]), 2),
            }
        return out

    def attribute(self, received_at: float, now: float) -> tuple[str, bool, dict[str, float]]:
        """Where the control loop was between a sample's arrival and now: the section
        (leaf first) that overlapped most of it, whether it was waiting there (CPU
        under half its wall time) rather than computing, and each section's overlap."""
        ident = threading.get_ident()
        overlap: dict[str, float] = collections.defaultdict(float)
        cpu_share: dict[str, tuple[float, float]] = {}
        cpu_now = time.thread_time()
        queued_at = next(
            (q for r, q in reversed(self._queued) if abs(r - received_at) < 5e-4), received_at
        )
        if queued_at > received_at:
            overlap[READER] = queued_at - received_at
            received_at = queued_at  # from here on the sample waited for the loop
        spans = list(self._recent[ident]) + [
            (s, t, now, cpu_now - c)
            for s, t, c in self._open[ident]  # still running
        ]
        for section, start, end, cpu in spans:
            seconds = min(end, now) - max(start, received_at)
            if seconds > 0:
                overlap[section] += seconds
                if end > start:
                    wall, used = cpu_share.get(section, (0.0, 0.0))
                    cpu_share[section] = (wall + end - start, used + cpu)
        leaves = {k: v for k, v in overlap.items() if k != "tick"}
        in_tick = (v for k, v in leaves.items() if k not in (WAKE, READER))
        in_tick_other = overlap.get("tick", 0.0) - sum(in_tick)
        if in_tick_other > 0:
            leaves["tick_other"] = in_tick_other
            cpu_share["tick_other"] = cpu_share.get("tick", (0.0, 0.0))
        uncovered = (now - received_at) - sum(v for k, v in leaves.items() if k != READER)
        if uncovered > 0:
            leaves["between_sections"] = uncovered  # the loop's own glue, or not running
        cause = max(leaves, key=leaves.__getitem__) if leaves else "between_sections"
        wall, used = cpu_share.get(cause, (0.0, 0.0))
        waiting = cause in (WAKE, READER, "lock") or wall <= 0 or used < 0.5 * wall
        return cause, waiting, {k: round(v * 1e3, 1) for k, v in sorted(leaves.items())}


class _TimedLock:
    """The core's RLock with its acquire wait timed as the ``lock`` section."""

    def __init__(self, inner: Any, timeline: Timeline) -> None:
        self._inner, self._timeline = inner, timeline

    def acquire(self, *args: Any, **kwargs: Any) -> bool:
        token = self._timeline.enter("lock")
        try:
            return bool(self._inner.acquire(*args, **kwargs))
        finally:
            self._timeline.leave("lock", *token)

    def release(self) -> None:
        self._inner.release()

    def __enter__(self) -> bool:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


@dataclass
class SlowSample:
    seconds: float
    section: str  # of the control loop, where most of the wait went
    waiting: bool  # rather than computing there
    sections_ms: dict[str, float]
    start: float  # the sample's arrival
    end: float  # its projection
    cause: str = ""


class AttributingLatency(LatencyStats):
    """``LatencyStats`` that names the cause of every sample wait over ``SLOW_S``."""

    def __init__(self, timeline: Timeline) -> None:
        super().__init__()
        self._timeline = timeline
        self.slow: list[SlowSample] = []
        self.frozen = False  # the window ended: later samples are not its
        self.created = time.perf_counter()

    def add(self, seconds: float) -> None:
        super().add(seconds)
        if seconds > SLOW_S and not self.frozen:
            now = time.perf_counter()
            section, waiting, overlap = self._timeline.attribute(now - seconds, now)
            self.slow.append(SlowSample(seconds, section, waiting, overlap, now - seconds, now))

    def report(self, probes: dict[str, list[tuple[float, float]]]) -> dict[str, Any]:
        """The slow samples by cause: the section, and for a wait (not computing) what
        held the thread, from the probes of the same moment: ``probes`` maps "gc"
        (collections), "gil" (a thread of this process) and "os" (one in another
        process) to (start, seconds) of their pauses or late wake-ups."""
        for sample in self.slow:
            sample.cause = _cause(sample, probes)
        causes = collections.Counter(sample.cause for sample in self.slow)
        stalls = _stalls(self.slow)
        worst = sorted(stalls, key=lambda stall: -stall[0].seconds)[:5]
        return {
            "threshold_ms": SLOW_S * 1e3,
            "count": len(self.slow),
            "of_samples": self.count,
            "by_cause": dict(causes.most_common()),
            "stalls": len(stalls),  # slow samples whose waits overlap are one stall
            "worst_stalls": [
                {
                    "at_s": round(s.start - self.created, 1),  # after the window began
                    "latency_ms": round(s.seconds * 1e3, 1),
                    "samples": n,
                    "cause": s.cause,
                    "sections_ms": s.sections_ms,
                }
                for s, n in worst
            ],
        }


def _stalls(slow: list[SlowSample]) -> list[tuple[SlowSample, int]]:
    """Slow samples grouped by overlapping waits: (the longest of each, how many)."""
    groups: list[list[SlowSample]] = []
    for sample in sorted(slow, key=lambda s: s.start):
        if groups and sample.start < max(s.end for s in groups[-1]):
            groups[-1].append(sample)
        else:
            groups.append([sample])
    return [(max(group, key=lambda s: s.seconds), len(group)) for group in groups]


def _cause(sample: SlowSample, probes: dict[str, list[tuple[float, float]]]) -> str:
    """``section: computing`` or ``section: waiting (why)``: the longest pause of each
    probe that overlapped the wait, against the time spent in that section."""
    name = {
        WAKE: "waking from the source read",
        READER: "the glove reader thread, before queuing the sample",
    }.get(sample.section, sample.section)
    if not sample.waiting:
        return f"{name}: computing"
    wait = sample.sections_ms.get(sample.section, 0.0) / 1e3

    def longest(probe: str) -> float:
        return max(
            (
                late
                for t, late in probes.get(probe, [])
                if t < sample.end and t + late > sample.start
            ),
            default=0.0,
        )

    if longest("gc") >= 0.5 * wait:
        why = "the garbage collector"
    elif longest("os") >= 0.5 * wait:
        why = "OS scheduling: a thread in another process was as late"
    elif longest("gil") >= 0.5 * wait:
        why = "the GIL: a thread of this process was as late, one elsewhere not"
    elif sample.section == "lock":
        why = "the core lock"
    else:
        why = "unclear: no probe was as late"
    return f"{name}: waiting ({why})"


class GcTimer:
    """How long each cyclic-GC collection in the server process stops it (GIL held)."""

    def __init__(self) -> None:
        self.pauses: list[tuple[float, float]] = []  # (start, seconds)
        self.taken: list[tuple[float, float]] = []  # those of the last take()
        self._start = 0.0
        gc.callbacks.append(self._callback)

    def _callback(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._start = time.perf_counter()
        else:
            self.pauses.append((self._start, time.perf_counter() - self._start))

    def take(self) -> dict[str, float]:
        self.taken, self.pauses = self.pauses, []
        return {"collections": len(self.taken), **late_ms([p for _, p in self.taken])}


class GilProbe:
    """A thread in the server process that sleeps 2 ms in a loop and records how late
    it wakes: to run again it needs the GIL (and a core)."""

    def __init__(self) -> None:
        self.lateness: list[tuple[float, float]] = []  # (start, seconds late)
        self.taken: list[tuple[float, float]] = []  # those of the last take()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="bench-gil-probe")
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            start = time.perf_counter()
            time.sleep(0.002)
            self.lateness.append((start, time.perf_counter() - start - 0.002))

    def take(self) -> dict[str, float]:
        self.taken, self.lateness = self.lateness, []
        return late_ms([late for _, late in self.taken])

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

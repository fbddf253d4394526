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
from typing import Any

import numpy as np

from app.streams.latency import LatencyStats

SLOW_S = 0.020  # a sample that waited longer is attributed to a cause
CONTROL_SECTIONS = ("source_read", "lock", "pipeline", "sim_target", "tick")
VIEW_SECTIONS = ("scene_send", "panels")
WAKE = "source_read"  # arrived while the loop sat in its read: the wait was its wake-up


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
        self._open: dict[int, list[tuple[str, float]]] = collections.defaultdict(list)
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
        start = time.perf_counter()
        self._open[threading.get_ident()].append((section, start))
        return start, time.thread_time()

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

    def attribute(self, received_at: float, now: float) -> tuple[str, dict[str, float]]:
        """Where the control loop was between a sample's arrival and now: the section
        (leaf first) that overlapped most of it, and each section's overlap in ms."""
        ident = threading.get_ident()
        overlap: dict[str, float] = collections.defaultdict(float)
        cpu_share: dict[str, tuple[float, float]] = {}
        spans = list(self._recent[ident]) + [(s, t, now, -1.0) for s, t in self._open[ident]]
        for section, start, end, cpu in spans:
            seconds = min(end, now) - max(start, received_at)
            if seconds > 0:
                overlap[section] += seconds
                if cpu >= 0 and end > start:
                    wall, used = cpu_share.get(section, (0.0, 0.0))
                    cpu_share[section] = (wall + end - start, used + cpu)
        leaves = {k: v for k, v in overlap.items() if k != "tick"}
        in_tick_other = overlap.get("tick", 0.0) - sum(
            v for k, v in leaves.items() if k not in ("source_read",)
        )
        if in_tick_other > 0:
            leaves["tick_other"] = in_tick_other
        uncovered = (now - received_at) - sum(leaves.values())
        if uncovered > 0:
            leaves["between_sections"] = uncovered  # the loop's own glue, or not running
        cause = max(leaves, key=leaves.__getitem__) if leaves else "unknown"
        label = _cause_label(cause, cpu_share.get(cause))
        return label, {k: round(v * 1e3, 1) for k, v in sorted(leaves.items())}


def _cause_label(section: str, share: tuple[float, float] | None) -> str:
    if section == WAKE:
        return "waking from the source read (GIL or OS scheduling)"
    if section == "lock":
        return "waiting for the core lock"
    if share is None or share[0] <= 0:
        return section
    doing = "computing" if share[1] >= 0.5 * share[0] else "waiting"
    return f"{section} ({doing})"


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


class AttributingLatency(LatencyStats):
    """``LatencyStats`` that names the cause of every sample wait over ``SLOW_S``."""

    def __init__(self, timeline: Timeline) -> None:
        super().__init__()
        self._timeline = timeline
        self.slow: list[tuple[float, str, dict[str, float]]] = []

    def add(self, seconds: float) -> None:
        super().add(seconds)
        if seconds > SLOW_S:
            now = time.perf_counter()
            cause, overlap = self._timeline.attribute(now - seconds, now)
            self.slow.append((seconds, cause, overlap))

    def report(self) -> dict[str, Any]:
        causes = collections.Counter(cause for _, cause, _ in self.slow)
        worst = sorted(self.slow, key=lambda s: -s[0])[:5]
        return {
            "threshold_ms": SLOW_S * 1e3,
            "count": len(self.slow),
            "of_samples": self.count,
            "by_cause": dict(causes.most_common()),
            "worst": [
                {"latency_ms": round(s * 1e3, 1), "cause": c, "sections_ms": o} for s, c, o in worst
            ],
        }


class GcTimer:
    """How long each cyclic-GC collection in the server process stops it (GIL held)."""

    def __init__(self) -> None:
        self.pauses: list[float] = []
        self._start = 0.0
        gc.callbacks.append(self._callback)

    def _callback(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._start = time.perf_counter()
        else:
            self.pauses.append(time.perf_counter() - self._start)

    def take(self) -> dict[str, float]:
        taken, self.pauses = self.pauses, []
        return {"collections": len(taken), **late_ms(taken)}


class GilProbe:
    """A thread in the server process that sleeps 2 ms in a loop and records how late
    it wakes: to run again it needs the GIL (and a core)."""

    def __init__(self) -> None:
        self.lateness: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="bench-gil-probe")
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            start = time.perf_counter()
            time.sleep(0.002)
            self.lateness.append(time.perf_counter() - start - 0.002)

    def take(self) -> dict[str, float]:
        taken, self.lateness = self.lateness, []
        return late_ms(taken)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

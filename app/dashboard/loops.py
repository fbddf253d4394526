"""The dashboard's loop threads: an iteration run until stopped, errors contained."""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable

CPU_READ_PERIOD_S = 0.1  # thread_time is a system call: read it at 10 Hz only


class LoopThread(threading.Thread):
    """Runs ``iteration`` until ``stop`` is set. An iteration that raises is counted
    and printed (the first five), and the loop goes on after 50 ms: a bug must not
    freeze the hand or every tab. ``cpu_s`` is the thread's CPU time so far."""

    def __init__(self, name: str, iteration: Callable[[], None], stop: threading.Event) -> None:
        super().__init__(name=name)
        self._iteration = iteration
        self._stop_event = stop
        self.errors = 0
        self.cpu_s = 0.0

    def run(self) -> None:
        cpu_start = time.thread_time()
        cpu_read = time.perf_counter()
        while not self._stop_event.is_set():
            try:
                self._iteration()
            except Exception:
                self.errors += 1
                if self.errors <= 5:
                    traceback.print_exc()
                self._stop_event.wait(0.05)
            if time.perf_counter() - cpu_read >= CPU_READ_PERIOD_S:
                cpu_read = time.perf_counter()
                self.cpu_s = time.thread_time() - cpu_start
        self.cpu_s = time.thread_time() - cpu_start


def next_due(due: float, period: float, now: float) -> float:
    """The tick after ``due``; after a stall, skip ahead rather than burst."""
    due += period
    return due if due >= now else now + period

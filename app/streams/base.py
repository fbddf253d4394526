"""What a source delivers (:class:`Sample`) and how consumers poll it (:class:`Source`).

Every source runs its own reader thread (socket, serial port, LSL inlet, synthetic
generator) that pushes checked samples into a bounded queue; consumers (the dashboard
loop at 100 Hz, ``fdms project``, the recorder) poll with :meth:`Source.read` /
:meth:`Source.drain` from their own thread and never block the reader.

Counters hold ``received == accepted + sum(dropped) + queued`` at any instant:
``accepted`` are samples handed to the consumer. When the queue is full (a burst of
thousands of samples) the *oldest* is dropped as ``burst_overflow``, so the consumer
always works on the freshest posture. ``lost`` turns true after 200 ms without a good
sample and clears by itself when samples return.

A *finite* source (a recording replayed without ``loop``) marks the end of its stream
with :meth:`QueueSource._finish`; :attr:`QueueSource.finished` turns true once that
mark is set and the consumer has taken every queued sample, so ``fdms project`` and
other consumers can stop on their own. Live sources and the synthetic glove (whose
scenarios repeat) never finish. ``realtime`` is false for a source that produces as
fast as the consumer takes samples (its stream clock, not the wall clock, is then the
measure of a run); ``nominal_rate_hz`` is the sample rate when the source knows it;
``listen_address`` says where a source that waits for a sender is listening.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from app.streams.drops import DropCounter, DropReason
from app.streams.gate import SampleGate
from synergies.errors import FdmsError, FdmsRuntimeError, first_line

LOST_AFTER_S = 0.2
DEFAULT_CAPACITY = 1024


class StreamError(FdmsError):
    """A source spec or stream is unusable as given (bad syntax, stream not found, a
    layout we cannot read): bad input, exit 2."""


class StreamUnavailableError(FdmsRuntimeError):
    """A well-formed source cannot run here and now: its port is in use, its device is
    missing or does not answer. A runtime failure (exit 1), not a ``ValueError``."""


class SourceStoppedError(FdmsRuntimeError):
    """A source's reader stopped on an error (``Source.error``): nothing more will come,
    and a command that was waiting for samples says so instead of holding the last
    posture for ever. A runtime failure (exit 1)."""

    @classmethod
    def of(cls, source: Source) -> SourceStoppedError:
        # Another library's message (OpenCV's, pyserial's) may run over several lines.
        reason = first_line(source.error) if source.error is not None else "no error"
        return cls(f"{source.name}: reader stopped: {reason}")


@dataclass(frozen=True)
class Sample:
    """One reading. ``t`` is the sender's clock (s); ``received_at`` is
    ``time.perf_counter()`` when it reached us, the start of the latency measurement."""

    t: float
    values: np.ndarray
    names: tuple[str, ...]
    kind: str  # "raw" (normalised 0..1), "glove" (rad), "hand" (10 joints, rad), "keypoints"
    received_at: float
    status: int | None = None  # CyberGlove status byte (bit 0: wrist switch) when sent
    # False when the sender gave no timestamp and ``t`` is our receive time
    # (``time.perf_counter()``); the gate keeps the two clocks apart (see SampleGate).
    stamped: bool = True
    confidence: float | None = None  # a camera's detection score (0..1) of these keypoints


@dataclass(frozen=True)
class SourceStats:
    received: int
    accepted: int
    dropped: dict[str, int]
    queued: int
    lost: bool
    lost_events: int
    rate_hz: float
    status: str = ""

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())


class SampleBatch(Protocol):
    """What ``Pipeline.run`` and ``Recorder.process`` take: anything that hands over
    its queued samples (a source, or a sample read ahead followed by its queue)."""

    def drain(self, max_items: int | None = None) -> list[Sample]: ...


@runtime_checkable
class Source(Protocol):
    name: str
    error: BaseException | None  # why the reader stopped, if it did

    def read(self, timeout: float = 0.0) -> Sample | None: ...
    def peek_latest(self) -> Sample | None: ...

    def drain(self, max_items: int | None = None) -> list[Sample]: ...
    def stats(self) -> SourceStats: ...
    @property
    def lost(self) -> bool: ...
    @property
    def finished(self) -> bool: ...
    def close(self) -> None: ...


@dataclass
class _Counters:
    received: int = 0
    accepted: int = 0
    lost_events: int = 0
    last_good: float | None = None
    window_start: float = field(default_factory=time.perf_counter)
    window_count: int = 0
    rate_hz: float = 0.0


class QueueSource:
    """Base of every source: gate, bounded queue, counters, stream-lost, reader thread.

    Subclasses run their reading loop in :meth:`_run` (started by :meth:`start`) and
    call :meth:`_emit` for each decoded sample and :meth:`_drop` for what they could
    not decode; both are safe from the reader thread.
    """

    calibration: Any = None  # a source that knows its glove's calibration sets this
    realtime: bool = True  # False: produces as fast as consumed (no wall-clock pacing)
    nominal_rate_hz: float | None = None  # the sender's sample rate, when known
    listen_address: str | None = None  # e.g. "udp 127.0.0.1:9000" for a listening source

    def __init__(
        self,
        name: str,
        *,
        capacity: int = DEFAULT_CAPACITY,
        lost_after: float = LOST_AFTER_S,
        block_when_full: bool = False,
    ) -> None:
        self.name = name
        self._capacity = capacity
        self._lost_after = lost_after
        self._block_when_full = block_when_full
        self._queue: deque[Sample] = deque()
        self._cond = threading.Condition()
        self._drops = DropCounter()
        self._gate = SampleGate()
        self._c = _Counters()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._status = "starting"
        self._ended = False  # the producer said no more samples will come (_finish)
        self.error: BaseException | None = None

    # ---- producer side (reader thread) -------------------------------------------
    def _set_status(self, text: str) -> None:
        self._status = text

    def _drop(self, reason: DropReason, n: int = 1) -> None:
        with self._cond:
            self._c.received += n
        self._drops.add(reason, n)

    def _emit(self, sample: Sample) -> bool:
        """Gate one sample and queue it; returns whether it was accepted."""
        now = sample.received_at
        with self._cond:
            # As-fast-as-possible producers wait for room instead of dropping.
            while self._block_when_full and len(self._queue) >= self._capacity:
                if self._stop.is_set():
                    return False
                self._cond.wait(0.1)
            self._c.received += 1
            last = self._c.last_good
            if last is not None and now - last > self._lost_after:
                # A sender that went away may come back with a fresh clock.
                self._gate.reset()
            reason = self._gate.check(
                sample.t, sample.values, sample.names, sample.kind, stamped=sample.stamped
            )
            if reason is not None:
                self._drops.add(reason)
                return False
            if last is not None and now - last > self._lost_after:
                self._c.lost_events += 1
            self._c.last_good = now
            self._c.window_count += 1
            if now - self._c.window_start >= 1.0:
                self._c.rate_hz = self._c.window_count / (now - self._c.window_start)
                self._c.window_start, self._c.window_count = now, 0
            while len(self._queue) >= self._capacity:
                self._queue.popleft()
                self._drops.add(DropReason.BURST_OVERFLOW)
            self._queue.append(sample)
            self._cond.notify_all()
            return True

    def _finish(self, ended: bool = True) -> None:
        """Mark the end of a finite stream (``ended=False``: it was restarted, e.g. a
        replay played again). Call after the last :meth:`_emit`."""
        with self._cond:
            self._ended = ended
            self._cond.notify_all()

    def _reset_clock(self) -> None:
        """The sender restarted (reconnect): its timestamps may start over."""
        with self._cond:
            self._gate.reset()

    # ---- consumer side ------------------------------------------------------------
    def read(self, timeout: float = 0.0) -> Sample | None:
        """The oldest queued sample, waiting up to ``timeout`` s; None if none came."""
        with self._cond:
            if not self._queue and timeout > 0:
                self._cond.wait_for(
                    lambda: bool(self._queue) or self._ended or self._stop.is_set(), timeout
                )
            if not self._queue:
                return None
            sample = self._queue.popleft()
            self._c.accepted += 1
            self._cond.notify_all()
            return sample

    def peek_latest(self) -> Sample | None:
        """The newest queued sample, left in the queue (for displays that only need it)."""
        with self._cond:
            return self._queue[-1] if self._queue else None

    def drain(self, max_items: int | None = None) -> list[Sample]:
        """Everything queued (at most ``max_items``), oldest first, without waiting."""
        with self._cond:
            n = len(self._queue) if max_items is None else min(max_items, len(self._queue))
            out = [self._queue.popleft() for _ in range(n)]
            self._c.accepted += n
            if n:
                self._cond.notify_all()
            return out

    def __iter__(self) -> Iterator[Sample]:
        while not self._stop.is_set() and not self.finished:
            sample = self.read(timeout=0.1)
            if sample is not None:
                yield sample

    @property
    def lost(self) -> bool:
        if self._ended:  # a stream that ended is not a lost one
            return False
        last = self._c.last_good
        return last is None or time.perf_counter() - last > self._lost_after

    @property
    def finished(self) -> bool:
        """True once a finite source has ended and every queued sample was taken:
        nothing more will come (unless the source is restarted, e.g. a replay)."""
        with self._cond:
            return self._ended and not self._queue

    @property
    def closed(self) -> bool:
        return self._stop.is_set()

    def stats(self) -> SourceStats:
        with self._cond:
            c = self._c
            rate = c.rate_hz
            now = time.perf_counter()
            if c.last_good is None or now - c.last_good > 1.0:
                rate = 0.0
            return SourceStats(
                received=c.received,
                accepted=c.accepted,
                dropped=self._drops.snapshot(),
                queued=len(self._queue),
                lost=self.lost,
                lost_events=c.lost_events,
                rate_hz=rate,
                status=self._status,
            )

    # ---- lifecycle ----------------------------------------------------------------
    def start(self) -> QueueSource:
        if self._thread is None:
            self._thread = threading.Thread(target=self._guarded_run, name=self.name, daemon=True)
            self._thread.start()
        return self

    def _guarded_run(self) -> None:
        try:
            self._run()
        except Exception as err:  # a reader must never take the consumer down
            self.error = err
            self._set_status(f"reader stopped: {err}")

    def _run(self) -> None:
        raise NotImplementedError

    def _on_close(self) -> None:
        """Release sockets/ports; called once from :meth:`close`."""

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        self._on_close()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._set_status("closed")

    def wait_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Poll ``predicate`` until true or ``timeout`` s (for tools and tests)."""
        deadline = time.perf_counter() + timeout
        while not predicate():
            if time.perf_counter() > deadline:
                return False
            time.sleep(0.005)
        return True

    def __enter__(self) -> QueueSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

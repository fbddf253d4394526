"""The teleop core's live half: what the control loop calls, sample by sample.

A mixin of :class:`~app.dashboard.core.TeleopCore` (it uses the core's lock, source,
pipeline, switcher and recorder). The control loop (``app.dashboard.app``) sleeps in
:meth:`~LiveControl.wait_for_sample` and projects what arrived with
:meth:`~LiveControl.control_tick`; with the sliders it calls ``control_tick`` at
100 Hz to hold their posture, and records each such step on the topics a stream's
steps use.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import numpy as np

from app.streams.base import QueueSource, Sample, SampleBatch
from app.streams.pipeline import PipelineOutput


class LiveControl:
    # Provided by TeleopCore.
    lock: Any
    hand: Any
    source: QueueSource | None
    pipeline: Any
    switcher: Any
    recorder: Any
    auto_mode: Any
    demo_arm: Any
    traces: Any
    slider_coords: np.ndarray
    target: np.ndarray
    input_posture: np.ndarray | None
    source_error: str | None
    _discard_while_paused: bool
    _now: Callable[[], float]
    _command: Callable[[np.ndarray], None]
    _after_switch: Callable[[], None]
    _changed: Callable[[str], None]
    # Provided by SceneControl.
    _after_output: Callable[[float, bool], None]
    take_announcement: Callable[[], bool]

    def wait_for_sample(self, timeout: float) -> tuple[QueueSource, Sample] | None:
        """Block up to ``timeout`` s for the next sample (the loop sleeps here, so a
        sample is projected the moment it arrives, not at the next 100 Hz tick)."""
        source = self.source
        if source is None or self._discard_while_paused:
            time.sleep(timeout)
            return None
        sample = source.read(timeout=timeout)
        return None if sample is None else (source, sample)

    def control_tick(self, first: tuple[QueueSource, Sample] | None = None) -> int:
        """Project the queued samples (after ``first``, from :meth:`wait_for_sample`) or,
        with the sliders, hold their posture; returns the number of targets made."""
        switched = False
        with self.lock:
            source, pipeline = self.source, self.pipeline
            if source is None or pipeline is None:
                now = self._now()
                self._command(self.switcher.from_coords(self.slider_coords, now))
                self._record_slider_step(now)
                return 0
            if self._discard_while_paused:
                source.drain()  # the hand holds; samples that came while paused are skipped
                return 0
            batch: SampleBatch = source
            if first is not None and first[0] is source:
                batch = _FirstThenQueued(first[1], source)
            if self.recorder is not None:
                outputs = self.recorder.process(pipeline, batch)
            else:
                outputs = pipeline.run(batch)
            for out in outputs:
                self._take_output(out)
                if self.auto_mode is not None and self.auto_mode.observe(out):
                    self._after_switch()  # the selector switched: new sliders, new plot
                    switched = True
            if source.error is not None and self.source_error is None:
                self.source_error = str(source.error)
        if self.take_announcement() or switched:
            self._changed("synergy")
        return len(outputs)

    def _record_slider_step(self, t: float) -> None:
        """While recording with the sliders: switches, hand target and coordinates on the
        same topics a stream's steps use (a stream's come from ``Recorder.process``)."""
        recorder = self.recorder
        if recorder is None or not recorder.active:
            return
        from app.mcapfile.schemas import HAND_TARGET, SYNERGY_COORDS

        recorder.record_switches(SimpleNamespace(switcher=self.switcher))
        synergy, pcs = self.switcher.active.name, self.switcher.pcs
        recorder.record(
            HAND_TARGET,
            {
                "t": t,
                "name": list(self.hand.joints),
                "position": [float(v) for v in self.target],
                "synergy": synergy,
                "pcs": pcs,
            },
        )
        recorder.record(
            SYNERGY_COORDS,
            {
                "t": t,
                "synergy": synergy,
                "pcs": pcs,
                "coords": [float(v) for v in self.slider_coords],
            },
        )

    def _take_output(self, out: PipelineOutput) -> None:
        self.input_posture = out.q
        self.slider_coords = out.coords
        self.traces.append(out.t, out.q, out.target)
        self._command(out.target)
        if self.source is not None:
            # A replayed demonstration moves the arm along its own path (demo_arm.py).
            started_over = self.demo_arm.follow(self.source, out.t)
            self._after_output(out.t, started_over)


class _FirstThenQueued:
    """A sample already read from ``source``, then whatever it has queued: what
    ``Pipeline.run`` / ``Recorder.process`` drain, so both see every sample once."""

    def __init__(self, first: Sample, source: QueueSource) -> None:
        self._first: Sample | None = first
        self._source = source

    def drain(self, max_items: int | None = None) -> list[Sample]:
        head = [self._first] if self._first is not None else []
        self._first = None
        rest = self._source.drain(None if max_items is None else max(max_items - len(head), 0))
        return head + rest

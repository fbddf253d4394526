"""``recording:PATH`` -- replay a recorded glove stream as a live source, with a timeline.

The replayed samples go through whatever pipeline the consumer runs, so the dashboard
re-projects the recorded motion with the synergy and PC count chosen *now*; the
recorded hand targets stay available (``recorded_frame``) for the ghost hand. The
source carries the recorded calibration and retargeting map (``calibration``,
``retarget``) so ``Pipeline.for_source(src, switcher, retarget=src.retarget)``
calibrates exactly as the session did.

Timeline: ``play``/``pause``, ``seek(s)``, ``step(n)``, ``speed`` 0.25-4x, ``loop``,
``position``/``duration`` in seconds from the first sample. Emitted timestamps stay
monotonic across seeks and loops (the recorded ``t`` plus an offset that grows on
every jump back), so the source gate and the low-pass filter see a sane clock while
intervals within a stretch of playback are the recorded ones. At the end of a replay
without ``loop`` the source is ``finished`` (``fdms project`` stops there) until
``play`` starts it again.

The file is untrusted: a recorded input message that is not a sample is dropped and
counted as ``garbage`` where it falls in the replay, and where the log times go back
the timeline counts a typical sample period (reading the messages:
:mod:`app.streams.sources.recorded_messages`).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from app.mcapfile.metadata import attachment_document
from app.mcapfile.reader import Recording, load_recording
from app.mcapfile.schemas import EVENTS, HAND_POSTURE, HAND_TARGET, SYNERGY_COORDS
from app.streams.base import QueueSource
from app.streams.calibration import Calibration
from app.streams.drops import DropReason
from app.streams.keypoint_stage import KeypointSettings
from app.streams.playback_clock import (
    MAX_SPEED,
    MIN_SPEED,
    PlaybackClock,
    PlaybackControls,
    checked_speed,
)
from app.streams.retarget import RetargetMap
from app.streams.sources.recorded_messages import (
    first_sample,
    input_topic,
    raw_samples,
    recorded_vector,
    recorder_order,
    timeline,
)
from app.streams.spec import SourceSpec, option_bool, option_float


@dataclass(frozen=True)
class RecordedFrame:
    """The hand as recorded at one sample: for the ghost hand and comparisons."""

    index: int
    t: float
    target: np.ndarray | None  # projected target as recorded
    posture: np.ndarray | None  # retargeted posture before projection
    coords: np.ndarray | None
    synergy: str | None
    pcs: int | None
    problem: str | None = None  # a recorded vector here is malformed: left out (None)


def _recorded_config(recording: Recording, stem: str, names: tuple[str, ...]) -> object | None:
    """The parsed ``<stem>-<n>.yaml`` attachment of an n-sensor layout, else ``<stem>.yaml``."""
    for name in (f"{stem}-{len(names)}.yaml", f"{stem}.yaml"):
        data = recording.attachments.get(name)
        if data is not None:
            return attachment_document(name, data, recording.path)
    return None


def recorded_calibration(recording: Recording, names: tuple[str, ...]) -> Calibration | None:
    document = _recorded_config(recording, "calibration", names)
    return None if document is None else Calibration.from_dict(document, "recorded calibration")


def recorded_retarget(recording: Recording, names: tuple[str, ...]) -> RetargetMap | None:
    document = _recorded_config(recording, "retarget", names)
    return None if document is None else RetargetMap.from_dict(document, "recorded retarget map")


def recorded_keypoint_settings(recording: Recording) -> KeypointSettings | None:
    """How the session turned a camera's keypoints into postures (``keypoints.yaml``)."""
    data = recording.attachments.get("keypoints.yaml")
    if data is None:
        return None
    document = attachment_document("keypoints.yaml", data, recording.path)
    return KeypointSettings.from_dict(document, "recorded keypoints.yaml")


def _aligned(recording: Recording, topic: str, raw_log: np.ndarray) -> np.ndarray:
    """For each raw sample, the index of the message of ``topic`` logged with it, or -1."""
    channel = recording.channels.get(topic)
    if channel is None or not len(channel):
        return np.full(len(raw_log), -1)
    # Sorted first: log times that went back (see ``timeline``) are not in order.
    order = np.argsort(channel.log_time, kind="stable")
    times = channel.log_time[order]
    idx = np.searchsorted(times, raw_log, side="right") - 1
    ok = (idx >= 0) & (times[np.maximum(idx, 0)] == raw_log)
    return np.where(ok, order[np.maximum(idx, 0)], -1)


class ReplaySource(PlaybackControls, QueueSource):
    def __init__(
        self, path: str | Path, *, speed: float = 1.0, loop: bool = False, playing: bool = True
    ) -> None:
        self.recording = load_recording(path)
        super().__init__(f"recording:{path}")
        self._samples = raw_samples(self.recording)
        names = first_sample(self.recording, self._samples).names
        raw = self.recording[input_topic(self.recording)]
        self._offsets = timeline(raw.log_time)  # seconds from the first sample
        if len(self._offsets) > 1 and self._offsets[-1] > 0:
            self.nominal_rate_hz = (len(self._offsets) - 1) / float(self._offsets[-1])
        self.calibration = recorded_calibration(self.recording, names)
        self.retarget = recorded_retarget(self.recording, names)
        self.keypoint_settings = recorded_keypoint_settings(self.recording)
        self._targets = _aligned(self.recording, HAND_TARGET, raw.log_time)
        self._postures = _aligned(self.recording, HAND_POSTURE, raw.log_time)
        self._coords = _aligned(self.recording, SYNERGY_COORDS, raw.log_time)
        self._control = threading.Condition()
        self._clock = PlaybackClock(
            end=self.duration, speed=checked_speed(speed, "replay speed"), playing=playing
        )
        self.loop = loop
        self._next = 0  # index of the next sample to emit
        self._t_offset = 0.0
        self._last_t: float | None = None
        self._last_index = -1
        self.bad_frames = 0  # recorded frames asked for with a malformed vector
        note = " (recovered from a truncated file)" if self.recording.recovered else ""
        self._set_status(f"replaying {Path(path).name}{note}")

    # -- timeline ----------------------------------------------------------------------
    @property
    def duration(self) -> float:
        return float(self._offsets[-1])

    @property
    def n_samples(self) -> int:
        return len(self._samples)

    @property
    def position(self) -> float:
        with self._control:
            return self._clock.position()

    @property
    def index(self) -> int:
        """Index of the last emitted sample (-1 before the first)."""
        return self._last_index

    def play(self) -> None:
        with self._control:
            if not self._clock.playing:
                if self._next >= self.n_samples:  # at the end: play again from the start
                    self._seek_locked(0.0)
                self._finish(False)  # playing again: the stream goes on
                self._clock.play()
                self._control.notify_all()

    def seek(self, seconds: float) -> None:
        """Jump to ``seconds`` from the start; the next sample emitted is the one there."""
        with self._control:
            self._seek_locked(seconds)
            self._control.notify_all()

    def _seek_locked(self, seconds: float) -> None:
        pos = min(max(float(seconds), 0.0), self.duration)
        self._next = int(np.searchsorted(self._offsets, pos, side="left"))
        self._last_index = self._next - 1  # so step(1) emits the sample at the new position
        self._clock.move_to(pos)

    def step(self, n: int = 1) -> None:
        """Pause and emit the sample ``n`` after (or, negative, before) the current one."""
        with self._control:
            target = min(max(self._last_index + n, 0), self.n_samples - 1)
            self._next = target
            self._emit_index(target)
            self._clock.pause(at=float(self._offsets[target]))
            self._control.notify_all()

    # -- ghost hand ----------------------------------------------------------------------
    def recorded_frame(
        self, index: int | None = None, joints: int | None = None
    ) -> RecordedFrame | None:
        """The recorded hand at sample ``index`` (default: the last emitted one). Each
        recorded vector is checked (``recorded_vector``; targets and postures against
        ``joints``, the hand's joint count, when given): a malformed one is None and
        named in ``problem``, and counted in ``bad_frames``."""
        i = self._last_index if index is None else index
        if not 0 <= i < self.n_samples:
            return None
        vectors: dict[str, np.ndarray | None] = {}
        bad: list[str] = []
        synergy = pcs = None
        for topic, rows, key, length in (
            (HAND_TARGET, self._targets, "position", joints),
            (HAND_POSTURE, self._postures, "position", joints),
            (SYNERGY_COORDS, self._coords, "coords", None),
        ):
            vectors[topic] = None
            if rows[i] < 0:
                continue
            message = self.recording[topic].messages[rows[i]]
            vectors[topic] = recorded_vector(message, key, length)
            if vectors[topic] is None:
                bad.append(f"{topic} {key}")
            if topic == HAND_TARGET:
                synergy = (
                    message.get("synergy") if isinstance(message.get("synergy"), str) else None
                )
                pcs = message.get("pcs") if type(message.get("pcs")) is int else None
        problem = None
        if bad:
            self.bad_frames += 1
            shape = f"{joints} finite numbers" if joints is not None else "finite numbers"
            problem = f"sample {i}: recorded {', '.join(bad)} is not {shape}; left out"
        sample = self._samples[i]
        return RecordedFrame(
            i,
            float("nan") if sample is None else sample.t,
            vectors[HAND_TARGET],
            vectors[HAND_POSTURE],
            vectors[SYNERGY_COORDS],
            synergy,
            pcs,
            problem,
        )

    def timeline_events(self) -> list[tuple[float, dict[str, Any]]]:
        """(position s, event) of every recorded event, for markers on the slider."""
        if EVENTS not in self.recording.channels:
            return []
        events = self.recording[EVENTS]
        raw = self.recording[input_topic(self.recording)]
        first = raw.log_time[0]
        # Where the log times went back the timeline is shifted from them (``timeline``):
        # an event moves with the sample handed over just before it.
        shift = self._offsets - (raw.log_time - first) / 1e9
        before = np.searchsorted(recorder_order(raw), recorder_order(events), side="right") - 1
        return [
            ((lt - first) / 1e9 + shift[max(int(b), 0)], e)
            for lt, b, e in zip(events.log_time, before, events.messages, strict=True)
        ]

    # -- emitting ----------------------------------------------------------------------
    def _emit_index(self, i: int) -> None:
        sample = self._samples[i]
        if sample is None:  # not a sample: counted where it falls, as a live source would
            self._drop(DropReason.GARBAGE)
            self._last_index = i
            return
        t = sample.t + self._t_offset
        if self._last_t is not None and t <= self._last_t:
            # A jump back (seek, step back, loop): shift the clock so it keeps increasing.
            period = float(np.median(np.diff(self._offsets))) if self.n_samples > 1 else 0.01
            self._t_offset += self._last_t - t + max(period, 1e-6)
            t = sample.t + self._t_offset
        self._last_t, self._last_index = t, i
        self._emit(replace(sample, t=t, received_at=time.perf_counter()))

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._control:
                if not self._clock.playing:
                    self._control.wait(0.1)
                    continue
                pos = self._clock.position()
                while self._next < self.n_samples and self._offsets[self._next] <= pos:
                    self._emit_index(self._next)
                    self._next += 1
                if self._next >= self.n_samples:
                    if self.loop:
                        self._seek_locked(0.0)
                        continue
                    self._clock.pause(at=self.duration)
                    self._set_status("replay ended")
                    self._finish()  # end of stream: consumers may stop (see .finished)
                    continue
                due = self._clock.wall_seconds(self._offsets[self._next] - pos)
                self._control.wait(min(max(due, 0.0), 0.05))

    def _on_close(self) -> None:
        with self._control:
            self._control.notify_all()


def open_recording_source(spec: SourceSpec) -> ReplaySource:
    return ReplaySource(
        spec.target,
        speed=option_float(spec, "speed", 1.0, MIN_SPEED, MAX_SPEED),
        loop=option_bool(spec, "loop", False),
    )

"""``Recorder``: records a live session in the background, for the dashboard and the CLI.

The live loop only pays for a ``time.time_ns()`` and a queue put per message: payload
building, JSON encoding, compression and file I/O run on the recorder's own thread,
which flushes at least every 50 ms (``writer.DEFAULT_FLUSH_INTERVAL_S``) so a crash
loses at most 100 ms. The log time of each message is the wall clock when the live
loop handed it over. Every event's ``t`` is seconds since the recording started on
that same clock (``(log_time - started_at_ns) / 1e9``); the producer's own time of an
event, where it has one, goes into its ``detail`` (``stream_t``: the glove stream's
sample clock; ``sim_t``: simulation time).

An attachment is not written again when a reader already gets the same bytes for its
name: from the last attachment of that name or, while there is none, from the
layout-independent one it falls back to (``calibration-22.yaml`` -> ``calibration.yaml``).

A write error (disk full, file deleted, device gone) stops the recording, sets
``error`` to a one-line message and leaves the file readable up to the last flush.
"""

from __future__ import annotations

import contextlib
import queue
import re
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.mcapfile.errors import RecordingError, RecordingRefusedError
from app.mcapfile.foxglove import frame_names, scene_update
from app.mcapfile.metadata import SessionInfo, write_session_header
from app.mcapfile.schemas import (
    ARM_POSE,
    EVENTS,
    FOXGLOVE_TOPICS,
    GRASP_QUALITY,
    SCENE,
    TOPICS,
)
from app.mcapfile.writer import DEFAULT_FLUSH_INTERVAL_S, RecordingWriter
from app.recording import messages
from app.recording.live import PipelineTap, process_and_record
from synergies.errors import FdmsError, UnknownNameError

if TYPE_CHECKING:
    from app.streams.base import SampleBatch
    from app.streams.pipeline import Pipeline, PipelineOutput

DEFAULT_DIRECTORY = Path("recordings")
MAX_QUEUED = 200_000  # ~ 5 min of a stalled disk at 100 Hz x 7 channels, then drop
_STOP = object()
# /tf at most this often: every body's pose is ~6 kB of JSON, and Foxglove interpolates
# between frames; at 30 Hz the hand still moves smoothly (the joint states keep every frame).
TF_PERIOD_NS = 1_000_000_000 // 30
_LAYOUT_SUFFIX = re.compile(r"-\d+(\.[A-Za-z0-9]+)$")  # calibration-22.yaml: per glove layout


@dataclass(frozen=True)
class _Attachment:
    name: str
    media_type: str
    data: bytes

    @staticmethod
    def payloads(_: object) -> list[tuple[str, dict]]:
        return []


def _grasp_payloads(sample: Any) -> list[tuple[str, dict]]:
    from app.sim.grasp import SAMPLE_FIELDS

    row = sample.to_row()
    return [(GRASP_QUALITY, {k: row[k] for k in SAMPLE_FIELDS})]


def _already_attached(attached: Mapping[str, bytes], name: str, data: bytes) -> bool:
    """The same bytes are what a reader gets for ``name`` already: the last attachment
    of that name, or, while there is none, the one it falls back to
    (``calibration-22.yaml`` -> ``calibration.yaml``, see ``reprojection``)."""
    if name in attached:
        return attached[name] == data
    fallback = _LAYOUT_SUFFIX.sub(r"\1", name)
    return fallback != name and attached.get(fallback) == data


def default_recording_path(name: str = "session", directory: Path = DEFAULT_DIRECTORY) -> Path:
    """``recordings/<UTC timestamp>-<name>.mcap``, never an existing file."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-.") or "session"
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    path = directory / f"{stamp}-{safe}.mcap"
    n = 1
    while path.exists():
        n += 1
        path = directory / f"{stamp}-{safe}-{n}.mcap"
    return path


@dataclass(frozen=True)
class RecorderStatus:
    recording: bool
    path: Path | None
    started_at_ns: int | None
    elapsed_s: float
    messages: int
    bytes: int
    dropped: int  # objects not recorded: queue overflow (stalled disk) or malformed
    error: str | None

    @property
    def text(self) -> str:
        """One status line for the dashboard."""
        if self.error:
            return f"recording stopped: {self.error}"
        if not self.recording:
            return f"saved {self.path} ({self.messages} messages)" if self.path else "not recording"
        minutes, seconds = divmod(int(self.elapsed_s), 60)
        return f"REC {minutes:02d}:{seconds:02d} · {self.bytes / 1e6:.1f} MB · {self.path}"


# A queued item: (converter, object, log time ns). Converters turn what the live loop
# handed over into (topic, payload) pairs, on the recorder thread.
_Item = tuple[Callable[[Any], list[tuple[str, dict]]], Any, int]


class Recorder:
    """Start/stop recording; feed it pipeline outputs, simulation states and events.

    All ``record_*`` methods are cheap no-ops while not recording, and thread-safe.
    """

    def __init__(self, flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S) -> None:
        self.flush_interval_s = flush_interval_s
        self._lock = threading.Lock()
        self._queue: queue.SimpleQueue[_Item | object] = queue.SimpleQueue()
        self._writer: RecordingWriter | None = None
        self._thread: threading.Thread | None = None
        self._path: Path | None = None
        self._started_ns: int | None = None
        self._stopped_ns: int | None = None
        self._messages = 0
        self._dropped = 0
        self._error: str | None = None
        self._active = False
        self._wake = threading.Event()  # stop() wakes the recorder thread at once
        self.pipeline_tap = PipelineTap()
        self._task_success = False
        self._frames: tuple[str, ...] | None = None  # body frame ids of the recorded scene
        self._last_tf_ns = 0
        self.last_problem: str | None = None  # why the last dropped object was not recorded

    # -- control ---------------------------------------------------------------------
    def start(
        self,
        path: str | Path | None = None,
        session: SessionInfo | None = None,
        *,
        directory: Path = DEFAULT_DIRECTORY,
        overwrite: bool = True,
    ) -> Path:
        """Open the file and start recording; raises ``RecordingError`` if it cannot.

        ``overwrite=False`` refuses an existing ``path``; a default path (``path`` None)
        never replaces an existing file.
        """
        session = session or SessionInfo()
        with self._lock:
            if self._active:
                raise RecordingRefusedError(f"already recording to {self._path}")
            if path is None:
                target, overwrite = default_recording_path(session.name, directory), False
            else:
                target = Path(path)
            writer = RecordingWriter(
                target, flush_interval_s=self.flush_interval_s, overwrite=overwrite
            )
            started = time.time_ns()
            try:
                write_session_header(writer, session, started)
            except BaseException:
                writer.abandon()  # what was written stays a readable (empty) recording
                raise
            self._writer, self._path, self._started_ns = writer, target, started
            self._stopped_ns, self._messages, self._dropped, self._error = None, 0, 0, None
            self._queue = queue.SimpleQueue()
            self._wake.clear()
            self.pipeline_tap = PipelineTap()
            self._task_success = False
            self._active = True
            self._thread = threading.Thread(target=self._run, name="fdms-recorder", daemon=True)
            self._thread.start()
        self._event("recording_started", str(target), started, {"source": session.source})
        self._describe_scene(session.scene, started)
        return target

    def _describe_scene(self, scene: str, started_ns: int) -> None:
        """The scene's shapes once on ``/scene``; from now on each ``record_sim`` also
        writes every body's pose to ``/tf`` (what Foxglove's 3D panel needs)."""
        self._frames, self._last_tf_ns = None, 0
        if not scene:
            return
        from app.sim.model import load_model

        try:
            model = load_model(scene)
        except FdmsError:  # not one of our scenes: the joint states are still recorded
            return
        self._frames = frame_names([model.body(i).name for i in range(model.nbody)])
        self._put(lambda m: [(SCENE, scene_update(m, started_ns))], model, started_ns)

    def stop(self) -> RecorderStatus:
        """Write everything queued, close the file (summary + footer), return the status."""
        with self._lock:
            thread = self._thread
            if self._active:
                self._active = False
                self._queue.put(_STOP)
                self._wake.set()
        if thread is not None:
            thread.join()
        with self._lock:
            self._thread = None
        return self.status

    @property
    def recording(self) -> bool:
        return self._active

    @property
    def error(self) -> str | None:
        return self._error

    @property
    def path(self) -> Path | None:
        return self._path

    @property
    def status(self) -> RecorderStatus:
        writer = self._writer
        end = self._stopped_ns if self._stopped_ns is not None else time.time_ns()
        return RecorderStatus(
            recording=self._active,
            path=self._path,
            started_at_ns=self._started_ns,
            elapsed_s=0.0 if self._started_ns is None else (end - self._started_ns) / 1e9,
            messages=self._messages,
            bytes=writer.bytes_written if writer is not None else 0,
            dropped=self._dropped,
            error=self._error,
        )

    # -- feeding (live loop side) ------------------------------------------------------
    def _put(
        self, convert: Callable[[Any], list[tuple[str, dict]]], obj: Any, log_ns: int | None = None
    ) -> None:
        if not self._active:
            return
        if self._queue.qsize() > MAX_QUEUED:
            self._dropped += 1
            return
        self._queue.put((convert, obj, time.time_ns() if log_ns is None else log_ns))

    def record_step(self, step: messages.Step) -> None:
        """One pipeline step: raw sample, calibrated angles, posture, target, coords."""
        self._put(messages.from_step, step)

    def process(
        self, pipeline: Pipeline, source: SampleBatch, max_items: int | None = None
    ) -> list[PipelineOutput]:
        """Drop-in for ``pipeline.run(source)`` that records every step while recording."""
        return process_and_record(self, pipeline, source, max_items)

    def record_attachment(self, name: str, media_type: str, data: bytes) -> None:
        """A file to keep with the session (a new calibration, a task plan, ...)."""
        self._put(_Attachment.payloads, _Attachment(name, media_type, data))

    def record_sample(self, sample: Any) -> None:
        """A raw ``Sample`` that did not go through a pipeline (e.g. dropped ones)."""
        self._put(messages.from_sample, sample)

    def record_sim(self, state: Any, ee_body: int | None = None) -> None:
        """A ``SimState``: hand and arm joints, and the pose of body ``ee_body`` if given.

        The moment the task turns successful is recorded as a ``task_success`` event.
        """
        if not self._active:
            return
        now = time.time_ns()
        frames = None
        if self._frames is not None and now - self._last_tf_ns >= TF_PERIOD_NS:
            frames, self._last_tf_ns = self._frames, now
        self._put(messages.from_sim_state, messages.SimSnapshot(state, ee_body, now, frames), now)
        task = getattr(state, "task", None)
        if task is None:
            return
        success = bool(task.success)
        if success and not self._task_success:
            self.record_event("task_success", text=task.text, task=task.name, sim_t=state.time)
        self._task_success = success

    def record_arm_pose(
        self, position: Any, quat_wxyz: Any, t: float, frame: str = "world"
    ) -> None:
        """The end-effector pose, when the caller computes it itself; ``t`` (the caller's
        time) is not recorded: the pose's timestamp is the log time."""
        if self._active:
            now = time.time_ns()  # the timestamp is the log time, like every foxglove.* one
            self._put(
                lambda p: [(ARM_POSE, messages.pose_payload(*p, stamp_ns=now))],
                (t, tuple(position), tuple(quat_wxyz), frame),
                now,
            )

    def record_grasp(self, sample: Any) -> None:
        """A ``GraspSample`` (``app.sim.grasp``) on ``/grasp/quality``."""
        self._put(_grasp_payloads, sample)

    def record_event(self, type: str, text: str = "", **detail: Any) -> None:
        """A session event (``schemas.EVENT_TYPES``): synergy switch, M/F toggle, ...

        Its ``t`` is seconds since the recording started, set here; put the producer's
        own time in ``detail`` (``stream_t=`` sample clock, ``sim_t=`` simulation time).
        """
        if "t" in detail:
            raise FdmsError(
                "an event's t is seconds since the recording started, set by the recorder; "
                "pass the producer's time as stream_t= or sim_t="
            )
        if self._active:
            self._event(type, text, time.time_ns(), detail)

    def _event(self, type: str, text: str, log_ns: int, detail: dict[str, Any]) -> None:
        started = self._started_ns
        if started is None:
            return
        event = messages.Event(type, text, (log_ns - started) / 1e9, detail)
        self._put(messages.from_event, event, log_ns)

    def record(self, topic: str, payload: Mapping[str, Any]) -> None:
        """Any payload on one of the standard topics (``schemas.TOPICS``)."""
        if topic not in TOPICS:
            raise UnknownNameError("recording topic", topic, TOPICS)
        self._put(lambda p: [(topic, dict(p))], payload)

    # -- recorder thread ---------------------------------------------------------------
    def _run(self) -> None:
        writer = self._writer
        assert writer is not None
        stopping = False
        while not stopping:
            # Wake on a timer, not per item: a put then never has to hand the GIL to a
            # waiting thread, which keeps the live loop's cost per message at a queue
            # append. Half the flush interval keeps data on disk within 100 ms.
            self._wake.wait(self.flush_interval_s / 2)
            self._wake.clear()
            batch: list[_Item | object] = []
            with contextlib.suppress(queue.Empty):
                while len(batch) < 5000:
                    batch.append(self._queue.get_nowait())
            stopping = any(entry is _STOP for entry in batch)
            try:
                for entry in batch:
                    if entry is not _STOP:
                        self._write(writer, entry)  # type: ignore[arg-type]
                writer.maybe_flush()
                if stopping:
                    writer.close()
            except RecordingError as err:
                self._fail(str(err))
                return
        self._stopped_ns = time.time_ns()

    def _write(self, writer: RecordingWriter, entry: _Item) -> None:
        convert, obj, log_ns = entry
        if isinstance(obj, _Attachment):
            if not _already_attached(writer.attachments, obj.name, obj.data):
                writer.add_attachment(obj.name, obj.media_type, obj.data, log_ns)
            return
        try:
            payloads = convert(obj)
        except Exception as err:  # one malformed object must not end the session
            self._dropped += 1
            self.last_problem = f"not recorded: {type(obj).__name__}: {type(err).__name__}: {err}"
            return
        for topic, payload in payloads:
            # MCAP's sequence counts per channel (the writer's default); the order over
            # all channels, the order the live loop handed things over, goes in the
            # fdms payloads (Foxglove's schemas have no field for it).
            if topic not in FOXGLOVE_TOPICS:
                payload["order"] = self._messages
            writer.write(topic, payload, log_ns)
            self._messages += 1

    def _fail(self, message: str) -> None:
        self._error = message
        self._active = False
        self._stopped_ns = time.time_ns()
        writer = self._writer
        if writer is not None and not writer.closed:
            # Keep what is flushed; try to finish the file properly if the disk allows.
            with contextlib.suppress(RecordingError):
                writer.close()


__all__ = ["Recorder", "RecorderStatus", "default_recording_path", "EVENTS"]

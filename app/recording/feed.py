"""``ChannelFeed``: the live loop's side of a session's channels, shared by every output.

The recorder (``recorder.py``: an MCAP file) and the live Foxglove view
(``live_foxglove.py``: a websocket server) publish the same channels
(``app/mcapfile/schemas.py``) with the same payloads (``messages.py``), because both are
a ``ChannelFeed`` and differ only in where a finished message goes (``_emit``). This
class holds everything else: what the live loop calls (``record_step``, ``process``,
``record_sim``, ``record_event`` ...), which costs it a ``time.time_ns()`` and a queue
put; the thread that turns what was handed over into ``(topic, payload)`` pairs; the
``/tf`` rate limit, the ``/scene`` description and the ``task_success`` edge.

The log time of each message is the wall clock when the live loop handed it over.
Every event's ``t`` is seconds since the feed started (a recording: since it started)
on that same clock; the producer's own time of an event, where it has one, goes into
its ``detail`` (``stream_t``: the glove stream's sample clock; ``sim_t``: simulation
time). The ``fdms.*`` payloads carry ``order``, the feed's count of messages so far.

``Feeds`` fans one live loop out to several feeds (the dashboard's recorder and its
Foxglove view), each with its own thread and queue, so a slow one never delays another.
"""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from app.mcapfile.errors import RecordingError
from app.mcapfile.foxglove import frame_names, scene_update
from app.mcapfile.schemas import ARM_POSE, FOXGLOVE_TOPICS, GRASP_QUALITY, SCENE, TOPICS
from app.recording import messages
from app.recording.live import PipelineTap, process_and_record
from synergies.errors import FdmsError, UnknownNameError

if TYPE_CHECKING:
    from app.streams.base import SampleBatch
    from app.streams.pipeline import Pipeline, PipelineOutput

_STOP = object()
# /tf at most this often: every body's pose is ~6 kB of JSON, and Foxglove interpolates
# between frames; at 30 Hz the hand still moves smoothly (the joint states keep every frame).
TF_PERIOD_NS = 1_000_000_000 // 30
_BATCH = 5000  # items the feed thread takes per wake-up


@dataclass(frozen=True)
class Attachment:
    """A file handed over with the session (a calibration, a map); only a file keeps it."""

    name: str
    media_type: str
    data: bytes


# A queued item: (converter, object, log time ns). Converters turn what the live loop
# handed over into (topic, payload) pairs, on the feed's thread.
_Item = tuple[Callable[[Any], list[tuple[str, dict]]], Any, int]


def _grasp_payloads(sample: Any) -> list[tuple[str, dict]]:
    from app.sim.grasp import SAMPLE_FIELDS

    row = sample.to_row()
    return [(GRASP_QUALITY, {k: row[k] for k in SAMPLE_FIELDS})]


def _no_payloads(_: object) -> list[tuple[str, dict]]:
    return []


class ChannelFeed:
    """The live loop's API and the converting thread; subclasses say where messages go.

    All ``record_*`` methods are cheap no-ops while the feed is not active, and
    thread-safe. A subclass implements ``_emit`` (one message) and may override
    ``_attach``, ``_after_batch`` (once per wake-up; ``stopping`` on the last) and
    ``_fail``; an ``_emit`` that raises ``RecordingError`` stops the feed.
    """

    max_queued = 200_000  # items waiting for the thread before new ones are dropped
    thread_name = "fdms-feed"

    def __init__(self, wake_interval_s: float) -> None:
        self.wake_interval_s = wake_interval_s
        self._lock = threading.Lock()
        self._queue: queue.SimpleQueue[_Item | object] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._started_ns: int | None = None
        self._stopped_ns: int | None = None
        self._messages = 0
        self._dropped = 0
        self._active = False
        self._wake = threading.Event()  # stopping wakes the thread at once
        self.pipeline_tap = PipelineTap()
        self._task_success = False
        self._frames: tuple[str, ...] | None = None  # body frame ids of the scene
        self._last_tf_ns = 0
        self.last_problem: str | None = None  # why the last dropped object was not sent

    @property
    def active(self) -> bool:
        return self._active

    # -- lifecycle (subclasses call these) ----------------------------------------------
    def _begin(self, started_ns: int) -> None:
        """Start the thread; call with ``self._lock`` held and the output ready."""
        self._started_ns, self._stopped_ns = started_ns, None
        self._messages, self._dropped = 0, 0
        self._queue = queue.SimpleQueue()
        self._wake.clear()
        self.pipeline_tap = PipelineTap()
        self._task_success = False
        self._active = True
        self._thread = threading.Thread(target=self._run, name=self.thread_name, daemon=True)
        self._thread.start()

    def _end(self) -> None:
        """Send everything queued, then stop the thread (``_after_batch(stopping=True)``)."""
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

    def _describe_scene(self, scene: str, started_ns: int) -> None:
        """The scene's shapes once on ``/scene``; from now on each ``record_sim`` also
        sends every body's pose to ``/tf`` (what Foxglove's 3D panel needs)."""
        self._frames, self._last_tf_ns = None, 0
        if not scene:
            return
        from app.sim.model import load_model

        try:
            model = load_model(scene)
        except FdmsError:  # not one of our scenes: the joint states are still sent
            return
        self._frames = frame_names([model.body(i).name for i in range(model.nbody)])
        self._put(lambda m: [(SCENE, scene_update(m, started_ns))], model, started_ns)

    # -- feeding (live loop side) ------------------------------------------------------
    def _put(
        self, convert: Callable[[Any], list[tuple[str, dict]]], obj: Any, log_ns: int | None = None
    ) -> None:
        if not self._active:
            return
        if self._queue.qsize() > self.max_queued:
            self._dropped += 1
            return
        self._queue.put((convert, obj, time.time_ns() if log_ns is None else log_ns))

    def record_step(self, step: messages.Step) -> None:
        """One pipeline step: raw sample, calibrated angles, posture, target, coords."""
        self._put(messages.from_step, step)

    def process(
        self, pipeline: Pipeline, source: SampleBatch, max_items: int | None = None
    ) -> list[PipelineOutput]:
        """Drop-in for ``pipeline.run(source)`` that sends every step while active."""
        return process_and_record((self,), pipeline, source, max_items)

    def record_switches(self, pipeline: Any) -> None:
        """The switcher's events since the last call (``pipeline.switcher``)."""
        if self._active:
            self.pipeline_tap.record_switches(self, pipeline)

    def record_attachment(self, name: str, media_type: str, data: bytes) -> None:
        """A file to keep with the session (a new calibration, a task plan, ...)."""
        self._put(_no_payloads, Attachment(name, media_type, data))

    def record_sample(self, sample: Any) -> None:
        """A raw ``Sample`` that did not go through a pipeline (e.g. dropped ones)."""
        self._put(messages.from_sample, sample)

    def record_sim(self, state: Any, ee_body: int | None = None) -> None:
        """A ``SimState``: hand and arm joints, and the pose of body ``ee_body`` if given.

        The moment the task turns successful is sent as a ``task_success`` event.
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
        time) is not sent: the pose's timestamp is the log time."""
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

        Its ``t`` is seconds since the feed started, set here; put the producer's own
        time in ``detail`` (``stream_t=`` sample clock, ``sim_t=`` simulation time).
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

    # -- the feed's thread -------------------------------------------------------------
    def _run(self) -> None:
        stopping = False
        while not stopping:
            # Wake on a timer, not per item: a put then never has to hand the GIL to a
            # waiting thread, which keeps the live loop's cost per message at a queue
            # append.
            self._wake.wait(self.wake_interval_s)
            self._wake.clear()
            batch: list[_Item | object] = []
            with contextlib.suppress(queue.Empty):
                while len(batch) < _BATCH:
                    batch.append(self._queue.get_nowait())
            stopping = any(entry is _STOP for entry in batch)
            try:
                for entry in batch:
                    if entry is not _STOP:
                        self._send(entry)  # type: ignore[arg-type]
                self._after_batch(stopping)
            except RecordingError as err:
                self._fail(str(err))
                return
        self._stopped_ns = time.time_ns()

    def _send(self, entry: _Item) -> None:
        convert, obj, log_ns = entry
        if isinstance(obj, Attachment):
            self._attach(obj, log_ns)
            return
        try:
            payloads = convert(obj)
        except Exception as err:  # one malformed object must not end the session
            self._dropped += 1
            self.last_problem = f"not recorded: {type(obj).__name__}: {type(err).__name__}: {err}"
            return
        for topic, payload in payloads:
            # MCAP's sequence counts per channel; the order over all channels, the
            # order the live loop handed things over, goes in the fdms payloads
            # (Foxglove's schemas have no field for it).
            if topic not in FOXGLOVE_TOPICS:
                payload["order"] = self._messages
            self._emit(topic, payload, log_ns)
            self._messages += 1

    def _emit(self, topic: str, payload: dict[str, Any], log_ns: int) -> None:
        raise NotImplementedError

    def _attach(self, attachment: Attachment, log_ns: int) -> None:
        """Attachments have no channel; an output without files ignores them."""

    def _after_batch(self, stopping: bool) -> None:
        """Called after each wake-up's messages; ``stopping`` on the last one."""

    def _fail(self, message: str) -> None:
        """The output failed (``_emit`` raised ``RecordingError``): the feed stops."""
        self._active = False
        self._stopped_ns = time.time_ns()


class Feeds:
    """One live loop, several feeds: every call goes to each (inactive ones ignore it).

    ``process`` runs the pipeline once and hands each step to every active feed.
    """

    def __init__(self, *feeds: ChannelFeed | None) -> None:
        self.feeds: tuple[ChannelFeed, ...] = tuple(f for f in feeds if f is not None)

    @property
    def active(self) -> bool:
        return any(feed.active for feed in self.feeds)

    def _active(self) -> Sequence[ChannelFeed]:
        return [feed for feed in self.feeds if feed.active]

    def process(
        self, pipeline: Pipeline, source: SampleBatch, max_items: int | None = None
    ) -> list[PipelineOutput]:
        return process_and_record(self._active(), pipeline, source, max_items)

    def record_switches(self, pipeline: Any) -> None:
        for feed in self.feeds:
            feed.record_switches(pipeline)

    def record_sim(self, state: Any, ee_body: int | None = None) -> None:
        for feed in self.feeds:
            feed.record_sim(state, ee_body)

    def record_event(self, type: str, text: str = "", **detail: Any) -> None:
        for feed in self.feeds:
            feed.record_event(type, text, **detail)

    def record(self, topic: str, payload: Mapping[str, Any]) -> None:
        for feed in self.feeds:
            feed.record(topic, payload)

"""Record what the live pipeline does: every step, and every switch of the synergy.

``process_and_record(feeds, pipeline, source)`` is a drop-in for
``pipeline.run(source)`` that hands every step to each feed (a recording, the live
Foxglove view); ``process_sample`` does it for one sample. Each sample is processed
under ``Pipeline.lock`` (the lock the GUI holds while it switches synergies), and
switcher events that happened since the previous sample are recorded before it, so
the file holds switches and samples in the order the pipeline saw them -- which is
what lets a replay with the recorded synergy reproduce the recorded hand targets
exactly. A switch event's ``detail.stream_t`` is the switcher's time of the switch
(the glove stream's sample clock, which the blend runs on); its ``t``, like every
event's, is seconds since the recording started. Each new glove layout's calibration
and retargeting map are attached the first time it appears (a camera's keypoint
settings as ``keypoints.yaml``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

import yaml

from app.recording.messages import Step

if TYPE_CHECKING:
    from app.streams.base import Sample, SampleBatch
    from app.streams.pipeline import Pipeline, PipelineOutput


class Recorder(Protocol):
    """What the tap needs of a ``app.recording.feed.ChannelFeed`` (a ``Recorder``, the
    live Foxglove view). A protocol, so this module does not import ``feed.py`` (which
    imports it).
    """

    @property
    def active(self) -> bool: ...

    @property
    def pipeline_tap(self) -> PipelineTap: ...

    def record_step(self, step: Step) -> None: ...

    def record_event(self, type: str, text: str = "", **detail: Any) -> None: ...

    def record_attachment(self, name: str, media_type: str, data: bytes) -> None: ...


def switch_event_type(previous: Any, event: Any) -> str:
    """Name a ``SwitchEvent`` by what changed since the previous one."""
    if previous is None:
        return "synergy_switch"
    if event.phase != previous.phase and event.phase is not None:
        return "phase_switch"
    if event.synergy != previous.synergy:
        both_fdms = event.synergy.startswith("fdms:") and previous.synergy.startswith("fdms:")
        return "unit_toggle" if both_fdms else "synergy_switch"
    if event.pcs != previous.pcs:
        return "pcs_change"
    return "synergy_switch"


class PipelineTap:
    """Per-recording memory of what was already recorded from one pipeline."""

    def __init__(self) -> None:
        self.switcher_id: int | None = None
        self.events_seen = 0
        self.layouts_seen: set[tuple[str, ...]] = set()

    def record_switches(self, recorder: Recorder, pipeline: Pipeline) -> None:
        switcher = pipeline.switcher
        if id(switcher) != self.switcher_id:
            # A new recording or a new switcher: its current state is the starting point.
            self.switcher_id = id(switcher)
            self.events_seen = switcher.events_total
            last = switcher.events[-1] if switcher.events else None
            recorder.record_event(
                "synergy_switch",
                text=switcher.status_line(),
                stream_t=last.t if last else 0.0,
                synergy=switcher.active.name,
                unit=switcher.unit.code,
                pcs=switcher.pcs,
                phase=switcher.phase.name if switcher.phase else None,
                lock=switcher.lock_values,
                initial=True,
            )
            return
        new = switcher.events_total - self.events_seen
        if not new:
            return
        lock = switcher.lock_values  # the state after the last of these switches
        # The switcher keeps its last EVENTS_KEPT switches: more since the last call
        # (none at the recorder's poll rate) and the oldest of them are gone.
        kept = list(switcher.events)
        first = max(0, len(kept) - new)
        for index in range(first, len(kept)):
            event = kept[index]
            previous = kept[index - 1] if index else None
            recorder.record_event(
                switch_event_type(previous, event),
                text=switcher.status_line(),
                stream_t=event.t,
                synergy=event.synergy,
                unit=event.unit,
                pcs=event.pcs,
                phase=event.phase,
                lock=lock,
            )
        self.events_seen = switcher.events_total

    def record_layout(self, recorder: Recorder, pipeline: Pipeline, sample: Sample) -> None:
        if sample.names in self.layouts_seen or sample.kind == "hand":
            return
        self.layouts_seen.add(sample.names)
        if sample.kind == "keypoints":  # the camera's fit, calibration and filter
            settings = pipeline.keypoints.settings.to_dict()
            recorder.record_attachment("keypoints.yaml", "application/yaml", _yaml(settings))
            return
        n = len(sample.names)
        if sample.kind == "raw":
            calibration = pipeline.calibration_for(sample.names)
            if calibration is not None:
                recorder.record_attachment(
                    f"calibration-{n}.yaml", "application/yaml", _yaml(calibration.to_dict())
                )
        retarget = pipeline.retarget_for(sample.names)
        if retarget is not None:
            recorder.record_attachment(
                f"retarget-{n}.yaml", "application/yaml", _yaml(retarget.to_dict())
            )


def _yaml(document: dict) -> bytes:
    return yaml.safe_dump(document, sort_keys=False).encode()


def process_and_record(
    feeds: Sequence[Recorder],
    pipeline: Pipeline,
    source: SampleBatch,
    max_items: int | None = None,
) -> list[PipelineOutput]:
    """``pipeline.run(source)`` that hands every step to each of ``feeds`` (the active ones)."""
    feeds = [feed for feed in feeds if feed.active]
    if not feeds:
        return pipeline.run(source, max_items)
    outputs = []
    for sample in source.drain(max_items):
        out = process_sample(feeds, pipeline, sample)
        if out is not None:
            outputs.append(out)
    return outputs


def process_sample(
    feeds: Sequence[Recorder], pipeline: Pipeline, sample: Sample
) -> PipelineOutput | None:
    """``pipeline.process(sample)``, the switches before it and the step to each feed."""
    with pipeline.lock:
        for feed in feeds:
            feed.pipeline_tap.record_switches(feed, pipeline)
            feed.pipeline_tap.record_layout(feed, pipeline, sample)
        out = pipeline.process(sample)
        switcher = pipeline.switcher
        step = Step(sample, out, switcher.active.name, switcher.pcs)
        for feed in feeds:
            feed.record_step(step)
    return out

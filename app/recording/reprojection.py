"""Re-project a recorded glove stream offline, with the recorded or another synergy.

The paper compares synergies on exactly the same motion: this feeds the recorded raw
samples through the same ``Pipeline`` the live session used (the recorded
calibration and retargeting map), with either

* the recorded synergy (``synergy=None``): the switcher starts from the recorded
  initial state and replays every recorded switch at its place in the stream, which
  reproduces the recorded hand targets exactly; or
* any synergy and PC count of the (recorded or given) database, held throughout.

The hand is the database's (``database.hand``): the targets are over its joints, the
switcher starts from its flat posture. A recording made with another hand than the
paper's names it; its recorded database is read for the ``hand`` given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.mcapfile.errors import CorruptRecordingError
from app.mcapfile.metadata import recorded_database
from app.mcapfile.reader import Recording
from app.mcapfile.schemas import EVENTS
from app.streams.pipeline import Pipeline
from app.streams.sources.recorded_messages import (
    first_sample,
    input_topic,
    raw_samples,
    recorded_vector,
    recorder_order,
)
from app.streams.sources.recording import (
    recorded_calibration,
    recorded_keypoint_settings,
    recorded_retarget,
)
from synergies.database import SynergyDatabase
from synergies.hand import HandDescription
from synergies.switching import SynergySwitcher
from synergies.textfile import finite_number

SWITCH_EVENTS = ("synergy_switch", "phase_switch", "unit_toggle", "pcs_change")


@dataclass(frozen=True)
class Reprojection:
    t: np.ndarray  # (n,) sample timestamps of the recorded raw stream (NaN: not a sample)
    accepted: np.ndarray  # (n,) bool: the pipeline produced a target for this sample
    targets: np.ndarray  # (n, the hand's joints), NaN rows where the sample was dropped
    postures: np.ndarray  # (n, the hand's joints) retargeted postures (the ghost hand)
    coords: list[np.ndarray]  # per sample; k changes with the synergy


def is_switch(event: dict) -> bool:
    """Whether a recorded event is a synergy switch as fdms records it: a switch type,
    its ``detail`` a mapping with the synergy's name, the PC count (an integer; null
    keeps the count), the lock values (finite numbers) and a time (``stream_time``).

    The file is untrusted: an event that is not one (a ``detail`` that is no mapping,
    no lock, a lock of text or past a float's range) is left out, as a malformed sample
    is (and as an event without a synergy always was). What the switcher judges (a
    synergy the database lacks, a PC count or lock for another hand) is its one line."""
    detail = event.get("detail")
    if event.get("type") not in SWITCH_EVENTS or not isinstance(detail, dict):
        return False
    pcs, t = detail.get("pcs"), detail.get("stream_t", event.get("t"))
    return (
        isinstance(detail.get("synergy"), str)
        and (pcs is None or type(pcs) is int)
        and recorded_vector(detail, "lock", None) is not None
        and finite_number(t) is not None
    )


def switch_events(recording: Recording) -> list[tuple[int, dict]]:
    """(sequence, event) for every recorded synergy switch (``is_switch``), in stream
    order."""
    channel = recording.channels.get(EVENTS)
    if channel is None:
        return []
    return [
        (int(seq), event)
        for seq, event in zip(recorder_order(channel), channel.messages, strict=True)
        if is_switch(event)
    ]


def stream_time(event: dict) -> float:
    """A switch event's time on the switcher's (sample) clock: ``detail.stream_t``; files
    written before events had one clock kept it in ``t``."""
    return float(event.get("detail", {}).get("stream_t", event.get("t")))


def reproject(
    recording: Recording,
    *,
    database: SynergyDatabase | None = None,
    synergy: str | None = None,
    pcs: int | None = None,
    hand: HandDescription | None = None,
) -> Reprojection:
    """``database`` (None: the recorded one, for ``hand``: see ``recorded_database``)
    with the recorded synergy (``synergy`` None) or ``synergy`` at ``pcs``."""
    db = (
        database
        if database is not None
        else recorded_database(recording.attachments, recording.metadata, hand)
    )
    samples = raw_samples(recording)
    first = first_sample(recording, samples)
    events = switch_events(recording)
    names = first.names
    start_lock = db.hand.flat_posture()
    if events:
        start_lock = np.asarray(events[0][1]["detail"]["lock"], dtype=float)
    if synergy is None:
        if not events:
            raise CorruptRecordingError(f"{recording.path}: no recorded synergy to follow")
        start = events[0][1]
        detail = start["detail"]
        switcher = SynergySwitcher(
            db, detail["synergy"], detail.get("pcs"), start_lock, t=stream_time(start)
        )
        pending = events[1:]
    else:
        switcher = SynergySwitcher(db, synergy, pcs, start_lock, t=first.t)
        pending = []
    pipeline = Pipeline(
        switcher,
        recorded_calibration(recording, names),
        recorded_retarget(recording, names),
        keypoints=recorded_keypoint_settings(recording),
    )
    sequence = recorder_order(recording[input_topic(recording)])
    n = len(samples)
    targets = np.full((n, db.hand.n_joints), np.nan)
    postures = np.full((n, db.hand.n_joints), np.nan)
    accepted = np.zeros(n, dtype=bool)
    coords: list[np.ndarray] = []
    k = 0
    for i, sample in enumerate(samples):
        while k < len(pending) and pending[k][0] < sequence[i]:
            event = pending[k][1]
            detail = event["detail"]
            lock = np.asarray(detail["lock"], dtype=float)
            switcher.activate(detail["synergy"], detail.get("pcs"), lock, stream_time(event))
            k += 1
        out = None if sample is None else pipeline.process(sample)
        if out is None:
            coords.append(np.zeros(0))
            continue
        accepted[i] = True
        targets[i], postures[i] = out.target, out.q
        coords.append(out.coords)
    t = np.array([np.nan if s is None else s.t for s in samples])
    return Reprojection(t, accepted, targets, postures, coords)

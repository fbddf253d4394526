"""A recording's input messages read as the untrusted data they are: samples, vectors,
the replay's timeline and the recorder's order.

The file is untrusted. A recorded input message that is not a sample as fdms writes
it (``t`` a number, ``name`` a list of strings, ``position`` a list of numbers or
nulls) is None here, and the replay drops and counts it as ``garbage`` where it
falls, as a live source drops what it cannot decode; a file with no sample at all is
refused (:func:`first_sample`). The timeline follows the log times, except where
they go back (the recorder stamps them with the wall clock, which NTP may step back
mid-session): there a step counts as one typical sample period, so the replay keeps
the recorded order instead of stopping.

Shared by the ``recording:PATH`` source and the re-projection of a recording.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from app.mcapfile.errors import CorruptRecordingError
from app.mcapfile.reader import ChannelData, Recording
from app.mcapfile.schemas import GLOVE_RAW, INPUT_TOPICS
from app.streams.base import Sample
from synergies.textfile import finite_number, real_number


def recorded_vector(message: dict[str, Any], key: str, length: int | None) -> np.ndarray | None:
    """``message[key]`` as a vector, or None unless it is a list of ``length`` finite
    numbers (``length`` None: as many as the message's ``name`` list, if it has one).
    The file is untrusted: a string, a short list or NaN must not reach the ghost hand."""
    value = message.get(key)
    names = message.get("name")
    if length is None and isinstance(names, list):
        length = len(names)
    if not isinstance(value, list) or not value or (length is not None and len(value) != length):
        return None
    numbers = [finite_number(v) for v in value]
    if any(n is None for n in numbers):
        return None
    return np.array(numbers, dtype=float)


def recorded_sample(message: dict[str, Any], received_at: float) -> Sample | None:
    """A recorded input message as a ``Sample``, or None when it is not one as fdms
    writes it (see the module's docstring); an integer past a float's range is not a
    number. Values the gate judges (NaN from null, NaN and inf, a range, a layout, a
    kind) are left to it, as for a live source: so ``real_number``, not
    ``finite_number``."""
    names, position = message.get("name"), message.get("position")
    kind, status = message.get("kind", "raw"), message.get("status")
    t, confidence = real_number(message.get("t")), message.get("confidence")
    if t is None or not isinstance(kind, str):
        return None
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        return None
    if not isinstance(position, list):
        return None
    values = [np.nan if v is None else real_number(v) for v in position]
    if any(v is None for v in values):
        return None
    if status is not None and (not isinstance(status, int) or isinstance(status, bool)):
        return None
    if confidence is not None:
        confidence = real_number(confidence)
        if confidence is None:
            return None
    return Sample(
        t=t,
        values=np.array(values, dtype=float),
        names=tuple(names),
        kind=kind,
        received_at=received_at,
        status=status,
        confidence=confidence,
    )


def input_topic(recording: Recording) -> str:
    """The channel of the session's input: the glove's, else a camera's keypoints."""
    for topic in INPUT_TOPICS:
        channel = recording.channels.get(topic)
        if channel is not None and len(channel):
            return topic
    raise CorruptRecordingError(
        f"{recording.path}: no glove samples ({GLOVE_RAW}) or camera keypoints to replay"
    )


def raw_samples(recording: Recording) -> list[Sample | None]:
    """The recorded input messages (a glove's or a camera's keypoints) as ``Sample``s,
    None for one that is not a sample (``recorded_sample``); ``received_at`` is now,
    for latency."""
    channel = recording.channels[input_topic(recording)]
    now = time.perf_counter()
    return [recorded_sample(m, now) for m in channel.messages]


def first_sample(recording: Recording, samples: list[Sample | None]) -> Sample:
    """The first well-formed sample (its layout picks the recorded calibration); a file
    without one has nothing to replay."""
    for sample in samples:
        if sample is not None:
            return sample
    raise CorruptRecordingError(
        f"{recording.path}: none of the {len(samples)} messages of channel "
        f"{input_topic(recording)} is a sample (a number t, a list of names, a list of "
        "numbers as position)"
    )


def timeline(log_time: np.ndarray) -> np.ndarray:
    """Seconds from the first message for each message: its log time, except that a
    step back in the log times (the wall clock stepped back) counts as the median
    forward step, so the timeline never decreases and keeps the recorded order."""
    if len(log_time) < 2:
        return np.zeros(len(log_time))
    steps = np.diff(log_time.astype(np.int64))
    forward = steps[steps >= 0]
    period = int(np.median(forward.astype(np.float64))) if len(forward) else 0
    steps = np.where(steps < 0, period, steps)
    return np.concatenate(([0.0], np.cumsum(steps) / 1e9))


def recorder_order(channel: ChannelData) -> np.ndarray:
    """Each message's place in the recorder's order over all channels: the ``order``
    field; files written before it had one MCAP sequence over all channels (so has a
    file whose ``order`` fields are not all integers)."""
    orders = [m.get("order") for m in channel.messages]
    if orders and all(type(o) is int and abs(o) < 2**63 for o in orders):
        return np.array(orders, dtype=np.int64)
    return channel.sequence

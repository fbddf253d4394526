"""The checks every sample passes before a consumer sees it.

One gate per source, so a bad value is refused the same way whether it came from a
UDP datagram, an LSL chunk or a serial frame: the sample is dropped and counted by
reason; nothing raises.
"""

from __future__ import annotations

import math

import numpy as np

from app.streams.drops import DropReason
from app.streams.keypoint_image import IMAGE_CHANNELS
from app.streams.keypoints import KEYPOINT_CHANNELS
from synergies.glove import GLOVE_18, GLOVE_22
from synergies.hand import JOINTS

# "raw" is a normalised sensor reading (CyberGlove bytes (b-1)/254, 12-bit (v-1)/4093),
# "glove" calibrated sensor angles and "hand" the 10 hand joints, both in radians.
# Anything beyond half a turn is not a finger angle but a broken sender. "keypoints"
# are 21 hand landmarks in metres (a camera's); one 5 m from the others is no hand.
SAMPLE_KINDS: tuple[str, ...] = ("raw", "glove", "hand", "keypoints")
VALUE_RANGES: dict[str, tuple[float, float]] = {
    "raw": (0.0, 1.0),
    "glove": (-math.pi, math.pi),
    "hand": (-math.pi, math.pi),
    "keypoints": (-5.0, 5.0),
}
LAYOUTS: dict[str, tuple[tuple[str, ...], ...]] = {
    "raw": (GLOVE_22, GLOVE_18),
    "glove": (GLOVE_22, GLOVE_18),
    "hand": (JOINTS,),
    # A camera's sample: world and image landmarks; a recording made before: world only.
    "keypoints": (KEYPOINT_CHANNELS + IMAGE_CHANNELS, KEYPOINT_CHANNELS),
}
_KNOWN_NAMES: dict[str, frozenset[str]] = {
    kind: frozenset(n for layout in layouts for n in layout) for kind, layouts in LAYOUTS.items()
}


def check_names(names: tuple[str, ...], kind: str) -> DropReason | None:
    """A sample's channel names must be one whole layout of its kind, in order."""
    layouts = LAYOUTS.get(kind)
    if layouts is None:
        return DropReason.UNKNOWN_JOINT_NAMES
    if any(names == layout for layout in layouts):
        return None
    if not set(names) <= _KNOWN_NAMES[kind]:
        return DropReason.UNKNOWN_JOINT_NAMES
    return DropReason.WRONG_LENGTH


class SampleGate:
    """Stateful check of values and timestamp order; reset when a sender restarts.

    Timestamps come from one of two clocks: the sender's (``stamped`` samples) or our
    receive time (a sender that sends no stamp). They cannot be compared, so a stream
    keeps to one: once a stamped sample passed, a sample without a stamp is dropped as
    ``missing_stamp`` (it would otherwise be a "backward" or a huge forward jump); a
    stream that starts without stamps and then sends them switches to the sender's
    clock for good. :meth:`reset` (a sender restart) forgets the clock.
    """

    def __init__(self) -> None:
        self._last_t: float | None = None
        self._stamped: bool | None = None  # the clock of the stream, once known

    def reset(self) -> None:
        self._last_t = None
        self._stamped = None

    def check(
        self,
        t: float,
        values: np.ndarray,
        names: tuple[str, ...],
        kind: str,
        *,
        stamped: bool = True,
    ) -> DropReason | None:
        if values.ndim != 1 or values.shape[0] != len(names):
            return DropReason.WRONG_LENGTH
        reason = check_names(names, kind)
        if reason is not None:
            return reason
        if not math.isfinite(t):
            return DropReason.NAN if math.isnan(t) else DropReason.INF
        # One reduction for the common case; classify only when something is off.
        lo, hi = VALUE_RANGES[kind]
        if not (values.min() >= lo and values.max() <= hi):
            if np.isnan(values).any():
                return DropReason.NAN
            if np.isinf(values).any():
                return DropReason.INF
            return DropReason.OUT_OF_RANGE
        if self._stamped and not stamped:
            return DropReason.MISSING_STAMP
        if stamped and self._stamped is False:
            self._last_t = None  # receive time -> the sender's clock: a new time line
        if self._last_t is not None:
            if t == self._last_t:
                return DropReason.DUPLICATE_TIMESTAMP
            if t < self._last_t:
                return DropReason.BACKWARD_TIMESTAMP
        self._last_t, self._stamped = t, stamped
        return None

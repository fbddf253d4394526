"""``lsl:NAME`` -- a Lab Streaming Layer inlet (pylsl; its wheel bundles liblsl).

The stream is resolved by name or source_id in the reader thread, so the source
starts "lost" and comes alive when the outlet appears; pylsl's inlet recovers by
itself when an outlet with the same source_id restarts. Channel labels come from the
stream description (``desc/channels/channel/label``); a channel ``unit`` of
``normalized`` marks raw glove readings, otherwise glove channels are radians.
Without labels, 18/22 channels are read as that CyberGlove layout and 10 as the hand.
"""

from __future__ import annotations

import time

import numpy as np

from app.streams.base import QueueSource, Sample
from app.streams.drops import DropReason
from app.streams.spec import SourceSpec, option_float
from synergies.glove import GLOVE_18, GLOVE_22, GLOVE_LAYOUTS
from synergies.hand import JOINTS

RESOLVE_WAIT_S = 0.5


def channel_labels(info: object) -> tuple[tuple[str, ...], str]:
    """(labels, unit of the first channel) from a pylsl StreamInfo's description."""
    labels: list[str] = []
    unit = ""
    channels = info.desc().child("channels")  # type: ignore[attr-defined]
    ch = channels.child("channel")
    while not ch.empty():
        labels.append(ch.child_value("label"))
        unit = unit or ch.child_value("unit")
        ch = ch.next_sibling("channel")
    return tuple(labels), unit


def layout_for(
    labels: tuple[str, ...], unit: str, n_channels: int
) -> tuple[tuple[str, ...], str, list[int]] | DropReason:
    """(canonical names, kind, column of each name) or why the stream cannot be used."""
    if not any(labels):
        if n_channels in GLOVE_LAYOUTS:
            labels = GLOVE_LAYOUTS[n_channels]
        elif n_channels == len(JOINTS):
            labels = JOINTS
        else:
            return DropReason.WRONG_LENGTH
    if len(labels) != n_channels:
        return DropReason.WRONG_LENGTH
    names = set(labels)
    if names == set(JOINTS):
        layout, kind = JOINTS, "hand"
    elif names == set(GLOVE_22) or names == set(GLOVE_18):
        layout = GLOVE_22 if len(names) == 22 else GLOVE_18
        kind = "raw" if unit.lower() in ("normalized", "normalised", "raw") else "glove"
    elif names <= set(JOINTS) or names <= set(GLOVE_22):
        return DropReason.WRONG_LENGTH
    else:
        return DropReason.UNKNOWN_JOINT_NAMES
    return layout, kind, [labels.index(n) for n in layout]


class LslSource(QueueSource):
    def __init__(self, name: str, resolve_timeout: float) -> None:
        super().__init__(f"lsl:{name}")
        self.stream_name = name
        self.resolve_timeout = resolve_timeout
        self._set_status(f"resolving LSL stream {name!r}")

    def _resolve(self) -> object | None:
        import pylsl

        pred = f"name='{self.stream_name}' or source_id='{self.stream_name}'"
        found = pylsl.resolve_bypred(pred, 1, RESOLVE_WAIT_S)
        return found[0] if found else None

    def _run(self) -> None:
        import pylsl

        info = None
        while info is None and not self._stop.is_set():
            info = self._resolve()
        if info is None:
            return
        inlet = pylsl.StreamInlet(
            info, max_buflen=10, recover=True, processing_flags=pylsl.proc_clocksync
        )
        try:
            full = inlet.info(timeout=5.0)
            labels, unit = channel_labels(full)
            layout = layout_for(labels, unit, full.channel_count())
            if isinstance(layout, DropReason):
                self._set_status(
                    f"LSL stream {self.stream_name!r} has unusable channels ({layout.value})"
                )
                self._pull_and_drop(inlet, layout)
                return
            names, kind, columns = layout
            self._set_status(f"connected: LSL {self.stream_name!r}, {len(names)} channels ({kind})")
            cols = np.asarray(columns)
            while not self._stop.is_set():
                chunk, stamps = inlet.pull_chunk(timeout=0.05, max_samples=1024)
                if not stamps:
                    continue
                now = time.perf_counter()
                data = np.asarray(chunk, dtype=np.float64)
                for row, stamp in zip(data, stamps, strict=True):
                    self._emit(Sample(float(stamp), row[cols], names, kind, now))
        finally:
            inlet.close_stream()

    def _pull_and_drop(self, inlet: object, reason: DropReason) -> None:
        while not self._stop.is_set():
            _, stamps = inlet.pull_chunk(timeout=0.05)  # type: ignore[attr-defined]
            if stamps:
                self._drop(reason, len(stamps))


def open_lsl(spec: SourceSpec) -> LslSource:
    return LslSource(spec.target, option_float(spec, "timeout", 5.0, 0.0, 3600.0))

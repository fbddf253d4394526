"""``lsl:NAME`` -- a Lab Streaming Layer inlet (pylsl; its wheel bundles liblsl).

The stream is resolved by name or source_id when the source is opened, waiting up to
``timeout`` s (option, default 5): a stream that is not there is a one-line
:class:`StreamError` ("no LSL stream named 'X' found within 5 s"), exit 2 in the CLI.
``timeout=0`` waits for it in the background instead: the source starts "lost" and
comes alive when the outlet appears. pylsl's inlet recovers by itself when an outlet
with the same source_id restarts. Channel labels come from the stream description
(``desc/channels/channel/label``); a channel ``unit`` of ``normalized`` marks raw glove
readings, otherwise glove channels are radians. Without labels, 18/22 channels are read
as that CyberGlove layout and 10 as the hand.

The reader waits in ``pull_sample`` (which returns as soon as a sample is there) and
then takes whatever else has arrived without waiting: ``pull_chunk`` with a timeout
waits for that whole timeout unless its buffer fills, which delivered samples in
bursts, up to 50 ms late (bench/streams.py measures both).

liblsl logs at INFO level to stderr by default ("Loaded default config"); unless the
user configured it (``LSLAPICFG`` or an ``lsl_api.cfg`` that has a ``[log]`` section),
:func:`import_pylsl` lowers that to warnings before liblsl starts.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from app.streams.base import QueueSource, Sample, StreamError
from app.streams.drops import DropReason
from app.streams.spec import SourceSpec, option_float
from synergies.errors import InputFileError
from synergies.glove import GLOVE_18, GLOVE_22, GLOVE_LAYOUTS
from synergies.hand import JOINTS
from synergies.textfile import read_text_file

RESOLVE_WAIT_S = 0.5
PULL_WAIT_S = 0.05  # longest wait for a sample before checking for close
MAX_CHUNK = 1024
LOG_SECTION = "[log]\nlevel = -1\n"  # warnings and errors only (liblsl's loguru levels)
# Where liblsl looks for its configuration when LSLAPICFG is not set, in its order.
CONFIG_FILES: tuple[str, ...] = ("lsl_api.cfg", "~/lsl_api/lsl_api.cfg", "/etc/lsl_api/lsl_api.cfg")
_configured = False
LSL_CONFIG_BYTES = 64 * 1024


def _user_config() -> str | None:
    """The text of the configuration liblsl would load, or None for its defaults."""
    env = os.environ.get("LSLAPICFG")
    candidates = [env] if env else list(CONFIG_FILES)
    for name in candidates:
        path = Path(name).expanduser()
        try:
            return read_text_file(path, LSL_CONFIG_BYTES)  # not /dev/zero, nor a FIFO
        except InputFileError:
            continue
    return None


def import_pylsl() -> ModuleType:
    """pylsl, with liblsl's INFO log lines silenced (see the module doc)."""
    global _configured
    import pylsl

    if not _configured:
        _configured = True
        text = _user_config()
        quiet = LOG_SECTION if text is None else None
        if text is not None and "[log]" not in text.lower():
            quiet = text.rstrip("\n") + "\n" + LOG_SECTION  # the user's settings, quieter
        if quiet is not None and hasattr(pylsl, "set_config_content"):
            # No effect if liblsl already started (someone used pylsl first).
            with contextlib.suppress(NotImplementedError, OSError):
                pylsl.set_config_content(quiet)
    return pylsl


def resolve_stream(name: str, timeout: float) -> object | None:
    """The StreamInfo of the stream named (or with source_id) ``name``, waiting up to
    ``timeout`` s; None if it did not appear."""
    pylsl = import_pylsl()
    pred = f"name='{name}' or source_id='{name}'"
    found = pylsl.resolve_bypred(pred, 1, timeout)
    return found[0] if found else None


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
    def __init__(self, name: str, resolve_timeout: float, info: object | None = None) -> None:
        super().__init__(f"lsl:{name}")
        self.stream_name = name
        self.resolve_timeout = resolve_timeout
        self._info = info
        if info is not None:
            rate = float(info.nominal_srate())  # type: ignore[attr-defined]
            self.nominal_rate_hz = rate if rate > 0 else None  # 0: an irregular rate
            self._set_status(f"found LSL stream {name!r}")
        else:
            self._set_status(f"resolving LSL stream {name!r}")

    def _resolve(self) -> object | None:
        return resolve_stream(self.stream_name, RESOLVE_WAIT_S)

    def _run(self) -> None:
        pylsl = import_pylsl()

        info = self._info
        while info is None and not self._stop.is_set():
            info = self._resolve()
        if info is None:
            return
        rate = float(info.nominal_srate())  # type: ignore[attr-defined]
        self.nominal_rate_hz = rate if rate > 0 else None
        inlet = pylsl.StreamInlet(
            info, max_buflen=10, recover=True, processing_flags=pylsl.proc_clocksync
        )
        try:
            full = inlet.info(timeout=5.0)
            labels, unit = channel_labels(full)
            layout = layout_for(labels, unit, full.channel_count())
            if full.channel_format() == pylsl.cf_string:
                # Text, not numbers: any value may be "x", and reading it as a float
                # would stop the reader at the first one.
                self._set_status(f"LSL stream {self.stream_name!r} sends text, not numbers")
                self._pull_and_drop(inlet, DropReason.GARBAGE)
                return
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
                chunk, stamps = self._pull(inlet)
                if not stamps:
                    continue
                now = time.perf_counter()
                data = np.asarray(chunk, dtype=np.float64)
                for row, stamp in zip(data, stamps, strict=True):
                    self._emit(Sample(float(stamp), row[cols], names, kind, now))
        finally:
            inlet.close_stream()

    def _pull(self, inlet: Any) -> tuple[list[Any], list[float]]:
        """The samples that have arrived, oldest first: waits (up to PULL_WAIT_S) for the
        first only, so each sample is handed on as soon as it is here."""
        first, stamp = inlet.pull_sample(timeout=PULL_WAIT_S)
        if stamp is None:
            return [], []
        more, stamps = inlet.pull_chunk(timeout=0.0, max_samples=MAX_CHUNK - 1)
        return [first, *more], [stamp, *stamps]

    def _pull_and_drop(self, inlet: object, reason: DropReason) -> None:
        while not self._stop.is_set():
            _, stamps = self._pull(inlet)
            if stamps:
                self._drop(reason, len(stamps))


def open_lsl(spec: SourceSpec) -> LslSource:
    """Resolve the stream now (up to ``timeout`` s) or, with ``timeout=0``, in the
    background; a stream not found in time is a :class:`StreamError`."""
    timeout = option_float(spec, "timeout", 5.0, 0.0, 3600.0)
    info = None
    if timeout > 0:
        info = resolve_stream(spec.target, timeout)
        if info is None:
            raise StreamError(
                f"no LSL stream named {spec.target!r} found within {timeout:g} s "
                f"(by name or source_id); is its outlet running? "
                f"(lsl:NAME?timeout=S waits longer, timeout=0 in the background)"
            )
    return LslSource(spec.target, timeout, info)

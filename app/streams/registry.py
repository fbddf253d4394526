"""``open_source(spec)``: one place that turns a source string into a running source.

Every kind is a module of ``app.streams.sources``, imported only when used (so
``pylsl`` or ``pyserial`` load only for LSL or serial, and ``mcap`` only for a
``recording:PATH`` replay). Plugins add kinds with :func:`register_source_kind`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from app.streams.base import QueueSource, StreamError
from app.streams.spec import KIND_SYNTAX, SourceSpec, parse_source_spec

SourceFactory = Callable[[SourceSpec], QueueSource]

_FACTORIES: dict[str, SourceFactory] = {}

# kind -> "module:function" of the factories that live in app.streams.sources.
_BUILTIN: dict[str, str] = {
    "synthetic": "app.streams.sources.synthetic:open_synthetic",
    "udp": "app.streams.sources.udp:open_udp",
    "lsl": "app.streams.sources.lsl:open_lsl",
    "serial": "app.streams.sources.cyberglove_serial:open_serial",
    "cyberglove-wifi": "app.streams.sources.cyberglove_wifi:open_wifi",
    "recording": "app.streams.sources.recording:open_recording_source",
    "camera": "app.streams.sources.camera:open_camera",
    "video": "app.streams.sources.camera:open_video",
}


def register_source_kind(kind: str, factory: SourceFactory) -> None:
    """Make ``open_source`` hand specs of ``kind`` to ``factory`` (replacing any before)."""
    if kind not in KIND_SYNTAX:
        raise StreamError(f"cannot register unknown source kind {kind!r}")
    _FACTORIES[kind] = factory


def _factory(kind: str) -> SourceFactory | None:
    if kind in _FACTORIES:
        return _FACTORIES[kind]
    target = _BUILTIN.get(kind)
    if target is None:
        return None
    module_name, _, func = target.partition(":")
    factory: SourceFactory = getattr(importlib.import_module(module_name), func)
    return factory


def available_kinds() -> tuple[str, ...]:
    """Kinds ``open_source`` can open now (``sliders`` is the dashboard's own)."""
    return tuple(k for k in KIND_SYNTAX if k != "sliders" and (k in _FACTORIES or k in _BUILTIN))


def open_source(spec: SourceSpec | str) -> QueueSource:
    """Open and start a source; raises :class:`StreamError` (exit 2 in the CLI)."""
    return build_source(spec).start()


def build_source(spec: SourceSpec | str) -> QueueSource:
    """Open a source (its options checked, its file, device or socket opened) without
    starting its reader: ``fdms serve`` refuses a bad start source before its web
    server binds, and starts the source once the dashboard is built to take samples."""
    if isinstance(spec, str):
        spec = parse_source_spec(spec)
    if not spec.is_stream:
        raise StreamError("'sliders' is not a stream: the dashboard's PC sliders drive the hand")
    factory = _factory(spec.kind)
    if factory is None:
        raise StreamError(f"{spec.kind} source not available: no provider registered for {spec}")
    return factory(spec)

"""Each scene pose message serialized once for all tabs, not once per tab.

viser writes its broadcast buffer (the scene: ~1,100 pose messages a second) to every
tab through a producer of its own, and each producer turns every message into its
wire dict again (``Message.as_serializable_dict``: type hints and a cast per field,
~5 us a message). With eight tabs that is eight times the same work, the largest part
of what a tab costs the server (bench/load.py, ``cpu_8_over_1``). Here the broadcast
buffer's windows give each pose message, the first time a producer takes it, the dict
of that first serialization; every other producer gets the same dict.

Shared only where no tab can see a difference:

- **pose messages only** (``SHARED_TYPES``): a node name and a tuple of floats, made
  new for each update and stamped before they are queued (viser's
  ``_queue_scene_message``); nothing changes them afterwards. A message whose dict
  would carry a binary buffer (those are indexed per frame) is not shared.
- **stored on the message itself**, as viser caches its own redundancy key there
  (``_cached_redundancy_key``): no table to bound, no key to confuse; the dict lives as
  long as the message, which viser drops once a newer pose of its node replaced it
  and every tab has taken it.

Installed by ``viser_guard`` on the broadcast buffer only (each tab's own buffer holds
that tab's GUI updates, serialized once anyway). If viser's buffer no longer has the
``window_generator`` this wraps, nothing is installed: only speed is lost.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Sequence
from typing import Any

import viser._messages as messages

# The scene sync's pose updates (viser_guard.POSE_MESSAGES): nearly all the broadcast.
SHARED_TYPES: frozenset[type] = frozenset(
    {messages.SetPositionMessage, messages.SetOrientationMessage}
)
_SERIALIZE = "as_serializable_dict"
_NOT_SHARED = "_fdms_not_shared"  # marks a message whose dict has a binary buffer


class _SharedDict:
    """Stands in for ``message.as_serializable_dict``: the dict made the first time."""

    __slots__ = ("wire",)

    def __init__(self, wire: dict[str, Any]) -> None:
        self.wire = wire

    def __call__(self, binary_buffers: list[Any] | None = None) -> dict[str, Any]:
        return self.wire


def share_serialization(buffer: Any) -> bool:
    """Wrap ``buffer.window_generator`` (viser's broadcast ``AsyncMessageBuffer``);
    False (nothing done) if this viser does not have it."""
    original = getattr(buffer, "window_generator", None)
    if not callable(original):
        return False

    def window_generator(*args: Any, **kwargs: Any) -> AsyncIterator[Sequence[Any]]:
        return _shared_windows(original(*args, **kwargs))

    buffer.window_generator = window_generator
    return True


async def _shared_windows(windows: Any) -> AsyncIterator[Sequence[Any]]:
    # The producer closes its generator when its tab goes (``aclose``); closing this
    # one closes viser's, whose own cleanup (its GC cursor, its flush waiter) then runs.
    try:
        async for window in windows:
            for message in window:
                if type(message) in SHARED_TYPES:
                    state = message.__dict__
                    if _SERIALIZE not in state and _NOT_SHARED not in state:
                        _share(message)
            yield window
    finally:
        await windows.aclose()


def _share(message: Any) -> None:
    binary: list[Any] = []
    wire = type(message).as_serializable_dict(message, binary)
    if binary:
        message.__dict__[_NOT_SHARED] = True
    else:
        message.__dict__[_SERIALIZE] = _SharedDict(wire)

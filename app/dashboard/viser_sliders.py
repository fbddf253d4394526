"""A slider given a new range in place: viser 1.x has public setters for a slider's
``min``, ``max``, ``step`` and ``precision`` but none for its marks.

Why in place rather than removed and added anew: the browser's viser client applies
the GUI updates of a batch of messages after the batch's removals (MessageHandler.tsx,
``FrameSynchronizedMessageHandler``: a ``GuiRemoveMessage`` is handled in the loop,
each ``GuiUpdateMessage`` is collected and applied after it). A batch is what arrived
since the last drawn frame, so a slider removed in the same frame as its last value
updates logs ``Tried to update non-existent component`` once for each of them: a
dozen a second on software WebGL, whose frames span several 10 Hz panel ticks. The
server sends nothing after a removal (viser refuses a write to a removed handle);
only a widget that is never removed has no such window.

Part of the guard: ``viser_guard.check_handle_internals`` checks ``INTERNALS`` when a
tab opens, so a changed viser fails closed there.
"""

from __future__ import annotations

import viser
import viser._gui_api as gui_api
import viser._messages as messages

INTERNALS: tuple[tuple[object, str], ...] = (
    (messages, "GuiSliderMark"),
    (gui_api, "_compute_precision_digits_covering"),
)


def set_slider_range(
    handle: viser.GuiSliderHandle,
    low: float,
    high: float,
    step: float,
    marks: tuple[tuple[float, str], ...],
    value: float,
) -> None:
    """What ``add_slider(min=low, max=high, step=step, marks=marks,
    initial_value=value)`` would have built, on an existing slider (viser sends only
    the props that changed)."""
    handle.min, handle.max, handle.step = low, high, step
    # The digits add_slider shows: covering the value, the bounds and the step.
    handle.precision = gui_api._compute_precision_digits_covering(value, low, high, step)
    handle._marks = tuple(messages.GuiSliderMark(value=float(v), label=text) for v, text in marks)
    handle.value = value  # after the range, so the browser never clamps it to the old one

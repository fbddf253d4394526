"""The validation layer: every message a tab sends is checked here before viser or any
panel sees it.

viser applies a GUI update to the widget's state *before* any callback runs, and does
not check it against what the server offered (a dropdown value that is not one of its
options, a slider beyond its range, any property, not just ``value``). So the check
cannot live in the panels' callbacks: ``MessageGate`` sits in front of viser's
dispatch (installed by ``viser_guard``) and lets a message through only when

- its type is one a tab legitimately sends (anything else is dropped: fail closed);
- it targets a widget of the sending tab's own GUI that is enabled and visible, and
  so is every folder and tab group around it;
- the sender controls the hand, or the widget was declared a view control
  (``ClientSession.view_control``: a view choice such as the trace finger, Take
  control, Download);
- the value fits what the widget offers (``value_refusal``).

A refused message changes nothing: the tab is told (one notification, rate-limited)
and its widget is put back to the server's value. Every panel callback that runs
for a passed message runs inside ``ClientSession.guarded``, so its error is that
tab's notification, never another tab's problem. Uploads never reach viser: the
``UploadReceiver`` streams them to disk.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import viser

from app.dashboard import viser_guard
from app.dashboard.viser_guard import messages
from synergies.textfile import finite_number

if TYPE_CHECKING:
    from app.dashboard.tab import ClientSession
    from app.dashboard.uploads import UploadReceiver

MAX_TEXT_CHARS = 500
_CAMERA_LIMIT = 1e6  # metres; anything larger is not a camera pose, it is an attack


def _finite(values: Any, limit: float = _CAMERA_LIMIT) -> bool:
    try:
        return all((n := finite_number(v)) is not None and abs(n) <= limit for v in values)
    except TypeError:
        return False


def _in_range(value: Any, low: Any, high: Any) -> bool:
    """``value`` is a finite number in [low, high] (a bound None: no bound)."""
    number = finite_number(value)
    if number is None:
        return False
    tolerance = 1e-9 * max(1.0, abs(number))  # the browser's float rounding of a step
    return (low is None or number >= low - tolerance) and (
        high is None or number <= high + tolerance
    )


def value_refusal(handle: Any, updates: Any) -> str | None:
    """Why this update of ``handle`` is refused, or None when it fits the widget."""
    if not isinstance(updates, dict) or set(updates) != {"value"}:
        return "only a widget's value can be changed"
    value = updates["value"]
    if isinstance(handle, viser.GuiButtonHandle):
        return None if value is True else "a button can only be pressed"
    if isinstance(handle, (viser.GuiButtonGroupHandle, viser.GuiDropdownHandle)):
        options = tuple(handle.options)
        return None if isinstance(value, str) and value in options else "not one of its options"
    if isinstance(handle, viser.GuiCheckboxHandle):
        return None if isinstance(value, bool) else "not true or false"
    if isinstance(handle, (viser.GuiSliderHandle, viser.GuiNumberHandle)):
        if not _in_range(value, handle.min, handle.max):
            return f"not a number in [{handle.min}, {handle.max}]"
        return None
    if isinstance(handle, viser.GuiTextHandle):
        if not isinstance(value, str) or len(value) > MAX_TEXT_CHARS:
            return f"not a text of at most {MAX_TEXT_CHARS} characters"
        return "contains a NUL character" if "\0" in value else None
    if isinstance(handle, viser.GuiMultiSliderHandle):
        ok = isinstance(value, (list, tuple)) and len(value) == len(handle.value)
        ok = ok and all(_in_range(v, handle.min, handle.max) for v in value)
        return None if ok else f"not numbers in [{handle.min}, {handle.max}]"
    # A widget kind added without a rule here is refused until it gets one.
    return f"{type(handle).__name__} inputs are not accepted"


class MessageGate:
    """``gate(scope, client_id, message) -> bool`` for ``viser_guard``.

    ``scope`` is None for the server-wide dispatch: the dashboard has no server-wide
    inputs (every widget belongs to one tab), so nothing is let through there — the
    share-tunnel request included.
    """

    def __init__(
        self,
        session_of: Callable[[int], ClientSession | None],
        uploads: UploadReceiver,
    ) -> None:
        self.session_of = session_of
        self.uploads = uploads
        self.refused = 0
        self._handlers: dict[type, Callable[[ClientSession, Any], bool]] = {
            messages.GuiUpdateMessage: self._gui_update,
            messages.GuiButtonHoldMessage: self._button_hold,
            messages.CommandTriggerMessage: self._command,
            messages.TransformControlsUpdateMessage: self._transform,
            messages.TransformControlsDragStartMessage: self._transform,
            messages.TransformControlsDragEndMessage: self._transform,
            messages.FileTransferStartUpload: self._upload,
            messages.FileTransferPart: self._upload,
        }

    def __call__(self, scope: Any, client_id: int, message: Any) -> bool:
        if scope is None:
            return False
        if type(message) is messages.ViewerCameraMessage:
            return self._camera(message)
        handler = self._handlers.get(type(message))
        session = self.session_of(client_id)
        if handler is None or session is None:
            self.refused += 1
            return False
        passed = handler(session, message)
        if not passed:
            self.refused += 1
        return passed

    # ---- per message type ---------------------------------------------------------------
    @staticmethod
    def _camera(message: Any) -> bool:
        # Each tab's own view; any tab may move it, with numbers that are numbers.
        numbers = (
            *message.wxyz,
            *message.position,
            *message.look_at,
            *message.up_direction,
            message.fov,
            message.near,
            message.far,
            message.image_height,
            message.image_width,
        )
        return _finite(numbers)

    def _gui_update(self, session: ClientSession, message: Any) -> bool:
        handle = viser_guard.gui_input_handle(session.client, message.uuid)
        if handle is None:
            return False  # not this tab's widget (or removed): nothing to update
        why = self._sender_refusal(session, handle) or value_refusal(handle, message.updates)
        if why is not None:
            session.refuse(handle, why)
            return False
        if not isinstance(handle, viser.GuiButtonHandle):
            session.note_input(handle, message.updates["value"])
        viser_guard.wrap_callbacks(handle, "update_cb", session.guarded)
        return True

    def _button_hold(self, session: ClientSession, message: Any) -> bool:
        handle = viser_guard.gui_input_handle(session.client, message.uuid)
        if handle is None or self._sender_refusal(session, handle) is not None:
            return False
        return finite_number(message.frequency) is not None

    def _command(self, session: ClientSession, message: Any) -> bool:
        handle = viser_guard.command_handle(session.client, message.uuid)
        if handle is None:
            return False
        if handle.disabled or not (session.is_controller() or session.is_view_control(handle)):
            label = getattr(handle, "label", "")
            session.refuse(None, f"hotkey {label!r}: only the controlling tab can use it")
            return False
        viser_guard.wrap_callbacks(handle, "trigger_cb", session.guarded)
        return True

    def _transform(self, session: ClientSession, message: Any) -> bool:
        if viser_guard.transform_controls(session.client, message.name) is None:
            return False
        # viser runs the handler of the scope the message names: only the tab's own.
        if getattr(message, "owner", None) != str(session.client_id):
            session.refuse(None, "that arm target is not this tab's")
            return False
        if not session.is_controller():
            session.refuse(None, "only the controlling tab can move the arm")
            return False
        pose = getattr(message, "wxyz", ()), getattr(message, "position", ())
        return _finite((*pose[0], *pose[1]), limit=100.0)

    def _upload(self, session: ClientSession, message: Any) -> bool:
        self.uploads.receive(session, message)
        return False  # never viser's: it would hold the whole file in memory

    @staticmethod
    def _sender_refusal(session: ClientSession, handle: Any) -> str | None:
        if getattr(handle, "disabled", False) or not getattr(handle, "visible", True):
            return "it is disabled"
        if viser_guard.in_hidden_container(handle):  # e.g. the Replay folder, not replaying
            return "it is hidden"
        if not (session.is_controller() or session.is_view_control(handle)):
            return "view only: take control first"
        return None

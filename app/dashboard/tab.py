"""One browser tab: its own panels, enabled only while it holds control.

Every tab gets its own GUI widgets (``client.gui``) so that the controlling tab's
inputs are live while the other tabs' are disabled. All tabs mirror the one shared
:class:`~app.dashboard.core.TeleopCore`: after any action the dashboard refreshes
every session. A callback runs only for a real user input from the controlling tab;
values we set ourselves (mirroring) arrive with ``client_id`` None and are ignored.

Before any callback, ``app.dashboard.gate`` has checked the message against what this
tab was offered; this class holds what the gate asks (is this tab the controller, is
this widget a view control, which upload buttons exist) and is where a refused input
or a failing panel is reported: to this tab only, never aborting another tab's refresh
or the shared live loop.
"""

from __future__ import annotations

import collections
import contextlib
import inspect
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import viser

from app.dashboard import viser_guard
from app.dashboard.control import ControlLock, ControlState
from app.dashboard.core import TeleopCore
from app.dashboard.core_views import SourceView
from app.dashboard.opener import tab_source
from app.dashboard.shared import NOT_SHARED, SharedViews
from app.dashboard.viser_downloads import DownloadSender
from synergies.errors import FdmsError, FdmsRuntimeError

if TYPE_CHECKING:
    from app.dashboard.arm import ArmDriver
    from app.dashboard.grasp import GraspMonitor
    from app.dashboard.opener import SourceOpener
    from app.dashboard.setup import LoadedInputs
    from app.recording.recorder import Recorder
    from app.sim.simulation import Simulation

NOTIFY_INTERVAL_S = 1.0  # one refusal/error notification a second per tab, at most
# A button group's clicks waiting for their callbacks, per widget: a burst of clicks
# beyond this keeps the newest (a callback that never ran cannot grow the queue).
CLICKS_QUEUED = 16
UploadCallback = Callable[[Path, str], None]
H = TypeVar("H")


def set_content(handle: viser.GuiMarkdownHandle, text: str) -> None:
    """Set a markdown's text only when it changed.

    viser drops an unchanged value too, but only after re-parsing the markdown and
    resolving its props' type hints (~35 us); panels set their texts at 10 Hz per
    tab and most of those texts rarely change.
    """
    if handle.content != text:
        handle.content = text


def set_visible(handle: Any, visible: bool) -> None:
    """``handle.visible = visible`` only when it changes (same reason, ~30 us)."""
    if handle.visible != visible:
        handle.visible = visible


class Panel(Protocol):
    def refresh(self) -> None:
        """Redraw from the core's state (structure and values)."""

    def refresh_live(self) -> None:
        """Update fast-changing values (called at the panel rate)."""

    def set_enabled(self, enabled: bool) -> None:
        """Enable the panel's inputs for the controller, disable them for viewers."""


@dataclass(frozen=True)
class PanelTab:
    """Panels shown together under one tab of the page's tab strip (the tab labels
    stay in view, so every panel is one click away on a small screen)."""

    label: str
    factories: tuple[Callable[[ClientSession], Panel], ...]


Layout = list["Callable[[ClientSession], Panel] | PanelTab"]


def without_panel(layout: Layout, factory: Callable[[ClientSession], Panel]) -> Layout:
    """``layout`` without one kind of panel, wherever it stands (e.g. no Arm panel for
    a hand on a fixed mount)."""
    out: Layout = []
    for entry in layout:
        if isinstance(entry, PanelTab):
            out.append(PanelTab(entry.label, tuple(f for f in entry.factories if f is not factory)))
        elif entry is not factory:
            out.append(entry)
    return out


@dataclass(frozen=True)
class TabServices:
    """What the dashboard hands every tab's panels besides the core and the lock."""

    sim: Simulation
    arm: ArmDriver | None  # None: a hand on a fixed mount (no Arm panel then)
    recorder: Recorder
    inputs: LoadedInputs
    recordings_dir: Path
    set_ghost: Callable[[bool], None]  # show the ghost hand (the unprojected input)
    ghost_visible: Callable[[], bool]
    set_ghost_as_recorded: Callable[[bool], None]  # replay: ghost at the recorded target
    ghost_as_recorded: Callable[[], bool]
    refresh_all: Callable[[], None]  # redraw every tab
    opener: SourceOpener | None = None  # opens sources off the GUI thread; None: inline
    source_view: Callable[[], SourceView] | None = None  # one view per tick for all tabs
    shared: SharedViews = NOT_SHARED  # what all tabs show alike, once per panel tick
    max_file_bytes: int = 512 * 1024**2  # the largest download or upload
    grasp: GraspMonitor | None = None  # the live grasp analysis; None: no held object
    more_recording_dirs: tuple[Path, ...] = ()  # fdms serve --allow-recordings-from
    presets_dir: Path = Path("presets")  # the Presets panel's folder
    # The server's downloads in flight (one per tab, a budget for all); a tab built
    # without one gets its own.
    downloads: DownloadSender = field(default_factory=DownloadSender)

    @property
    def recording_dirs(self) -> tuple[Path, ...]:
        """Where a tab may replay recordings from."""
        return (self.recordings_dir, *self.more_recording_dirs)


class ClientSession:
    def __init__(
        self,
        client: viser.ClientHandle,
        core: TeleopCore,
        lock: ControlLock,
        panel_factories: Layout,
        services: TabServices,
    ) -> None:
        self.client = client
        self.core = core
        self.lock = lock
        self.services = services
        self._refresh_lock = threading.RLock()
        self.controlling = lock.is_controller(client.client_id)
        self._view_controls: set[str] = set()
        self._uploads: dict[str, UploadCallback] = {}
        self._sent: dict[str, Any] = {}  # widget uuid -> the value this tab last sent
        # Button group uuid -> the options clicked whose callbacks have not run yet:
        # every click is an action of its own, not a state to converge on.
        self._clicks: dict[str, collections.deque[str]] = {}
        self._last_notice = 0.0
        self._last_notice_key: tuple[str, str] | None = None
        self.errors = 0  # panel errors caught in this tab
        viser_guard.check_handle_internals(client)
        with self._refresh_lock:
            self.panels: list[Panel] = self._build(panel_factories)
        self.apply_control(lock.state)

    def _build(self, layout: Layout) -> list[Panel]:
        """The panels in page order: plain factories where they stand, each PanelTab's
        panels inside its tab of one tab strip."""
        panels: list[Panel] = []
        strip: viser.GuiTabGroupHandle | None = None
        for entry in layout:
            if isinstance(entry, PanelTab):
                strip = strip or self.gui.add_tab_group()
                with strip.add_tab(entry.label):
                    panels += [factory(self) for factory in entry.factories]
            else:
                panels.append(entry(self))
        return panels

    @property
    def client_id(self) -> int:
        return self.client.client_id

    @property
    def gui(self) -> viser.GuiApi:
        return self.client.gui

    # ---- what the gate asks -------------------------------------------------------------
    def is_controller(self) -> bool:
        return self.lock.is_controller(self.client_id)

    def view_control(self, handle: H) -> H:
        """Declare ``handle`` a view choice: a viewer may use it (it changes nothing shared)."""
        self._view_controls.add(viser_guard.handle_uuid(handle))
        return handle

    def is_view_control(self, handle: Any) -> bool:
        return viser_guard.handle_uuid(handle) in self._view_controls

    def on_upload_file(self, handle: viser.GuiUploadButtonHandle, callback: UploadCallback) -> None:
        """``callback(path, filename)`` with each upload to ``handle``, streamed to disk.
        The file is deleted after the callback: keep it by linking or copying it."""
        self._uploads[viser_guard.handle_uuid(handle)] = callback

    def upload_callback(self, uuid: str) -> UploadCallback | None:
        return self._uploads.get(uuid)

    def refuse(self, handle: Any, why: str) -> None:
        """A refused input: put this tab's widget back and tell this tab why."""
        if handle is not None and not isinstance(handle, viser.GuiButtonHandle):
            with contextlib.suppress(Exception):  # a removed widget: nothing to put back
                viser_guard.resync_value(handle)
        label = getattr(handle, "label", None)
        self._notify_throttled("Input refused", f"{label}: {why}" if label else why)

    def guarded(self, callback: Callable[[Any], Any]) -> Callable[[Any], Any]:
        """``callback`` with its errors caught and reported to this tab."""
        if inspect.iscoroutinefunction(callback):

            async def run_async(event: Any) -> Any:
                try:
                    return await callback(event)
                except Exception as err:
                    self.panel_error(err)

            run_async._fdms_wrapped = True  # type: ignore[attr-defined]
            return run_async

        def run(event: Any) -> Any:
            try:
                return callback(event)
            except FdmsError as err:
                self.notify("Not possible", str(err), error=True)
            except Exception as err:
                self.panel_error(err)

        run._fdms_wrapped = True  # type: ignore[attr-defined]
        return run

    def panel_error(self, err: BaseException) -> None:
        self.errors += 1
        if self.errors <= 3:
            traceback.print_exception(err, file=sys.stderr)
        self._notify_throttled("Dashboard error", f"{type(err).__name__}: {err}".splitlines()[0])

    def _notify_throttled(self, title: str, body: str) -> None:
        # A tab repeating the same bad input (a script, a stuck key) gets the same
        # notification at most once a second; a different one is shown at once.
        now = time.monotonic()
        key = (title, body)
        if key == self._last_notice_key and now - self._last_notice < NOTIFY_INTERVAL_S:
            return
        self._last_notice, self._last_notice_key = now, key
        with contextlib.suppress(Exception):  # the tab is gone
            self.notify(title, body[:300], error=True)

    # ---- guarding inputs ---------------------------------------------------------------
    def accepts(self, event: viser.GuiEvent) -> bool:
        """True for a user input from the controlling tab; mirrors and viewers are ignored."""
        if event.client_id is None:
            return False
        if not self.lock.is_controller(event.client_id):
            # A viewer's widget is disabled, but a click can race a control change:
            # put the viewer's widgets back to the shared state.
            self.refresh()
            return False
        return True

    def note_input(self, handle: Any, value: Any) -> None:
        """The gate accepted ``value`` for ``handle`` from this tab (called on viser's
        event loop, in message order, before viser stores it and runs the callback)."""
        uuid = viser_guard.handle_uuid(handle)
        stored = viser_guard.as_stored(handle, value)
        if isinstance(handle, viser.GuiButtonGroupHandle):
            self._clicks.setdefault(uuid, collections.deque(maxlen=CLICKS_QUEUED)).append(stored)
        else:
            self._sent[uuid] = stored
        live = viser_guard.gui_inputs(self.client)
        if len(self._sent) + len(self._clicks) > 2 * len(live):  # widgets rebuilt
            self._sent = {uuid: v for uuid, v in self._sent.items() if uuid in live}
            self._clicks = {uuid: q for uuid, q in self._clicks.items() if uuid in live}

    def sent_value(self, event: viser.GuiEvent) -> Any:
        """The value this tab last sent for the event's widget that the gate accepted:
        what a callback acts on. Not ``handle.value``: viser stores the input, then runs
        the callback on its thread pool, and a refresh on another thread (the view loop,
        a source opening) may write the shared state's older value into the widget in
        between."""
        uuid = viser_guard.handle_uuid(event.target)
        return self._sent.get(uuid, event.target.value)

    def clicked(self, event: viser.GuiEvent) -> str:
        """The option of a button group this click chose. Not ``handle.value``: two
        clicks that land before the first one's callback runs would both read the
        second's option. Each callback takes the oldest click not yet taken (clicks
        whose callbacks run at once may swap: each is still done once)."""
        queue = self._clicks.get(viser_guard.handle_uuid(event.target))
        with contextlib.suppress(IndexError):
            if queue is not None:
                return queue.popleft()
        return str(event.target.value)

    def run_action(self, action: Callable[[], object]) -> None:
        """Run a core action; a bad input becomes a notification in this tab."""
        try:
            action()
        except (FdmsError, FdmsRuntimeError) as err:
            self.notify("Not possible", str(err), error=True)
            self.refresh()

    def open_source(self, text: str) -> None:
        """Open a source off the GUI thread; its failure is this tab's notification.
        Every source a tab picks, types or replays passes ``tab_source`` here."""
        spec = tab_source(text, self.services.recording_dirs)
        opener = self.services.opener
        if opener is None:
            self.core.set_source(str(spec))
            return
        opener.open(
            spec, lambda title, body: self.notify(title, body, error=True), self.panel_error
        )

    def notify(self, title: str, body: str, *, error: bool = False) -> None:
        self.client.add_notification(
            title=title, body=body, color="red" if error else None, auto_close_seconds=6.0
        )

    # ---- refreshing ------------------------------------------------------------------------
    def refresh(self) -> None:
        with self._refresh_lock:
            for panel in self.panels:
                self._each(panel.refresh)
            self._apply_enabled()

    def refresh_live(self) -> None:
        # The widgets are this tab's own: their messages go to the tab's buffer, which
        # the server-wide atomic() does not cover. Grouped here, viser wakes its event
        # loop once per refresh instead of once per changed widget.
        with self._refresh_lock, self.client.atomic():
            for panel in self.panels:
                self._each(panel.refresh_live)

    def _each(self, step: Callable[[], None]) -> None:
        """One panel's step; its error is this tab's, the other panels and tabs go on."""
        try:
            step()
        except Exception as err:
            self.panel_error(err)

    def apply_control(self, state: ControlState) -> None:
        with self._refresh_lock:
            self.controlling = state.is_controller(self.client_id)
            self._apply_enabled()

    def _apply_enabled(self) -> None:
        for panel in self.panels:
            self._each(lambda panel=panel: panel.set_enabled(self.controlling))

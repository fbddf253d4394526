"""Every open browser tab's :class:`~app.dashboard.tab.ClientSession`, by client id.

viser runs connect and disconnect callbacks on pool threads, so a tab that closes at
once can be gone before its panels are built: its disconnect then finds no session,
and its connect, when the build ends, must not register it (a ghost session, or a
ghost controller). :class:`TabSessions` remembers the tabs that left early and looks
on both sides of the build. It also sends each tab what concerns them all: a change
of controller, a refresh after a core change, a word to the controlling tab.

A read-only mapping (client id -> session) for the dashboard and the tests; every
look-up takes the lock, and iteration goes over a copy.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, ItemsView, Iterator, Mapping, ValuesView

from app.dashboard.control import ControlLock, ControlState
from app.dashboard.tab import ClientSession


class TabSessions(Mapping[int, ClientSession]):
    def __init__(self, control: ControlLock, on_leave: Callable[[int], None]) -> None:
        """``on_leave(client_id)``: drop what else the tab holds, once its session is
        gone and before it leaves the control lock."""
        self._control = control
        self._on_leave = on_leave
        self._lock = threading.Lock()
        self._by_id: dict[int, ClientSession] = {}
        self._departed: set[int] = set()  # disconnected before their session was built

    # ---- the mapping -------------------------------------------------------------------
    def __getitem__(self, client_id: int) -> ClientSession:
        with self._lock:
            return self._by_id[client_id]

    def __iter__(self) -> Iterator[int]:
        return iter(self._copy())

    def __len__(self) -> int:
        with self._lock:
            return len(self._by_id)

    def values(self) -> ValuesView[ClientSession]:
        return self._copy().values()  # not a look-up per key: a tab may leave meanwhile

    def items(self) -> ItemsView[int, ClientSession]:
        return self._copy().items()

    def all(self) -> list[ClientSession]:
        return list(self._copy().values())

    def _copy(self) -> dict[int, ClientSession]:
        with self._lock:
            return dict(self._by_id)

    # ---- tabs coming and going -----------------------------------------------------------
    def connect(self, client_id: int, build: Callable[[], ClientSession]) -> None:
        """Register the tab and build its session (viser's connect callback)."""
        with self._lock:
            if client_id in self._departed:
                self._departed.discard(client_id)
                return
        self._control.connect(client_id, f"tab {client_id}")
        session = build()
        with self._lock:
            gone = client_id in self._departed
            self._departed.discard(client_id)
            if not gone:
                self._by_id[client_id] = session
        if gone:
            self._control.disconnect(client_id)
            return
        # Control may have been taken while this tab was building its panels.
        session.apply_control(self._control.state)

    def disconnect(self, client_id: int) -> None:
        """Forget the tab (viser's disconnect callback), even one still being built."""
        with self._lock:
            if self._by_id.pop(client_id, None) is None:
                self._departed.add(client_id)  # its connect is still building
        self._on_leave(client_id)
        self._control.disconnect(client_id)

    # ---- what every tab is told -------------------------------------------------------
    def apply_control(self, state: ControlState) -> None:
        for session in self.all():
            session.apply_control(state)

    def refresh_all(self) -> None:
        for session in self.all():
            session.refresh()

    def refresh_after(self, what: str) -> None:
        """After a core action (``TeleopCore.on_change``): new coordinates refresh the
        live values, anything else rebuilds every tab."""
        controller = self._control.state.controller_id
        for session in self.all():
            if what == "coords":
                # The controller's sliders already show what it set.
                if session.client_id != controller:
                    session.refresh_live()
            else:
                session.refresh()

    def notify_controller(self, title: str, body: str, *, error: bool = False) -> None:
        """A notification in the controlling tab, if there is one."""
        controller = self._control.state.controller_id
        session = None if controller is None else self.get(controller)
        if session is not None:
            session.notify(title, body, error=error)

"""Who may move the hand: one controlling browser client at a time.

A client that connects while control is free and no one else is connected takes
control (the first client, or the same person reloading the page); the others view.
When the controller releases control or disconnects, control is free and a viewer
takes it with "Take control": a free lock is never handed to a viewer automatically,
since a person in front of a viewer tab should decide to move a robot, not inherit it. This module is plain
logic with a lock, no viser, so it is tested directly.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class ControlState:
    """A snapshot of the lock: the controller's id (None when free) and its label."""

    controller_id: int | None
    controller_label: str | None

    def is_controller(self, client_id: int | None) -> bool:
        return client_id is not None and client_id == self.controller_id

    def describe_for(self, client_id: int) -> str:
        """The status line a client sees about control."""
        if self.controller_id is None:
            return "No one controls the hand. Press **Take control** to drive it."
        if self.controller_id == client_id:
            return f"You control the hand ({self.controller_label})."
        return f"View only: {self.controller_label} controls the hand."


class ControlLock:
    """Thread-safe single-controller lock over client ids.

    ``on_change`` listeners get the new ``ControlState`` after every change, outside
    the lock, so they may call back into it.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._controller_id: int | None = None
        self._labels: dict[int, str] = {}
        self._listeners: list[Callable[[ControlState], None]] = []

    def on_change(self, listener: Callable[[ControlState], None]) -> None:
        self._listeners.append(listener)

    @property
    def state(self) -> ControlState:
        with self._lock:
            return self._state_locked()

    def connect(self, client_id: int, label: str | None = None) -> ControlState:
        """Register a client; it takes control if control is free and it is alone."""
        with self._lock:
            alone = not self._labels
            self._labels[client_id] = label or f"client {client_id}"
            changed = False
            if self._controller_id is None and alone:
                self._controller_id = client_id
                changed = True
            state = self._state_locked()
        if changed:
            self._notify(state)
        return state

    def disconnect(self, client_id: int) -> ControlState:
        with self._lock:
            self._labels.pop(client_id, None)
            changed = self._controller_id == client_id
            if changed:
                self._controller_id = None
            state = self._state_locked()
        if changed:
            self._notify(state)
        return state

    def take(self, client_id: int) -> bool:
        """Give control to ``client_id`` if it is free (or already theirs)."""
        with self._lock:
            if client_id not in self._labels:
                return False
            if self._controller_id not in (None, client_id):
                return False
            changed = self._controller_id != client_id
            self._controller_id = client_id
            state = self._state_locked()
        if changed:
            self._notify(state)
        return True

    def release(self, client_id: int) -> bool:
        """Free control if ``client_id`` holds it."""
        with self._lock:
            if self._controller_id != client_id:
                return False
            self._controller_id = None
            state = self._state_locked()
        self._notify(state)
        return True

    def is_controller(self, client_id: int | None) -> bool:
        with self._lock:
            return client_id is not None and client_id == self._controller_id

    def clients(self) -> tuple[int, ...]:
        with self._lock:
            return tuple(self._labels)

    def _state_locked(self) -> ControlState:
        label = None if self._controller_id is None else self._labels.get(self._controller_id)
        return ControlState(self._controller_id, label)

    def _notify(self, state: ControlState) -> None:
        for listener in list(self._listeners):
            listener(state)

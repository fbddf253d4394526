"""What the ghost hand shows, and whether.

The ghost (``ghost.py``) stands at the unprojected input or, during a replay when the
Replay panel asks for it, at the hand as recorded (the target the file holds). It is
shown while the Source panel wants it and there is a posture to show. A source whose
data cannot be shown costs its ghost only, never the scene or the panels: the
controlling tab is told once per source.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from app.dashboard.core import TeleopCore
from app.dashboard.ghost import GhostHand

# The ghost is a reference, not the robot: a third of the scene rate (20 Hz) shows
# the approximation error well and saves the live loop ~2 % of a core.
GHOST_EVERY_NTH_FRAME = 3


class GhostFeed:
    def __init__(
        self,
        hand: GhostHand,
        core: TeleopCore,
        n_joints: int,
        notify_controller: Callable[[str, str], None],
        refresh_all: Callable[[], None],
    ) -> None:
        """``notify_controller(title, body)``: an error in the controlling tab;
        ``refresh_all()``: redraw every tab after a setting changed."""
        self.hand = hand
        self._core = core
        self._n_joints = n_joints
        self._notify_controller = notify_controller
        self._refresh_all = refresh_all
        self.wanted = True  # the Source panel's "ghost hand"
        self.as_recorded = False  # replay: ghost at the recorded target, not the input
        self._told_about: object = None  # the source whose bad data the controller was told
        hand.set_visible(False)

    def set_wanted(self, wanted: bool) -> None:
        self.wanted = bool(wanted)
        self._refresh_all()

    def set_as_recorded(self, as_recorded: bool) -> None:
        self.as_recorded = bool(as_recorded)
        self._refresh_all()

    def show(self, arm_q: np.ndarray, frame: int) -> None:
        """Scene frame number ``frame``: show, hide or move the ghost."""
        try:  # one source's bad data costs its ghost, never the scene or the panels
            posture = self._posture()
        except Exception as err:
            posture = None
            self._tell_controller_once(self._core.replay, f"not shown: {err}")
        visible = self.wanted and posture is not None
        if visible != self.hand.visible:
            self.hand.set_visible(visible)
        if visible and posture is not None and frame % GHOST_EVERY_NTH_FRAME == 0:
            self.hand.update(arm_q, posture)

    def invalidate(self) -> None:
        """Nobody watches: send the whole ghost to the next tab."""
        self.hand.sync.invalidate()

    def _posture(self) -> np.ndarray | None:
        """The unprojected input, or during a replay optionally the hand as recorded."""
        replay = self._core.replay
        if self.as_recorded and replay is not None:
            frame = replay.recorded_frame(joints=self._n_joints)
            if frame is not None and frame.problem is not None:
                self._tell_controller_once(replay, f"{frame.problem} (the file is malformed)")
            return None if frame is None else frame.target
        return self._core.input_posture

    def _tell_controller_once(self, about: object, body: str) -> None:
        """A source's bad data, told to the controlling tab once per source."""
        if self._told_about is about:
            return
        self._told_about = about
        self._notify_controller("Ghost hand", body)

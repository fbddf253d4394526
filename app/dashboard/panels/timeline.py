"""Replay panel, shown while the source is a recording: timeline, speed, step.

The replayed glove stream goes through the live pipeline, so it is re-projected with
whatever synergy and PCs are chosen now. Play/pause is the Source panel's.
"""

from __future__ import annotations

import viser

from app.dashboard.tab import ClientSession

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")
GHOST_MODES = ("unprojected input", "hand as recorded")


class ReplayPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        gui = session.gui
        self.gui_folder = gui.add_folder("Replay", visible=False)
        with self.gui_folder:
            self.gui_info = gui.add_markdown("")
            self.gui_timeline = gui.add_slider(
                "Time (s)", min=0.0, max=1.0, step=0.01, initial_value=0.0
            )
            self.gui_speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1x")
            self.gui_step = gui.add_button_group("Step", ("◀ 1", "1 ▶"))
            self.gui_ghost = gui.add_dropdown(
                "Ghost shows",
                GHOST_MODES,
                hint="the input re-projected now, or the hand as recorded",
            )
        self._source_id = -1

        @self.gui_timeline.on_update
        def _(event: viser.GuiEvent) -> None:
            replay = session.core.replay
            if session.accepts(event) and replay is not None:
                seconds = float(session.sent_value(event))
                session.run_action(lambda: replay.seek(seconds))

        @self.gui_speed.on_update
        def _(event: viser.GuiEvent) -> None:
            replay = session.core.replay
            if session.accepts(event) and replay is not None:
                speed = float(session.sent_value(event).rstrip("x"))
                session.run_action(lambda: setattr(replay, "speed", speed))

        @self.gui_step.on_click
        def _(event: viser.GuiEvent) -> None:
            n = -1 if session.clicked(event).startswith("◀") else 1
            replay = session.core.replay
            if session.accepts(event) and replay is not None:
                session.run_action(lambda: replay.step(n))

        @self.gui_ghost.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                as_recorded = session.sent_value(event) == GHOST_MODES[1]
                session.run_action(lambda: session.services.set_ghost_as_recorded(as_recorded))

        self.refresh()

    def refresh(self) -> None:
        replay = self.session.core.replay
        self.gui_folder.visible = replay is not None
        if replay is None:
            return
        if id(replay) != self._source_id:
            self._source_id = id(replay)
            self.gui_timeline.max = max(float(replay.duration), 0.01)
            recovered = " (recovered from a truncated file)" if replay.recording.recovered else ""
            self.gui_info.content = (
                f"{replay.n_samples} samples, {replay.duration:.1f} s{recovered}; "
                "re-projected with the synergy chosen now."
            )
        self.gui_speed.value = f"{replay.speed:g}x" if f"{replay.speed:g}x" in SPEEDS else "1x"
        as_recorded = self.session.services.ghost_as_recorded()
        self.gui_ghost.value = GHOST_MODES[1] if as_recorded else GHOST_MODES[0]
        self.refresh_live()

    def refresh_live(self) -> None:
        replay = self.session.core.replay
        if replay is None:
            return
        self.gui_timeline.value = round(min(float(replay.position), self.gui_timeline.max), 2)

    def set_enabled(self, enabled: bool) -> None:
        self.gui_timeline.disabled = not enabled
        self.gui_speed.disabled = not enabled
        self.gui_ghost.disabled = not enabled
        self.gui_step.visible = enabled  # button groups cannot be disabled

"""Who controls the hand: a status line and Take/Release buttons, at the top of every tab.

Controlling means owning the dashboard's inputs; while a stream (a replay, a glove)
drives the hand's motion the line says so, and a viewer is told how control changes
hands (the holder releases it, or leaves)."""

from __future__ import annotations

import viser

from app.dashboard.tab import ClientSession, set_content

TAKE_HINT = "take control of the hand (possible while no other tab holds it)"


class ControlPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        gui = session.gui
        self.gui_status = gui.add_markdown("")
        # How a viewer becomes the controller: usable by every tab (the lock decides).
        self.gui_take = session.view_control(
            gui.add_button("Take control", icon=viser.Icon.HAND_GRAB, hint=TAKE_HINT)
        )
        self.gui_release = session.view_control(
            gui.add_button(
                "Release control",
                icon=viser.Icon.HAND_OFF,
                hint="let another tab take control",
            )
        )

        @self.gui_take.on_click
        def _(event: viser.GuiEvent) -> None:
            if event.client_id is not None:
                session.lock.take(event.client_id)

        @self.gui_release.on_click
        def _(event: viser.GuiEvent) -> None:
            if event.client_id is not None:
                session.lock.release(event.client_id)

        self.refresh()

    def refresh(self) -> None:
        session = self.session
        state = session.lock.state
        text = state.describe_for(session.client_id)
        if state.controller_id == session.client_id and session.core.source_spec.is_stream:
            # "You control the hand" would read false while a replay moves it.
            text = (
                f"You control the hand's settings ({state.controller_label}); the stream moves it."
            )
        elif state.controller_id is not None and state.controller_id != session.client_id:
            text += " Ask it to press **Release control** (or close it), then Take control."
        set_content(self.gui_status, text)

    def refresh_live(self) -> None:
        pass

    def set_enabled(self, enabled: bool) -> None:
        state = self.session.lock.state
        self.refresh()
        # "Take control" only makes sense while control is free; never disabled by
        # the lock itself, since it is how a viewer becomes the controller.
        self.gui_take.visible = not enabled
        self.gui_take.disabled = state.controller_id is not None
        self.gui_take.hint = (
            f"{state.controller_label} controls the hand: it must release control first"
            if state.controller_id is not None
            else TAKE_HINT
        )
        self.gui_release.visible = enabled

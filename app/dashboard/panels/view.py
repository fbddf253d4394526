"""View panel: the simulation's own pace (pause, a 10 ms step, x0.25..x2) and the
camera (front, top, follow the hand, reset view).

Pace is shared — the controller's, like every input that changes the scene; the
physics and a replay's timeline pause, step and change speed together
(``TeleopCore.set_sim_paused``). The camera is each tab's own view choice: any tab,
viewers included, moves its own camera.
"""

from __future__ import annotations

import contextlib

import numpy as np
import viser

from app.dashboard.camera import UP, front_view, top_view
from app.dashboard.tab import ClientSession, set_content, set_visible

SPEEDS = ("x0.25", "x0.5", "x1", "x2")
CAMERAS = ("Front", "Top", "Follow hand", "Reset view")


class ViewPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        self.sim = session.services.sim
        self._palm = self.sim.model.body(self.sim.hand.palm).id
        self._follow = False
        self._start_view = self._front()
        gui = session.gui
        with gui.add_folder("View", expand_by_default=False):
            self.gui_pace = gui.add_button_group("Physics", ("⏸ Pause", "▶ Run", "Step 10 ms"))
            self.gui_speed = gui.add_dropdown(
                "Speed", SPEEDS, initial_value="x1", hint="simulated seconds per second"
            )
            self.gui_status = gui.add_markdown("")
            self.gui_camera = session.view_control(gui.add_button_group("Camera", CAMERAS))
            self.gui_camera_status = gui.add_markdown("")
        core = session.core

        @self.gui_pace.on_click
        def _(event: viser.GuiEvent) -> None:
            choice = session.clicked(event)
            if not session.accepts(event):
                return
            if choice.startswith("Step"):
                session.run_action(core.step_sim)
            else:
                paused = choice.startswith("⏸")
                session.run_action(lambda: core.set_sim_paused(paused))
            session.services.refresh_all()

        @self.gui_speed.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                speed = float(session.sent_value(event).lstrip("x"))
                session.run_action(lambda: core.set_sim_speed(speed))

        @self.gui_camera.on_click
        def _(event: viser.GuiEvent) -> None:
            choice = session.clicked(event)
            if event.client_id is not None:  # a view choice: any tab, its own camera
                self._camera(choice)

        self.refresh()

    def _front(self) -> tuple[np.ndarray, np.ndarray]:
        state = self.sim.poses()
        return front_view(state.xpos, state.xquat, self._palm)

    def _camera(self, choice: str) -> None:
        self._follow = choice == "Follow hand"
        if choice == "Front":
            self._look(*self._front())
        elif choice == "Top":
            self._look(*top_view(self.sim.poses().xpos, self._palm))
        elif choice == "Reset view":
            self._look(*self._start_view)
        set_content(
            self.gui_camera_status,
            "Camera follows the hand (Front, Top or Reset view stops it)." if self._follow else "",
        )

    def _look(self, eye: np.ndarray, look_at: np.ndarray) -> None:
        camera = self.session.client.camera
        # Before the tab has reported its camera, viser cannot move it (it asserts).
        with contextlib.suppress(AssertionError):
            camera.up_direction = UP
            camera.position = eye
            camera.look_at = look_at

    def refresh(self) -> None:
        self.gui_speed.value = f"x{self.sim.speed:g}"
        self.refresh_live()

    def refresh_live(self) -> None:
        sim = self.sim
        # A line that changes only with the pace (a clock here would redraw 10x a second).
        pace = f"paused at {sim.poses().time:.2f} s" if sim.paused else f"running x{sim.speed:g}"
        set_content(self.gui_status, f"Physics {pace}.")
        if self._follow:
            state = sim.poses()
            # Keep the eye's offset from what it looks at; put that on the palm.
            with contextlib.suppress(AssertionError):
                camera = self.session.client.camera
                offset = np.asarray(camera.position) - np.asarray(camera.look_at)
                camera.position = state.xpos[self._palm] + offset

    def set_enabled(self, enabled: bool) -> None:
        # viser button groups cannot be disabled: a viewer does not get them at all.
        set_visible(self.gui_pace, enabled)
        self.gui_speed.disabled = not enabled
        self.gui_speed.hint = (
            "simulated seconds per second" if enabled else "view only: take control to change it"
        )

"""Arm panel: an end-effector gizmo solved by IK, jog buttons and hotkeys, Home.

The gizmo lives in the controlling tab's own scene (``client.scene``): a viewer has
none to drag. Hotkeys (command palette): J/L jog x, K/I jog y, U/O jog z, H home;
not WASD/QE or the arrows, which viser uses to move the camera.
"""

from __future__ import annotations

from typing import cast

import numpy as np
import viser

from app.dashboard import viser_guard
from app.dashboard.arm import JOG_STEP_M, ArmDriver
from app.dashboard.tab import ClientSession, set_content

JOGS: dict[str, tuple[str, np.ndarray]] = {
    # label: (hotkey, world-frame step direction)
    "X−": ("J", np.array([-1.0, 0.0, 0.0])),
    "X+": ("L", np.array([1.0, 0.0, 0.0])),
    "Y−": ("K", np.array([0.0, -1.0, 0.0])),
    "Y+": ("I", np.array([0.0, 1.0, 0.0])),
    "Z−": ("U", np.array([0.0, 0.0, -1.0])),
    "Z+": ("O", np.array([0.0, 0.0, 1.0])),
}


class ArmPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        self.arm: ArmDriver = session.services.arm
        gui = session.gui
        self.gui_gizmo: viser.TransformControlsHandle | None = None
        self._palm = session.services.sim.model.body(session.services.sim.hand.palm).id
        self._ticks = -1
        with gui.add_folder("Arm", expand_by_default=False):
            self.gui_hint = gui.add_markdown(
                "Drag the gizmo at the palm, or jog: J/L x, K/I y, U/O z (1 cm), H home."
            )
            self.gui_jog = gui.add_button_group("Jog 1 cm", tuple(JOGS))
            self.gui_home = gui.add_button("Home", icon=viser.Icon.HOME)
            self.gui_status = gui.add_markdown("")
        self.gui_commands = [
            self._add_jog_command(label, key, d) for label, (key, d) in JOGS.items()
        ]
        self.gui_home_command = gui.add_command(
            "Arm home", hotkey="H", description="arm to its start pose"
        )

        @self.gui_jog.on_click
        def _(event: viser.GuiEvent) -> None:
            choice = session.clicked(event)  # taken first: a refused click is used up
            if session.accepts(event):
                self._jog(JOGS[choice][1])

        @self.gui_home.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                self._home()

        @self.gui_home_command.on_trigger
        def _(event: object) -> None:
            if session.lock.is_controller(session.client_id):
                self._home()

    def _add_jog_command(self, label: str, key: str, direction: np.ndarray) -> viser.CommandHandle:
        command = self.session.gui.add_command(
            f"Jog {label}",
            hotkey=cast(viser_guard.HotkeyKey, key),
            description=f"move the palm 1 cm along {label}",
        )

        @command.on_trigger
        def _(event: object) -> None:
            if self.session.lock.is_controller(self.session.client_id):
                self._jog(direction)

        return command

    def _jog(self, direction: np.ndarray) -> None:
        target = self.arm.jog(direction * JOG_STEP_M)
        if self.gui_gizmo is not None:
            self.gui_gizmo.position = target.position
            self.gui_gizmo.wxyz = target.wxyz

    def _home(self) -> None:
        pose = self.arm.home()
        if self.gui_gizmo is not None:
            self.gui_gizmo.position = pose.position
            self.gui_gizmo.wxyz = pose.wxyz

    def _make_gizmo(self) -> None:
        pose = self.arm.last_target or self.arm.ee_pose()
        gizmo = self.session.client.scene.add_transform_controls(
            "/arm_target", scale=0.08, position=pose.position, wxyz=pose.wxyz, depth_test=False
        )

        def moved(event: object) -> None:
            if self.session.lock.is_controller(self.session.client_id):
                self.arm.request(np.array(gizmo.position), np.array(gizmo.wxyz))

        # A scene node's callback is not a GUI widget's: guard it here, so that its
        # error is this tab's notification like any panel's.
        gizmo.on_update(self.session.guarded(moved))

        self.gui_gizmo = gizmo

    def refresh(self) -> None:
        self._ticks = -1
        self.refresh_live()

    def refresh_live(self) -> None:
        self._ticks += 1
        if self._ticks % 5:  # 2 Hz: enough to read, and a moving arm is not redrawn 10x a second
            return
        error = self.arm.last_error
        ik = f"IK: {error}" if error else f"IK solves: {self.arm.solves}"
        # Where the palm is now, whoever moves the arm (a replay, the gizmo, a jog).
        x, y, z = self.session.services.sim.poses().xpos[self._palm]
        set_content(self.gui_status, f"Palm at x {x:.3f} · y {y:.3f} · z {z:.3f} m · {ik}")

    def set_enabled(self, enabled: bool) -> None:
        # The hotkeys first: a tab applies messages in order, so a Home button it shows
        # enabled means its hotkeys are live too (what a test, or a user, can see).
        for command in (*self.gui_commands, self.gui_home_command):
            command.disabled = not enabled
        self.gui_jog.visible = enabled  # button groups cannot be disabled
        self.gui_home.disabled = not enabled
        if enabled and self.gui_gizmo is None:
            self._make_gizmo()
        elif not enabled and self.gui_gizmo is not None:
            self.gui_gizmo.remove()
            self.gui_gizmo = None

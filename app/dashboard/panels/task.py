"""Task panel: the task's phase, the scene's task status from the simulation's detector
(e.g. ``switch pressed ✓``, ``scissors cycles 2/3``), the held object's state live
(``on its support``, ``held``, ``slipped 18 mm / 4°``, ``dropped``, with its drift from
the grasp), and a Reset of the scene that puts the object back.

The phase is the replayed demonstration's own (reach, grasp, lift, press, hold) while
one plays in its scene; under sliders or a glove nobody says which phase the operator
is in, so it is read off the object: on its support (reach and grasp), in the air (the
manipulation), the task signal reached (hold), or the grip lost."""

from __future__ import annotations

import viser

from app.dashboard.tab import ClientSession, set_content


def phase_from_object(detail: dict[str, object]) -> str:
    """The operator's task phase read off the object's state (``detail`` of a task
    status with a held object)."""
    hold = detail.get("hold")
    if hold in ("dropped", "slipped"):
        return f"grip lost ({hold})"
    if hold == "resting":
        return "reach and grasp"
    return "hold" if detail.get("cause") == "ok" else "lifted: manipulate"


class TaskPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        self.sim = session.services.sim
        gui = session.gui
        with gui.add_folder("Task"):
            self.gui_status = gui.add_markdown("")
            self.gui_reset = gui.add_button("Reset scene", icon=viser.Icon.RESTORE)

        @self.gui_reset.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                session.run_action(self.sim.reset)

        self.refresh()

    def refresh(self) -> None:
        self.refresh_live()

    def refresh_live(self) -> None:
        task = self.sim.task
        if task.name == "none":
            set_content(self.gui_status, f"Scene **{self.sim.scene}**: no task to detect.")
        else:
            mark = "**" if task.success else ""
            lines = [f"Task **{task.name}**: {mark}{task.text}{mark}"]
            detail = task.detail
            if "hold" in detail:
                demo_phase = self.session.core.demo_arm.phase_of(self.session.core.source)
                if demo_phase is not None:
                    lines.append(f"Phase: **{demo_phase}** (the replayed demonstration's)")
                else:
                    lines.append(f"Phase: **{phase_from_object(detail)}** (from the object)")
                lines.append(
                    f"Object: **{detail['hold']}**, lifted {detail['lift_mm']:.0f} mm, drift "
                    f"{detail['object_drift_mm']:.1f} mm / {detail['object_drift_deg']:.1f}° "
                    f"· outcome so far: `{task.cause}`"
                )
            set_content(self.gui_status, "  \n".join(lines))

    def set_enabled(self, enabled: bool) -> None:
        self.gui_reset.disabled = not enabled

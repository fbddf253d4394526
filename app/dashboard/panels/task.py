"""Task panel: what plays, the task's phase, the scene's task status from the
simulation's detector (e.g. ``switch pressed ✓``, ``scissors cycles 2/3``), the held
object's state live (``on its support``, ``held``, ``slipped 18 mm / 4°``,
``dropped``, with its drift from the grasp), and Reset scene.

The phase is the replayed demonstration's own (reach, grasp, lift, press, hold, and
return on the way back to its start) while one plays in its scene, with the plan step
in force in the Synergy panel's words (``app.dashboard.phases``); under sliders or a
glove nobody says which phase the operator is in, so it is read off the object: on its
support (reach / grasp), in the air (lift / the manipulation), the task signal reached
(hold), or the grip lost.

Reset scene restores the start in every mode (``TeleopCore.reset_scene``): a replay
that drives the scene plays again from its beginning; otherwise the scene goes back to
its keyframe and the arm home.
"""

from __future__ import annotations

from pathlib import Path

import viser

from app.dashboard.phases import PhaseMap, object_phase, phase_word
from app.dashboard.tab import ClientSession, set_content

RESET_HINT = "put the scene back at its start (a replay plays again from its beginning)"


def phase_from_object(detail: dict[str, object], phases: PhaseMap) -> str:
    """The operator's task phase read off the object (see ``phases.object_phase``)."""
    return object_phase(detail, phases)


def playing_text(core: object, scene: str) -> str:
    """What plays in the scene: the task's own demonstration, a recorded session, or
    an operator (sliders, a glove)."""
    source = core.source  # type: ignore[attr-defined]
    demo_arm = core.demo_arm  # type: ignore[attr-defined]
    spec = str(core.source_spec)  # type: ignore[attr-defined]
    if demo_arm.is_demo(source):
        return f"Replaying the **{scene}** demonstration (`{spec}`), arm path included."
    if demo_arm.drives(source):
        name = Path(str(source.recording.path)).name
        return f"Replaying the session **{name}** as recorded in this scene."
    if spec == "sliders":
        return "The PC sliders drive the hand; the phase is read off the object."
    return f"`{spec}` drives the hand; the phase is read off the object."


class TaskPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        self.sim = session.services.sim
        gui = session.gui
        with gui.add_folder("Task"):
            self.gui_status = gui.add_markdown("")
            self.gui_reset = gui.add_button("Reset scene", icon=viser.Icon.RESTORE, hint=RESET_HINT)

        @self.gui_reset.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                session.run_action(self._reset)

        self.refresh()

    def _reset(self) -> None:
        core = self.session.core
        core.reset_scene()
        arm = self.session.services.arm
        if arm is not None and not core.demo_arm.drives(core.source):
            arm.home()  # the arm the replay does not drive

    def refresh(self) -> None:
        self._show(fresh=True)  # after an action: the text as it is now

    def refresh_live(self) -> None:
        self._show()

    def _show(self, fresh: bool = False) -> None:
        # The same text in every tab: made once per panel tick for all of them.
        shared = self.session.services.shared
        set_content(self.gui_status, shared.get("task", self._status_text, fresh=fresh))

    def _status_text(self) -> str:
        task = self.sim.task
        core = self.session.core
        if task.name == "none":
            return f"Scene **{self.sim.scene}**: no task to detect."
        mark = "**" if task.success else ""
        lines = [
            playing_text(core, self.sim.scene),
            f"Task **{task.name}**: {mark}{task.text}{mark}",
        ]
        detail = task.detail
        if "hold" in detail:
            phases: PhaseMap = core.phases
            demo_phase = core.demo_arm.phase_of(core.source)
            if demo_phase is not None:
                step = phases.step_of(demo_phase)
                where = f" · {phases.step_text(step)}" if step is not None else ""
                lines.append(f"Phase: **{phase_word(demo_phase)}**{where}")
            else:
                lines.append(f"Phase: **{phase_from_object(detail, phases)}** (from the object)")
            lines.append(
                f"Object: **{detail['hold']}**, lifted {detail['lift_mm']:.0f} mm, drift "
                f"{detail['object_drift_mm']:.0f} mm / {detail['object_drift_deg']:.0f}° "
                f"· outcome so far: `{task.cause}`"
            )
        runs = core.demo_arm.run_causes if core.demo_arm.drives(core.source) else []
        if runs:
            ok = runs.count("ok")
            lines.append(f"Last run: `{runs[-1]}` · {ok} of {len(runs)} runs `ok`")
        return "  \n".join(lines)

    def set_enabled(self, enabled: bool) -> None:
        self.gui_reset.disabled = not enabled
        self.gui_reset.hint = RESET_HINT if enabled else "view only: take control to reset"

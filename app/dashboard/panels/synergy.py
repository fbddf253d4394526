"""Synergy panel: which synergy drives the hand, the M/F role of each finger, the PC count.

Every change goes to the core, which asks the switcher to rebuild the FDMS of the new
unit from the grasp posture set and switch to it bumplessly; this module only maps
widgets to those actions and draws the core's state.
"""

from __future__ import annotations

import numpy as np
import viser
import viser.uplot as uplot

from app.dashboard.auto import AUTO, TOP_UNITS
from app.dashboard.core import BY_PHASE
from app.dashboard.tab import ClientSession, set_content

FINGER_LABELS: dict[str, str] = {
    "thumb": "Thumb",
    "index": "Index",
    "middle": "Middle",
    "ring": "Ring",
    "pinky": "Pinky",
}
ROLE_OPTIONS = ("M", "F")


def finger_label(finger: str) -> str:
    """A finger's widget label: ``Index``; another hand's finger by its own name."""
    return FINGER_LABELS.get(finger, finger.replace("_", " ").capitalize())


POSTERIOR_COLOURS = ("#2f7ed8", "#e67e22", "#7f8c8d")


def synergy_label(name: str, n_fingers: int = 5) -> str:
    """Dropdown text of a synergy selection (``n_fingers``: the hand's)."""
    if name == "grasp":
        return f"Grasp synergy ({'M' * n_fingers})"
    if name == BY_PHASE:
        return "By task phase (switching)"
    if name == AUTO:
        return "Auto (Markov)"
    if name.startswith("fdms:"):
        return f"FDMS {name[5:]}"
    if name.startswith("task:"):
        return f"Task synergy: {name[5:]}"
    return name


class SynergyPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        core = session.core
        gui = session.gui
        self._in_plan = False
        self._in_auto = False
        self._posterior_version = -1
        self._ticks = 0
        self._max_pcs = 0
        self._choices = list(core.synergy_choices())
        self._n_fingers = n_fingers = core.hand.n_fingers
        self._by_label = {synergy_label(n, n_fingers): n for n in self._choices}
        with gui.add_folder("Synergy"):
            self.gui_status = gui.add_markdown("")
            self.gui_synergy = gui.add_dropdown(
                "Synergy",
                [synergy_label(n, n_fingers) for n in self._choices],
                hint="Grasp synergy, one of the FDMS units, a task synergy, switch by task "
                "phase, or let a Markov model choose the unit from the glove's motion",
            )
            # One M/F control per finger the hand has, in its order.
            self.gui_fingers = {
                finger: gui.add_dropdown(
                    finger_label(finger),
                    ROLE_OPTIONS,
                    hint=f"{finger_label(finger)}: M manipulates (in the synergy), F holds its posture",
                )
                for finger in core.hand.fingers
            }
            self.gui_pcs = gui.add_slider("PCs", min=1, max=2, step=1, initial_value=1)
            self.gui_auto_hold = gui.add_checkbox(
                "Hold unit",
                initial_value=False,
                visible=False,
                hint="Freeze the automatically chosen unit (the posterior keeps following)",
            )
            self.gui_auto_posterior = gui.add_uplot(
                data=(np.zeros(2), *(np.zeros(2) for _ in range(TOP_UNITS))),
                series=(
                    uplot.Series(label="t (s)"),
                    *(
                        uplot.Series(label=f"top {k + 1}", stroke=colour, width=1.5)
                        for k, colour in enumerate(POSTERIOR_COLOURS)
                    ),
                ),
                title="Unit posterior",
                scales={"x": uplot.Scale(time=False), "y": uplot.Scale(range=(0.0, 1.0))},
                aspect=3.0,
                visible=False,
            )
            self.gui_auto_legend = gui.add_markdown("", visible=False)
            self.gui_phase = gui.add_markdown("", visible=False)
            self.gui_phase_buttons = gui.add_button_group(
                "Phase", ("◀ Previous", "Next ▶"), visible=False
            )

        @self.gui_synergy.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                name = self._by_label.get(self.gui_synergy.value)
                if name is not None and name != core.selection:
                    session.run_action(lambda: core.select_synergy(name))

        for finger, handle in self.gui_fingers.items():
            self._bind_finger(finger, handle)

        @self.gui_auto_hold.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                hold = bool(self.gui_auto_hold.value)
                session.run_action(lambda: core.set_auto_hold(hold))

        @self.gui_pcs.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event) and int(self.gui_pcs.value) != core.switcher.pcs:
                session.run_action(lambda: core.set_pcs(int(self.gui_pcs.value)))

        @self.gui_phase_buttons.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                step = -1 if self.gui_phase_buttons.value.startswith("◀") else 1
                session.run_action(lambda: core.advance_phase(step))

        self.refresh()

    def _bind_finger(self, finger: str, handle: viser.GuiDropdownHandle) -> None:
        session, core = self.session, self.session.core

        @handle.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                role = handle.value
                session.run_action(lambda: core.set_finger(finger, role))

    def refresh(self) -> None:
        view = self.session.core.synergy_view()
        self.gui_status.content = f"**{view.status}**"
        if view.selection not in self._by_label.values():
            # A unit outside the paper's twelve, built by the finger toggles.
            self._choices.insert(-1, view.selection)
            n_fingers = self._n_fingers
            self._by_label = {synergy_label(n, n_fingers): n for n in self._choices}
            self.gui_synergy.options = [synergy_label(n, n_fingers) for n in self._choices]
        self.gui_synergy.value = synergy_label(view.selection, self._n_fingers)
        for finger, letter in zip(self.session.core.hand.fingers, view.unit, strict=True):
            self.gui_fingers[finger].value = letter
        # A slider needs min < max; with one PC (or none, FFFFF) it is shown disabled.
        self.gui_pcs.max = max(view.max_pcs, 2)
        self.gui_pcs.value = max(view.pcs, 1)
        in_plan = view.phase_text is not None
        self._in_plan = in_plan
        self.gui_phase.visible = in_plan
        self.gui_phase_buttons.visible = in_plan and self.session.controlling
        if in_plan:
            self.gui_phase.content = view.phase_text or ""
        self._max_pcs = view.max_pcs
        self._in_auto = view.auto is not None
        self.gui_auto_hold.visible = self._in_auto
        self.gui_auto_posterior.visible = self._in_auto
        self.gui_auto_legend.visible = self._in_auto
        if view.auto is not None:
            self.gui_auto_hold.value = view.auto.hold
            self._draw_posterior()

    def refresh_live(self) -> None:
        # The posterior plot at 5 Hz (every other panel tick), only while it is shown.
        self._ticks += 1
        if self._in_auto and not self._ticks % 2:
            self._draw_posterior()
            set_content(self.gui_status, f"**{self.session.core.synergy_view().status}**")

    def _draw_posterior(self) -> None:
        mode = self.session.core.auto_mode
        if mode is None or mode.version == self._posterior_version:
            return
        self._posterior_version = mode.version
        t, series = mode.series()
        # Fixed series labels (a relabel makes viser rebuild the plot); the legend line
        # names the units, which change as the ranking does.
        legend = " · ".join(
            f"<span style='color:{colour}'>■</span> {unit} {p[-1]:.2f}"
            for colour, (unit, p) in zip(POSTERIOR_COLOURS, series, strict=False)
        )
        set_content(self.gui_auto_legend, legend)
        self.gui_auto_posterior.data = (t, *(p for _, p in series))

    def set_enabled(self, enabled: bool) -> None:
        self.gui_synergy.disabled = not enabled
        for handle in self.gui_fingers.values():
            handle.disabled = not enabled
        # One PC only (or none, FFFFF): nothing to choose.
        self.gui_pcs.disabled = not enabled or self._max_pcs <= 1
        self.gui_auto_hold.disabled = not enabled
        # viser button groups cannot be disabled: a viewer does not get them at all.
        self.gui_phase_buttons.visible = enabled and self._in_plan

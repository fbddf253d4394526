"""Synergy panel: which synergy drives the hand, the M/F role of each finger, the PC count.

Every change goes to the core, which asks the switcher to rebuild the FDMS of the new
unit from the grasp posture set and switch to it bumplessly; this module only maps
widgets to those actions and draws the core's state.
"""

from __future__ import annotations

import viser

from app.dashboard.labels import synergy_label
from app.dashboard.panels.synergy_parts import VIEW_ONLY, AutoPart, PendingPart, PhasePart
from app.dashboard.tab import ClientSession, set_content

FINGER_LABELS: dict[str, str] = {
    "thumb": "Thumb",
    "index": "Index",
    "middle": "Middle",
    "ring": "Ring",
    "pinky": "Pinky",
}
ROLE_OPTIONS = ("M", "F")
SYNERGY_HINT = (
    "Grasp synergy, one of the FDMS units, a task synergy, switch by task phase, or let "
    "a Markov model choose the unit from the glove's motion"
)
PCS_HINT = "number of principal components (coordinates) the synergy uses"


def finger_label(finger: str) -> str:
    """A finger's widget label: ``Index``; another hand's finger by its own name."""
    return FINGER_LABELS.get(finger, finger.replace("_", " ").capitalize())


class SynergyPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        core = session.core
        gui = session.gui
        self._ticks = 0
        self._max_pcs = 0
        self._choices = list(core.synergy_choices())
        self._n_fingers = n_fingers = core.hand.n_fingers
        self._by_label = {synergy_label(n, n_fingers): n for n in self._choices}
        with gui.add_folder("Synergy"):
            self.gui_status = gui.add_markdown("")
            self.pending = PendingPart(session)
            self.gui_synergy = gui.add_dropdown(
                "Synergy",
                [synergy_label(n, n_fingers) for n in self._choices],
                hint=SYNERGY_HINT,
            )
            self.gui_roles = gui.add_markdown(
                "**M** moves in the synergy · **F** holds its posture"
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
            self.gui_pcs = gui.add_slider(
                "PCs", min=1, max=2, step=1, initial_value=1, hint=PCS_HINT
            )
            self.phase = PhasePart(session)
            self.auto = AutoPart(session)

        @self.gui_synergy.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                name = self._by_label.get(session.sent_value(event))
                if name is not None and name != core.selection:
                    session.run_action(lambda: core.select_synergy(name))

        for finger, handle in self.gui_fingers.items():
            self._bind_finger(finger, handle)

        @self.gui_pcs.on_update
        def _(event: viser.GuiEvent) -> None:
            if not session.accepts(event):
                return
            pcs = int(session.sent_value(event))
            if pcs != core.switcher.pcs:
                session.run_action(lambda: core.set_pcs(pcs))

        self.refresh()

    def _bind_finger(self, finger: str, handle: viser.GuiDropdownHandle) -> None:
        session, core = self.session, self.session.core

        @handle.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                role = session.sent_value(event)
                session.run_action(lambda: core.set_finger(finger, role))

    def refresh(self) -> None:
        view = self.session.core.synergy_view()
        self.gui_status.content = f"**{view.status}**"
        if view.selection not in self._by_label.values():
            # A unit outside the paper's twelve, built by the finger toggles: with the
            # FDMS units, after the last of them (never between the modes).
            last_fdms = max(i for i, n in enumerate(self._choices) if n.startswith("fdms:"))
            self._choices.insert(last_fdms + 1, view.selection)
            n_fingers = self._n_fingers
            self._by_label = {synergy_label(n, n_fingers): n for n in self._choices}
            self.gui_synergy.options = [synergy_label(n, n_fingers) for n in self._choices]
        self.gui_synergy.value = synergy_label(view.selection, self._n_fingers)
        # A change waiting for the replay's next start shows the unit it will make.
        unit = view.pending_unit or view.unit
        for finger, letter in zip(self.session.core.hand.fingers, unit, strict=True):
            self.gui_fingers[finger].value = letter
        # A slider needs min < max; with one PC (or none, FFFFF) it is shown disabled.
        self.gui_pcs.max = max(view.max_pcs, 2)
        self.gui_pcs.value = max(view.pcs, 1)
        self._max_pcs = view.max_pcs
        self.pending.refresh(view)
        self.phase.refresh(view)
        self.auto.refresh(view)

    def refresh_live(self) -> None:
        # At 5 Hz (every other panel tick): the posterior plot while it is shown, the
        # seconds a deferred change still waits.
        self._ticks += 1
        if self._ticks % 2:
            return
        core = self.session.core
        if core.auto_mode is not None:
            self.auto.draw()
            set_content(self.gui_status, f"**{core.synergy_view().status}**")
        if core.pending:
            self.pending.refresh(core.synergy_view())

    def set_enabled(self, enabled: bool) -> None:
        self.gui_synergy.disabled = not enabled
        for handle in self.gui_fingers.values():
            handle.disabled = not enabled
        # One PC only (or none, FFFFF): nothing to choose.
        self.gui_pcs.disabled = not enabled or self._max_pcs <= 1
        self.gui_pcs.hint = (
            VIEW_ONLY
            if not enabled
            else "this synergy has one PC: nothing to choose"
            if self._max_pcs <= 1
            else PCS_HINT
        )
        self.gui_synergy.hint = SYNERGY_HINT if enabled else VIEW_ONLY
        self.auto.set_enabled(enabled)
        self.phase.set_enabled(enabled)
        self.pending.set_enabled(enabled)

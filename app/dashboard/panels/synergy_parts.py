"""Parts of the Synergy panel that explain themselves: automatic selection, the task
phase, and the changes deferred to a replay's next start.

Built inside the Synergy folder by ``SynergyPanel``; each part draws from the core's
``SynergyView`` and says why a control does nothing (no stream to observe, a replay
that drives the scene, view only).
"""

from __future__ import annotations

import numpy as np
import viser
import viser.uplot as uplot

from app.dashboard.auto import TOP_UNITS
from app.dashboard.core_views import SynergyView
from app.dashboard.tab import ClientSession, set_content, set_visible

POSTERIOR_COLOURS = ("#2f7ed8", "#e67e22", "#7f8c8d")
VIEW_ONLY = "view only: take control to change it"


def _axes(x: str, y: str) -> tuple[uplot.Axis, uplot.Axis]:
    return (uplot.Axis(label=x), uplot.Axis(label=y))


def stable_slots(shown: tuple[str, ...], leading: tuple[str, ...]) -> tuple[str, ...]:
    """The plot's lines for the ``leading`` units: a unit already shown keeps its line
    (and colour); a newcomer takes the line of one that left."""
    if len(shown) != len(leading):
        return leading
    slots: list[str | None] = []
    for unit in shown:
        slots.append(unit if unit in leading and unit not in slots else None)
    newcomers = iter(unit for unit in leading if unit not in slots)
    return tuple(unit if unit is not None else next(newcomers) for unit in slots)


class AutoPart:
    """Hold unit, the posterior of the three leading units (each line named by its
    unit), and a note when there is no stream for the model to observe."""

    def __init__(self, session: ClientSession) -> None:
        self.session = session
        gui = session.gui
        self._shown = False
        self._version = -1
        self._units: tuple[str, ...] = ()
        self.gui_hold = gui.add_checkbox(
            "Hold unit",
            initial_value=False,
            visible=False,
            hint="Freeze the automatically chosen unit (the posterior keeps following)",
        )
        self.gui_note = gui.add_markdown("", visible=False)
        self.gui_plot = gui.add_uplot(
            data=(np.zeros(2), *(np.zeros(2) for _ in range(TOP_UNITS))),
            series=self._series(("…",) * TOP_UNITS),
            title="Unit posterior",
            scales={"x": uplot.Scale(time=False), "y": uplot.Scale(range=(0.0, 1.05))},
            axes=_axes("seconds before now (s)", "posterior"),
            legend=uplot.Legend(live=False),
            aspect=2.5,
            visible=False,
        )
        self.gui_legend = gui.add_markdown("", visible=False)
        core = session.core

        @self.gui_hold.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                hold = bool(session.sent_value(event))
                session.run_action(lambda: core.set_auto_hold(hold))

    @staticmethod
    def _series(units: tuple[str, ...]) -> tuple[uplot.Series, ...]:
        return (
            uplot.Series(label="t (s)"),
            *(
                uplot.Series(label=unit, stroke=colour, width=1.5)
                for unit, colour in zip(units, POSTERIOR_COLOURS, strict=False)
            ),
        )

    def refresh(self, view: SynergyView) -> None:
        self._shown = view.auto is not None
        streaming = self.session.core.source_spec.is_stream
        set_visible(self.gui_hold, self._shown)
        set_visible(self.gui_note, self._shown and not streaming)
        set_visible(self.gui_plot, self._shown and streaming)
        set_visible(self.gui_legend, self._shown and streaming)
        if view.auto is None:
            return
        self.gui_hold.value = view.auto.hold
        set_content(
            self.gui_note,
            f"Auto (Markov) needs a glove stream: it chooses the unit from the glove's "
            f"motion, and the sliders have none, so the unit stays **{view.unit}**. "
            "Pick a Source (a synthetic glove, a recording or a live glove).",
        )
        self.draw()

    def draw(self) -> None:
        mode = self.session.core.auto_mode
        if not self._shown or mode is None or mode.version == self._version:
            return
        self._version = mode.version
        t, series = mode.leading(TOP_UNITS)
        history = dict(series)
        units = stable_slots(self._units, tuple(history))
        if units != self._units:
            # A relabel rebuilds the plot (the browser mounts a new one): only when
            # another unit enters the top three, not when the three change places.
            self._units = units
            self.gui_plot.series = self._series(units)
        colour = dict(zip(units, POSTERIOR_COLOURS, strict=False))
        legend = " · ".join(  # best now first, each in its line's colour
            f"<span style='color:{colour[unit]}'>■</span> {unit} {p[-1]:.2f}" for unit, p in series
        )
        set_content(self.gui_legend, f"now: {legend}")
        self.gui_plot.data = (t, *(history[unit] for unit in units))

    def set_enabled(self, enabled: bool) -> None:
        self.gui_hold.disabled = not enabled
        self.gui_hold.hint = (
            "Freeze the automatically chosen unit (the posterior keeps following)"
            if enabled
            else VIEW_ONLY
        )


class PendingPart:
    """What waits for the replay's next start, and *Apply now*."""

    def __init__(self, session: ClientSession) -> None:
        self.session = session
        gui = session.gui
        self._pending = False
        self.gui_pending = gui.add_markdown("", visible=False)
        self.gui_apply = gui.add_button(
            "Apply now (restart the replay)",
            icon=viser.Icon.PLAYER_SKIP_BACK,
            visible=False,
            hint="apply the waiting changes and play the replay again from its start, "
            "the scene reset there",
        )

        @self.gui_apply.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                session.run_action(session.core.apply_now)

    def refresh(self, view: SynergyView) -> None:
        self._pending = bool(view.pending)
        text = ""
        if view.pending:
            when = (
                f"in {view.pending_in_s:.1f} s"
                if view.pending_in_s is not None
                else "when it plays again"
            )
            unit = f" → unit {view.pending_unit}" if view.pending_unit else ""
            text = (
                f"⏳ **Waits for the replay's next start** ({when}): {view.pending}{unit}. "
                "Changes during a replay wait, so the object is not knocked over mid-run."
            )
        if view.pending_error:
            text = f"{text}  \nNot applied: {view.pending_error}".strip()
        set_visible(self.gui_pending, bool(text))
        set_content(self.gui_pending, text)
        self.set_enabled(self.session.controlling)

    def set_enabled(self, enabled: bool) -> None:
        set_visible(self.gui_apply, enabled and self._pending)


class PhasePart:
    """The task phase (by task phase), following the demonstration or stepped by hand."""

    def __init__(self, session: ClientSession) -> None:
        self.session = session
        gui = session.gui
        core = session.core
        self._in_plan = False
        self.gui_phase = gui.add_markdown("", visible=False)
        self.gui_follow = gui.add_checkbox(
            "Follow the demonstration",
            initial_value=True,
            visible=False,
            hint="the plan step follows the replayed demonstration's phase; ◀/▶ step by hand",
        )
        self.gui_buttons = gui.add_button_group("Phase", ("◀ Previous", "Next ▶"), visible=False)

        @self.gui_follow.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                follow = bool(session.sent_value(event))
                session.run_action(lambda: core.set_follow_demo(follow))

        @self.gui_buttons.on_click
        def _(event: viser.GuiEvent) -> None:
            step = -1 if session.clicked(event).startswith("◀") else 1
            if session.accepts(event):
                session.run_action(lambda: core.advance_phase(step))

    def refresh(self, view: SynergyView) -> None:
        core = self.session.core
        self._in_plan = view.phase_text is not None
        demo = core.demo_arm.is_demo(core.source)
        set_visible(self.gui_phase, self._in_plan)
        set_content(self.gui_phase, view.phase_text or "")
        set_visible(self.gui_follow, self._in_plan and demo)
        self.gui_follow.value = bool(core.follow_demo)
        self.set_enabled(self.session.controlling)

    def set_enabled(self, enabled: bool) -> None:
        # viser button groups cannot be disabled: a viewer does not get them at all.
        set_visible(self.gui_buttons, enabled and self._in_plan)
        self.gui_follow.disabled = not enabled

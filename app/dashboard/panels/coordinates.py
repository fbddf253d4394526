"""Coordinates panel: one slider per principal component, PC1..PCk, range +-3 sqrt(lambda).

With the ``sliders`` source they drive the hand; with a stream they follow the
stream's live coordinates (and are disabled, since the glove drives). The sliders are
re-ranged (never removed) whenever the synergy or its PC count changes.
"""

from __future__ import annotations

import numpy as np
import viser

from app.dashboard.tab import ClientSession, set_visible
from app.dashboard.viser_sliders import set_slider_range

SLIDER_STEPS = 200  # resolution of a PC slider over its full range


class CoordinatesPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        gui = session.gui
        self.gui_folder = gui.add_folder("Coordinates")
        with self.gui_folder:
            self.gui_hint = gui.add_markdown("")
            self.gui_reset = gui.add_button("Reset", icon=viser.Icon.REFRESH)
        self._pool: list[viser.GuiSliderHandle] = []  # every slider built; none removed
        self.gui_sliders: list[viser.GuiSliderHandle] = []  # the shown ones, PC1..PCk
        self._limits: list[float] = []  # each slider's range, +-limit
        self._structure_version = -1
        self._enabled = False

        @self.gui_reset.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                session.run_action(session.core.reset_coords)

        self.refresh()

    def _rebuild(self) -> None:
        """One slider per PC of the active synergy. A synergy switch (each phase of the
        switch demonstration) re-ranges the sliders built before and hides the spare
        ones; none is ever removed: the browser applies a frame's updates after its
        removals, so updates already sent to a removed slider would land on nothing
        (``viser_sliders``). The pool is bounded by the largest PC count shown."""
        core = self.session.core
        view = core.synergy_view()
        coords = core.slider_coords
        self._limits = []
        with self.gui_folder:
            for i, limit in enumerate(view.coord_ranges):
                limit = float(limit) if limit > 0 else 1e-3
                value = float(np.clip(coords[i], -limit, limit)) if i < len(coords) else 0.0
                marks = ((-limit, f"{-limit:.2f}"), (0.0, "0"), (limit, f"{limit:.2f}"))
                hint = f"coordinate of PC{i + 1} of {view.active}, range ±3√λ"
                step = 2 * limit / SLIDER_STEPS
                if i < len(self._pool):
                    handle = self._pool[i]
                    set_slider_range(handle, -limit, limit, step, marks, value)
                    handle.hint = hint
                    set_visible(handle, True)
                else:
                    handle = self.session.gui.add_slider(
                        f"PC{i + 1}",
                        min=-limit,
                        max=limit,
                        step=step,
                        initial_value=value,
                        marks=marks,
                        hint=hint,
                    )
                    self._bind(i, handle)
                    self._pool.append(handle)
                self._limits.append(limit)
        shown = len(self._limits)
        for handle in self._pool[shown:]:
            set_visible(handle, False)
        self.gui_sliders = self._pool[:shown]
        self._structure_version = core.structure_version

    def _bind(self, index: int, handle: viser.GuiSliderHandle) -> None:
        session = self.session

        @handle.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                value = float(session.sent_value(event))
                session.run_action(lambda: session.core.set_coord(index, value))

    def refresh(self) -> None:
        core = self.session.core
        if core.structure_version != self._structure_version:
            self._rebuild()
        self._mirror()
        streaming = core.source_spec.is_stream
        self.gui_hint.content = (
            f"Following the stream ({core.source_spec}); Source → sliders to drive them."
            if streaming
            else "The sliders drive the hand; each spans ±3√λ of its PC."
        )

    def refresh_live(self) -> None:
        core = self.session.core
        if self.session.controlling and not core.source_spec.is_stream:
            # The controller's own sliders are the truth; echoing a value back while
            # the user drags would make the knob jump to an older position.
            return
        self._mirror()

    def _mirror(self) -> None:
        coords = np.asarray(self.session.core.slider_coords, dtype=float).tolist()
        # Every slider of every tab, ten times a second: plain floats and the limits
        # kept at build, not np.clip on a scalar (~10x slower) and two prop reads.
        for handle, value, limit in zip(self.gui_sliders, coords, self._limits, strict=False):
            handle.value = min(max(value, -limit), limit)

    def set_enabled(self, enabled: bool) -> None:
        self._enabled = enabled
        streaming = self.session.core.source_spec.is_stream
        drive = enabled and not streaming
        why = (
            "view only: take control to drive"
            if not enabled
            else "the stream drives the hand: Source → sliders to use these"
            if streaming
            else "back to the synergy's mean posture"
        )
        for handle in self._pool:  # the hidden ones too: shown again as they are
            handle.disabled = not drive
        self.gui_reset.disabled = not drive
        self.gui_reset.hint = why

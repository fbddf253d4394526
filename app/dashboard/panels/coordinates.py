"""Coordinates panel: one slider per principal component, PC1..PCk, range +-3 sqrt(lambda).

With the ``sliders`` source they drive the hand; with a stream they follow the
stream's live coordinates (and are disabled, since the glove drives). The sliders are
rebuilt whenever the synergy or its PC count changes.
"""

from __future__ import annotations

import numpy as np
import viser

from app.dashboard.tab import ClientSession

SLIDER_STEPS = 200  # resolution of a PC slider over its full range


class CoordinatesPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        gui = session.gui
        self.gui_folder = gui.add_folder("Coordinates")
        with self.gui_folder:
            self.gui_hint = gui.add_markdown("")
            self.gui_reset = gui.add_button("Reset", icon=viser.Icon.REFRESH)
        self.gui_sliders: list[viser.GuiSliderHandle] = []
        self._limits: list[float] = []  # each slider's range, +-limit
        self._structure_version = -1
        self._enabled = False

        @self.gui_reset.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                session.run_action(session.core.reset_coords)

        self.refresh()

    def _rebuild(self) -> None:
        core = self.session.core
        for handle in self.gui_sliders:
            handle.remove()
        self.gui_sliders = []
        self._limits = []
        view = core.synergy_view()
        coords = core.slider_coords
        with self.gui_folder:
            for i, limit in enumerate(view.coord_ranges):
                limit = float(limit) if limit > 0 else 1e-3
                handle = self.session.gui.add_slider(
                    f"PC{i + 1}",
                    min=-limit,
                    max=limit,
                    step=2 * limit / SLIDER_STEPS,
                    initial_value=float(np.clip(coords[i], -limit, limit))
                    if i < len(coords)
                    else 0.0,
                    marks=((-limit, f"{-limit:.2f}"), (0.0, "0"), (limit, f"{limit:.2f}")),
                    hint=f"coordinate of PC{i + 1} of {view.active}, range ±3√λ",
                )
                self._bind(i, handle)
                self.gui_sliders.append(handle)
                self._limits.append(limit)
        self._structure_version = core.structure_version

    def _bind(self, index: int, handle: viser.GuiSliderHandle) -> None:
        session = self.session

        @handle.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                session.run_action(lambda: session.core.set_coord(index, float(handle.value)))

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
        for handle in self.gui_sliders:
            handle.disabled = not drive
        self.gui_reset.disabled = not drive
        self.gui_reset.hint = why

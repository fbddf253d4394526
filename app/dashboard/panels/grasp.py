"""Grasp panel: the held object's grasp quality live (``app.dashboard.grasp``).

A status line (Ferrari–Canny epsilon, force closure, slip margin, contacts, grip
force) and a plot of epsilon and slip margin over the last seconds; the contacts
themselves are drawn as arrows in the 3D view by the monitor. The panel only reads
the monitor's latest copy: nothing is computed in the live loop.
"""

from __future__ import annotations

import numpy as np
import viser.uplot as uplot

from app.dashboard.grasp import GraspView
from app.dashboard.tab import ClientSession, set_content

_EMPTY = (np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))


def status_text(view: GraspView) -> str:
    sample = view.latest
    if sample is None:
        return "Grasp: waiting for the first analysis…"
    closure = "force closure ✓" if sample.force_closure else "**no force closure**"
    return (
        f"ε **{sample.epsilon:.3f}** · {closure}  \n"
        f"slip margin {sample.slip_margin:.2f} (weighted {sample.slip_margin_weighted:.2f})  \n"
        f"**{sample.contacts}** contacts, {sample.digits} digits · grip "
        f"{sample.grip_force_n:.1f} N · {_carried(sample.weight_share)}"
    )


def _carried(share: float) -> str:
    # The hand's net force against gravity over the weight: below 0 while it grasps an
    # object still on its support, pressing it down onto it.
    if share < 0:
        return f"presses it onto its support with {-100 * share:.0f} % of its weight"
    return f"carries {100 * share:.0f} % of the weight"


def _drawn(view: GraspView) -> tuple[str, tuple[np.ndarray, ...]]:
    """The status line and the plot's data (time as seconds before now)."""
    if len(view.t) < 2:
        return status_text(view), _EMPTY
    t = view.t - view.t[-1]
    return status_text(view), (t, view.epsilon, view.slip_margin, view.slip_margin_weighted)


class GraspPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        self.monitor = session.services.grasp
        self._drawn = -1
        self._ticks = 0
        gui = session.gui
        with gui.add_folder("Grasp"):
            self.gui_status = gui.add_markdown("")
            self.gui_plot = gui.add_uplot(
                data=_EMPTY,
                series=(
                    uplot.Series(label="t (s)"),
                    uplot.Series(label="ε (Ferrari–Canny)", stroke="#2f7ed8", width=1.5),
                    uplot.Series(label="slip margin", stroke="#c0392b", width=1.5),
                    uplot.Series(label="weighted", stroke="#e67e22", dash=(4, 4), width=1),
                ),
                title="Grasp quality",
                scales={"x": uplot.Scale(time=False), "y": uplot.Scale(range=(0.0, 1.0))},
                aspect=2.5,
            )
        self.refresh()

    def refresh(self) -> None:
        if self.monitor is None:
            scene = self.session.services.sim.scene
            set_content(self.gui_status, f"Scene **{scene}**: no held object to analyse.")
            return
        self._draw(self.monitor.view())

    def refresh_live(self) -> None:
        if self.monitor is None:
            return
        view = self.monitor.view()  # read every tick: it keeps the analysis running
        self._ticks += 1
        if self._ticks % 2 == 0:  # the plot at 5 Hz, as the Plots panel's traces
            self._draw(view)

    def _draw(self, view: GraspView) -> None:
        if view.version == self._drawn:
            return
        self._drawn = view.version
        # The same in every tab: made once per analysis for all of them.
        text, data = self.session.services.shared.get("grasp", lambda: _drawn(view), view.version)
        set_content(self.gui_status, text)
        self.gui_plot.data = data

    def set_enabled(self, enabled: bool) -> None:
        pass  # a view: nothing to control

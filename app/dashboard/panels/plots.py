"""Plots panel (viser uPlot): contribution ratios of the active synergy with the 80 % and
90 % lines; live traces of input vs projected joint angles of one finger; the
approximation error (RMS over the ten joints, rad).

uPlot draws lines only (a JS bar renderer cannot be sent from Python), so the
contribution bars are drawn as a filled step outline.
"""

from __future__ import annotations

import numpy as np
import viser
import viser.uplot as uplot

from app.dashboard.panels.synergy import finger_label
from app.dashboard.tab import ClientSession
from app.dashboard.traces import TraceBuffer, rms_error

BAR_HALF_WIDTH = 0.35
_EMPTY = (np.zeros(2), np.zeros(2))
# The legends name the lines only: uPlot's live values ("--" off the plot, raw floats
# such as 38.090259 on it) are formatted in the browser, where we cannot round them.
LEGEND = uplot.Legend(live=False)
PERCENT_TICKS = uplot.Axis(
    label="share of variance",
    splits=(0.0, 0.2, 0.4, 0.6, 0.8, 1.0),
    values=("0%", "20%", "40%", "60%", "80%", "100%"),
)


def contribution_bars(ratios: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x, y of a step outline that looks like one bar per PC (PC i centred at x = i)."""
    xs, ys = [0.5], [0.0]
    for i, ratio in enumerate(np.asarray(ratios, dtype=float), start=1):
        xs += [i - BAR_HALF_WIDTH, i - BAR_HALF_WIDTH, i + BAR_HALF_WIDTH, i + BAR_HALF_WIDTH]
        ys += [0.0, ratio, ratio, 0.0]
    xs.append(len(ratios) + 0.5)
    ys.append(0.0)
    return np.array(xs), np.array(ys)


def contribution_series(ratios: np.ndarray, cumulative: np.ndarray) -> tuple[np.ndarray, ...]:
    """Data arrays for the contribution plot: x, bars, cumulative, 80 %, 90 %."""
    x, bars = contribution_bars(ratios)
    # The cumulative ratio as a step that reaches each PC's value at its bar.
    cum = np.interp(x, np.arange(1, len(cumulative) + 1), cumulative) if len(cumulative) else x * 0
    return x, bars, cum, np.full_like(x, 0.8), np.full_like(x, 0.9)


def contribution_text(cumulative: np.ndarray, pcs: int) -> str:
    """The figures the bars show, rounded: what k PCs explain, and the 80 / 90 % marks."""
    if not len(cumulative):
        return "No PCs: every finger is fixed."
    k = min(max(pcs, 1), len(cumulative))
    marks = []
    for level in (0.8, 0.9):
        reached = np.flatnonzero(np.asarray(cumulative) >= level - 1e-9)
        if len(reached):
            marks.append(f"{level:.0%} at {reached[0] + 1} PCs")
    return f"{k} PCs explain {cumulative[k - 1]:.0%} of the variance; " + ", ".join(marks)


def _history(traces: TraceBuffer) -> tuple[np.ndarray, ...] | None:
    """``(seconds before now, raw, projected, RMS error)`` of the traces; None below two
    samples."""
    t, raw, projected = traces.snapshot()
    if len(t) < 2:
        return None
    return t - t[-1], raw, projected, rms_error(raw, projected)


class PlotsPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        gui = session.gui
        self._drawn_version = -1
        self._structure_version = -1
        self._ticks = 0
        self._hand = hand = session.core.hand
        self._by_label = {finger_label(f): f for f in hand.fingers}
        labels = list(self._by_label)
        with gui.add_folder("Plots"):
            self.gui_contribution = gui.add_uplot(
                data=(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)),
                series=(
                    uplot.Series(label="PC"),
                    uplot.Series(
                        label="ratio", stroke="#2f7ed8", fill="rgba(47,126,216,0.35)", width=1
                    ),
                    uplot.Series(label="cumulative", stroke="#333", width=1.5),
                    uplot.Series(label="80%", stroke="#e67e22", dash=(4, 4), width=1),
                    uplot.Series(label="90%", stroke="#c0392b", dash=(4, 4), width=1),
                ),
                title="Contribution ratio",
                # A little headroom above 100 %: the top tick is not clipped.
                scales={"x": uplot.Scale(time=False), "y": uplot.Scale(range=(0.0, 1.05))},
                axes=(uplot.Axis(label="principal component"), PERCENT_TICKS),
                legend=LEGEND,
                aspect=2.0,
            )
            self.gui_contribution_text = gui.add_markdown("")
            # A view choice: every tab picks its own finger (the gate checks the value).
            self.gui_finger = session.view_control(
                gui.add_dropdown(
                    "Trace finger", labels, initial_value=labels[1 if len(labels) > 1 else 0]
                )
            )
            self.gui_traces = gui.add_uplot(
                data=(np.zeros(2), *(np.zeros(2) for _ in range(4))),
                series=(
                    uplot.Series(label="t (s)"),
                    uplot.Series(label="input 1", stroke="#7f8c8d", width=1.5),
                    uplot.Series(label="projected 1", stroke="#2f7ed8", width=1.5),
                    uplot.Series(label="input 2", stroke="#bdc3c7", width=1.5),
                    uplot.Series(label="projected 2", stroke="#16a085", width=1.5),
                ),
                title="Joint angles (rad)",
                scales={"x": uplot.Scale(time=False)},
                axes=(uplot.Axis(label="seconds before now (s)"), uplot.Axis(label="angle (rad)")),
                legend=LEGEND,
                aspect=2.0,
            )
            self.gui_error = gui.add_uplot(
                data=_EMPTY,
                series=(
                    uplot.Series(label="t (s)"),
                    uplot.Series(label="RMS error (rad)", stroke="#c0392b", width=1.5),
                ),
                title="Approximation error",
                scales={"x": uplot.Scale(time=False)},
                axes=(uplot.Axis(label="seconds before now (s)"), uplot.Axis(label="RMS (rad)")),
                legend=LEGEND,
                aspect=3.0,
            )

        @self.gui_finger.on_update
        def _(event: viser.GuiEvent) -> None:
            # A view choice, not a control: every tab picks its own finger.
            self._drawn_version = -1
            self._relabel()
            self._draw_traces()

        self._relabel()
        self.refresh()

    def _finger(self) -> str:
        return self._by_label[self.gui_finger.value]

    def _joints(self) -> tuple[int, ...]:
        """The traced joints: the finger's last two (its flexion joints; on the paper's
        hand, MCP and PIP)."""
        return self._hand.finger_joint_indices(self._finger())[-2:]

    def _relabel(self) -> None:
        joints = [self._hand.joints[i] for i in self._joints()]
        series = list(self.gui_traces.series)
        for k, joint in enumerate(joints):
            series[1 + 2 * k] = {**series[1 + 2 * k], "label": f"{joint} input"}
            series[2 + 2 * k] = {**series[2 + 2 * k], "label": f"{joint} projected"}
        self.gui_traces.series = tuple(series)

    def refresh(self) -> None:
        core = self.session.core
        if core.structure_version != self._structure_version:
            view = core.synergy_view()
            self.gui_contribution.data = contribution_series(view.contribution, view.cumulative)
            self.gui_contribution_text.content = contribution_text(view.cumulative, view.pcs)
            self._structure_version = core.structure_version
        self._draw_traces()

    def refresh_live(self) -> None:
        # Every other panel tick (5 Hz): each redraw sends 5 x 500 samples per tab.
        self._ticks += 1
        if self._ticks % 2:
            return
        self._draw_traces()

    def _draw_traces(self) -> None:
        traces = self.session.core.traces
        version = traces.version
        if version == self._drawn_version:
            return
        self._drawn_version = version
        # The history is the same for every tab (only the traced finger is each tab's
        # own): copied and reduced once per version for all of them.
        history = self.session.services.shared.get("traces", lambda: _history(traces), version)
        if history is None:
            self.gui_traces.data = (np.zeros(2), *(np.zeros(2) for _ in range(4)))
            self.gui_error.data = _EMPTY
            return
        t, raw, projected, error = history
        series = []
        for j in self._joints():
            series += [raw[:, j], projected[:, j]]
        self.gui_traces.data = (t, *series)
        self.gui_error.data = (t, error)

    def set_enabled(self, enabled: bool) -> None:
        pass  # plots are views; every tab may choose its own finger

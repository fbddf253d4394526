"""Help panel: what the picture shows and which keys do what, in one place instead of
hover-only tooltips."""

from __future__ import annotations

from app.dashboard.tab import ClientSession

HELP = """\
**The 3D view.** The solid hand and arm are the robot as simulated. The
**translucent ghost hand** is the glove's posture before projection (what the hand
would do without the synergy); the gap between the two is the approximation error
(Plots). During a replay the ghost can show the hand as recorded (Replay panel).

**Synergy.** **M** fingers manipulate: they move in the synergy's few coordinates.
**F** fingers are fixed: they hold the posture they had when the unit became active.
Each PC slider spans ±3√λ of its component. *By task phase* switches synergies as the
task's phases change; *Auto (Markov)* chooses the unit from the glove's motion.

**Replays.** A replayed demonstration or session drives the hand (and the arm);
changes made meanwhile wait for its next start, shown as ⏳ in the Synergy panel.
*Reset scene* (Task) always restores the start. Source → `sliders` to drive yourself.

**Colours.** Plots: blue bars = each PC's share of the variance, black = cumulative,
orange / red dashes = 80 % / 90 %; posterior lines are named by their unit.
Source: ● live · ○ waiting · ⏸ paused · ⚠ stream lost · ■ replay ended.

**Keys** (in the 3D view; the command palette lists them): J / L, K / I, U / O jog
the palm 1 cm along x, y, z; H sends the arm home. The mouse orbits (drag), pans
(right drag) and zooms (wheel); W A S D Q E move the camera. View → Camera presets.
"""


class HelpPanel:
    def __init__(self, session: ClientSession) -> None:
        gui = session.gui
        with gui.add_folder("Help", expand_by_default=False):
            gui.add_markdown(HELP)

    def refresh(self) -> None:
        pass

    def refresh_live(self) -> None:
        pass

    def set_enabled(self, enabled: bool) -> None:
        pass

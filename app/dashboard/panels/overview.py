"""The "what you are seeing" line at the top of every tab: what drives the hand (a
replayed demonstration, a recorded session, the sliders, a glove), through which
synergy, and how to take over — so a newcomer does not have to guess from the
picture whether the hand moves by itself."""

from __future__ import annotations

from pathlib import Path

from app.dashboard.auto import AUTO
from app.dashboard.labels import synergy_label
from app.dashboard.scene_control import BY_PHASE
from app.dashboard.tab import ClientSession, set_content


def seeing_text(core: object, scene: str, controlling: bool) -> str:
    source = core.source  # type: ignore[attr-defined]
    spec = core.source_spec  # type: ignore[attr-defined]
    demo_arm = core.demo_arm  # type: ignore[attr-defined]
    # Named unlike the Synergy panel's status line, so the two are never the same text.
    fingers = core.hand.n_fingers  # type: ignore[attr-defined]
    synergy = synergy_label(core.selection, fingers)  # type: ignore[attr-defined]
    if core.selection in (BY_PHASE, AUTO):  # type: ignore[attr-defined]
        synergy += f", now {synergy_label(core.switcher.active.name, fingers)}"  # type: ignore[attr-defined]
    paused = " (paused)" if core.paused else ""  # type: ignore[attr-defined]
    if demo_arm.is_demo(source):
        what = (
            f"the **{scene}** demonstration replays{paused} (`{spec}`, a simulated glove "
            "with its arm path) and drives hand and arm"
        )
    elif demo_arm.drives(source):
        name = Path(str(source.recording.path)).name
        what = f"the session **{name}** replays{paused} and drives hand and arm"
    elif spec.kind == "recording":
        what = f"the session **{Path(spec.target).name}** replays{paused} and drives the hand"
    elif spec.kind == "synthetic":
        what = f"a simulated glove playing `{spec.target}`{paused} drives the hand"
    elif spec.is_stream:
        what = f"your glove `{spec}`{paused} drives the hand"
    else:
        what = f"**you** drive the hand in the {scene} scene with the PC sliders"
    take_over = " To drive it yourself: Source → `sliders`." if spec.is_stream else ""
    view_only = " This tab is view only." if not controlling else ""
    return f"**What you are seeing:** {what}, through **{synergy}**.{take_over}{view_only}"


class OverviewPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        self.gui_line = session.gui.add_markdown("")
        self.refresh()

    def refresh(self) -> None:
        core = self.session.core
        scene = self.session.services.sim.scene
        set_content(self.gui_line, seeing_text(core, scene, self.session.controlling))

    def refresh_live(self) -> None:
        pass

    def set_enabled(self, enabled: bool) -> None:
        self.refresh()

"""Loading a preset from a real tab (a raw websocket client on loopback): a file that
parses but cannot be applied whole is one line and changes nothing — not the synergy,
not the PCs, not the source — and a good one applies (the positive control).

The browser test (tests/test_browser_scenes.py) saves and loads through the page and
loads a file that is not YAML; these are the files that are YAML and still wrong,
where a partial load would be possible: each is checked whole before anything changes.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from dashboard_fixtures import wait_until
from raw_tab import RawTab

from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig

PRESET = "fdms_preset: 1\nsynergy: {synergy}\nunit: {unit}\npcs: {pcs}\nsource: {source}\n"
BAD = {
    # automatic selection with no PC: the synergy would change, then set_pcs fail
    "auto-no-pcs": ("auto", "MMMMM", 0, "sliders", "automatic selection needs pcs"),
    # a recording that is not there: opened after the synergy changed, off the GUI thread
    "missing-recording": (
        "fdms:MMMFF",
        "MMMFF",
        2,
        "recording:{recordings}/gone.mcap",
        "no such file",
    ),
    "unknown-task": ("task:nope", "MMMMM", 2, "sliders", "presets/unknown-task.yaml"),
    "too-many-pcs": ("fdms:MFFFF", "MFFFF", 3, "sliders", "at most 2 PCs"),
}


@pytest.fixture(scope="module")
def dashboard(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Dashboard]:
    base = tmp_path_factory.mktemp("presets")
    recordings, presets = base / "recordings", base / "presets"
    recordings.mkdir()
    presets.mkdir()
    for name, (synergy, unit, pcs, source, _) in BAD.items():
        source = source.format(recordings=recordings)
        text = PRESET.format(synergy=synergy, unit=unit, pcs=pcs, source=source)
        (presets / f"{name}.yaml").write_text(text)
    good = PRESET.format(synergy="fdms:MMMFF", unit="MMMFF", pcs=3, source="sliders")
    (presets / "good.yaml").write_text(good)
    app = Dashboard(
        DashboardConfig(
            port=0,
            scene="bare",
            source="sliders",
            recordings_dir=recordings,
            presets_dir=presets,
        )
    )
    app.start()
    try:
        yield app
    finally:
        app.stop()


def state(app: Dashboard) -> tuple[str, int, str, str]:
    core = app.core
    assert core is not None
    return core.selection, core.switcher.pcs, str(core.source_spec), core.synergy_view().status


def load(tab: RawTab, name: str) -> int:
    start = tab.mark()
    tab.set_value("Presets", name)
    tab.click("Load preset")
    return start


@pytest.fixture(scope="module")
def tab(dashboard: Dashboard) -> Iterator[RawTab]:
    controller = RawTab(f"ws://127.0.0.1:{dashboard.server.get_port()}")  # type: ignore[union-attr]
    wait_until(lambda: len(dashboard.sessions) == 1)  # listed: it controls the hand
    controller.widget("Load preset")
    try:
        yield controller
    finally:
        controller.close()


@pytest.mark.parametrize("name", list(BAD))
def test_a_preset_that_cannot_be_applied_whole_is_one_line_and_changes_nothing(
    dashboard: Dashboard, tab: RawTab, name: str
) -> None:
    before = state(dashboard)
    start = load(tab, name)
    notice = tab.notification(BAD[name][-1], start)
    props = notice.get("props", notice)
    assert "\n" not in str(props.get("body")).strip(), props
    assert state(dashboard) == before
    assert dashboard.opener is None or dashboard.opener.opening is None  # nothing opening


def test_a_good_preset_applies(dashboard: Dashboard, tab: RawTab) -> None:
    assert state(dashboard)[0] != "fdms:MMMFF"
    load(tab, "good")
    wait_until(lambda: state(dashboard)[:2] == ("fdms:MMMFF", 3))
    assert state(dashboard)[3].startswith("FDMS MMMFF · 6 joints · 3 PCs")

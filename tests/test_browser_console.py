"""The default dashboard in a real headless Chromium: its console stays clean while the
switch demonstration plays and its phases switch synergies.

Each switch gives the Coordinates panel another PC set. It used to remove the old PC
sliders and add new ones; the browser's viser client applies the GUI updates of one
drawn frame after that frame's removals, so the 10 Hz slider values already sent to a
removed slider landed on nothing: "Tried to update non-existent component" a dozen
times a second (software WebGL draws a frame every few panel ticks). Two tabs are open,
the controller and a viewer, since every tab has sliders of its own.

Software WebGL is slow here: every step waits on a condition, nothing on a sleep.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

# browser_context: the browser test's Chromium, here on this module's dashboard.
from test_browser_dashboard import GUARD_MS, browser_context  # noqa: F401

from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig

pytestmark = pytest.mark.browser

# The Synergy panel's status line, e.g. "FDMS MMFFF · 4 joints · 2 PCs" (the active
# synergy: it changes with each switch), as this tab's browser draws it now.
_STATUS = r"""() => {
    const line = [...document.querySelectorAll('strong')]
        .find(e => / · \d+ joints · \d+ PCs$/.test(e.textContent));
    return line ? line.textContent : null;
}"""
SWITCHES = 3  # the browser draws this many switches: the second's messages are long applied


@pytest.fixture(scope="module")
def dashboard() -> Iterator[Dashboard]:
    """What a plain ``fdms serve`` starts: the switch scene, its demonstration replayed."""
    app = Dashboard(DashboardConfig(port=0))
    app.start()
    yield app
    app.stop()


def test_console_stays_clean_across_synergy_switches(
    dashboard: Dashboard,
    browser_context: object,  # noqa: F811
) -> None:
    assert dashboard.core is not None and dashboard.server is not None
    url = f"http://127.0.0.1:{dashboard.server.get_port()}"
    errors: list[str] = []  # console errors of both tabs, from their first message
    crashes: list[str] = []  # uncaught exceptions in the pages
    tabs = []
    # One after the other: the first tab to connect takes control.
    for name, line in (("controller", "You control the hand"), ("viewer", "View only: tab")):
        tab = browser_context.new_page()  # type: ignore[attr-defined]
        tab.on(
            "console",
            lambda m, name=name: errors.append(f"{name}: {m.text}") if m.type == "error" else None,
        )
        tab.on("pageerror", lambda err, name=name: crashes.append(f"{name}: {err}"))
        tab.goto(url)
        tab.get_by_text(line).first.wait_for()
        tabs.append(tab)
    controller = tabs[0]

    # Wait until each tab has drawn SWITCHES changes of the active synergy.
    first = dashboard.core.structure_version
    seen: list[list[str]] = [[], []]
    for _ in range(GUARD_MS // 50):
        for tab, statuses in zip(tabs, seen, strict=True):
            status = tab.evaluate(_STATUS)
            if status is not None and (not statuses or statuses[-1] != status):
                statuses.append(status)
        if all(len(statuses) > SWITCHES for statuses in seen):
            break
        controller.wait_for_timeout(50)
    else:
        raise AssertionError(f"the tabs did not draw {SWITCHES} synergy switches: {seen}")
    # The server rebuilt the sliders at least that often (each switch bumps it).
    assert dashboard.core.structure_version - first >= SWITCHES

    stale = [e for e in errors if "non-existent component" in e]
    assert not stale, f"{len(stale)} updates to removed widgets, e.g. {stale[:3]}"
    assert not crashes, crashes
    for tab in tabs:
        tab.close()

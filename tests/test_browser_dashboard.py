"""The dashboard in a real headless Chromium against a real simulation.

Software WebGL draws 5-13 frames/s here and compiles shaders for the first seconds, so
every step waits on a condition (playwright waits, or polling the server's state);
no step relies on a fixed sleep and nothing asserts on speed.
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TypeVar

import numpy as np
import pytest
from core_fixtures import RING_PINKY

from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig
from app.dashboard.headless import chromium_executable, launch_chromium_context
from synergies.errors import FdmsRuntimeError
from synergies.hand import HAND

pytestmark = pytest.mark.browser
T = TypeVar("T")

# Guards against a hung browser only (playwright needs some timeout); not a speed check.
GUARD_MS = 120_000
ARTIFACTS = Path(os.environ.get("FDMS_ARTIFACTS", Path(tempfile.gettempdir()) / "fdms-artifacts"))


MANIPULATED = [i for i in range(HAND.n_joints) if i not in RING_PINKY]


def _chromium() -> str:
    # Never skipped: a dashboard nobody opened in a browser is not tested.
    try:
        return chromium_executable()
    except FdmsRuntimeError as err:
        pytest.fail(f"{err} (the browser test needs it)")


def wait_until(predicate: Callable[[], bool], what: str, page: object) -> None:
    """Poll the server-side ``predicate``, yielding to the browser between polls."""
    for _ in range(GUARD_MS // 50):
        if predicate():
            return
        page.wait_for_timeout(50)  # type: ignore[attr-defined]
    raise AssertionError(f"timed out waiting for: {what}")


def pixel_std(png: bytes) -> float:
    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float)
    return float(image.std())


@pytest.fixture(scope="module")
def dashboard() -> Iterator[Dashboard]:
    # The bare scene: no task object for a finger to rest on, so a fixed finger's
    # simulated angle shows the lock alone.
    app = Dashboard(DashboardConfig(port=0, scene="bare", source="sliders"))
    app.start()
    yield app
    app.stop()


@pytest.fixture(scope="module")
def browser_context(dashboard: Dashboard) -> Iterator[object]:
    from playwright.sync_api import sync_playwright

    executable = _chromium()
    with tempfile.TemporaryDirectory(prefix="fdms-chromium-") as profile, sync_playwright() as pw:
        context = launch_chromium_context(pw, profile, 800, 600, executable=executable)
        context.set_default_timeout(GUARD_MS)
        yield context
        context.close()


def widget(page: object, label: str) -> object:
    """The widget a viser label names (its ``for`` is the widget's DOM id)."""
    label_el = page.locator("label", has_text=label).filter(has_text=label)  # type: ignore[attr-defined]
    for i in range(label_el.count()):
        if label_el.nth(i).inner_text().strip() == label:
            widget_id = label_el.nth(i).get_attribute("for")
            return page.locator(f'[id="{widget_id}"]')  # type: ignore[attr-defined]
    raise AssertionError(f"no widget labelled {label!r}")


def choose(page: object, label: str, option: str) -> None:
    """Pick ``option`` in the viser dropdown labelled ``label``, as a user does."""
    widget(page, label).click()
    page.get_by_role("option", name=option, exact=True).click()  # type: ignore[attr-defined]


# The visible widgets of the shown tab (viser draws only the shown tab's content, next
# to its tab list); true when they are the same elements as at the last poll.
_SETTLED = """() => {
    const shown = [...document.querySelectorAll('[role="tablist"]')].map(l => l.nextElementSibling);
    const now = shown.filter(Boolean).flatMap(c => [...c.querySelectorAll('.uplot, input, button')])
        .filter(e => e.offsetParent !== null);
    const prev = window.__fdmsSeen;
    window.__fdmsSeen = now;
    return prev !== null && prev.length === now.length && prev.every(e => e.isConnected && now.includes(e));
}"""


def expand(page: object, folder: str) -> None:
    """Open a collapsed folder by its title, as a user does."""
    title = page.get_by_text(folder, exact=True).first  # type: ignore[attr-defined]
    title.click()


def open_tab(page: object, name: str) -> None:
    """Show one tab of the panel's tab strip (Synergy, Task, Recording, Source, Help).
    The browser mounts a tab's widgets anew when it is shown: this returns once they
    stand still, so a locator resolved afterwards is not replaced under the action."""
    page.get_by_role("tab", name=name, exact=True).click()  # type: ignore[attr-defined]
    page.evaluate("() => { window.__fdmsSeen = null; }")  # type: ignore[attr-defined]
    for _ in range(GUARD_MS // 250):
        page.wait_for_timeout(250)  # type: ignore[attr-defined]
        if page.evaluate(_SETTLED):  # type: ignore[attr-defined]
            return
    raise AssertionError(f"tab {name} did not settle")


def on_mounted(action: Callable[[], T]) -> T:
    """Run a playwright action on an element the browser may mount anew meanwhile (a
    plot is, when its lines are relabelled or its panel is redrawn): again on the new
    one, never on a detached one."""
    from playwright.sync_api import Error

    for _ in range(GUARD_MS // 1000):
        try:
            return action()
        except Error as err:
            if "not attached to the DOM" not in str(err):
                raise
    raise AssertionError("the element kept being replaced")


def pc_slider_labels(page: object) -> list[str]:
    texts = page.locator("label").all_inner_texts()  # type: ignore[attr-defined]
    return [t.strip() for t in texts if t.strip().startswith("PC") and t.strip()[2:].isdigit()]


def test_dashboard_in_browser(dashboard: Dashboard, browser_context: object) -> None:
    from playwright.sync_api import expect

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page = browser_context.new_page()  # type: ignore[attr-defined]
    page.goto(f"http://127.0.0.1:{dashboard.server.get_port()}")
    page.get_by_text("You control the hand").wait_for()
    # No share button (it would open a public tunnel). viser draws it as a tabler
    # "share" icon beside the "adjustments" one in the panel's title bar.
    page.locator("svg.tabler-icon-adjustments").first.wait_for()
    assert page.locator("svg.tabler-icon-share").count() == 0

    # The 3D canvas is drawn: the largest canvas is not one flat colour.
    canvas = max(
        page.locator("canvas").all(), key=lambda c: (c.bounding_box() or {"width": 0})["width"]
    )
    wait_until(lambda: pixel_std(canvas.screenshot()) > 8.0, "a non-blank 3D canvas", page)

    # Ring and Pinky to F: the FDMS MMMFF is rebuilt, at most 6 PC sliders.
    choose(page, "Ring", "F")
    page.get_by_text("MMMFM · 8 joints").wait_for()
    choose(page, "Pinky", "F")
    page.get_by_text("MMMFF · 6 joints").wait_for()
    page.locator("label", has_text="PC2").first.wait_for()
    labels = pc_slider_labels(page)
    assert 1 <= len(labels) <= 6, labels
    assert dashboard.core is not None and dashboard.sim is not None
    assert dashboard.core.switcher.active.name == "fdms:MMMFF"

    # Let ring and pinky reach their commanded angles, then move PC1 with the mouse.
    target_before = dashboard.core.target.copy()
    wait_until(
        lambda: np.abs(dashboard.sim.snapshot().hand_q - target_before)[RING_PINKY].max() < 1e-3,
        "ring and pinky at their targets",
        page,
    )
    before = dashboard.sim.snapshot().hand_q
    slider = widget(page, "PC1")
    slider.scroll_into_view_if_needed()
    thumb = slider.locator('[role="slider"]')
    box = slider.bounding_box()
    thumb.hover()
    page.mouse.down()
    page.mouse.move(box["x"] + 0.92 * box["width"], box["y"] + box["height"] / 2, steps=8)
    page.mouse.up()
    wait_until(
        lambda: (
            np.abs(dashboard.sim.snapshot().hand_q[MANIPULATED] - before[MANIPULATED]).max() > 0.1
        ),
        "the simulated M-finger joints to move",
        page,
    )
    after = dashboard.sim.snapshot().hand_q
    # The commanded ring and pinky angles are exactly the ones they held...
    np.testing.assert_array_equal(dashboard.core.target[RING_PINKY], target_before[RING_PINKY])
    # ...and the simulated joints stay there, while the M joints moved > 0.1 rad.
    np.testing.assert_allclose(after[RING_PINKY], before[RING_PINKY], atol=3e-3)

    # A second tab is view-only: disabled inputs and a line naming the controller.
    viewer = browser_context.new_page()  # type: ignore[attr-defined]
    viewer.goto(page.url)
    viewer.get_by_text("View only: tab").wait_for()
    # The inputs' disabled state is a later message than the line: wait for it.
    expect(widget(viewer, "Ring")).to_be_disabled(timeout=GUARD_MS)
    slider_thumb = widget(viewer, "PC1").locator('[role="slider"]')
    expect(slider_thumb).to_have_attribute("aria-disabled", "true", timeout=GUARD_MS)
    viewer.get_by_text("MMMFF · 6 joints").wait_for()  # it mirrors the shared state
    # Control changes hands only when released (or on disconnect), then by "Take control".
    page.get_by_role("button", name="Release control").click()
    viewer.get_by_role("button", name="Take control").click()
    viewer.get_by_text("You control the hand").wait_for()
    page.get_by_text("View only: tab").wait_for()
    expect(widget(viewer, "Ring")).to_be_enabled(timeout=GUARD_MS)
    expect(widget(page, "Ring")).to_be_disabled(timeout=GUARD_MS)
    viewer.close()  # disconnecting frees control; the first tab takes it back
    page.get_by_text("No one controls the hand").wait_for()
    page.get_by_role("button", name="Take control").click()
    page.get_by_text("You control the hand").wait_for()

    # The arm: hotkey L jogs the palm 1 cm along +x, solved by the IK worker. Its hotkeys
    # come alive with control, in a message after the line above, and a key pressed
    # before the tab has applied it is dropped by the tab itself (never sent). The arm
    # panel enables its hotkeys before its Home button, so the tab showing Home enabled
    # has them registered: press L then (the server saying so is not enough: its
    # message may still be on the way, as a slow host showed).
    open_tab(page, "Task")
    expand(page, "Arm")  # (a tab shows a folder's widgets only while it is open)
    expect(page.get_by_role("button", name="Home", exact=True)).to_be_enabled(timeout=GUARD_MS)
    palm = dashboard.arm.ee_pose().position
    page.mouse.click(60, 540)  # focus the 3D view, away from the panel
    page.keyboard.press("l")
    wait_until(lambda: dashboard.arm.solves >= 1, "an IK solve for the jog", page)
    assert dashboard.arm.last_target is not None
    np.testing.assert_allclose(dashboard.arm.last_target.position, palm + [0.01, 0, 0], atol=1e-6)

    # The synthetic glove: the projected traces update, in the server and in the plot.
    open_tab(page, "Source")
    choose(page, "Source", "synthetic:grasps")
    wait_until(lambda: len(dashboard.core.traces) > 50, "projected samples in the traces", page)
    open_tab(page, "Synergy")
    plot = page.locator(".uplot", has_text="Joint angles").first
    on_mounted(plot.scroll_into_view_if_needed)
    first = on_mounted(plot.screenshot)
    version = dashboard.core.traces.version
    wait_until(lambda: dashboard.core.traces.version > version + 20, "new samples", page)
    wait_until(lambda: on_mounted(plot.screenshot) != first, "the traces plot to redraw", page)
    t, raw, projected = dashboard.core.traces.snapshot()
    np.testing.assert_array_equal(
        projected[:, RING_PINKY], projected[-1:, RING_PINKY].repeat(len(t), 0)
    )

    on_mounted(page.get_by_text("Synergy", exact=True).first.scroll_into_view_if_needed)
    warning = page.locator(".mantine-Notification-root", has_text="Software WebGL")
    if warning.count():  # this machine's software renderer notice, not our UI
        warning.locator("button").first.click()
        warning.wait_for(state="detached")
    shot = page.screenshot()
    # For a person to look at; the README's images are scripts/screenshot.py's alone.
    (ARTIFACTS / "dashboard.png").write_bytes(shot)

    # Automatic selection: on the switch demo the Markov model picks MFFFF when the
    # thumb presses; the status line names the unit, the posterior plot draws, and
    # "Hold unit" freezes the choice.
    open_tab(page, "Source")
    choose(page, "Source", "synthetic:switch")
    open_tab(page, "Synergy")
    choose(page, "Synergy", "Auto (Markov)")
    page.get_by_text("Auto (Markov): Grasp synergy MMMMM").first.wait_for()
    wait_until(lambda: dashboard.core.switcher.unit.code == "MFFFF", "an automatic MFFFF", page)
    page.get_by_text("Auto (Markov): FDMS MFFFF").first.wait_for()
    posterior = page.locator(".uplot", has_text="Unit posterior").first
    on_mounted(posterior.scroll_into_view_if_needed)  # rebuilt when a unit enters the top 3
    page.get_by_text("MFFFF 0.").first.wait_for()  # the legend names the leading unit
    drawn = on_mounted(posterior.screenshot)
    wait_until(
        lambda: on_mounted(posterior.screenshot) != drawn, "the posterior plot to redraw", page
    )
    widget(page, "Hold unit").click()
    wait_until(lambda: dashboard.core.auto_mode.hold, "the unit held", page)
    page.get_by_text("unit held").first.wait_for()
    held = dashboard.core.switcher.unit.code
    wait_until(
        lambda: dashboard.core.auto_mode.auto.selector.top(1)[0][0] != held,
        "the posterior to move on while held",
        page,
    )
    assert dashboard.core.switcher.unit.code == held
    (ARTIFACTS / "dashboard-auto.png").write_bytes(page.screenshot())
    page.close()

"""``fdms serve --hand`` for each built-in hand, in a real headless Chromium.

The hand is drawn, there is one M/F control per finger it has (no Pinky on the
four-fingered hand), toggling a finger to F rebuilds the FDMS over the other fingers
(the PC count drops to theirs), and the synthetic glove drives the hand while the F
finger holds. The recipe is tests/test_browser_dashboard.py's.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from test_browser_dashboard import (
    GUARD_MS,
    _chromium,
    choose,
    open_tab,
    pixel_std,
    wait_until,
    widget,
)

from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig
from app.dashboard.headless import launch_chromium
from hand_assets.handfile import builtin_hand_path

pytestmark = pytest.mark.browser

# hand -> (finger labels, finger to hold, status before -> after, max PCs before -> after)
CASES = {
    "four_finger": (
        ["Thumb", "Index", "Middle", "Ring"],
        "Ring",
        ("MMMM · 16 joints", "MMMF · 12 joints"),
        (16, 12),
    ),
    "five_finger": (
        ["Thumb", "Index", "Middle", "Ring", "Pinky"],
        "Ring",
        ("MMMMM · 18 joints", "MMMFM · 15 joints"),
        (18, 15),
    ),
}


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    from playwright.sync_api import sync_playwright

    executable = _chromium()
    with sync_playwright() as pw:
        instance = launch_chromium(pw, executable=executable)
        yield instance
        instance.close()


@pytest.fixture(params=list(CASES))
def served(request: pytest.FixtureRequest) -> Iterator[tuple[str, Dashboard]]:
    # As `fdms serve --hand NAME` does: the hand's bare scene, the sliders first.
    config = DashboardConfig(
        port=0, scene="bare", source="sliders", hand=builtin_hand_path(request.param)
    )
    app = Dashboard(config)
    app.start()
    try:
        yield request.param, app
    finally:
        app.stop()


def pcs_max(page: object) -> int:
    slider = widget(page, "PCs").locator('[role="slider"]')
    return int(float(slider.get_attribute("aria-valuemax")))


def test_serve_a_built_in_hand(browser: object, served: tuple[str, Dashboard]) -> None:
    name, dashboard = served
    labels, held, (status_before, status_after), (max_before, max_after) = CASES[name]
    assert dashboard.core is not None and dashboard.sim is not None
    hand = dashboard.core.hand
    context = browser.new_context(viewport={"width": 800, "height": 600})  # type: ignore[attr-defined]
    context.set_default_timeout(GUARD_MS)
    page = context.new_page()
    page.goto(f"http://127.0.0.1:{dashboard.server.get_port()}")  # type: ignore[union-attr]
    page.get_by_text("You control the hand").wait_for()
    canvas = max(
        page.locator("canvas").all(), key=lambda c: (c.bounding_box() or {"width": 0})["width"]
    )
    wait_until(lambda: pixel_std(canvas.screenshot()) > 8.0, "a non-blank 3D canvas", page)

    # One M/F control per finger of the hand, and no other.
    for label in labels:
        assert widget(page, label).is_visible()
    if "Pinky" not in labels:
        assert page.locator("label", has_text="Pinky").count() == 0
    # A fixed mount: no arm, no Arm panel (its Home button).
    assert not dashboard.sim.has_arm and dashboard.arm is None
    assert page.get_by_role("button", name="Home").count() == 0
    page.get_by_text(status_before).first.wait_for()
    assert pcs_max(page) == max_before

    # A finger to F: the FDMS over the other fingers, with their number of PCs.
    choose(page, held, "F")
    page.get_by_text(status_after).first.wait_for()
    wait_until(lambda: pcs_max(page) == max_after, f"{max_after} PCs on the slider", page)
    assert dashboard.core.switcher.active.max_pcs == max_after

    # The synthetic glove drives the hand; the F finger holds its lock.
    fixed = list(hand.finger_joint_indices(held.lower()))
    lock = dashboard.core.switcher.lock_values[fixed]
    before = dashboard.sim.snapshot().hand_q
    open_tab(page, "Source")  # the Source panel is in its tab
    choose(page, "Source", "synthetic:grasps")
    wait_until(lambda: len(dashboard.core.traces) > 50, "projected samples", page)
    wait_until(
        lambda: np.abs(dashboard.sim.snapshot().hand_q - before).max() > 0.1,
        "the simulated hand to move",
        page,
    )
    t, raw, projected = dashboard.core.traces.snapshot()
    assert raw.shape[1] == projected.shape[1] == hand.n_joints
    np.testing.assert_array_equal(projected[:, fixed], np.tile(lock, (len(t), 1)))
    assert dashboard.sim.warnings() == {} and dashboard.loop_errors == 0
    context.close()

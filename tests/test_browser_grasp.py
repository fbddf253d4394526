"""The Grasp panel and the contact arrows in a real headless Chromium (issue 18).

The switch demonstration plays in its scene (``synthetic:switch``: the arm follows the
demonstration, the hand grasps and lifts the switch). The page, on its Task tab, must
show the Grasp panel with its status line and plot, the plot must redraw, and the
arrows must be in the 3D view: the server's arrows node carries one arrow per contact,
heads on the contact points; and drawn large in pure green (the colour nothing else in
the scene has) they appear in the canvas, and disappear with the node hidden.

Software WebGL is slow here: every step waits on a condition, nothing on a sleep.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Iterator

import numpy as np
import pytest

# browser_context: the browser test's Chromium, here on this module's dashboard.
from test_browser_dashboard import GUARD_MS, browser_context, open_tab, wait_until  # noqa: F401

from app.dashboard.app import Dashboard

pytestmark = pytest.mark.browser
# From grasp_fixtures (a plugin of the whole suite, tests/conftest.py): switch_playing: the switch demonstration playing


@pytest.fixture(scope="module")
def dashboard(switch_playing: Dashboard) -> Dashboard:
    """The browser context's dashboard: this module's (a module fixture wins over the
    ``dashboard`` of ``dashboard_fixtures``, a global plugin)."""
    return switch_playing


@pytest.fixture(scope="module")
def page(switch_playing: Dashboard, browser_context: object) -> Iterator[object]:  # noqa: F811
    tab = browser_context.new_page()  # type: ignore[attr-defined]
    tab.goto(f"http://127.0.0.1:{switch_playing.server.get_port()}")  # type: ignore[union-attr]
    tab.get_by_text("You control the hand").wait_for()
    open_tab(tab, "Task")  # the Grasp panel is one of the Task tab's
    yield tab
    tab.close()


def green_pixels(page: object) -> int:
    """Pixels of the 3D canvas that are clearly green (an arrow drawn (0, 255, 0))."""
    from PIL import Image

    canvas = max(
        page.locator("canvas").all(),  # type: ignore[attr-defined]
        key=lambda c: (c.bounding_box() or {"width": 0})["width"],
    )
    png = page.screenshot(clip=canvas.bounding_box())  # type: ignore[attr-defined]
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return int(((g > 120) & (g > r + 70) & (g > b + 70)).sum())


def settled(measure: Callable[[], int], page: object) -> int:
    """The measure once two readings in a row agree (the browser drew what it was sent)."""
    last = measure()
    for _ in range(GUARD_MS // 500):
        page.wait_for_timeout(500)  # type: ignore[attr-defined]
        now = measure()
        if now == last:
            return now
        last = now
    raise AssertionError("the canvas did not settle")


def test_grasp_panel_and_contact_arrows(switch_playing: Dashboard, page: object) -> None:
    monitor = switch_playing.grasp
    assert monitor is not None
    page.get_by_text("Grasp quality").first.wait_for()  # type: ignore[attr-defined]

    def grasping() -> bool:
        latest = monitor.view().latest
        return latest is not None and latest.contacts >= 3 and latest.force_closure

    wait_until(grasping, "the hand to grasp the switch (3+ contacts, force closure)", page)
    status = page.get_by_text("force closure ✓").first  # type: ignore[attr-defined]
    status.wait_for()
    assert "contacts" in status.inner_text()
    plot = page.locator(".uplot", has_text="Grasp quality").first  # type: ignore[attr-defined]

    def plot_pixels() -> str:  # the plot's own canvas, without a (slow) screenshot
        return str(plot.evaluate("e => e.querySelector('canvas').toDataURL()"))

    drawn = plot_pixels()
    wait_until(lambda: plot_pixels() != drawn, "the grasp plot to redraw", page)

    # The arrows node: one arrow per contact of the latest analysis, heads on them.
    wait_until(lambda: monitor.arrow_count >= 3, "contact arrows", page)
    monitor.stop()  # freeze the analysis: from here the test sets the arrows itself
    arrows = monitor.arrows
    assert arrows is not None and arrows.visible
    points = np.asarray(arrows.points)
    assert points.shape == (monitor.arrow_count, 2, 3)
    lengths = np.linalg.norm(points[:, 1] - points[:, 0], axis=1)
    assert np.all(lengths >= 0.01) and np.all(lengths <= 0.04)

    # In the canvas: large and pure green they show, hidden they go. (The transform
    # gizmo and the axes have some green too: that is the baseline.)
    arrows.visible = False
    baseline = settled(lambda: green_pixels(page), page)
    head = points[:, 1]
    arrows.points = np.stack([head - 8 * (points[:, 1] - points[:, 0]), head], 1)
    arrows.colors = np.tile(np.array([0, 255, 0], dtype=np.uint8), (len(points), 1))
    arrows.shaft_radius, arrows.head_radius = 0.006, 0.012
    arrows.visible = True
    wait_until(lambda: green_pixels(page) > baseline + 500, "green arrows in the 3D view", page)
    arrows.visible = False
    wait_until(lambda: green_pixels(page) < baseline + 100, "the arrows hidden again", page)

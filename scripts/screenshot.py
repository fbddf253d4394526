"""Take the README's screenshots: the default dashboard — switch scene, the synthetic
glove replaying the switch demonstration, *by task phase* following it — at the moment
the held handle's button is pressed, at 1280x720 (docs/dashboard.png) and 900x600
(docs/dashboard-900x600.png): the top line, the Synergy panel and the tab strip with
Task and Recording in reach.

    PYTHONPATH=. python scripts/screenshot.py [-o docs]

Needs chromium on PATH and playwright (the test extra).
"""

from __future__ import annotations

import argparse
import threading
from pathlib import Path

from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig
from app.dashboard.headless import launch_chromium

GUARD_MS = 300_000  # a hung browser only; software WebGL is slow
SIZES = {(1280, 720): "dashboard.png", (900, 600): "dashboard-900x600.png"}


def wait_for(condition: object, what: str) -> None:
    pause = threading.Event()
    for _ in range(GUARD_MS // 20):
        if condition():  # type: ignore[operator]
            return
        pause.wait(0.02)
    raise SystemExit(f"timed out waiting for {what}")


def dismiss_webgl_notice(page: object) -> None:
    """This machine's software renderer notice, not our UI."""
    notice = page.locator(".mantine-Notification-root", has_text="Software WebGL")  # type: ignore[attr-defined]
    if notice.count():
        notice.locator("button").first.click()
        notice.wait_for(state="detached")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=Path("docs"), help="folder")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    dashboard = Dashboard(DashboardConfig(port=0))  # the defaults of `fdms serve`
    dashboard.start()
    try:
        core, sim = dashboard.core, dashboard.sim
        assert core is not None and sim is not None
        with sync_playwright() as pw:
            browser = launch_chromium(pw)
            # One page, resized between the shots: a second page in the same headless
            # browser is not drawn while the first one is (and software WebGL is slow).
            width, height = next(iter(SIZES))
            page = browser.new_page(viewport={"width": width, "height": height})
            page.set_default_timeout(GUARD_MS)
            page.goto(dashboard.url)
            page.get_by_text("What you are seeing").wait_for()
            # The next loop of the replay from its start, then the press with the handle
            # held; then the physics and the glove pause there (the browser draws more
            # slowly than the replay runs).
            wait_for(lambda: core.demo_arm.phase == "reach", "the replay's start")
            wait_for(lambda: sim.task.success, "the switch pressed with the handle held")
            core.set_sim_paused(True)
            page.get_by_text("replays (paused)").first.wait_for()  # the top line
            dismiss_webgl_notice(page)
            for (width, height), name in SIZES.items():
                page.set_viewport_size({"width": width, "height": height})
                page.wait_for_timeout(2000)  # let the 3D view draw the pressed pose
                page.screenshot(path=str(args.output / name))
                print(f"wrote {args.output / name}")
            browser.close()
    finally:
        dashboard.stop()


if __name__ == "__main__":
    main()

"""Take the README's screenshot (docs/dashboard.png): the default dashboard — switch
scene, the synthetic glove replaying the switch demonstration — under automatic FDMS
selection, at the moment the held handle's button is pressed, with the Task panel.

    PYTHONPATH=. python scripts/screenshot.py [-o docs/dashboard.png]

Needs chromium on PATH and playwright (the test extra).
"""

from __future__ import annotations

import argparse
import threading
from pathlib import Path

from app.dashboard.app import Dashboard
from app.dashboard.auto import AUTO
from app.dashboard.config import DashboardConfig
from app.dashboard.headless import CHROMIUM_ARGS, chromium_executable

GUARD_MS = 180_000  # a hung browser only; software WebGL is slow


def wait_for(condition: object, what: str) -> None:
    pause = threading.Event()
    for _ in range(GUARD_MS // 20):
        if condition():  # type: ignore[operator]
            return
        pause.wait(0.02)
    raise SystemExit(f"timed out waiting for {what}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=Path("docs/dashboard.png"))
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    dashboard = Dashboard(DashboardConfig(port=0))  # the defaults of `fdms serve`
    dashboard.start()
    try:
        core, sim = dashboard.core, dashboard.sim
        assert core is not None and sim is not None
        with sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=chromium_executable(), headless=True, args=list(CHROMIUM_ARGS)
            )
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.set_default_timeout(GUARD_MS)
            page.goto(dashboard.url)
            page.get_by_text("You control the hand").wait_for()
            core.select_synergy(AUTO)
            # The next loop of the replay from its start, then the press.
            wait_for(lambda: core.demo_arm.phase == "reach", "the replay's start")
            wait_for(lambda: sim.task.success, "the switch pressed with the handle held")
            # Freeze the glove there (the physics goes on holding that posture): the
            # browser draws more slowly than the replay runs.
            core.set_paused(True)
            task = page.get_by_text("switch pressed ✓").first
            task.wait_for()
            task.scroll_into_view_if_needed()
            notice = page.locator(".mantine-Notification-root", has_text="Software WebGL")
            if notice.count():  # this machine's software renderer notice, not our UI
                notice.locator("button").first.click()
                notice.wait_for(state="detached")
            page.wait_for_timeout(1000)  # let the 3D view draw the pressed pose
            args.output.write_bytes(page.screenshot())
            browser.close()
    finally:
        dashboard.stop()
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()

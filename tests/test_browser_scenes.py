"""What a newcomer sees, in a real headless Chromium (issue 23).

- ``fdms serve --scene S`` (a real process per scene, one browser for all): the scene's
  own demonstration plays — the Arm panel's palm position moves and each run ends ``ok``
  in the Task panel (the task done, the object held through it).
- On the default dashboard (in this process, so the test can look at the simulation):
  Ring and Pinky set to F during the reach wait for the replay's next start, visibly,
  and the run in progress still holds the object; Reset scene restores the start in
  every mode; a replayed session starts where its recording began; a preset saved and
  loaded restores the status line, a malformed one is one line and changes nothing.

Software WebGL draws a few frames a second here: every step waits on a condition, and
nothing asserts on speed.
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from fdms_cli import fdms_serve
from test_browser_dashboard import GUARD_MS, _chromium, choose, expand, open_tab, wait_until

from app.dashboard.auto import AUTO
from app.dashboard.core import BY_PHASE
from app.dashboard.headless import launch_chromium
from app.dashboard.panels.presets import PresetsPanel
from app.dashboard.recorded_scene import recorded_scene
from app.mcapfile.reader import load_recording

pytestmark = pytest.mark.browser
MANIPULATION = {"switch": "press", "scissors": "cycle", "spray": "pull", "pen": "click"}
PALM = re.compile(r"Palm at x (-?[\d.]+) · y (-?[\d.]+) · z (-?[\d.]+) m")


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        launched = launch_chromium(pw, executable=_chromium())
        yield launched
        launched.close()


def new_page(browser: object, width: int = 1280, height: int = 720) -> object:
    page = browser.new_page(viewport={"width": width, "height": height})  # type: ignore[attr-defined]
    page.set_default_timeout(GUARD_MS)
    return page


def text_input(page: object, label: str) -> object:
    """A viser text field by its label (its label's ``for`` names no element: the
    field sits in the label's row)."""
    row = page.locator(
        ".mantine-Flex-root", has=page.locator("label", has_text=re.compile(f"^{label}$"))
    )  # type: ignore[attr-defined]
    return row.locator("input").first


def palm(page: object) -> np.ndarray:
    text = page.get_by_text("Palm at x").first.inner_text()  # type: ignore[attr-defined]
    found = PALM.search(text)
    assert found, text
    return np.array([float(v) for v in found.groups()])


@pytest.mark.parametrize("scene", list(MANIPULATION))
def test_each_scene_plays_its_own_demonstration(browser: object, scene: str, tmp_path) -> None:
    serve = fdms_serve("--scene", scene, "--port", "0", cwd=tmp_path, log=tmp_path / "err.txt")
    with serve as line:
        assert f"source synthetic:{scene}" in line  # the scene's own demonstration
        url = line.split()[2]
        page = new_page(browser)
        page.goto(url)
        page.get_by_text(f"the {scene} demonstration replays").wait_for()
        open_tab(page, "Task")
        page.get_by_text(f"Replaying the {scene} demonstration").wait_for()
        expand(page, "Arm")
        start = palm(page)
        for _ in range(GUARD_MS // 100):  # the arm moves along the demonstration's path
            if np.linalg.norm(palm(page) - start) > 0.03:
                break
            page.wait_for_timeout(100)
        else:
            raise AssertionError("the palm did not move")
        # The run succeeds (the task's signal, pressed, cut or clicked in its manipulation
        # phase, with the object held through the hold after it): the outcome the Task
        # panel keeps once the demonstration loops. (Waiting for the manipulation phase
        # itself raced: it lasts a fraction of a second a loop for some tasks.)
        page.get_by_text(re.compile(r"Last run: ok · \d+ of \d+ runs ok")).wait_for()
        page.close()


@pytest.fixture(scope="module")
def dashboard() -> Iterator[object]:
    from app.dashboard.app import Dashboard
    from app.dashboard.config import DashboardConfig

    with tempfile.TemporaryDirectory(prefix="fdms-newcomer-") as folder:
        app = Dashboard(
            DashboardConfig(
                port=0,
                recordings_dir=Path(folder) / "recordings",
                presets_dir=Path(folder) / "presets",
            )
        )
        app.start()
        yield app
        app.stop()


def object_position(sim: object) -> np.ndarray:
    adr = sim.model.joint("switch_free").qposadr[0]  # type: ignore[attr-defined]
    with sim._lock:  # type: ignore[attr-defined]
        return sim.data.qpos[adr : adr + 3].copy()  # type: ignore[attr-defined]


def knock_object(sim: object) -> None:
    """What a bad grasp does: the handle off its pedestal, lying on the table."""
    adr = sim.model.joint("switch_free").qposadr[0]  # type: ignore[attr-defined]
    with sim._lock:  # type: ignore[attr-defined]
        sim.data.qpos[adr : adr + 2] += (0.15, 0.1)  # type: ignore[attr-defined]


def at_start(sim: object) -> bool:
    adr = sim.model.joint("switch_free").qposadr[0]  # type: ignore[attr-defined]
    key = sim.model.key_qpos[0][adr : adr + 3]  # type: ignore[attr-defined]
    return bool(np.linalg.norm(object_position(sim) - key) < 0.01)


def test_a_newcomer_session(dashboard: object, browser: object) -> None:
    core, sim = dashboard.core, dashboard.sim  # type: ignore[attr-defined]
    page = new_page(browser)
    page.goto(dashboard.url)  # type: ignore[attr-defined]
    page.get_by_text("You control the hand").wait_for()
    page.get_by_text("the switch demonstration replays").wait_for()
    assert core.selection == BY_PHASE  # the paper's switching framework follows the demo
    page.get_by_text("Following the demonstration").first.wait_for()

    # Ring and Pinky to F during the reach: deferred to the replay's next start, visibly.
    # The physics (and the replay with it) is paused in the reach while this slow
    # browser makes the two choices, as View → Pause does.
    wait_until(lambda: core.demo_arm.phase == "reach", "the replay's reach", page)
    core.set_sim_paused(True)
    starts = core.demo_arm.starts
    choose(page, "Ring", "F")
    page.get_by_text("Waits for the replay's next start").wait_for()
    page.get_by_text("Ring → F → unit MMMFM").wait_for()
    choose(page, "Pinky", "F")
    page.get_by_text("Ring → F, Pinky → F → unit MMMFF").wait_for()
    assert core.switcher.unit.code == "MMMMM" and core.demo_arm.phase == "reach"
    core.set_sim_paused(False)
    # The run in progress is not wrecked: the handle is carried through the press.
    wait_until(
        lambda: core.demo_arm.phase == "press" and sim.task.detail.get("hold") == "held",
        "the handle held during the press",
        page,
    )
    assert core.demo_arm.starts == starts
    page.get_by_text("FDMS MMMFF · 6 joints").first.wait_for()  # at the next start
    assert core.demo_arm.starts > starts and not core.pending

    # Reset scene, whatever the mode: the replay from its start, the handle on its pedestal.
    open_tab(page, "Task")
    for mode in ("fdms:MMMFF", BY_PHASE, AUTO):
        if core.selection != mode:
            core.select_synergy(mode)
            core.apply_now()
        wait_until(lambda: core.demo_arm.phase == "lift", "the lift", page)
        core.set_sim_paused(True)  # the replay cannot loop back to its start by itself
        knock_object(sim)
        assert not at_start(sim)
        page.get_by_role("button", name="Reset scene").click()
        wait_until(lambda: at_start(sim), "the handle back on its pedestal", page)
        core.set_sim_paused(False)
        wait_until(lambda: core.demo_arm.phase == "reach", "the replay from its start", page)
        assert core.selection == mode
    # The camera presets move this tab's own camera: Top looks down on the hand.
    expand(page, "View")
    page.get_by_role("button", name="Top", exact=True).click()
    session = dashboard.sessions.all()[0]
    wait_until(
        lambda: session.client.camera.position[2] - session.client.camera.look_at[2] > 0.5,
        "the camera above the hand",
        page,
    )
    # ... and with the sliders.
    open_tab(page, "Source")
    choose(page, "Source", "sliders")
    wait_until(lambda: not core.source_spec.is_stream, "the sliders", page)
    knock_object(sim)
    open_tab(page, "Task")
    page.get_by_role("button", name="Reset scene").click()
    wait_until(lambda: at_start(sim), "the handle back on its pedestal", page)

    # A replay starts where its recording began.
    open_tab(page, "Source")
    choose(page, "Source", "synthetic:switch")
    open_tab(page, "Recording")
    wait_until(
        lambda: core.demo_arm.phase == "lift" and sim.task.detail.get("lifted"),
        "the handle lifted",
        page,
    )
    # Paused there while this slow browser presses Record (the demonstration loops in
    # 6.7 s): the recording begins in the lift, with the handle up in the hand.
    core.set_sim_paused(True)
    page.get_by_role("button", name="Record").click()
    wait_until(lambda: dashboard.recorder.recording, "the recording", page)  # type: ignore[attr-defined]
    core.set_sim_paused(False)
    wait_until(lambda: core.demo_arm.phase == "press", "the press", page)
    page.get_by_role("button", name="Stop recording").click()
    page.get_by_text("Recording saved").first.wait_for()
    session = next(iter(sorted(dashboard.config.recordings_dir.glob("*.mcap"))))  # type: ignore[attr-defined]
    recorded = recorded_scene(load_recording(session), "switch", sim.free_bodies)
    assert recorded is not None
    recorded_from = recorded.start_at(0).bodies["switch"][0]  # in the lift, in the hand
    wait_until(lambda: core.demo_arm.phase == "reach", "the next run", page)  # the handle moved
    assert np.linalg.norm(object_position(sim) - recorded_from) > 0.03
    choose(page, "Sessions", session.name)
    # The physics paused (View → Pause), so the restored start stands still to be seen.
    core.set_sim_paused(True)
    page.get_by_role("button", name="Replay session").click()

    def replay_installed() -> bool:
        with core.lock:  # the source and the scene's start are installed together
            return core.replay is not None

    wait_until(replay_installed, "the replay", page)
    # The handle where it was when Record was pressed, not where the demo had put it.
    assert np.linalg.norm(object_position(sim) - recorded_from) < 0.02
    core.set_sim_paused(False)
    open_tab(page, "Task")
    page.get_by_text(f"Replaying the session {session.name}").wait_for()

    # Presets: saved and loaded restores the status line; a malformed one changes nothing.
    open_tab(page, "Source")
    choose(page, "Source", "sliders")
    wait_until(lambda: not core.source_spec.is_stream, "the sliders", page)
    open_tab(page, "Synergy")
    choose(page, "Synergy", "FDMS MMMFF")
    wait_until(lambda: core.selection == "fdms:MMMFF", "FDMS MMMFF", page)
    saved = core.synergy_view().status
    status = page.get_by_text(saved, exact=True).first
    status.wait_for()
    open_tab(page, "Recording")
    name = text_input(page, "Name")
    name.fill("ring-pinky")
    name.press("Enter")
    page.get_by_role("button", name="Save preset").click()
    page.get_by_text("Saved ring-pinky.yaml").wait_for()
    open_tab(page, "Synergy")
    choose(page, "Synergy", "Grasp synergy (MMMMM)")
    page.get_by_text("Grasp synergy MMMMM · 10 joints").first.wait_for()
    open_tab(page, "Recording")
    choose(page, "Presets", "ring-pinky")
    page.get_by_role("button", name="Load preset").click()
    open_tab(page, "Synergy")
    status.wait_for()  # the same status line as when it was saved
    assert core.synergy_view().status == saved
    (dashboard.config.presets_dir / "broken.yaml").write_text("synergy: fdms:MMMFF\nunit: [M\n")  # type: ignore[attr-defined]
    panel = next(
        p
        for s in dashboard.sessions.all()
        for p in s.panels
        if isinstance(p, PresetsPanel)  # type: ignore[attr-defined]
    )
    wait_until(lambda: "broken" in panel.gui_presets.options, "the file listed", page)
    open_tab(page, "Recording")
    choose(page, "Presets", "broken")
    page.get_by_role("button", name="Load preset").click()
    notice = page.locator(".mantine-Notification-root", has_text="presets/broken.yaml")
    notice.wait_for()
    body = notice.locator(".mantine-Notification-description").inner_text()
    assert "\n" not in body.strip() and "not valid YAML" in body, body
    assert core.synergy_view().status == saved and not core.source_spec.is_stream
    page.close()

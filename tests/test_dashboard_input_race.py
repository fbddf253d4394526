"""A tab's input is what its callback acts on, even when a refresh lands first.

viser sets a widget's server-side value when the tab's message arrives, then runs the
widget's callback later on its thread pool. A refresh on another thread (the view
loop, a source opening) may meanwhile write the shared state's older value back into
the widget. The callback then read that older value and the tab's input was lost
(the CI run's one failure: "Ghost shows" set, the ghost never switched). Here the
refresh is forced into that gap on every callback: a real dashboard, raw tabs over
loopback websockets.
"""

from __future__ import annotations

import concurrent.futures
import shutil
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
import viser
from dashboard_fixtures import wait_until
from raw_tab import RawTab

from app.dashboard.app import Dashboard
from app.dashboard.panels.timeline import ReplayPanel
from app.dashboard.tab import CLICKS_QUEUED

SAMPLE = Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap"

# From dashboard_fixtures (a plugin of the whole suite, tests/conftest.py): dashboard,
# tabs, recordings


@pytest.fixture()
def refresh_before_each_callback(dashboard: Dashboard) -> Iterator[list[int]]:
    """Every tab refreshed (the shared state written back into its widgets) between
    an input landing and its callback running; yields the count of forced refreshes."""
    executor: ThreadPoolExecutor = dashboard.server._thread_executor  # type: ignore[union-attr]
    submit = executor.submit
    forced = [0]

    def refresh_then_submit(fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        for session in dashboard.sessions.all():
            session.refresh()
        forced[0] += 1
        return submit(fn, *args, **kwargs)

    executor.submit = refresh_then_submit  # type: ignore[method-assign]
    try:
        yield forced
    finally:
        executor.submit = submit  # type: ignore[method-assign]


def test_a_refresh_between_an_input_and_its_callback_loses_nothing(
    dashboard: Dashboard, tabs, refresh_before_each_callback: list[int]
) -> None:
    controller, viewer = tabs
    core = dashboard.core
    assert core is not None and dashboard.ghost.wanted and core.switcher.pcs == 2
    steps: list[tuple[str, Any, str | None, Callable[[], bool]]] = [
        ("PCs", 3, None, lambda: core.switcher.pcs == 3),  # a slider
        ("Ghost hand", False, "GuiCheckboxMessage", lambda: not dashboard.ghost.wanted),
        ("Ring", "F", None, lambda: core.synergy_view().unit == "MMMFM"),  # a dropdown
        ("Ghost hand", True, "GuiCheckboxMessage", lambda: dashboard.ghost.wanted),
    ]
    for label, value, kind, applied in steps:
        forced = refresh_before_each_callback[0]
        controller.set_value(label, value, kind)
        wait_until(lambda forced=forced: refresh_before_each_callback[0] > forced)
        wait_until(applied)
    # The viewer's copy ends at the state the controller's input made.
    pcs = viewer.widget("PCs")["uuid"]
    wait_until(lambda: last_value(viewer, pcs) == 3)


def last_value(tab: RawTab, uuid: str) -> Any:
    """The value the server last sent the tab for widget ``uuid``."""
    with tab._changed:
        values = [
            m["updates"]["value"]
            for m in tab.messages
            if m["type"] == "GuiUpdateMessage" and m["uuid"] == uuid and "value" in m["updates"]
        ]
    return values[-1] if values else None


def test_a_seek_during_playback_goes_where_the_tab_asked(
    dashboard: Dashboard, tabs, recordings: Path, refresh_before_each_callback: list[int]
) -> None:
    """The timeline: every panel tick writes the playing position into it, the case a
    user meets most (before, the forced refresh made the seek go to where it was)."""
    controller, _ = tabs
    core = dashboard.core
    assert core is not None
    shutil.copy(SAMPLE, recordings / "sample.mcap")
    controller.set_value("Custom", f"recording:{recordings / 'sample.mcap'}?loop=1&speed=0.25")
    controller.click("Open custom source")
    wait_until(lambda: core.replay is not None and core.replay.index >= 0)
    session = dashboard.sessions[min(dashboard.sessions)]
    (panel,) = [p for p in session.panels if isinstance(p, ReplayPanel)]
    wait_until(lambda: panel.gui_folder.visible)
    replay = core.replay
    assert replay is not None and replay.duration > 2.0
    seeks: list[float] = []
    seek = replay.seek
    replay.seek = lambda seconds: (seeks.append(seconds), seek(seconds))[1]  # type: ignore[method-assign]
    controller.set_value("Time (s)", 2.0)
    wait_until(lambda: bool(seeks))
    assert seeks == [2.0]


@pytest.fixture()
def clicks_held(dashboard: Dashboard) -> Iterator[tuple[list[str], threading.Event]]:
    """Every callback held until released: two clicks land before the first runs.
    Yields the labels of the widgets whose callbacks were held, and the release."""
    executor: ThreadPoolExecutor = dashboard.server._thread_executor  # type: ignore[union-attr]
    submit = executor.submit
    release = threading.Event()
    held: list[str] = []
    futures: list[Future] = []

    def hold_then_submit(fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        event = args[0] if args else None
        if isinstance(event, viser.GuiEvent):
            held.append(str(event.target.label))

        def later() -> Any:
            release.wait(timeout=60)
            return fn(*args, **kwargs)

        futures.append(submit(later))
        return futures[-1]

    executor.submit = hold_then_submit  # type: ignore[method-assign]
    try:
        yield held, release
    finally:
        release.set()
        executor.submit = submit  # type: ignore[method-assign]
        concurrent.futures.wait(futures, timeout=60)  # before the dashboard stops


def test_two_clicks_on_one_button_group_do_both(
    dashboard: Dashboard, tabs, clicks_held: tuple[list[str], threading.Event]
) -> None:
    """viser stores a button group's option, then runs the click's callback: before,
    a second click landing first made both callbacks do the second's action."""
    controller, _ = tabs
    core = dashboard.core
    assert core is not None
    done: list[str] = []
    core.step_sim = lambda: done.append("step")  # type: ignore[method-assign]
    core.set_sim_paused = lambda paused: done.append(f"paused={paused}")  # type: ignore[method-assign]
    held, release = clicks_held
    controller.set_value("Physics", "Step 10 ms", "GuiButtonGroupMessage")
    controller.set_value("Physics", "⏸ Pause", "GuiButtonGroupMessage")
    wait_until(lambda: held.count("Physics") == 2)
    release.set()
    wait_until(lambda: len(done) == 2)
    assert sorted(done) == ["paused=True", "step"]


def test_a_burst_of_clicks_queues_a_bounded_number(
    dashboard: Dashboard, tabs, clicks_held: tuple[list[str], threading.Event]
) -> None:
    """Clicks whose callbacks have not run are kept for them, CLICKS_QUEUED at most."""
    controller, _ = tabs
    core = dashboard.core
    assert core is not None
    done: list[str] = []
    core.step_sim = lambda: done.append("step")  # type: ignore[method-assign]
    held, release = clicks_held
    burst = 3 * CLICKS_QUEUED
    for _ in range(burst):
        controller.set_value("Physics", "Step 10 ms", "GuiButtonGroupMessage")
    wait_until(lambda: held.count("Physics") == burst)
    session = dashboard.sessions[min(dashboard.sessions)]
    assert max(map(len, session._clicks.values())) == CLICKS_QUEUED
    release.set()
    wait_until(lambda: len(done) == burst)
    assert not any(session._clicks.values())

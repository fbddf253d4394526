"""What a tab costs the server: work every tab needs alike is done once for all tabs.

- ``viser_share``: viser's per-tab writers get one serialization of each scene pose
  message, not one each; every tab still receives every pose, as it was sent.
- ``shared.SharedViews``: a panel text or plot the same in every tab is made once per
  panel tick; a real dashboard with three raw tabs computes the task line once a tick.

Real servers on loopback and raw websocket tabs (``raw_tab.RawTab``); counts, never
times.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import viser
import viser._messages as messages
from dashboard_fixtures import wait_until
from raw_tab import RawTab

from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig
from app.dashboard.panels.task import TaskPanel
from app.dashboard.server import start_viser
from app.dashboard.shared import NOT_SHARED, SharedViews
from app.dashboard.viser_share import _share, share_serialization

NODE = "/t_share/frame"
MOVES = 12


@pytest.fixture()
def server() -> Iterator[viser.ViserServer]:
    srv = start_viser("127.0.0.1", 0)
    yield srv
    srv.stop()


def _count_serializations(monkeypatch: pytest.MonkeyPatch) -> list[tuple[float, ...]]:
    """Every SetPositionMessage of ``NODE`` viser's own serializer turns into a dict."""
    calls: list[tuple[float, ...]] = []
    original = messages.SetPositionMessage.as_serializable_dict

    def counted(self: Any, binary_buffers: Any = None) -> dict[str, Any]:
        if self.name == NODE:
            calls.append(tuple(self.position))
        return original(self, binary_buffers)

    monkeypatch.setattr(messages.SetPositionMessage, "as_serializable_dict", counted)
    return calls


def test_each_pose_is_serialized_once_for_all_tabs(
    server: viser.ViserServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert server._fdms_shared  # type: ignore[attr-defined]  # installed by the guard
    calls = _count_serializations(monkeypatch)
    url = f"ws://127.0.0.1:{server.get_port()}"
    tabs = [RawTab(url) for _ in range(3)]
    try:
        frame = server.scene.add_frame(NODE, show_axes=False)
        for tab in tabs:
            tab.wait_for(lambda m: m["type"] == "FrameMessage" and m["name"] == NODE)
        for i in range(1, MOVES + 1):
            frame.position = (0.01 * i, 0.0, 0.5)
            for tab in tabs:  # each move reaches every tab before the next one
                tab.wait_for(
                    lambda m, i=i: (
                        m["type"] == "SetPositionMessage"
                        and m["name"] == NODE
                        and m["position"] == [0.01 * i, 0.0, 0.5]
                    )
                )
        # One serialization per pose, though three writers sent each of them.
        moved = [c for c in calls if c[0] > 0]  # not a pose viser sent with the node
        assert moved == [(0.01 * i, 0.0, 0.5) for i in range(1, MOVES + 1)]
        received = [
            [
                m
                for m in tab.messages
                if m["type"] == "SetPositionMessage" and m["name"] == NODE and m["position"][0] > 0
            ]
            for tab in tabs
        ]
        assert received[0] == received[1] == received[2]  # the same wire messages
        assert len(received[0]) == MOVES
    finally:
        for tab in tabs:
            tab.close()
    # A closed tab's writer is cleaned up as viser's own would be: no cursor is left
    # holding down what the broadcast buffer may drop.
    cursors = server._websock_server._broadcast_buffer.generator_cursors  # type: ignore[attr-defined]
    wait_until(lambda: not cursors)


def test_a_pose_carrying_an_array_is_not_shared() -> None:
    """A dict with a binary buffer is indexed per frame: each writer makes its own."""
    message = messages.SetPositionMessage("/a", np.array([1.0, 2.0, 3.0]))  # type: ignore[arg-type]
    _share(message)
    buffers: list[Any] = []
    wire = message.as_serializable_dict(buffers)
    assert "__binary_index" in wire["position"] and len(buffers) == 1
    again: list[Any] = []
    message.as_serializable_dict(again)
    assert len(again) == 1  # serialized again, into this frame's buffers

    plain = messages.SetPositionMessage("/b", (1.0, 2.0, 3.0))
    _share(plain)
    assert plain.as_serializable_dict([]) is plain.as_serializable_dict([])


def test_no_window_generator_means_nothing_is_installed() -> None:
    assert share_serialization(object()) is False


# ---- panels: the same value for every tab, once a tick -----------------------------------
def test_shared_views_compute_once_a_tick_and_per_version() -> None:
    shared = SharedViews(max_age_s=60.0)
    made: list[int] = []

    def compute() -> int:
        made.append(1)
        return len(made)

    assert shared.get("x", compute) == shared.get("x", compute) == 1
    assert shared.get("x", compute, version=2) == 2  # another version: computed
    assert shared.get("x", compute, version=2) == 2
    shared.new_tick()
    assert shared.get("x", compute, version=2) == 3  # the next tick: computed again
    assert shared.get("x", compute, version=2, fresh=True) == 4  # after an action
    assert shared.get("x", compute, version=2) == 4  # ... and that is what is shared
    assert NOT_SHARED.get("x", compute) == 5 and NOT_SHARED.get("x", compute) == 6
    stale = SharedViews(max_age_s=0.0)  # a held-up view loop does not leave values standing
    assert stale.get("x", compute) == 7
    wait_until(lambda: stale.get("x", compute) != 7)


def test_three_tabs_make_the_task_line_once_a_tick(monkeypatch: pytest.MonkeyPatch) -> None:
    made = [0]
    original = TaskPanel._status_text

    def counted(self: TaskPanel) -> str:
        made[0] += 1
        return original(self)

    monkeypatch.setattr(TaskPanel, "_status_text", counted)
    app = Dashboard(DashboardConfig(port=0, scene="switch", source="synthetic:switch"))
    app.start()
    tabs: list[RawTab] = []
    try:
        assert app.server is not None
        url = f"ws://127.0.0.1:{app.server.get_port()}"
        tabs = [RawTab(url) for _ in range(3)]
        wait_until(lambda: len(app.sessions) == 3)
        ticks0, made0 = app.shared.tick, made[0]
        wait_until(lambda: app.shared.tick >= ticks0 + 20)
        ticks, lines = app.shared.tick - ticks0, made[0] - made0
        # One line a tick for the three tabs (a tick whose tabs took longer than a
        # tick to refresh may make it twice), never one a tab.
        assert lines <= 1.5 * ticks + 2, (lines, ticks)
        shown = [
            m["updates"]["_markdown"]
            for m in tabs[0].messages
            if m["type"] == "GuiUpdateMessage" and "_markdown" in m["updates"]
        ]
        assert any("Task **switch**" in text for text in shown)  # and it is the task's line
    finally:
        for tab in tabs:
            tab.close()
        app.stop()

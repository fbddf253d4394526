"""Downloads a tab cannot turn into server memory (scratch/review-security/
download_flood.py): a viewer that never reads clicked Download on a 60 MB session
twelve times and the server grew ~60 MB a click, for good, because every part of the
file was queued for it at once. Now a download is sent part by part as the tab takes
them, one per tab, within a budget for all tabs (``app.dashboard.viser_downloads``).

Real dashboard on loopback; the viewers that never read are ``raw_tab.SilentTab``s
(a 4 KiB receive buffer, nothing read after the handshake), a reading tab is a
``RawTab``. What the server holds is measured in bytes, in the tabs' own buffers.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from dashboard_fixtures import wait_until
from raw_tab import RawTab, SilentTab

from app.dashboard import viser_guard
from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig
from app.dashboard.panels.recording import RecordingPanel
from app.dashboard.viser_downloads import MAX_DOWNLOADS, PART_BYTES, PARTS_HELD

BIG_BYTES = 8 * PART_BYTES + 12345  # nine parts, the last one short
CLICKS = 6


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Dashboard, bytes]]:
    folder = tmp_path_factory.mktemp("recordings")
    data = os.urandom(BIG_BYTES)  # a download is not parsed: any bytes under the cap
    (folder / "big.mcap").write_bytes(data)
    app = Dashboard(
        DashboardConfig(
            port=0, source="sliders", scene="bare", recordings_dir=folder, max_upload_mb=16
        )
    )
    app.start()
    try:
        yield app, data
    finally:
        app.stop()


def _url(app: Dashboard) -> str:
    return f"ws://127.0.0.1:{app.server.get_port()}"  # type: ignore[union-attr]


def _queued(app: Dashboard, client_id: int) -> list[object]:
    """The messages queued for a tab in its own buffer (what it did not take)."""
    buffer = app.sessions[client_id].client._websock_connection._state.message_buffer
    with buffer.buffer_lock:
        return list(buffer.message_from_id.values())


def _held_download_bytes(app: Dashboard, client_id: int) -> int:
    parts = [m for m in _queued(app, client_id) if type(m).__name__ == "FileTransferPart"]
    return sum(len(m.content) for m in parts)  # type: ignore[attr-defined]


def _silent_viewer(app: Dashboard) -> tuple[SilentTab, int]:
    """A viewer that never reads, with big.mcap chosen in its Sessions list (the
    widget ids are the server's: the tab reads nothing to learn them)."""
    before = set(app.sessions)
    tab = SilentTab(app.server.get_port())  # type: ignore[union-attr]
    assert tab.status == 101
    wait_until(lambda: set(app.sessions) - before)
    (client_id,) = set(app.sessions) - before
    panel = _panel(app, client_id)
    uuid = viser_guard.handle_uuid(panel.gui_sessions)
    tab.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": "big.mcap"}})
    wait_until(lambda: panel.gui_sessions.value == "big.mcap")
    return tab, client_id


def _panel(app: Dashboard, client_id: int) -> RecordingPanel:
    (panel,) = [p for p in app.sessions[client_id].panels if isinstance(p, RecordingPanel)]
    return panel


def _click_download(app: Dashboard, tab: SilentTab, client_id: int) -> None:
    uuid = viser_guard.handle_uuid(_panel(app, client_id).gui_download)
    tab.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": True}})


def test_viewers_that_never_read_hold_two_parts_each_within_the_budget(
    served: tuple[Dashboard, bytes],
) -> None:
    app, _ = served
    first = RawTab(_url(app))  # the controller, reading
    wait_until(lambda: len(app.sessions) == 1)
    viewers = [_silent_viewer(app) for _ in range(MAX_DOWNLOADS)]
    try:
        tab, client_id = viewers[0]
        # Counted by the server: what reaches a silent tab's queue and what its kernel
        # socket buffer has already taken is a race, so the queue cannot count answers.
        refused = app.downloads.refused
        for _ in range(CLICKS):  # one download starts, the other clicks are refused
            _click_download(app, tab, client_id)
        wait_until(lambda: app.downloads.refused - refused == CLICKS - 1)
        assert app.downloads.in_flight == 1
        # What is queued for it: at most two parts; before, CLICKS whole files (~50 MB).
        assert _held_download_bytes(app, client_id) <= PARTS_HELD * PART_BYTES, (
            _held_download_bytes(app, client_id)
        )
        # The budget for all tabs: MAX_DOWNLOADS viewers get one each...
        for tab, client_id in viewers[1:]:
            _click_download(app, tab, client_id)
        wait_until(lambda: app.downloads.in_flight == MAX_DOWNLOADS)
        held = sum(_held_download_bytes(app, c) for _, c in viewers)
        assert held <= MAX_DOWNLOADS * PARTS_HELD * PART_BYTES, held
        # ... and the next tab's click is refused, told in that tab (one that reads).
        refused = app.downloads.refused
        first.set_value("Sessions", "big.mcap")
        start = first.mark()
        first.click("Download session")
        first.notification("downloads; try again soon", start)
        assert app.downloads.refused == refused + 1
        assert app.downloads.in_flight == MAX_DOWNLOADS
    finally:
        for tab, _ in viewers:
            tab.close()
        first.close()
    # The tabs that read nothing are gone: their downloads end, the budget is free.
    wait_until(lambda: app.downloads.in_flight == 0 and not app.sessions)


def _download(tab: RawTab, start: int) -> bytes:
    begin, data = tab.download(start)
    assert begin["size_bytes"] == len(data)
    return data


def test_a_tab_that_reads_gets_the_whole_file_and_can_download_again(
    served: tuple[Dashboard, bytes],
) -> None:
    app, data = served
    with RawTab(_url(app)) as controller, RawTab(_url(app)) as viewer:
        wait_until(lambda: len(app.sessions) == 2)
        for tab in (viewer, controller, viewer):  # a viewer may download (docs/security.md)
            tab.set_value("Sessions", "big.mcap")
            start = tab.mark()
            tab.click("Download session")
            assert _download(tab, start) == data
            wait_until(lambda: app.downloads.in_flight == 0)  # done: the next may start
    wait_until(lambda: not app.sessions)

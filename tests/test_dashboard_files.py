"""Files through the dashboard, attacked with a raw websocket client: downloads of
paths that are not listed, links out of the recordings directory, devices and FIFOs;
recording sources that are not files; uploads that are too big, lie about their size,
have hostile names, come from a viewer, or would overwrite a recording."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from dashboard_fixtures import wait_until
from raw_tab import RawTab

from app.dashboard.app import Dashboard
from app.dashboard.uploads import MAX_UPLOADS_AT_ONCE, sweep_orphaned_parts

# From dashboard_fixtures (a plugin of the whole suite, tests/conftest.py): recordings, dashboard, tabs


@pytest.mark.parametrize("value", ["/etc/passwd", "../../../../proc/self/environ", "good.mcap/.."])
def test_download_of_a_path_that_is_not_listed_sends_only_the_listed_session(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], recordings: Path, value: str
) -> None:
    for tab in tabs:  # viewer and controller alike
        tab.set_value("Sessions", "good.mcap")
        start = tab.mark()
        tab.set_value("Sessions", value)
        tab.notification("not one of its options", start)
        tab.click("Download session")
        begin, data = tab.download(start)
        name = begin["filename"]
        assert (name, data) == ("good.mcap", (recordings / "good.mcap").read_bytes())


@pytest.mark.parametrize(
    ("name", "why"),
    [
        ("passwd.mcap", "outside the recordings directory"),
        ("zero.mcap", "outside the recordings directory"),
        ("fifo.mcap", "not a regular file"),
    ],
)
def test_listed_links_devices_and_fifos_are_not_downloaded(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], name: str, why: str
) -> None:
    _, viewer = tabs
    start = viewer.mark()
    viewer.set_value("Sessions", name)  # one of the options: the names are listed
    viewer.click("Download session")
    viewer.notification(why, start)
    assert not any(m["type"] == "FileTransferStartDownload" for m in viewer.messages[start:])


@pytest.mark.parametrize(
    ("spec", "why"),
    [
        ("recording:{recordings}/fifo.mcap", "not a regular file"),
        ("recording:{recordings}/nonexistent.mcap", "No such file"),
        ("recording:{recordings}", "not a regular file"),
        # Outside the recordings directory: refused before anything is opened
        # (tests/test_dashboard_replay_scope.py has the links and ``..`` tricks).
        ("recording:/dev/zero", "outside the recordings directory"),
        ("recording:/etc", "outside the recordings directory"),
    ],
)
def test_bad_recording_sources_are_one_notification_and_change_nothing(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], recordings: Path, spec: str, why: str
) -> None:
    controller, _ = tabs
    before = str(dashboard.core.source_spec)  # type: ignore[union-attr]
    start = controller.mark()
    controller.set_value("Custom", spec.format(recordings=recordings))
    controller.click("Open custom source")
    controller.notification(why, start)
    wait_until(lambda: dashboard.opener.opening is None)
    assert str(dashboard.core.source_spec) == before  # type: ignore[union-attr]


def test_a_nul_in_a_source_name_is_refused_with_a_message(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab]
) -> None:
    controller, _ = tabs
    start = controller.mark()
    controller.set_value("Custom", "recording:/tmp/a\0b.mcap")
    controller.notification("NUL", start)


# ---- uploads -------------------------------------------------------------------------------
def _upload(
    tab: RawTab,
    filename: str,
    data: bytes,
    part: int = 512 * 1024,
    size: int | None = None,
    send_parts: int | None = None,
) -> tuple[str, list[bytes]]:
    """Upload ``data`` as a browser does; only the first ``send_parts`` parts if given
    (a stalled upload). Returns the transfer id and the parts."""
    uuid = tab.widget("Upload .mcap")["uuid"]
    parts = [data[i : i + part] for i in range(0, len(data), part)]
    transfer = f"t-{filename}-{len(data)}-{os.urandom(4).hex()}"
    tab.send(
        {
            "type": "FileTransferStartUpload",
            "source_component_uuid": uuid,
            "transfer_uuid": transfer,
            "filename": filename,
            "mime_type": "application/octet-stream",
            "part_count": len(parts),
            "size_bytes": len(data) if size is None else size,
        }
    )
    for i, content in enumerate(parts[:send_parts]):
        _send_part(tab, transfer, i, content)
    return transfer, parts


def _send_part(tab: RawTab, transfer: str, index: int, content: bytes) -> None:
    tab.send(
        {
            "type": "FileTransferPart",
            "source_component_uuid": tab.widget("Upload .mcap")["uuid"],
            "transfer_uuid": transfer,
            "part_index": index,
            "content": content,
        }
    )


def _hidden_leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".upload-"))


def test_uploads_are_stored_under_new_names_never_overwriting(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], recordings: Path
) -> None:
    controller, _ = tabs
    good = (recordings / "good.mcap").read_bytes()
    for name, stored in [
        ("good.mcap", "good-1.mcap"),  # an existing name: a new file next to it
        (".hidden.mcap", "hidden.mcap"),  # never a dot file that the list would hide
        ("../../escape.mcap", "escape.mcap"),
    ]:
        start = controller.mark()
        _upload(controller, name, good)
        controller.notification(f"{stored}: choose it", start)
        assert (recordings / stored).read_bytes() == good
    start = controller.mark()
    _upload(controller, "good.mcap", b"\x89MCAP0\r\n garbage that is no recording")
    controller.notification("refused", start)
    assert (recordings / "good.mcap").read_bytes() == good  # the good recording survives
    assert not (recordings / "good-2.mcap").exists()
    assert _hidden_leftovers(recordings) == []
    viser_state = dashboard.sessions[min(dashboard.sessions)].client.gui._current_file_upload_states
    assert viser_state == {}  # viser never buffered any of it


@pytest.mark.parametrize(
    ("who", "name", "size", "why"),
    [
        ("controller", "big.mcap", 2 * 1024**2, "upload limit"),  # the cap is 1 MB here
        ("controller", "liar.mcap", 100, "do not match"),  # declares 100 B, sends 200 kB
        ("controller", "a\0b.mcap", None, "invalid file name"),
        ("viewer", "view.mcap", None, "take control"),
    ],
)
def test_refused_uploads_leave_nothing_behind(
    dashboard: Dashboard,
    tabs: tuple[RawTab, RawTab],
    recordings: Path,
    who: str,
    name: str,
    size: int | None,
    why: str,
) -> None:
    tab = tabs[0] if who == "controller" else tabs[1]
    before = sorted(p.name for p in recordings.iterdir())
    start = tab.mark()
    data = os.urandom(2 * 1024**2 if name == "big.mcap" else 200_000)
    _upload(tab, name, data, size=size)
    tab.notification(why, start)
    wait_until(lambda: dashboard.uploads.in_progress == 0)
    assert sorted(p.name for p in recordings.iterdir()) == before


# ---- upload slots: held only by the controller, only while it sends ---------------------
def _stall_all_slots(dashboard: Dashboard, tab: RawTab) -> list[tuple[str, list[bytes]]]:
    """Fill every upload slot with a transfer that sent one part of two, and stops."""
    stalled = [
        _upload(tab, f"stalled-{i}.mcap", os.urandom(600_000), send_parts=1)
        for i in range(MAX_UPLOADS_AT_ONCE)
    ]
    wait_until(lambda: dashboard.uploads.in_progress == MAX_UPLOADS_AT_ONCE)
    start = tab.mark()
    _upload(tab, "one-more.mcap", b"x")
    tab.notification("another upload is in progress", start)  # the slots are held
    return stalled


def test_a_former_controllers_stalled_uploads_do_not_block_the_next_controller(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], recordings: Path
) -> None:
    first, second = tabs
    stalled = _stall_all_slots(dashboard, first)
    start = first.mark()
    first.click("Release control")
    first.notification("no longer controls the hand", start)
    # The transfer leaves the table before its file is deleted: wait for both.
    wait_until(lambda: dashboard.uploads.in_progress == 0 and _hidden_leftovers(recordings) == [])
    second.click("Take control")
    wait_until(lambda: dashboard.lock.state.controller_id == max(dashboard.sessions))
    start = second.mark()
    _upload(second, "handover.mcap", (recordings / "good.mcap").read_bytes())
    second.notification("handover.mcap: choose it", start)
    # The former controller's late parts are ignored: nothing of its files appears.
    for transfer, parts in stalled:
        _send_part(first, transfer, 1, parts[1])
    start = first.mark()
    first.set_value("Trace finger", "Bogus")  # answered after the parts were handled
    first.notification("not one of its options", start)
    assert not list(recordings.glob("stalled-*")) and _hidden_leftovers(recordings) == []
    assert dashboard.uploads.in_progress == 0


def test_an_upload_that_sends_nothing_is_dropped_after_the_idle_time(
    dashboard: Dashboard,
    tabs: tuple[RawTab, RawTab],
    recordings: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    controller, _ = tabs
    monkeypatch.setattr(dashboard.uploads, "idle_seconds", 0.5)  # 60 s in service
    start = controller.mark()
    _stall_all_slots(dashboard, controller)
    # Nobody starts another upload: the watcher alone frees the slots and the files.
    wait_until(lambda: dashboard.uploads.in_progress == 0)
    controller.notification("no data for 0.5 s", start)
    assert _hidden_leftovers(recordings) == []
    start = controller.mark()
    _upload(controller, "after-idle.mcap", (recordings / "good.mcap").read_bytes())
    controller.notification("after-idle.mcap: choose it", start)


def test_a_reused_transfer_id_leaves_no_file_and_takes_no_extra_slot(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], recordings: Path
) -> None:
    """The controller starts an upload, sends part of it and starts again under the same
    transfer id, again and again (scratch/review-security/upload_reuse.py): each restart
    used to replace the transfer and orphan its temporary file (19 of 20 survived the
    tab and the server)."""
    controller, _ = tabs
    button = controller.widget("Upload .mcap")["uuid"]
    part = os.urandom(100_000)
    start = controller.mark()
    for i in range(5):
        controller.send(
            {
                "type": "FileTransferStartUpload",
                "source_component_uuid": button,
                "transfer_uuid": "same",
                "filename": f"x{i}.mcap",
                "mime_type": "application/octet-stream",
                "part_count": 10,
                "size_bytes": 10 * len(part),
            }
        )
        for k in range(3):
            _send_part(controller, "same", k, part)
    sync = controller.mark()
    controller.set_value("Trace finger", "Bogus")  # answered after the messages above
    controller.notification("not one of its options", sync)
    controller.notification("restarted under the same transfer id", start)
    # Each restart replaced the transfer before: one transfer, one file, one slot.
    assert dashboard.uploads.in_progress == 1
    assert len(_hidden_leftovers(recordings)) == 1
    # The other slot is still free: a fresh id is an ordinary upload.
    start = controller.mark()
    _upload(controller, "after-reuse.mcap", (recordings / "good.mcap").read_bytes())
    controller.notification("after-reuse.mcap: choose it", start)
    controller.close()  # the tab leaves mid-upload: the last one's file goes too
    # The transfer leaves the table before its file is deleted: wait for both.
    wait_until(lambda: dashboard.uploads.in_progress == 0 and _hidden_leftovers(recordings) == [])


def test_a_device_that_is_no_glove_is_one_line_in_the_tab(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab]
) -> None:
    """``serial:/dev/zero`` fails to open with FdmsRuntimeError (the world, not the
    input): one notification naming it, not a "Dashboard error" and a traceback."""
    controller, _ = tabs
    session = dashboard.sessions[min(dashboard.sessions)]
    before = str(dashboard.core.source_spec)  # type: ignore[union-attr]
    start = controller.mark()
    controller.set_value("Custom", "serial:/dev/zero")
    controller.click("Open custom source")
    note = controller.notification("Cannot open serial:/dev/zero", start)
    assert "cannot open serial device /dev/zero" in note["props"]["body"]
    wait_until(lambda: dashboard.opener.opening is None)
    assert session.errors == 0  # no panel error: nothing printed, no "Dashboard error"
    assert not any(
        m["type"] == "NotificationShowMessage" and m["props"]["title"] == "Dashboard error"
        for m in controller.messages[start:]
    )
    assert str(dashboard.core.source_spec) == before  # type: ignore[union-attr]


def test_a_live_uploads_part_files_are_locked_so_no_sweep_takes_them(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], recordings: Path
) -> None:
    """Another server starting on this folder sweeps part files of killed servers only
    (tests/test_upload_sweep.py): this server's stalled transfers hold their locks."""
    controller, _ = tabs
    _stall_all_slots(dashboard, controller)
    parts = _hidden_leftovers(recordings)
    assert len(parts) == MAX_UPLOADS_AT_ONCE
    for name in parts:  # written to just now: made old, so only the lock protects them
        os.utime(recordings / name, (0, 0))
    assert sweep_orphaned_parts(recordings) == 0
    assert _hidden_leftovers(recordings) == parts
    dashboard.uploads.drop_all_but(None)  # (the tab is told; the slots are free again)
    assert _hidden_leftovers(recordings) == []

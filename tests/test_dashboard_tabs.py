"""Many tabs, silent tabs, and the live loop that must not wait for any of them (issue 21).

The server is a real ``fdms serve`` process (its memory is read from /proc, apart from
the test's clients); the tabs are raw loopback websockets: a normal one that reads,
and silent ones that register and never read (``raw_tab.SilentTab``). Rates are
measured over a number of scene frames and compared as a ratio in the same run;
nothing here is a time limit except the hung-test guards.
"""

from __future__ import annotations

import asyncio
import re
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from dashboard_fixtures import http_get, wait_until
from fdms_cli import run_fdms
from raw_tab import GUARD_SECONDS, RawTab, SilentTab

from app.dashboard.app import Dashboard
from app.dashboard.config import DEFAULT_MAX_TABS, DashboardConfig
from app.dashboard.viser_tabs import ThreadSafeEvent, make_thread_safe

ROOT = Path(__file__).resolve().parents[1]
SILENT = 99  # with the normal tab, 100 tabs: 16 accepted, 84 refused
FRAMES = 120


@dataclass
class Served:
    process: subprocess.Popen[str]
    port: int
    stderr: list[str]

    def rss_mb(self) -> float:
        status = Path(f"/proc/{self.process.pid}/status").read_text()
        return int(re.search(r"VmRSS:\s+(\d+)", status).group(1)) / 1024  # type: ignore[union-attr]


@pytest.fixture()
def served(request: pytest.FixtureRequest) -> Iterator[Served]:
    """``fdms serve`` in a child process; ``request.param``: more arguments."""
    extra = getattr(request, "param", ())
    command = ["serve", "--port", "0", "--scene", "bare", "--source", "synthetic:switch"]
    process = subprocess.Popen(
        [sys.executable, "-m", "app.cli", *command, *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert process.stdout is not None and process.stderr is not None
        match = None
        for line in process.stdout:  # viser's banner first, then fdms's line with the URL
            match = re.search(r"fdms dashboard: http://127\.0\.0\.1:(\d+)", line)
            if match:
                break
        assert match, process.stderr.read()
        stderr: list[str] = []
        reader = threading.Thread(target=lambda: stderr.extend(process.stderr), daemon=True)  # type: ignore[arg-type]
        reader.start()
        yield Served(process, int(match.group(1)), stderr)
    finally:
        process.terminate()
        process.wait(GUARD_SECONDS)


def _refused(tab: SilentTab, limit: int = DEFAULT_MAX_TABS) -> bool:
    return tab.status == 503 and f"--max-tabs {limit}" in tab.refusal


def test_silent_tabs_are_limited_dropped_and_do_not_slow_a_watching_tab(served: Served) -> None:
    normal = RawTab(f"ws://127.0.0.1:{served.port}")
    silent: list[SilentTab] = []
    try:
        normal.scene_rate(FRAMES // 2)  # warm: the tab is built, the scene sent
        alone = normal.scene_rate(FRAMES)
        rss_before = served.rss_mb()
        silent = [SilentTab(served.port) for _ in range(SILENT)]
        accepted = [tab for tab in silent if tab.status == 101]
        refused = [tab for tab in silent if tab.status != 101]
        assert len(accepted) == DEFAULT_MAX_TABS - 1
        assert len(refused) == SILENT - len(accepted) and all(map(_refused, refused))
        normal.scene_rate(FRAMES // 2)  # past the silent tabs' start (sessions built)
        crowded = normal.scene_rate(FRAMES)
        # The 15 silent tabs still held their slots while the rate was measured.
        assert _refused(SilentTab(served.port))
        assert crowded >= 0.8 * alone, (crowded, alone)

        # Past their bounded backlog, the server closes them and their slots are free.
        wait_until(lambda: all(tab.closed_by_server() for tab in accepted))
        assert any("read nothing while" in line for line in served.stderr)
        late = SilentTab(served.port)
        assert late.status == 101
        late.close()
        assert normal.scene_rate(FRAMES // 4) > 0  # the watching tab was never dropped
    finally:
        for tab in silent:
            tab.close()
    normal.close()
    assert served.rss_mb() - rss_before <= 20.0, (served.rss_mb(), rss_before)
    assert not [line for line in served.stderr if "Traceback" in line or "RuntimeError" in line]


def _accepted_when_free(port: int) -> SilentTab:
    """A new tab, once a slot is free (a closed tab's slot frees when its socket has)."""
    opened: list[SilentTab] = []

    def attempt() -> bool:
        tab = SilentTab(port)
        if tab.status == 101:
            opened.append(tab)
        return bool(opened)

    wait_until(attempt)
    return opened[0]


@pytest.mark.parametrize("served", [("--max-tabs", "3")], indirect=True)
def test_a_refused_tab_does_not_count_against_the_limit(served: Served) -> None:
    url = f"ws://127.0.0.1:{served.port}"
    tabs = [RawTab(url) for _ in range(3)]  # reading tabs: never dropped
    try:
        for _ in range(3):  # refused again and again: never a slot
            assert _refused(SilentTab(served.port), 3)
        page = http_get(served.port, "/", {"Host": f"127.0.0.1:{served.port}"})
        assert page.status == 503 and "--max-tabs 3" in page.read().decode()
        tabs.pop().close()
        last = _accepted_when_free(served.port)  # exactly the one freed slot
        try:
            assert _refused(SilentTab(served.port), 3)
        finally:
            last.close()
    finally:
        for tab in tabs:
            tab.close()


def test_cli_max_tabs_below_one_exits_2() -> None:
    result = run_fdms("serve", "--max-tabs", "0", "--port", "0")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "--max-tabs 0: must be at least 1" in lines[0], result.stderr


def test_the_glove_path_does_not_wait_for_a_stuck_view() -> None:
    """A panel refresh that never returns stalls the view loop (scene and panels);
    the control loop goes on projecting every glove sample."""
    app = Dashboard(DashboardConfig(port=0, scene="bare", source="synthetic:switch"))
    app.start()
    try:
        assert app.server is not None and app.core is not None
        with RawTab(f"ws://127.0.0.1:{app.server.get_port()}"):
            wait_until(lambda: len(app.sessions) == 1)
            session = next(iter(app.sessions.values()))
            entered, release = threading.Event(), threading.Event()

            def stuck() -> None:
                entered.set()
                release.wait()

            session.refresh_live = stuck  # type: ignore[method-assign]
            try:
                assert entered.wait(GUARD_SECONDS)
                frames = app.frames_sent
                pipeline = app.core.pipeline
                assert pipeline is not None
                outputs = pipeline.outputs
                wait_until(lambda: pipeline.outputs >= outputs + 100)
                assert app.frames_sent == frames  # the view loop was stuck throughout
            finally:
                release.set()
    finally:
        app.stop()


def test_viser_events_set_from_another_thread_wake_their_waiters_on_the_loop() -> None:
    """viser sets its buffers' asyncio.Event from the thread that queues a message and
    then again through call_soon_threadsafe. asyncio.Event.set from another thread
    touches the loop's waiters there (``deque mutated during iteration`` in the live
    loop; asyncio's debug mode refuses it outright). The guard's event only raises
    the flag off the loop, and the loop-side set wakes the waiter."""
    loop = asyncio.new_event_loop()
    loop.set_debug(True)  # a callback scheduled from the wrong thread raises
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    try:
        plain, guarded = asyncio.Event(), asyncio.Event()
        make_thread_safe(guarded, loop)
        for event in (plain, guarded):
            asyncio.run_coroutine_threadsafe(_waiter_ready(event), loop).result(GUARD_SECONDS)
        with pytest.raises(RuntimeError, match="thread"):
            plain.set()  # what viser did: the waiter's future is resolved off the loop
        woken = asyncio.run_coroutine_threadsafe(guarded.wait(), loop)
        guarded.set()  # off the loop: the flag only
        assert guarded.is_set()
        loop.call_soon_threadsafe(guarded.set)  # viser's follow-up, on the loop
        assert woken.result(GUARD_SECONDS) is True
    finally:
        loop.call_soon_threadsafe(loop.stop)
        thread.join()
        loop.close()


async def _waiter_ready(event: asyncio.Event) -> None:
    """Leave a task waiting on ``event`` (as viser's writer does when it is idle)."""
    asyncio.get_running_loop().create_task(event.wait())
    await asyncio.sleep(0)
    assert event._waiters  # type: ignore[attr-defined]


def test_the_server_uses_thread_safe_events_for_every_tab() -> None:
    app = Dashboard(DashboardConfig(port=0, scene="bare", source="sliders"))
    app.start()
    try:
        assert app.server is not None
        websock = app.server._websock_server
        with RawTab(f"ws://127.0.0.1:{app.server.get_port()}"):
            wait_until(lambda: len(app.sessions) == 1)
            buffers = [websock._broadcast_buffer]
            buffers += [state.message_buffer for state in websock._client_state_from_id.values()]
            assert len(buffers) == 2
            assert all(type(b.message_event) is ThreadSafeEvent for b in buffers)
    finally:
        app.stop()


def test_undecodable_messages_are_one_capped_line_not_a_traceback_each(served: Served) -> None:
    """Messages viser cannot decode (an unknown type, bad msgpack, wrong fields) fail in
    viser's reader, before the gate: each connection used to print a ~13-line
    "connection handler failed" traceback (scratch/review-security/log_flood.py: 30
    connections, 390 lines). Now each such tab is closed with one line, five at most,
    then one line saying the rest are not logged."""
    import websockets
    from raw_tab import connect

    from app.dashboard.viser_tabs import MAX_LOGGED, UNSUPPORTED_DATA
    from app.dashboard.viser_wire import encode_message

    url = f"ws://127.0.0.1:{served.port}"
    before = len(served.stderr)
    bad = [
        encode_message({"type": "NoSuchMessage"}),
        b"\xc1",  # never valid msgpack
        encode_message({"type": "GuiUpdateMessage", "uuid": "x"}),  # a field missing
    ]
    for i in range(4 * MAX_LOGGED):
        socket = connect(url)
        socket.send(bad[i % len(bad)])
        with pytest.raises(websockets.ConnectionClosed) as closed:
            while True:
                socket.recv(GUARD_SECONDS)  # whatever was queued, then the close
        assert closed.value.rcvd is not None and closed.value.rcvd.code == UNSUPPORTED_DATA
    wait_until(lambda: len(served.stderr) >= before + MAX_LOGGED + 1)
    new = served.stderr[before:]
    assert len(new) == MAX_LOGGED + 1, new
    assert all(line.startswith("fdms: ") for line in new), new
    assert "not logged" in new[-1]
    with RawTab(url) as tab:  # the server serves on
        tab.widget("Take control")

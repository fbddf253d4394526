"""Every attack of issue 10, replayed with a raw websocket client against a real server.

Each test sends exactly what a hostile tab (or a hostile page in the operator's
browser) could send, over a real loopback socket, and checks that it changes nothing
and that the server says so. Waits are on conditions (a message arriving, a counter
reaching a value); the only time limit is raw_tab's hung-test guard.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import websockets
from dashboard_fixtures import http_get, wait_until
from raw_tab import GUARD_SECONDS, RawTab, connect

from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig
from app.dashboard.viser_guard import GuardedViserServer

# From dashboard_fixtures (a plugin of the whole suite, tests/conftest.py): recordings, dashboard, tabs


# ---- viewers and bogus values -----------------------------------------------------------------
def test_viewer_control_messages_change_nothing(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab]
) -> None:
    _, viewer = tabs
    core, recorder, arm = dashboard.core, dashboard.recorder, dashboard.arm
    assert core is not None
    selection, pcs, solves = core.selection, core.switcher.pcs, arm.solves
    refused = dashboard.gate.refused
    attacks: list[Callable[[], None]] = [
        lambda: viewer.set_value("Synergy", "FDMS MFFFF"),
        lambda: viewer.set_value("PCs", 2.0),
        lambda: viewer.set_value("Thumb", "F"),
        lambda: viewer.click("Record"),
        lambda: viewer.click("Take control"),  # control is held: the button is disabled
        lambda: viewer.click("Reset scene"),
        lambda: viewer.command("Arm home"),
        lambda: viewer.send(
            {
                "type": "GuiUpdateMessage",
                "uuid": viewer.widget("Synergy")["uuid"],
                "updates": {"disabled": False},
            }
        ),
        lambda: viewer.send(
            {
                "type": "TransformControlsUpdateMessage",
                "name": "/arm_target",
                "wxyz": [1, 0, 0, 0],
                "position": [0, 0, 0],
                "owner": str(max(dashboard.sessions)),  # its own gizmo, as a browser sends
            }
        ),
    ]
    for n, attack in enumerate(attacks, start=1):
        attack()
        wait_until(lambda n=n: dashboard.gate.refused >= refused + n)
    assert (core.selection, core.switcher.pcs, arm.solves) == (selection, pcs, solves)
    assert not recorder.recording
    assert dashboard.lock.state.controller_id == min(dashboard.sessions)


@pytest.mark.parametrize(
    ("label", "value"),
    [
        ("Synergy", "/etc/passwd"),
        ("PCs", 99.0),
        ("PCs", float("nan")),
        ("Custom", "x" * 10_000),
        ("Ghost hand", "yes"),
    ],
)
def test_out_of_range_values_from_the_controller_are_refused(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], label: str, value: object
) -> None:
    controller, _ = tabs
    selection, pcs = dashboard.core.selection, dashboard.core.switcher.pcs  # type: ignore[union-attr]
    start = controller.mark()
    controller.set_value(label, value)
    controller.notification("Input refused", start)
    assert (dashboard.core.selection, dashboard.core.switcher.pcs) == (selection, pcs)  # type: ignore[union-attr]


def test_a_bogus_trace_finger_is_refused_and_the_live_loop_goes_on(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab]
) -> None:
    controller, viewer = tabs
    errors = dashboard.loop_errors
    start = viewer.mark()
    viewer.set_value("Trace finger", "Bogus")
    viewer.notification("not one of its options", start)
    viewer.set_value("Trace finger", "Thumb")  # a real option: a view choice any tab may make
    session = dashboard.sessions[max(dashboard.sessions)]
    plots = next(p for p in session.panels if type(p).__name__ == "PlotsPanel")
    wait_until(lambda: plots.gui_finger.value == "Thumb")
    frames = dashboard.frames_sent
    wait_until(lambda: dashboard.frames_sent > frames + 30)
    assert dashboard.loop_errors == errors and session.errors == 0


def test_a_panel_error_in_one_tab_stays_in_that_tab(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab]
) -> None:
    controller, viewer = tabs
    broken = dashboard.sessions[max(dashboard.sessions)]
    healthy = dashboard.sessions[min(dashboard.sessions)]
    source = next(p for p in broken.panels if type(p).__name__ == "SourcePanel")

    def fail() -> None:
        raise KeyError("a panel bug")

    source.refresh_live = fail  # type: ignore[method-assign]
    start_viewer, start_controller = viewer.mark(), controller.mark()
    viewer.notification("KeyError", start_viewer)
    # The other tab's panels still refresh: its live stats line keeps being sent.
    stats_uuid = next(
        p for p in healthy.panels if type(p).__name__ == "SourcePanel"
    ).gui_stats._impl.uuid
    core = dashboard.core
    assert core is not None
    controller.set_value("Custom", "synthetic:switch")
    controller.click("Open custom source")
    controller.wait_for(
        lambda m: (
            m["type"] == "GuiUpdateMessage"
            and m["uuid"] == stats_uuid
            and "Hz" in str(m["updates"])
        ),
        start_controller,
    )
    assert dashboard.loop_errors == 0 and healthy.errors == 0
    controller.set_value("Source", "sliders")
    wait_until(lambda: str(core.source_spec) == "sliders")


def test_an_arm_gizmo_error_is_the_controlling_tabs_notification(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], monkeypatch: pytest.MonkeyPatch
) -> None:
    controller, _ = tabs
    arm = dashboard.arm

    def fail(position: object, wxyz: object) -> None:
        raise RuntimeError("an IK bug")

    monkeypatch.setattr(arm, "request", fail)
    loop_errors = dashboard.loop_errors

    def move(owner: str) -> None:
        controller.send(
            {
                "type": "TransformControlsUpdateMessage",
                "name": "/arm_target",
                "wxyz": [1.0, 0.0, 0.0, 0.0],
                "position": [0.3, -0.1, 0.2],
                "owner": owner,  # viser runs the handler of the scene scope it names
            }
        )

    start = controller.mark()
    move(str(max(dashboard.sessions)))  # the viewer's gizmo: not the controller's to move
    controller.notification("not this tab's", start)
    move(str(min(dashboard.sessions)))
    controller.notification("RuntimeError: an IK bug", start)
    assert dashboard.loop_errors == loop_errors


# ---- the share tunnel ---------------------------------------------------------------------------
class TunnelRecorder:
    """Stands in for viser's tunnel client: records that one was asked for."""

    created = threading.Event()

    def __init__(self, *args: object, **kwargs: object) -> None:
        TunnelRecorder.created.set()
        raise RuntimeError("no tunnel in tests")


def test_a_raw_share_request_makes_no_share_request(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], monkeypatch: pytest.MonkeyPatch
) -> None:
    import viser._viser

    monkeypatch.setattr(viser._viser, "ViserTunnel", TunnelRecorder)
    TunnelRecorder.created.clear()
    for tab in tabs:
        tab.send({"type": "ShareUrlRequest"})
        # A refused input sent after it: once its answer is back, the share request
        # (dispatched before it, in order) has been handled.
        start = tab.mark()
        tab.set_value("Trace finger", "none")
        tab.notification("Input refused", start)
    assert not TunnelRecorder.created.is_set()
    assert GuardedViserServer.share_requests_refused == 0  # not even asked
    assert not any(m["type"] == "ShareUrlUpdated" for tab in tabs for m in tab.messages)


def test_negative_control_plain_viser_would_request_a_tunnel(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import viser._viser

    monkeypatch.setattr(viser._viser, "ViserTunnel", TunnelRecorder)
    TunnelRecorder.created.clear()
    plain = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        with RawTab(f"ws://127.0.0.1:{plain.get_port()}") as tab:
            tab.send({"type": "ShareUrlRequest"})
            assert TunnelRecorder.created.wait(GUARD_SECONDS)
    finally:
        plain.stop()


# ---- origin, host and token ---------------------------------------------------------------
def test_cross_origin_websocket_and_foreign_host_are_refused(dashboard: Dashboard) -> None:
    port = dashboard.server.get_port()  # type: ignore[union-attr]
    url = f"ws://127.0.0.1:{port}"
    for headers in (
        {"Origin": "http://evil.example"},
        {"Origin": f"http://evil.example:{port}"},
        {"Origin": f"http://localhost:{port + 1}"},
        {"Origin": "null"},
    ):
        with pytest.raises(websockets.InvalidStatus) as refused:
            connect(url, headers)
        assert refused.value.response.status_code == 403
    with connect(url, {"Origin": f"http://127.0.0.1:{port}"}):
        pass  # the page's own origin
    # DNS rebinding: a foreign name that resolves to us is not this server's name.
    assert http_get(port, "/", {"Host": f"evil.example:{port}"}).status == 403
    assert http_get(port, "/", {"Host": f"127.0.0.1:{port}"}).status == 200


@pytest.fixture(scope="module")
def exposed(recordings: Path) -> Iterator[Dashboard]:
    app = Dashboard(
        DashboardConfig(
            host="0.0.0.0",
            port=0,
            source="sliders",
            scene="bare",
            recordings_dir=recordings,
            allowed_origins=("https://proxy.example",),
        )
    )
    app.start()
    try:
        yield app
    finally:
        app.stop()


def test_off_loopback_needs_the_token_on_page_and_websocket(exposed: Dashboard) -> None:
    port = exposed.server.get_port()  # type: ignore[union-attr]
    token = exposed.token
    assert token and exposed.url.endswith(f":{port}/?token={token}")
    url = f"ws://127.0.0.1:{port}"
    for attempt in (url, f"{url}/?token=wrong", f"{url}/?token="):
        with pytest.raises(websockets.InvalidStatus) as refused:
            connect(attempt)
        assert refused.value.response.status_code == 403
    assert http_get(port, "/", {}).status == 403
    page = http_get(port, f"/?token={token}", {})
    assert page.status == 200
    cookie = page.getheader("Set-Cookie") or ""
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    # What a browser does next: the websocket with the cookie the page set.
    with RawTab(url, {"Cookie": cookie.split(";")[0], "Origin": f"http://127.0.0.1:{port}"}) as tab:
        tab.widget("Take control")
    with connect(f"{url}/?token={token}", {"Origin": "https://proxy.example"}):
        pass  # --allow-origin
    with pytest.raises(websockets.InvalidStatus):
        connect(f"{url}/?token={token}", {"Origin": "https://evil.example"})


def test_no_tokenless_mode_off_loopback() -> None:
    from app.dashboard.server import TokenRequiredError, access_policy

    with pytest.raises(TokenRequiredError):
        access_policy("0.0.0.0", None)
    with pytest.raises(TokenRequiredError):
        access_policy("0.0.0.0", "")
    assert access_policy("127.0.0.1", None).token is None


def test_tabs_that_close_at_once_leave_no_ghost_session_or_controller(
    dashboard: Dashboard,
) -> None:
    # viser builds a tab (connect callback) and tears it down (disconnect callback)
    # on separate pool threads: a tab gone before it was built must stay gone.
    port = dashboard.server.get_port()  # type: ignore[union-attr]
    for _ in range(20):
        RawTab(f"ws://127.0.0.1:{port}").close()
    wait_until(lambda: not dashboard.sessions and not dashboard.lock.clients())
    assert dashboard.lock.state.controller_id is None


def test_access_policy_rules() -> None:
    from app.dashboard.access import AccessPolicy

    class Headers(dict):
        def get_all(self, name: str) -> list[str]:
            return [self[name]] if name in self else []

    local = AccessPolicy(loopback=True, token=None, allowed_origins=("http://robot.lab:8080",))
    assert local.refusal("/", Headers(Host="127.0.0.1:8080"), 8080) is None
    assert local.refusal("/", Headers(Host="[::1]:8080"), 8080) is None
    assert (
        local.refusal("/", Headers(Host="localhost:8080", Origin="http://localhost:8080"), 8080)
        is None
    )
    assert "host" in (local.refusal("/", Headers(Host="evil.example:8080"), 8080) or "")
    assert (
        local.refusal("/", Headers(Host="robot.lab:8080", Origin="http://robot.lab:8080"), 8080)
        is None
    )
    assert "origin" in (
        local.refusal("/", Headers(Host="127.0.0.1:8080", Origin="http://127.0.0.1:9999"), 8080)
        or ""
    )
    remote = AccessPolicy(loopback=False, token="s3cret-token")
    assert "token" in (remote.refusal("/", Headers(Host="10.0.0.5:8080"), 8080) or "")
    assert remote.refusal("/?token=s3cret-token", Headers(Host="10.0.0.5:8080"), 8080) is None
    cookie = f"{remote.cookie_name(8080)}=s3cret-token"
    assert remote.refusal("/", Headers(Host="x:8080", Cookie=cookie), 8080) is None
    assert remote.refusal("/", Headers(Host="x:8080", Cookie=cookie + "x"), 8080) is not None
    assert remote.set_cookie("/?token=s3cret-token", 8080).startswith(cookie)


def test_a_slow_open_shows_opening_and_does_not_block_the_tab(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab]
) -> None:
    controller, _ = tabs
    core = dashboard.core
    assert core is not None
    start = controller.mark()
    controller.set_value("Custom", "lsl:NoSuchStream")  # LSL looks for it for 5 s
    controller.click("Open custom source")
    controller.wait_for(
        lambda m: (
            m["type"] == "GuiUpdateMessage"
            and "Opening **lsl:NoSuchStream**" in str(m["updates"].get("_markdown"))
        ),
        start,
    )
    # While it is being looked for, the same tab still drives the hand.
    target = "FDMS MFFFF" if core.selection != "fdms:MFFFF" else "FDMS MMMMM"
    controller.set_value("Synergy", target)
    wait_until(lambda: core.selection == f"fdms:{target[5:]}")
    assert dashboard.opener.opening == "lsl:NoSuchStream"
    controller.notification("Cannot open lsl:NoSuchStream", start)
    assert str(core.source_spec) != "lsl:NoSuchStream"


def test_listeners_off_loopback_warn() -> None:
    from app.streams.exposure import output_exposure_warning, source_exposure_warning
    from app.streams.spec import parse_source_spec

    for spec in ("udp:0.0.0.0:9000", "cyberglove-wifi:0.0.0.0:49500", "udp:[::]:9000"):
        warning = source_exposure_warning(parse_source_spec(spec))
        assert warning is not None and "listens on" in warning, spec
    for spec in ("udp:9000", "udp:127.0.0.1:9000", "cyberglove-wifi:49500", "synthetic:switch"):
        assert source_exposure_warning(parse_source_spec(spec)) is None, spec
    assert "every network interface" in (output_exposure_warning("lsl:HandTarget") or "")
    assert output_exposure_warning("udp:127.0.0.1:9001") is None


def test_widgets_in_a_hidden_folder_are_refused(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab]
) -> None:
    """The Replay folder is hidden while nothing is replayed; its widgets are visible
    themselves, so a gate that read only the widget's own flag let the controller set
    them (scratch/review-security/gate_battery.py). Shown, they pass again."""
    from app.dashboard.panels.timeline import ReplayPanel

    controller, _ = tabs
    session = dashboard.sessions[min(dashboard.sessions)]
    (replay,) = [p for p in session.panels if isinstance(p, ReplayPanel)]
    assert not replay.gui_folder.visible and replay.gui_timeline.visible
    step = controller.widget("Step", "GuiButtonGroupMessage")["props"]["options"][-1]
    for label, value, kind in [
        ("Time (s)", 0.5, "GuiSliderMessage"),
        ("Step", step, "GuiButtonGroupMessage"),
        ("Ghost shows", "hand as recorded", "GuiDropdownMessage"),
    ]:
        start = controller.mark()
        controller.set_value(label, value, kind)
        controller.notification(f"{label}: it is hidden", start)
    assert replay.gui_timeline.value == 0.0  # viser never stored the refused value
    replay.gui_folder.visible = True  # what a replay does: the same widgets now pass
    try:
        refused = dashboard.gate.refused
        controller.set_value("Time (s)", 0.5, "GuiSliderMessage")
        wait_until(lambda: replay.gui_timeline.value == 0.5)
        assert dashboard.gate.refused == refused
    finally:
        replay.gui_folder.visible = False

"""What a tab may replay: only recordings in the recordings directory (plus those given
with ``fdms serve --allow-recordings-from``), with links and ``..`` resolved.

The files outside are valid recordings, so only the directory check can refuse them;
the same files opened from inside, through a link that stays inside, or from an allowed
directory do replay (the positive controls). Every attack goes over a real loopback
websocket from a raw tab; the last test runs a real ``fdms serve`` process.
"""

from __future__ import annotations

import os
import shutil
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from dashboard_fixtures import wait_until
from fdms_cli import fdms_serve, run_fdms
from raw_tab import RawTab
from test_dashboard_rebinding import page_status, upgrade_status

from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig

# From dashboard_fixtures (a plugin of the whole suite, tests/conftest.py): tabs (over this module's dashboard)

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_RECORDING = ROOT / "recordings" / "sample-switch.mcap"  # a valid, replayable file


@pytest.fixture(scope="module")
def places(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("scope")
    places = {name: base / name for name in ("recordings", "outside", "extra")}
    for folder in places.values():
        folder.mkdir()
    shutil.copyfile(SAMPLE_RECORDING, places["recordings"] / "inside.mcap")
    shutil.copyfile(SAMPLE_RECORDING, places["outside"] / "secret.mcap")
    shutil.copyfile(SAMPLE_RECORDING, places["extra"] / "allowed.mcap")
    (places["recordings"] / "link-out.mcap").symlink_to(places["outside"] / "secret.mcap")
    (places["recordings"] / "link-in.mcap").symlink_to("inside.mcap")
    (places["recordings"] / "dir-out").symlink_to(places["outside"])
    return places


@pytest.fixture(scope="module")
def recordings(places: dict[str, Path]) -> Path:
    return places["recordings"]


@pytest.fixture(scope="module")
def dashboard(places: dict[str, Path]) -> Iterator[Dashboard]:
    app = Dashboard(
        DashboardConfig(
            port=0,
            source="sliders",
            scene="bare",
            recordings_dir=places["recordings"],
            allow_recordings_from=(places["extra"],),
        )
    )
    app.start()
    try:
        yield app
    finally:
        app.stop()


def _open_custom(tab: RawTab, spec: str) -> int:
    """Type ``spec`` in Custom and open it; returns the mark before, to wait from."""
    start = tab.mark()
    tab.set_value("Custom", spec)
    tab.click("Open custom source")
    return start


def _escapes(places: dict[str, Path]) -> list[tuple[str, str]]:
    recordings, outside = places["recordings"], places["outside"]
    return [
        (f"recording:{outside}/secret.mcap", "is outside"),  # any path, typed in Custom
        ("recording:/etc/passwd", "is outside"),
        (f"recording:{recordings}/../outside/secret.mcap", "is outside"),
        (f"recording:{os.path.relpath(outside / 'secret.mcap')}?speed=2", "is outside"),
        (f"recording:{recordings}/link-out.mcap", "links outside"),  # a link in the dir
        (f"recording:{recordings}/dir-out/secret.mcap", "links outside"),
        (f"recording:{places['extra']}/../outside/secret.mcap", "is outside"),
    ]


def test_recordings_outside_are_refused_whatever_the_path(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], places: dict[str, Path]
) -> None:
    controller, _ = tabs
    core = dashboard.core
    assert core is not None
    for spec, why in _escapes(places):
        start = _open_custom(controller, spec)
        note = controller.notification("outside the recordings directory", start)
        assert why in note["props"]["body"] and "\n" not in note["props"]["body"], spec
        assert str(core.source_spec) == "sliders" and core.replay is None, spec


def test_a_listed_link_out_is_refused_from_the_source_list_and_the_sessions(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], recordings: Path
) -> None:
    controller, _ = tabs
    core = dashboard.core
    assert core is not None
    link = f"recording:{recordings / 'link-out.mcap'}"
    assert link in controller.widget("Source")["props"]["options"]  # listed: a name in the dir
    start = controller.mark()
    controller.set_value("Source", link)
    controller.notification("links outside the recordings directory", start)
    start = controller.mark()
    controller.set_value("Sessions", "link-out.mcap")
    controller.click("Replay session")
    controller.notification("links outside the recordings directory", start)
    assert str(core.source_spec) == "sliders" and core.replay is None


def test_recordings_inside_and_from_allowed_directories_replay(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab], places: dict[str, Path]
) -> None:
    controller, _ = tabs
    core = dashboard.core
    assert core is not None
    for spec in (
        f"recording:{places['recordings']}/inside.mcap",
        f"recording:{places['recordings']}/link-in.mcap",  # a link that stays inside
        f"recording:{places['extra']}/allowed.mcap?speed=2",  # --allow-recordings-from
        "sliders",
    ):
        # Each through Custom: the Source list can be redrawn while a click on it arrives.
        _open_custom(controller, spec)
        wait_until(
            lambda spec=spec: (
                str(core.source_spec) == spec
                and (core.replay is not None) == spec.startswith("recording:")
                and dashboard.opener.opening is None  # done: the next open may start
            )
        )


def test_the_command_line_still_reads_any_path(places: dict[str, Path]) -> None:
    # The restriction is what a tab can make the server read, not the user's own files.
    secret = places["outside"] / "secret.mcap"
    result = run_fdms("project", "--source", f"recording:{secret}?speed=4", "--seconds", "0.5")
    assert result.returncode == 0, result.stderr


def test_allow_recordings_from_must_be_a_directory(tmp_path: Path) -> None:
    result = run_fdms("serve", "--allow-recordings-from", str(tmp_path / "none"))
    assert result.returncode == 2
    assert (
        result.stderr.strip()
        .splitlines()[-1]
        .endswith(f"--allow-recordings-from {tmp_path / 'none'}: not a directory")
    )


def _wait_until_listed(tab: RawTab) -> None:
    """viser sends a tab its widgets while the dashboard builds it, and drops what the
    tab sends until it is listed (the in-process tests wait on ``dashboard.sessions``).
    From outside: probe with a refused value until the refusal comes back."""
    tab.widget("Load preset")  # the last input of the last panel with inputs (Presets)
    pause = threading.Event()
    while True:
        start = tab.mark()
        tab.set_value("Trace finger", "Bogus")
        for _ in range(100):
            if any(m["type"] == "NotificationShowMessage" for m in tab.messages[start:]):
                return
            pause.wait(0.01)


def test_fdms_serve_process_scope_and_host_check(places: dict[str, Path], tmp_path: Path) -> None:
    """A real ``fdms serve``: its own recordings/ and one --allow-recordings-from
    directory replay, a path outside is refused, and a rebinding Host gets 403."""
    work = tmp_path / "work"
    shutil.copytree(places["recordings"], work / "recordings", symlinks=True)
    argv = ["--scene", "bare", "--source", "sliders", "--port", "0"]
    argv += ["--allow-recordings-from", str(places["extra"])]
    outside = os.path.relpath(places["outside"] / "secret.mcap", work)
    with fdms_serve(*argv, cwd=work, log=tmp_path / "stderr.txt") as line:
        port = int(line.split("http://127.0.0.1:", 1)[1].split()[0])
        assert page_status(port, f"127.attacker.example:{port}", None) == 403
        assert (
            upgrade_status(port, f"127.0.0.1.nip.io:{port}", f"http://127.0.0.1.nip.io:{port}")
            == 403
        )
        with RawTab(f"ws://127.0.0.1:{port}") as tab:
            _wait_until_listed(tab)
            source = tab.widget("Source")["uuid"]
            for spec in (
                "recording:recordings/inside.mcap",
                f"recording:{places['extra']}/allowed.mcap",
            ):
                start = _open_custom(tab, spec)
                tab.wait_for(
                    lambda m, spec=spec: (
                        m["type"] == "GuiUpdateMessage"
                        and m["uuid"] == source
                        and m["updates"].get("value") == spec
                    ),
                    start,
                )
            for spec in ("recording:recordings/link-out.mcap", f"recording:{outside}"):
                start = _open_custom(tab, spec)
                tab.notification("outside the recordings directory", start)

"""The dashboard server without a browser: where it binds, what it refuses, no share tunnel."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
import viser
from fdms_cli import ROOT, run_fdms
from test_dashboard_wire import listening_addresses, receive_until

from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig
from app.dashboard.server import (
    PortInUseError,
    ServerBindError,
    ensure_port_free,
    exposure_warning,
    is_loopback_host,
    start_viser,
)


@pytest.fixture(scope="module")
def dashboard() -> Iterator[Dashboard]:
    # Any attempt to open viser's public share tunnel fails the whole module.
    original = viser.ViserServer.request_share_url

    def refuse(self: viser.ViserServer, *args: object, **kwargs: object) -> None:
        raise AssertionError("the dashboard must never request a share URL")

    viser.ViserServer.request_share_url = refuse  # type: ignore[method-assign]
    app = Dashboard(DashboardConfig(port=0, source="sliders", scene="bare"))
    try:
        app.start()
        yield app
    finally:
        app.stop()
        viser.ViserServer.request_share_url = original  # type: ignore[method-assign]


def test_binds_loopback_only_by_default(dashboard: Dashboard) -> None:
    assert dashboard.server is not None
    port = dashboard.server.get_port()
    assert listening_addresses(port) == {"127.0.0.1"}
    assert dashboard.url == f"http://127.0.0.1:{port}"


def test_share_button_hidden_for_every_client(dashboard: Dashboard) -> None:
    assert dashboard.server is not None
    theme = receive_until(
        dashboard.server.get_port(), lambda m: m["type"] == "ThemeConfigurationMessage"
    )
    assert theme["show_share_button"] is False


def test_scene_has_one_node_per_drawn_body(dashboard: Dashboard) -> None:
    assert dashboard.sim is not None
    sync = dashboard.scene_sync
    assert sync.node_count == len(set(sync.body_ids.tolist()))
    assert sync.node_count < sum(len(m.geom_ids) for m in sync.meshes) + 1


def test_busy_port_is_refused_not_moved() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(PortInUseError, match=f"port {port}"):
            ensure_port_free("127.0.0.1", port)
        with pytest.raises(PortInUseError):
            start_viser("127.0.0.1", port)


def test_an_address_this_machine_lacks_is_refused_on_port_0_too() -> None:
    # 192.0.2.0/24 is TEST-NET-1 (RFC 5737): never an address of this machine.
    for port in (0, 18765):
        with pytest.raises(ServerBindError, match="cannot bind 192.0.2.7"):
            ensure_port_free("192.0.2.7", port)
    ensure_port_free("127.0.0.1", 0)  # the OS picks a free port: nothing to refuse


def _fdms(*args: str) -> subprocess.CompletedProcess[str]:
    return run_fdms(*args, env={**os.environ, "PYTHONUNBUFFERED": "1"})


def test_cli_busy_port_exits_1_with_one_line() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = _fdms("serve", "--scene", "bare", "--port", str(port))
    assert result.returncode == 1, result.stderr  # a runtime failure, not bad input
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    assert errors == [
        f"fdms serve: error: port {port} on 127.0.0.1 is already in use; "
        "stop the other server or pick another port with --port"
    ]


def test_cli_warns_for_non_loopback_host() -> None:
    # A busy port makes the command stop right after the warning.
    with socket.socket() as taken:
        taken.bind(("0.0.0.0", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = _fdms("serve", "--scene", "bare", "--host", "0.0.0.0", "--port", str(port))
    assert result.returncode == 1
    assert "anyone who has that URL can take control" in result.stderr


def _sample_copy(folder: Path) -> Path:
    """A recording in ``folder`` (the run's working directory), as a user's own."""
    copy = folder / "s.mcap"
    shutil.copyfile(Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap", copy)
    return copy


@pytest.mark.parametrize(
    ("source", "code", "said"),
    [
        ("recording:s.mcap?speed=9", 2, "option speed=9 of recording out of range"),
        ("recording:missing.mcap", 2, "missing.mcap: cannot open"),
        ("synthetic:grasps?seed=-1", 2, "option seed=-1 of synthetic"),
        # docs/camera.md: one line, exit 1 (no /dev/video63 on a test machine).
        ("camera:63", 1, "camera:63: "),
    ],
)
def test_cli_bad_start_source_fails_before_the_server_starts(
    source: str, code: int, said: str, tmp_path: Path
) -> None:
    """The source is opened before the server binds: its one line and no viser banner
    (whose URL would never be served); before, the banner came first."""
    _sample_copy(tmp_path)
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(ROOT)}
    result = run_fdms("serve", "--port", "0", "--source", source, cwd=tmp_path, env=env)
    assert result.returncode == code, result.stderr
    assert result.stdout == ""  # no banner, no "fdms dashboard:" line
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and said in lines[0], result.stderr


def test_cli_bad_start_source_on_a_busy_port_is_the_sources_error(tmp_path: Path) -> None:
    _sample_copy(tmp_path)
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(ROOT)}
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        source = "recording:s.mcap?speed=9"
        result = run_fdms("serve", "--port", port, "--source", source, cwd=tmp_path, env=env)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [
        "fdms serve: error: option speed=9 of recording out of range [0.25, 4.0]"
    ]


def test_cli_bad_scene_exits_2() -> None:
    result = _fdms("serve", "--scene", "moon")
    assert result.returncode == 2
    assert "unknown scene 'moon'" in result.stderr


def test_loopback_detection() -> None:
    assert is_loopback_host("127.0.0.1")
    assert is_loopback_host("::1")
    assert is_loopback_host("localhost")
    assert not is_loopback_host("0.0.0.0")
    assert not is_loopback_host("::")
    assert exposure_warning("127.0.0.1", 8080) is None
    warning = exposure_warning("0.0.0.0", 8080)
    assert warning is not None and "0.0.0.0:8080" in warning


def test_db_and_task_files_are_loaded_before_binding(tmp_path) -> None:
    from app.dashboard.setup import load_inputs
    from synergies.database import SynergyDatabase
    from synergies.errors import FdmsError

    db_path = SynergyDatabase.build_default().save(tmp_path / "db")
    task = tmp_path / "task.yaml"
    task.write_text(
        "task: poke\nphases:\n  - {name: reach, synergy: grasp, pcs: 1}\n"
        "  - {name: poke, synergy: 'fdms:FMFFF', pcs: 1}\n"
    )
    inputs = load_inputs(DashboardConfig(db_path=db_path, task_path=task))
    assert inputs.plan.task == "poke" and len(inputs.plan.phases) == 2
    assert "fdms:MMFFF" in inputs.database.names
    with pytest.raises(FdmsError, match="no such task file"):
        load_inputs(DashboardConfig(task_path=tmp_path / "missing.yaml"))
    with pytest.raises(FdmsError, match="unknown source kind"):
        load_inputs(DashboardConfig(source="telepathy"))

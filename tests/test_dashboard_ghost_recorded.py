"""A replayed recording whose /hand/target is malformed (a string, 3 numbers, NaN) is a
valid MCAP of JSON objects: it passes validation. With the ghost at "hand as recorded"
the shared view loop must go on for every tab (the scene and the panels), the bad frames
are left out, and the controller is told once. Real files, a real dashboard, raw tabs
over loopback websockets."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from dashboard_fixtures import wait_until
from mcap.writer import CompressionType, Writer

from app.dashboard.app import Dashboard
from app.dashboard.panels.timeline import ReplayPanel
from app.mcapfile.scan import read_mcap
from app.mcapfile.schemas import HAND_TARGET
from app.streams.sources.recording import ReplaySource

# From dashboard_fixtures (a plugin of the whole suite, tests/conftest.py): tabs (over this module's dashboard)

SAMPLE = Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap"
BAD = {"text": "not numbers", "short": [0.1, 0.2, 0.3], "nan": [float("nan")] * 10}


def hostile_copy(path: Path, position: object) -> Path:
    """The sample with every /hand/target position replaced (the rest as recorded)."""
    raw = read_mcap(SAMPLE)
    with open(path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="", library=raw.library)
        schemas = {
            sid: writer.register_schema(s.name, s.encoding, s.data)
            for sid, s in raw.schemas.items()
        }
        channels = {
            c.topic: writer.register_channel(
                c.topic, c.message_encoding, schemas.get(c.schema_id, 0), c.metadata
            )
            for c in raw.channels.values()
        }
        for m in raw.messages:
            data = m.data
            if m.topic == HAND_TARGET:
                data = json.dumps({**json.loads(data), "position": position}).encode()
            writer.add_message(
                channels[m.topic], log_time=m.log_time, publish_time=m.publish_time, data=data
            )
        for name, entries in raw.metadata.items():
            writer.add_metadata(name, entries)
        for a in raw.attachments:
            writer.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
        writer.finish()
    return path


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("recordings")
    for kind, position in BAD.items():
        hostile_copy(folder / f"bad-{kind}.mcap", position)
    return folder


@pytest.mark.parametrize("kind", list(BAD))
def test_a_malformed_recorded_target_is_left_out_and_named(recordings: Path, kind: str) -> None:
    source = ReplaySource(recordings / f"bad-{kind}.mcap", playing=False)
    try:
        frame = source.recorded_frame(0, joints=10)
        assert frame is not None and frame.target is None and frame.posture is not None
        assert frame.problem == (
            f"sample 0: recorded {HAND_TARGET} position is not 10 finite numbers; left out"
        )
        assert source.bad_frames == 1
        good = ReplaySource(SAMPLE, playing=False)
        try:  # the positive control: the sample's own targets come through
            assert good.recorded_frame(0, joints=10).target.shape == (10,)  # type: ignore[union-attr]
            assert good.recorded_frame(0, joints=9).target is None  # type: ignore[union-attr]
        finally:
            good.close()
    finally:
        source.close()


def test_the_view_loop_goes_on_for_every_tab_and_the_controller_is_told_once(
    dashboard: Dashboard, tabs, recordings: Path
) -> None:
    controller, viewer = tabs
    start = controller.mark()
    controller.set_value("Custom", f"recording:{recordings / 'bad-text.mcap'}?loop=1")
    controller.click("Open custom source")
    wait_until(lambda: dashboard.core.replay is not None)  # type: ignore[union-attr]
    # "Ghost shows" sits in the Replay folder, which the gate keeps closed until the
    # panel shows it for the replay (a tick later): set it only then.
    session = dashboard.sessions[min(dashboard.sessions)]
    (panel,) = [p for p in session.panels if isinstance(p, ReplayPanel)]
    wait_until(lambda: panel.gui_folder.visible)
    controller.set_value("Ghost hand", True, "GuiCheckboxMessage")
    controller.set_value("Ghost shows", "hand as recorded", "GuiDropdownMessage")
    replay = dashboard.core.replay  # type: ignore[union-attr]
    wait_until(lambda: replay.bad_frames >= 3)
    errors = dashboard.loop_errors
    told = controller.notification("is not 10 finite numbers", start)
    assert told["props"]["title"] == "Ghost hand"
    # The viewer keeps getting its panel updates and scene frames (before: none, and
    # an error each iteration)
    mark = viewer.mark()
    viewer.scene_rate(120)
    with viewer._changed:
        updates = [m for m in viewer.messages[mark:] if m["type"] == "GuiUpdateMessage"]
    assert updates, "no panel update while the ghost replays a malformed recording"
    assert dashboard.loop_errors == errors == 0
    with controller._changed:
        notes = [
            m
            for m in controller.messages[start:]
            if m["type"] == "NotificationShowMessage" and "finite numbers" in str(m)
        ]
    assert len(notes) == 1 and replay.bad_frames > 3  # told once, however many frames
    controller.set_value("Ghost shows", "unprojected input", "GuiDropdownMessage")

"""The live Foxglove view: ``fdms serve --foxglove`` and ``fdms project --out foxglove:``.

Real processes on loopback, free ports (port 0, read back from the process's own
output), and a websocket client written from the Foxglove WebSocket protocol
(``tests/foxglove_ws.py``), not the SDK: it sees the advertised channels, subscribes,
decodes the message-data frames and checks the JSON against the advertised schemas.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import jsonschema
import pytest

from app.mcapfile.reader import load_recording
from app.mcapfile.schemas import (
    ARM_POSE,
    EVENTS,
    FRAME_TRANSFORMS,
    GLOVE_CALIBRATED,
    GLOVE_RAW,
    HAND_POSTURE,
    HAND_TARGET,
    SCENE,
    SIM_JOINT_STATE,
    SYNERGY_COORDS,
    TOPICS,
    topic_schema,
)
from app.recording.feed import Feeds
from app.recording.live_foxglove import FoxgloveLive
from app.recording.recorder import Recorder
from app.streams.pipeline import Pipeline
from app.streams.registry import open_source
from synergies.database import SynergyDatabase
from synergies.hand import HAND, JOINTS
from synergies.switching import SynergySwitcher
from tests.fdms_cli import run_fdms
from tests.foxglove_ws import GUARD_SECONDS, FoxgloveClient, stalled_client
from tests.glove_loop import wait_for

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
PIPELINE_TOPICS = [GLOVE_RAW, GLOVE_CALIBRATED, HAND_POSTURE, HAND_TARGET, SYNERGY_COORDS]
SIM_TOPICS = [SIM_JOINT_STATE, ARM_POSE, FRAME_TRANSFORMS, SCENE]
URL = re.compile(r"(ws://127\.0\.0\.1:\d+)")


class Child:
    """An ``fdms`` process whose stdout and stderr are read into lists as they come."""

    def __init__(self, *args: str, env: dict[str, str] | None = None) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "app.cli", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env or ENV,
            cwd=ROOT,
        )
        self.out: list[str] = []
        self.err: list[str] = []
        self._readers = [
            threading.Thread(target=self._read, args=(self.proc.stdout, self.out), daemon=True),
            threading.Thread(target=self._read, args=(self.proc.stderr, self.err), daemon=True),
        ]
        for reader in self._readers:
            reader.start()

    @staticmethod
    def _read(stream, lines: list[str]) -> None:
        for line in stream:
            lines.append(line)

    def url(self, lines: list[str], prefix: str) -> str:
        def found() -> bool:
            return self.proc.poll() is not None or any(line.startswith(prefix) for line in lines)

        assert wait_for(found, GUARD_SECONDS), "".join(self.err)
        line = next((line for line in lines if line.startswith(prefix)), None)
        assert line is not None, "".join(self.err)
        match = URL.search(line)
        assert match, line
        return match.group(1)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(GUARD_SECONDS)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            for reader in self._readers:
                reader.join()


def _check_advertised(client: FoxgloveClient) -> None:
    """Every channel of a recording, with the recording's schema and encoding."""
    assert client.wait(lambda c: set(TOPICS) <= set(c.topics())), client.ops
    info = next(op for op in client.ops if op["op"] == "serverInfo")
    assert info["capabilities"] == []  # read only: no publish, services, parameters
    advertised = client.topics()
    for topic in TOPICS:
        channel, spec = advertised[topic], topic_schema(topic)
        assert channel["encoding"] == "json"
        assert channel["schemaEncoding"] == "jsonschema"
        assert channel["schemaName"] == spec.name
        assert json.loads(channel["schema"]) == spec.schema


def _decoded(client: FoxgloveClient, topic: str) -> list[dict]:
    """The topic's messages as JSON, each valid against the schema it was advertised with."""
    schema = json.loads(client.topics()[topic]["schema"])
    payloads = [message.json() for message in client.received(topic)]
    for payload in payloads:
        jsonschema.validate(payload, schema)
    return payloads


def _received_all(topics: list[str]):
    return lambda c: all(c.received(topic) for topic in topics)


def test_serve_publishes_the_recordings_channels_live_and_is_read_only() -> None:
    child = Child("serve", "--port", "0", "--foxglove", "0", "--source", "synthetic:grasps")
    try:
        client = FoxgloveClient(child.url(child.out, "fdms foxglove:"))
        assert client.subprotocol == "foxglove.sdk.v1"
        _check_advertised(client)
        client.subscribe(list(TOPICS))
        wanted = [*PIPELINE_TOPICS, *SIM_TOPICS, EVENTS]
        assert client.wait(_received_all(wanted)), {t: len(client.received(t)) for t in wanted}

        target = _decoded(client, HAND_TARGET)[-1]
        assert target["name"] == list(JOINTS) and len(target["position"]) == len(JOINTS)
        assert target["synergy"] == "grasp" and target["pcs"] == 2
        raw = _decoded(client, GLOVE_RAW)[-1]
        assert raw["kind"] == "raw" and len(raw["position"]) == len(raw["name"]) == 22
        joints = _decoded(client, SIM_JOINT_STATE)[-1]
        assert len(joints["hand_position"]) == len(JOINTS) and joints["task"] == "switch"
        frames = {t["child_frame_id"] for t in _decoded(client, FRAME_TRANSFORMS)[-1]["transforms"]}
        entities = {e["id"] for e in _decoded(client, SCENE)[0]["entities"]}
        assert "palm" in frames and "palm" in entities  # the 3D panel can place the hand
        assert _decoded(client, ARM_POSE)[-1]["frame_id"] == "world"
        first_event = _decoded(client, EVENTS)[0]
        assert first_event["type"] == "synergy_switch" and first_event["detail"]["initial"]
        for payload in _decoded(client, SYNERGY_COORDS) + _decoded(client, HAND_POSTURE):
            assert isinstance(payload["order"], int)
        now = time.time_ns()  # log times are the wall clock, as in a recording
        assert all(abs(m.log_time - now) < 600e9 for m in client.received(HAND_TARGET))

        # A client that tries to publish, call a service or touch parameters is refused.
        refusals = sum(op["op"] == "status" for op in client.ops)
        client.send(
            {
                "op": "advertise",
                "channels": [
                    {"id": 1, "topic": "/hand/target", "encoding": "json", "schemaName": "x"}
                ],
            }
        )
        client.send(b"\x01" + (1).to_bytes(4, "little") + b'{"position": [9, 9]}')
        client.send({"op": "getParameters", "parameterNames": []})
        client.send({"op": "setParameters", "parameters": [{"name": "pcs", "value": 9}]})
        client.send(
            b"\x02"
            + (1).to_bytes(4, "little")
            + (1).to_bytes(4, "little")
            + b"\x04\x00\x00\x00json{}"
        )
        assert client.wait(lambda c: sum(op["op"] == "status" for op in c.ops) >= refusals + 4), (
            client.ops
        )
        statuses = [op for op in client.ops if op["op"] == "status"]
        assert all(op["level"] == 2 for op in statuses), statuses  # errors, every one
        assert any("clientPublish" in op["message"] for op in statuses)
        assert any("parameters" in op["message"] for op in statuses)
        assert set(client.topics()) == set(TOPICS)  # nothing new was advertised
        # ... and the view goes on: the hand target still streams, from the pipeline.
        seen = len(client.received(HAND_TARGET))
        assert client.wait(lambda c: len(c.received(HAND_TARGET)) > seen + 10)
        assert all(t["pcs"] == 2 for t in _decoded(client, HAND_TARGET))
        client.close()
    finally:
        code = child.stop()
    err = "".join(child.err)
    assert code == 0, err
    assert "Traceback" not in err, err


def test_project_out_foxglove_publishes_the_pipeline_channels() -> None:
    child = Child("project", "--source", "synthetic:grasps", "--out", "foxglove:0")
    try:
        client = FoxgloveClient(child.url(child.err, "fdms project: foxglove live view on"))
        _check_advertised(client)  # all of them, like a recording without a scene
        client.subscribe([*PIPELINE_TOPICS, EVENTS])
        assert client.wait(_received_all([*PIPELINE_TOPICS, EVENTS]))
        assert client.wait(lambda c: len(c.received(HAND_TARGET)) >= 20)
        targets = _decoded(client, HAND_TARGET)
        coords = {c["t"]: c for c in _decoded(client, SYNERGY_COORDS)}
        for target in targets:
            assert target["synergy"] == "grasp" and len(target["position"]) == len(JOINTS)
            if target["t"] in coords:  # one step: the target, then its coordinates
                assert coords[target["t"]]["order"] == target["order"] + 1
        assert [t["t"] for t in targets] == sorted(t["t"] for t in targets)
        event = _decoded(client, EVENTS)[0]
        assert event["type"] == "synergy_switch" and event["detail"]["synergy"] == "grasp"
        client.close()
    finally:
        code = child.stop()
    err = "".join(child.err)
    assert code == 128 + signal.SIGTERM, err
    assert json.loads(child.out[-1])["summary"]["accepted"] >= 20
    assert "Traceback" not in err


def test_without_the_sdk_foxglove_is_one_line_naming_the_extra(tmp_path: Path) -> None:
    # A package that shadows the SDK and fails to import, as when it is not installed.
    shadow = tmp_path / "foxglove"
    shadow.mkdir()
    (shadow / "__init__.py").write_text("raise ImportError(\"No module named 'foxglove'\")\n")
    env = {**ENV, "PYTHONPATH": os.pathsep.join([str(ROOT), str(tmp_path)])}
    for args in (
        ("serve", "--port", "0", "--foxglove"),
        ("project", "--source", "synthetic:grasps", "--out", "foxglove:0", "--seconds", "1"),
    ):
        done = run_fdms(*args, env=env, cwd=ROOT, timeout=GUARD_SECONDS)
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and "pip install -e .[foxglove]" in lines[0], done.stderr
        assert done.stdout == ""


def test_a_busy_foxglove_port_is_one_line_exit_1() -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        done = run_fdms("project", "--out", f"foxglove:{port}", cwd=ROOT, timeout=GUARD_SECONDS)
    assert done.returncode == 1, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"127.0.0.1:{port}" in lines[0] and "in use" in lines[0], lines


def test_a_bad_foxglove_address_is_exit_2() -> None:
    done = run_fdms("serve", "--foxglove", "127.0.0.1:99999", cwd=ROOT, timeout=GUARD_SECONDS)
    assert done.returncode == 2 and "99999" in done.stderr, done.stderr


@pytest.fixture(scope="module")
def database() -> SynergyDatabase:
    return SynergyDatabase.build_default()


def test_the_live_view_carries_what_the_recording_holds(database, tmp_path: Path) -> None:
    """One live loop feeding a recording and the view: the same messages on both,
    and nothing built for the view while nobody watches."""
    live = FoxgloveLive(port=0)
    live.start()
    recorder = Recorder()
    path = recorder.start(tmp_path / "both.mcap")
    feeds = Feeds(recorder, live)
    source = open_source("synthetic:grasps?realtime=0&invalid=0")
    switcher = SynergySwitcher(database, "grasp", pcs=2, posture=HAND.flat_posture())
    pipeline = Pipeline.for_source(source, switcher)
    try:
        unwatched: list = []

        def twenty_steps() -> bool:
            unwatched.extend(feeds.process(pipeline, source))
            return len(unwatched) >= 20

        assert wait_for(twenty_steps)
        assert not live.watched
        client = FoxgloveClient(live.url)
        _check_advertised(client)
        client.subscribe([HAND_TARGET, SYNERGY_COORDS, EVENTS])
        assert wait_for(lambda: live.watched)

        def fifty_arrived() -> bool:
            feeds.process(pipeline, source, max_items=5)  # the live loop, a step at a time
            return len(client.received(HAND_TARGET)) >= 50

        assert wait_for(fifty_arrived, GUARD_SECONDS)
    finally:
        source.close()
        recorder.stop()
        live.stop()
    recorded = {m["t"]: m for m in load_recording(path)[HAND_TARGET].messages}
    live_targets = _decoded(client, HAND_TARGET)
    assert min(t["t"] for t in live_targets) > unwatched[-1].t
    for target in live_targets:
        mine, theirs = dict(target), dict(recorded[target["t"]])
        mine.pop("order"), theirs.pop("order")
        assert mine == theirs
    events = _decoded(client, EVENTS)
    assert events[0]["type"] == "synergy_switch" and events[0]["detail"]["initial"]
    # The view's first message ever is that event: nothing was built while unwatched.
    assert events[0]["order"] == 0
    client.close()


def test_a_client_that_never_reads_holds_up_nobody() -> None:
    """30 MB published past a client that subscribed to everything and reads nothing: a
    reading client gets every message and the feed drops none (the SDK drops the
    oldest in the stalled client's own queue)."""
    live = FoxgloveLive(port=0)
    live.start()
    try:
        reader = FoxgloveClient(live.url)
        _check_advertised(reader)
        stalled = stalled_client(live.port, list(reader.channels))
        reader.subscribe([FRAME_TRANSFORMS])
        assert wait_for(lambda: live.watched)
        frame = {
            "timestamp": {"sec": 1, "nsec": 0},
            "parent_frame_id": "world",
            "child_frame_id": "palm",
            "translation": {"x": 0.1, "y": 0.2, "z": 0.3},
            "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        }
        big = {"transforms": [frame] * 200}  # ~30 kB, a large /tf
        sent = 0
        for _ in range(10):  # in steps the feed's queue always holds
            for _ in range(100):
                live.record(FRAME_TRANSFORMS, big)
            sent += 100
            assert reader.wait(lambda c, n=sent: len(c.received(FRAME_TRANSFORMS)) >= n)
        assert len(reader.received(FRAME_TRANSFORMS)) == sent
        assert live.dropped == 0 and sent * len(reader.received(FRAME_TRANSFORMS)[0].data) > 25e6
        stalled.close()
        reader.close()
    finally:
        live.stop()


def test_the_dashboard_records_and_publishes_from_one_live_loop(tmp_path: Path) -> None:
    """``fdms serve --foxglove`` while recording: the Record button's file and the view
    carry the same hand targets and joint states (one live loop, ``Feeds``)."""
    from app.dashboard.app import Dashboard
    from app.dashboard.config import DashboardConfig
    from app.mcapfile.metadata import SessionInfo

    app = Dashboard(
        DashboardConfig(
            port=0,
            scene="bare",
            source="synthetic:grasps",
            recordings_dir=tmp_path,
            foxglove=("127.0.0.1", 0),
        )
    )
    app.start()
    try:
        assert app.foxglove is not None
        client = FoxgloveClient(app.foxglove.url)
        _check_advertised(client)
        client.subscribe([HAND_TARGET, SIM_JOINT_STATE])
        path = app.recorder.start(None, SessionInfo(scene="bare"), directory=tmp_path)
        assert client.wait(
            lambda c: min(len(c.received(HAND_TARGET)), len(c.received(SIM_JOINT_STATE))) >= 60
        )
        assert app.recorder.stop().error is None
    finally:
        app.stop()
    recording = load_recording(path)
    for topic in (HAND_TARGET, SIM_JOINT_STATE):
        recorded = {m["t"]: m for m in recording[topic].messages}
        both = [m for m in _decoded(client, topic) if m["t"] in recorded]
        assert len(both) >= 20, topic
        for live_message in both:
            mine, theirs = dict(live_message), dict(recorded[live_message["t"]])
            mine.pop("order"), theirs.pop("order")
            assert mine == theirs, topic
    client.close()

"""Foxglove sees a recording in 3D: /scene once, /tf per frame, all on the log-time clock,
every foxglove.* message valid under Foxglove's own published JSON schemas."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

import app.recording.feed as feed_module
from app.mcapfile.errors import CorruptRecordingError
from app.mcapfile.foxglove import time_payload
from app.mcapfile.metadata import SessionInfo
from app.mcapfile.reader import load_recording
from app.mcapfile.schemas import (
    ARM_POSE,
    FRAME_TRANSFORMS,
    HAND_TARGET,
    SCENE,
    SCHEMAS,
    SIM_JOINT_STATE,
)
from app.recording.messages import pose_payload
from app.recording.recorder import Recorder
from app.recording.reprojection import reproject
from app.sim.simulation import Simulation
from synergies.database import SynergyDatabase
from synergies.hand import HAND

SCHEMA_DIR = Path(__file__).parent / "data" / "foxglove"
OLD_LAYOUT = Path(__file__).parent / "data" / "recording-v1" / "old-layout.mcap"


def strict(schema: dict) -> dict:
    """Foxglove's schema with every property required and no other allowed: a message
    then has to carry every field of its type, spelt as Foxglove spells it."""
    schema = copy.deepcopy(schema)

    def tighten(node: object) -> None:
        if isinstance(node, dict):
            if node.get("type") == "object" and "properties" in node:
                node["required"] = list(node["properties"])
                node["additionalProperties"] = False
            for value in node.values():
                tighten(value)
        elif isinstance(node, list):
            for value in node:
                tighten(value)

    tighten(schema)
    return schema


def validator(name: str) -> jsonschema.Draft202012Validator:
    schema = json.loads((SCHEMA_DIR / f"{name}.json").read_text())
    return jsonschema.Draft202012Validator(strict(schema))


def test_time_rounds_before_it_splits() -> None:
    assert time_payload(0.9999999996) == {"sec": 1, "nsec": 0}
    assert pose_payload(0.9999999996, (0, 0, 0), (1, 0, 0, 0))["timestamp"] == {
        "sec": 1,
        "nsec": 0,
    }
    assert time_payload(2.5) == {"sec": 2, "nsec": 500_000_000}
    assert time_payload(1.0000000004) == {"sec": 1, "nsec": 0}
    for t in np.random.default_rng(0).random(1000) * 10:
        stamp = time_payload(float(t))
        assert 0 <= stamp["nsec"] < 10**9
        assert abs(stamp["sec"] + stamp["nsec"] / 1e9 - t) <= 1e-9


def test_the_strict_schemas_reject_what_foxglove_would_not_read() -> None:
    check = validator("FrameTransforms")
    good = {
        "transforms": [
            {
                "timestamp": {"sec": 1, "nsec": 2},
                "parent_frame_id": "world",
                "child_frame_id": "palm",
                "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
                "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            }
        ]
    }
    assert check.is_valid(good)
    for broken in (
        {"timestamp": {"sec": 1, "nsec": 10**9}},  # nsec out of range
        {"rotation": {"x": 0.0, "y": 0.0, "z": 0.0}},  # w missing
        {"child": "palm"},  # not a field of FrameTransform
    ):
        bad = copy.deepcopy(good)
        bad["transforms"][0].update(broken)
        assert not check.is_valid(bad), broken


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory):
    sim = Simulation("switch")
    palm = sim.model.body("palm").id
    recorder = Recorder()
    path = recorder.start(tmp_path_factory.mktemp("fox") / "fox.mcap", SessionInfo(scene="switch"))
    states = []
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(feed_module, "TF_PERIOD_NS", 0)  # every frame, not 30 per second
        for fraction in (0.1, 0.5, 0.9):
            sim.set_hand_target(HAND.lower + fraction * (HAND.upper - HAND.lower))
            sim.run_for(0.2)
            state = sim.poses()
            states.append(state)
            recorder.record_sim(state, ee_body=palm)
    assert recorder.stop().error is None
    return sim, states, load_recording(path)


def test_tf_is_written_at_most_30_times_a_second_the_joint_states_every_frame(tmp_path):
    sim = Simulation("switch")
    recorder = Recorder()
    path = recorder.start(tmp_path / "rate.mcap", SessionInfo(scene="switch"))
    for _ in range(20):  # far faster than 30 Hz
        sim.run_for(0.01)
        recorder.record_sim(sim.poses())
    assert recorder.stop().error is None
    rec = load_recording(path)
    assert len(rec[SIM_JOINT_STATE]) == 20
    tf_times = rec[FRAME_TRANSFORMS].log_time
    assert 1 <= len(tf_times) < 20
    assert np.all(np.diff(tf_times) >= feed_module.TF_PERIOD_NS)


def test_a_recording_of_a_scene_carries_its_shapes_once_and_every_body_pose(recorded) -> None:
    sim, states, rec = recorded
    assert rec[SCENE].schema_name == "foxglove.SceneUpdate"
    assert rec[FRAME_TRANSFORMS].schema_name == "foxglove.FrameTransforms"
    assert len(rec[SCENE]) == 1
    entities = {e["id"]: e for e in rec[SCENE].messages[0]["entities"]}
    # hand, arm and the task object each have their shapes, in their own body frame
    for body in ("palm", "thumb_distal", "pinky_distal", "wrist_3_link", "switch"):
        entity = entities[body]
        assert entity["frame_id"] == body and entity["frame_locked"]
        shapes = sum(len(entity[k]) for k in ("cubes", "spheres", "cylinders", "triangles"))
        assert shapes >= 1, body
    assert entities["switch"]["cylinders"], "the switch's barrel"
    # collision-only geoms (group 3) are not drawn twice: the palm has one visual box
    assert len(entities["palm"]["cubes"]) == 1

    frames = rec[FRAME_TRANSFORMS].messages
    assert len(frames) == len(states)
    names = sim.body_names
    for state, message, log_ns in zip(states, frames, rec[FRAME_TRANSFORMS].log_time, strict=True):
        transforms = {tf["child_frame_id"]: tf for tf in message["transforms"]}
        assert len(transforms) == len(names) - 1  # every body but the world
        tip = transforms["index_distal"]
        i = names.index("index_distal")
        assert tip["parent_frame_id"] == "world"
        # to a micrometre and 1e-7 of a unit quaternion
        translation = [tip["translation"][k] for k in "xyz"]
        np.testing.assert_allclose(translation, state.xpos[i], rtol=0, atol=5e-7)
        rotation = [tip["rotation"][k] for k in "wxyz"]
        np.testing.assert_allclose(rotation, state.xquat[i], rtol=0, atol=5e-8)
        stamp = tip["timestamp"]
        assert stamp["sec"] * 10**9 + stamp["nsec"] == log_ns  # one clock with log_time
    # the hand moved between frames, so Foxglove shows it moving
    first = {tf["child_frame_id"]: tf for tf in frames[0]["transforms"]}["index_distal"]
    last = {tf["child_frame_id"]: tf for tf in frames[-1]["transforms"]}["index_distal"]
    assert first["rotation"] != last["rotation"]


def test_every_foxglove_message_is_valid_under_foxglove_s_published_schema(recorded) -> None:
    _, _, rec = recorded
    checked = 0
    for topic, (name, _) in SCHEMAS.items():
        if not name.startswith("foxglove."):
            continue
        check = validator(name.removeprefix("foxglove."))
        assert rec[topic].schema_name == name
        for message in rec[topic].messages:
            errors = sorted(check.iter_errors(message), key=str)
            assert not errors, f"{topic}: {errors[0].message} at {list(errors[0].path)}"
            checked += 1
    assert checked == 1 + 3 + 3  # one scene, three /tf and three /arm/pose
    assert ARM_POSE in rec.channels


def test_old_recordings_with_one_sequence_over_all_channels_still_replay() -> None:
    """tests/data/recording-v1 predates per-channel sequences and the ``order`` field:
    its recorded synergy still reproduces its recorded targets. It was made with the
    embedded database of its day, whose task synergies were fitted on the arm-less
    demonstrations: the embedded database of today is refused by its hash, so it is
    passed explicitly (its grasp synergy, which the recording used, is the same)."""
    rec = load_recording(OLD_LAYOUT)
    assert "order" not in rec[HAND_TARGET].messages[0] and SCENE not in rec.channels
    sequences = np.concatenate([rec[topic].sequence for topic in rec.channels])
    assert len(np.unique(sequences)) == len(sequences)  # one counter over all channels
    with pytest.raises(CorruptRecordingError, match="sha256 mismatch"):
        reproject(rec)
    again = reproject(rec, database=SynergyDatabase.build_default())
    recorded_targets = rec[HAND_TARGET]["position"]
    assert again.accepted.sum() == len(recorded_targets)
    np.testing.assert_allclose(again.targets[again.accepted], recorded_targets, atol=1e-9)

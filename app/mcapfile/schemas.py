"""Topics of an fdms recording and the JSON Schema of each.

Every channel is JSON with ``jsonschema`` schema encoding, which Foxglove and the
``mcap`` CLI decode without our code. Field names follow ROS habits (``name`` /
``position`` as in ``sensor_msgs/JointState``) so the messages look familiar, and the
arm pose uses Foxglove's own ``foxglove.PoseInFrame`` layout so its 3D panel can draw it;
``/tf`` (``foxglove.FrameTransforms``) and ``/scene`` (``foxglove.SceneUpdate``, once) let
it draw the whole simulated hand and arm (see ``foxglove.py``).

``t`` in a payload is the producer's own clock (the glove sample's timestamp, the
simulation time), except on ``/events``: there every event's ``t`` is seconds since the
recording started (``(log_time - started_at_ns) / 1e9``, ``started_at_ns`` from the
``fdms.session`` metadata), whatever produced it, and a producer's own time goes into
``detail`` (``stream_t``: sample clock, ``sim_t``: simulation time). The MCAP log time
of every message is the wall clock in nanoseconds since the Unix epoch at the moment
the recorder received it; the ``timestamp`` of the ``foxglove.*`` messages is that same
log time. ``sequence`` counts per channel (0, 1, 2 ... on each); the order over all
channels, in which the live loop handed things over, is the ``order`` field of the
``fdms.*`` payloads (files written before it had one sequence over all channels).
``received_at`` on ``/glove/raw`` is wall-clock seconds since the Unix epoch.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from app.mcapfile.foxglove import (
    FRAME_TRANSFORMS_SCHEMA,
    POSE_IN_FRAME_SCHEMA,
    SCENE_UPDATE_SCHEMA,
)

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
PROFILE = ""  # no MCAP profile: plain JSON channels
LIBRARY = "fdms-teleop"

GLOVE_RAW = "/glove/raw"
CAMERA_KEYPOINTS = "/camera/keypoints"
# What a session's input samples are recorded on: a glove's or a camera's.
INPUT_TOPICS: tuple[str, ...] = (GLOVE_RAW, CAMERA_KEYPOINTS)
GLOVE_CALIBRATED = "/glove/calibrated"
HAND_POSTURE = "/hand/posture"
HAND_TARGET = "/hand/target"
SYNERGY_COORDS = "/synergy/coords"
SIM_JOINT_STATE = "/sim/joint_state"
ARM_POSE = "/arm/pose"
FRAME_TRANSFORMS = "/tf"
SCENE = "/scene"
EVENTS = "/events"
GRASP_QUALITY = "/grasp/quality"

# Event types on the /events channel; ``detail`` carries the specifics.
EVENT_TYPES: tuple[str, ...] = (
    "recording_started",  # t = 0.0; detail: source
    "synergy_switch",  # detail: synergy, pcs, stream_t
    "phase_switch",  # detail: plan, phase, index
    "unit_toggle",  # detail: unit (e.g. "MMFFF"), finger, mode
    "pcs_change",  # detail: pcs
    "source_change",  # detail: source
    "task_success",  # detail: task, sim_t (when from a simulation state)
    "calibration_change",  # detail: attachment name
    "stream_lost",
    "stream_recovered",
    "note",
)

_NUMBER_ARRAY = {"type": "array", "items": {"type": ["number", "null"]}}
_STRING_ARRAY = {"type": "array", "items": {"type": "string"}}


_ORDER = {
    "type": "integer",
    "description": "position in the recorder's order over all channels (per-channel "
    "order is the MCAP sequence)",
}


def _object(title: str, description: str, properties: dict[str, Any], required: list[str]) -> dict:
    if title.startswith("fdms."):
        properties = {**properties, "order": _ORDER}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    }


_VECTOR_STAMPED = {
    "t": {"type": "number", "description": "producer timestamp, seconds"},
    "name": _STRING_ARRAY,
    "position": _NUMBER_ARRAY,
}

SCHEMAS: dict[str, tuple[str, dict]] = {
    GLOVE_RAW: (
        "fdms.GloveSample",
        _object(
            "fdms.GloveSample",
            "A glove sample as the source delivered it (sensor counts or radians; "
            "null marks a non-finite value).",
            {
                "t": {"type": "number", "description": "source timestamp, seconds"},
                "received_at": {
                    "type": "number",
                    "description": "when it reached us: seconds since the Unix epoch",
                },
                "kind": {"type": "string", "description": "what the values are, e.g. raw"},
                "source": {"type": "string"},
                "name": _STRING_ARRAY,
                "position": _NUMBER_ARRAY,
            },
            ["t", "name", "position"],
        ),
    ),
    CAMERA_KEYPOINTS: (
        "fdms.HandKeypoints",
        _object(
            "fdms.HandKeypoints",
            "A camera's hand keypoints as the source delivered them: 21 landmarks in "
            "MediaPipe's order, metres, camera axes (x right, y down, z away), flattened "
            "to wrist.x, wrist.y, wrist.z, thumb_cmc.x, ...; then (since the image fit) "
            "the same 21 in the image, wrist.u, wrist.v, wrist.d, ...: centred, in image "
            "heights, d the relative depth (null marks a non-finite value).",
            {
                "t": {"type": "number", "description": "frame time, seconds"},
                "received_at": {
                    "type": "number",
                    "description": "when the frame was captured: seconds since the Unix epoch",
                },
                "kind": {"type": "string", "description": "keypoints"},
                "name": _STRING_ARRAY,
                "position": _NUMBER_ARRAY,
                "confidence": {"type": "number", "description": "detection score, 0..1"},
            },
            ["t", "name", "position"],
        ),
    ),
    GLOVE_CALIBRATED: (
        "fdms.GloveAngles",
        _object(
            "fdms.GloveAngles",
            "Calibrated glove sensor angles, radians.",
            _VECTOR_STAMPED,
            ["t", "name", "position"],
        ),
    ),
    HAND_POSTURE: (
        "fdms.HandPosture",
        _object(
            "fdms.HandPosture",
            "The retargeted hand posture before synergy projection (the ghost hand), radians.",
            _VECTOR_STAMPED,
            ["t", "name", "position"],
        ),
    ),
    HAND_TARGET: (
        "fdms.HandTarget",
        _object(
            "fdms.HandTarget",
            "The synergy-projected hand target sent to the hand, radians.",
            {
                **_VECTOR_STAMPED,
                "synergy": {"type": "string"},
                "pcs": {"type": "integer"},
            },
            ["t", "name", "position", "synergy", "pcs"],
        ),
    ),
    SYNERGY_COORDS: (
        "fdms.SynergyCoords",
        _object(
            "fdms.SynergyCoords",
            "Synergy coordinates z = S^T (p - center) of the posture, before clamping.",
            {
                "t": {"type": "number"},
                "synergy": {"type": "string"},
                "pcs": {"type": "integer"},
                "coords": _NUMBER_ARRAY,
            },
            ["t", "synergy", "pcs", "coords"],
        ),
    ),
    SIM_JOINT_STATE: (
        "fdms.SimJointState",
        _object(
            "fdms.SimJointState",
            "Simulated hand and arm joint positions, radians; t is simulation time.",
            {
                "t": {"type": "number"},
                "hand_name": _STRING_ARRAY,
                "hand_position": _NUMBER_ARRAY,
                "arm_name": _STRING_ARRAY,
                "arm_position": _NUMBER_ARRAY,
                "task": {"type": "string"},
                "task_success": {"type": "boolean"},
            },
            ["t", "hand_position", "arm_position"],
        ),
    ),
    ARM_POSE: (
        "foxglove.PoseInFrame",
        _object(
            "foxglove.PoseInFrame",
            "End-effector pose of the arm in the world frame; timestamp is the log time.",
            POSE_IN_FRAME_SCHEMA,
            ["timestamp", "frame_id", "pose"],
        ),
    ),
    FRAME_TRANSFORMS: (
        "foxglove.FrameTransforms",
        _object(
            "foxglove.FrameTransforms",
            "Every simulated body's pose in the world frame (frame id: the MuJoCo body name).",
            FRAME_TRANSFORMS_SCHEMA,
            ["transforms"],
        ),
    ),
    SCENE: (
        "foxglove.SceneUpdate",
        _object(
            "foxglove.SceneUpdate",
            "The scene's visual geoms, one entity per body in that body's frame; written once.",
            SCENE_UPDATE_SCHEMA,
            ["deletions", "entities"],
        ),
    ),
    EVENTS: (
        "fdms.Event",
        _object(
            "fdms.Event",
            "A discrete session event: synergy or phase switch, M/F toggle, PC count, "
            "source change, task success.",
            {
                "t": {
                    "type": "number",
                    "description": "seconds since the recording started, for every event "
                    "type: (log_time - fdms.session started_at_ns) / 1e9",
                },
                "type": {"type": "string", "enum": list(EVENT_TYPES)},
                "text": {"type": "string"},
                "detail": {
                    "type": "object",
                    "description": "specifics of the event; stream_t: its time on the "
                    "glove stream's sample clock (synergy switches), sim_t: simulation time",
                },
            },
            ["t", "type"],
        ),
    ),
    GRASP_QUALITY: (
        "fdms.GraspQuality",
        _object(
            "fdms.GraspQuality",
            "The grasp of the held object (app/sim/grasp.py): Ferrari-Canny L1 epsilon "
            "of the hand-object contacts (friction cones of 8 edges, torques over the "
            "object's radius of gyration), force closure, slip margin 1 - |f_t|/(mu f_n) "
            "(the contacts' smallest, and weighted by normal force), contact count, total "
            "normal force; t is simulation time.",
            {
                "t": {"type": "number"},
                "epsilon": {"type": "number"},
                "force_closure": {"type": "boolean"},
                "slip_margin": {"type": "number"},
                "slip_margin_weighted": {"type": "number"},
                "contacts": {"type": "integer"},
                "digits": {"type": "integer"},
                "grip_force_n": {"type": "number"},
                "weight_share": {
                    "type": "number",
                    "description": "the hand's net force on the object against gravity "
                    "over its weight (1: the grip carries it)",
                },
            },
            ["t", "epsilon", "force_closure", "slip_margin", "contacts", "grip_force_n"],
        ),
    ),
}

TOPICS: tuple[str, ...] = tuple(SCHEMAS)
# Channels in Foxglove's own message layouts, which leave no room for fields of ours.
FOXGLOVE_TOPICS: frozenset[str] = frozenset(
    topic for topic, (name, _) in SCHEMAS.items() if name.startswith("foxglove.")
)


@dataclass(frozen=True)
class TopicSchema:
    topic: str
    name: str
    schema: dict

    @property
    def encoded(self) -> bytes:
        return json.dumps(self.schema, sort_keys=True).encode()


def topic_schema(topic: str) -> TopicSchema:
    name, schema = SCHEMAS[topic]
    return TopicSchema(topic, name, schema)

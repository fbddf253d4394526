"""Turn live objects (samples, pipeline outputs, simulation states, events) into payloads.

These run on the recorder thread, never on the live loop. Each returns a list of
``(topic, payload)`` pairs following ``schemas.SCHEMAS``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.mcapfile.foxglove import frame_transforms, pose, time_ns_payload, time_payload
from app.mcapfile.schemas import (
    ARM_POSE,
    CAMERA_KEYPOINTS,
    EVENT_TYPES,
    EVENTS,
    FRAME_TRANSFORMS,
    GLOVE_CALIBRATED,
    GLOVE_RAW,
    HAND_POSTURE,
    HAND_TARGET,
    SIM_JOINT_STATE,
    SYNERGY_COORDS,
)
from synergies.errors import UnknownNameError
from synergies.hand import JOINTS

Payloads = list[tuple[str, dict[str, Any]]]


def _floats(values: Any) -> list[float]:
    return np.asarray(values, dtype=float).ravel().tolist()


@dataclass(frozen=True)
class Event:
    """``t``: seconds since the recording started (``Recorder.record_event`` sets it)."""

    type: str
    text: str = ""
    t: float = 0.0
    detail: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.type not in EVENT_TYPES:
            raise UnknownNameError("event type", self.type, EVENT_TYPES)


def sample_payload(sample: Any) -> dict[str, Any]:
    payload: dict[str, Any] = {
        "t": float(sample.t),
        # received_at is time.perf_counter(), which means nothing on another machine:
        # the file gets the same instant as wall-clock seconds since the Unix epoch.
        "received_at": time.time() - time.perf_counter() + float(sample.received_at),
        "kind": str(sample.kind),
        "name": list(sample.names),
        "position": _floats(sample.values),
    }
    status = getattr(sample, "status", None)
    if status is not None:
        payload["status"] = int(status)
    confidence = getattr(sample, "confidence", None)
    if confidence is not None:
        payload["confidence"] = float(confidence)
    return payload


def input_topic(sample: Any) -> str:
    """A camera's keypoints have their own channel; everything else is the glove's."""
    return CAMERA_KEYPOINTS if getattr(sample, "kind", None) == "keypoints" else GLOVE_RAW


def from_sample(sample: Any) -> Payloads:
    return [(input_topic(sample), sample_payload(sample))]


def from_event(event: Event) -> Payloads:
    payload: dict[str, Any] = {"t": float(event.t), "type": event.type}
    if event.text:
        payload["text"] = event.text
    if event.detail:
        payload["detail"] = {k: _plain(v) for k, v in event.detail.items()}
    return [(EVENTS, payload)]


def _plain(value: Any) -> Any:
    """Event details may hold numpy values or tuples; JSON wants plain types."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


def _arm_joint_names() -> list[str]:
    from hand_assets.ur3e import ARM_JOINTS

    return list(ARM_JOINTS)


def pose_payload(
    t: float, position: Any, quat_wxyz: Any, frame: str = "world", *, stamp_ns: int | None = None
) -> dict[str, Any]:
    """Foxglove ``PoseInFrame`` at ``t`` seconds since the Unix epoch (or at ``stamp_ns``,
    exact); MuJoCo quaternions are (w, x, y, z), Foxglove's x, y, z, w."""
    return {
        "timestamp": time_payload(t) if stamp_ns is None else time_ns_payload(stamp_ns),
        "frame_id": frame,
        "pose": pose(position, quat_wxyz),
    }


@dataclass(frozen=True)
class SimSnapshot:
    """What ``Recorder.record_sim`` queues: the state, which body is the end effector, the
    log time (the ``foxglove.*`` timestamps) and, when the recorder knows the scene, the
    frame id of each body (then every body's pose goes to ``/tf``)."""

    state: Any
    ee_body: int | None
    stamp_ns: int = 0
    frames: tuple[str, ...] | None = None


def from_sim_state(item: SimSnapshot) -> Payloads:
    state = item.state
    t = float(state.time)
    joints: dict[str, Any] = {
        "t": t,
        # Another hand's joints when the state names them (a hand file's simulation).
        "hand_name": list(getattr(state, "hand_joints", JOINTS)),
        "hand_position": _floats(state.hand_q),
        "arm_name": _arm_joint_names() if len(state.arm_q) else [],
        "arm_position": _floats(state.arm_q),
    }
    task = getattr(state, "task", None)
    if task is not None:
        joints["task"] = str(task.name)
        joints["task_success"] = bool(task.success)
    out: Payloads = [(SIM_JOINT_STATE, joints)]
    if item.ee_body is not None:
        ee = item.ee_body
        out.append(
            (ARM_POSE, pose_payload(0.0, state.xpos[ee], state.xquat[ee], stamp_ns=item.stamp_ns))
        )
    if item.frames is not None and len(item.frames) == len(state.xpos):
        out.append(
            (
                FRAME_TRANSFORMS,
                frame_transforms(item.stamp_ns, item.frames, state.xpos, state.xquat),
            )
        )
    return out


@dataclass(frozen=True)
class Step:
    """One sample through the pipeline, captured on the live loop under ``Pipeline.lock``."""

    sample: Any  # app.streams.base.Sample
    output: Any  # app.streams.pipeline.PipelineOutput, or None when the pipeline dropped it
    synergy: str
    pcs: int


def from_step(step: Step) -> Payloads:
    sample, out = step.sample, step.output
    payloads: Payloads = [(input_topic(sample), sample_payload(sample))]
    if out is None:
        return payloads
    t = float(out.t)
    if out.glove is not None:
        payloads.append(
            (GLOVE_CALIBRATED, {"t": t, "name": list(sample.names), "position": _floats(out.glove)})
        )
    joints = list(getattr(out, "joints", JOINTS))  # the hand's joints (a hand file's)
    payloads.append((HAND_POSTURE, {"t": t, "name": joints, "position": _floats(out.q)}))
    payloads.append(
        (
            HAND_TARGET,
            {
                "t": t,
                "name": joints,
                "position": _floats(out.target),
                "synergy": step.synergy,
                "pcs": int(step.pcs),
            },
        )
    )
    payloads.append(
        (
            SYNERGY_COORDS,
            {"t": t, "synergy": step.synergy, "pcs": int(step.pcs), "coords": _floats(out.coords)},
        )
    )
    return payloads

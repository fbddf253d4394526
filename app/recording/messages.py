"""Turn live objects (samples, pipeline outputs, simulation states, events) into payloads.

These run on the recorder thread, never on the live loop. Each returns a list of
``(topic, payload)`` pairs following ``schemas.SCHEMAS``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.recording.schemas import (
    ARM_POSE,
    EVENT_TYPES,
    EVENTS,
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
        "received_at": float(sample.received_at),
        "kind": str(sample.kind),
        "name": list(sample.names),
        "position": _floats(sample.values),
    }
    status = getattr(sample, "status", None)
    if status is not None:
        payload["status"] = int(status)
    return payload


def from_sample(sample: Any) -> Payloads:
    return [(GLOVE_RAW, sample_payload(sample))]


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


def pose_payload(t: float, position: Any, quat_wxyz: Any, frame: str = "world") -> dict[str, Any]:
    """Foxglove ``PoseInFrame``; MuJoCo quaternions are (w, x, y, z), Foxglove's x, y, z, w."""
    sec = int(np.floor(t))
    x, y, z = _floats(position)
    w, qx, qy, qz = _floats(quat_wxyz)
    return {
        "timestamp": {"sec": sec, "nsec": int(round((t - sec) * 1e9)) % 1_000_000_000},
        "frame_id": frame,
        "pose": {
            "position": {"x": x, "y": y, "z": z},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": w},
        },
    }


@dataclass(frozen=True)
class SimSnapshot:
    """What ``Recorder.record_sim`` queues: the state and which body is the end effector."""

    state: Any
    ee_body: int | None


def from_sim_state(item: SimSnapshot) -> Payloads:
    state = item.state
    t = float(state.time)
    joints: dict[str, Any] = {
        "t": t,
        "hand_name": list(JOINTS),
        "hand_position": _floats(state.hand_q),
        "arm_name": _arm_joint_names(),
        "arm_position": _floats(state.arm_q),
    }
    task = getattr(state, "task", None)
    if task is not None:
        joints["task"] = str(task.name)
        joints["task_success"] = bool(task.success)
    out: Payloads = [(SIM_JOINT_STATE, joints)]
    if item.ee_body is not None:
        out.append((ARM_POSE, pose_payload(t, state.xpos[item.ee_body], state.xquat[item.ee_body])))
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
    payloads: Payloads = [(GLOVE_RAW, sample_payload(sample))]
    if out is None:
        return payloads
    t = float(out.t)
    if out.glove is not None:
        payloads.append(
            (GLOVE_CALIBRATED, {"t": t, "name": list(sample.names), "position": _floats(out.glove)})
        )
    joints = list(JOINTS)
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

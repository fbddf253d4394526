"""The scene as a recording saw it: what a replay restores and the arm path it follows.

A dashboard session records the simulation's joint angles (``/sim/joint_state``, every
scene frame) and, when the recorder knows the scene, every body's pose (``/tf``, 30 Hz).
Replayed in the scene it was recorded in, the hand and arm start where they were when
the recording began, the task objects stand where they stood, and the arm moves along
its recorded angles while the glove stream is re-projected; a jump back on the
timeline (a seek, a step back, the replay played again) restores the scene as recorded
at that moment. A recording of another scene, or one without joint states, restores
the scene's own start keyframe and leaves the arm alone.

The file is untrusted: rows whose joint names, lengths or numbers are not what this
hand and arm have are left out (no row left: no arm path), never trusted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.mcapfile.schemas import FRAME_TRANSFORMS, GLOVE_RAW, SIM_JOINT_STATE
from app.sim.simulation import SceneStart
from hand_assets.ur3e import ARM_JOINTS
from synergies.hand import HAND

SESSION_METADATA = "fdms.session"
POSITION_LIMIT_M = 100.0  # a body pose further out than this is no scene pose


def recording_scene(recording: Any) -> str:
    """The scene a recording was made in ('' when it does not say)."""
    session = recording.metadata.get(SESSION_METADATA) or {}
    return str(session.get("scene", ""))


def _angles(names: Any, values: Any, expected: tuple[str, ...]) -> np.ndarray | None:
    if not isinstance(names, list) or tuple(names) != expected or not isinstance(values, list):
        return None
    if len(values) != len(expected) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
    ):
        return None
    row = np.asarray(values, dtype=float)
    return row if np.all(np.isfinite(row)) else None


def _pose(transform: Any) -> tuple[str, np.ndarray, np.ndarray] | None:
    """(body, position, w x y z) of one /tf transform, if it is a sane one."""
    if not isinstance(transform, dict):
        return None
    name = transform.get("child_frame_id")
    t, r = transform.get("translation"), transform.get("rotation")
    if not isinstance(name, str) or not isinstance(t, dict) or not isinstance(r, dict):
        return None
    try:
        pos = np.array([float(t[k]) for k in "xyz"])
        quat = np.array([float(r[k]) for k in "wxyz"])
    except (KeyError, TypeError, ValueError):
        return None
    norm = float(np.linalg.norm(quat)) if np.all(np.isfinite(quat)) else 0.0
    if not np.all(np.abs(pos) < POSITION_LIMIT_M) or not math.isfinite(norm) or norm < 1e-6:
        return None
    return name, pos, quat / norm


@dataclass(frozen=True)
class RecordedScene:
    """Per replayed glove sample: the recorded hand and arm angles and object poses."""

    hand: np.ndarray  # (n_samples, 10)
    arm: np.ndarray  # (n_samples, 6): the arm path a replay follows
    tf_index: np.ndarray  # (n_samples,) the /tf message in force, -1 before the first
    tf: tuple[dict[str, tuple[np.ndarray, np.ndarray]], ...]

    def start_at(self, index: int) -> SceneStart:
        """The scene as recorded at sample ``index``: joints and the objects' poses."""
        i = min(max(int(index), 0), len(self.arm) - 1)
        poses = self.tf[self.tf_index[i]] if self.tf_index[i] >= 0 else {}
        return SceneStart(hand_q=self.hand[i].copy(), arm_q=self.arm[i].copy(), bodies=poses)


def recorded_scene(
    recording: Any,
    scene: str,
    bodies: tuple[str, ...],
    hand_joints: tuple[str, ...] = HAND.joints,
) -> RecordedScene | None:
    """What ``recording`` saw of ``scene`` (of its free ``bodies``, only their poses are
    kept; ``hand_joints``: the hand's joints, as recorded); None if it was made
    elsewhere, with another hand, or has no usable joint states."""
    if recording_scene(recording) != scene:
        return None
    joints = recording.channels.get(SIM_JOINT_STATE)
    raw = recording.channels.get(GLOVE_RAW)
    if joints is None or raw is None or not len(joints) or not len(raw):
        return None
    times, hands, arms = [], [], []
    for log_time, message in zip(joints.log_time, joints.messages, strict=True):
        hand = _angles(message.get("hand_name"), message.get("hand_position"), hand_joints)
        arm = _angles(message.get("arm_name"), message.get("arm_position"), tuple(ARM_JOINTS))
        if hand is not None and arm is not None:
            times.append(int(log_time))
            hands.append(hand)
            arms.append(arm)
    if not times:
        return None
    # The joint state in force at each glove sample: the last one logged at or before
    # it (the first one for samples before it).
    at = np.maximum(np.searchsorted(np.array(times), raw.log_time, side="right") - 1, 0)
    tf_channel = recording.channels.get(FRAME_TRANSFORMS)
    tf: list[dict[str, tuple[np.ndarray, np.ndarray]]] = []
    tf_times: list[int] = []
    if tf_channel is not None:
        for log_time, message in zip(tf_channel.log_time, tf_channel.messages, strict=True):
            transforms = message.get("transforms")
            if not isinstance(transforms, list):
                continue
            wanted = (
                t for t in transforms if isinstance(t, dict) and t.get("child_frame_id") in bodies
            )
            poses = {p[0]: (p[1], p[2]) for p in map(_pose, wanted) if p is not None}
            tf.append(poses)
            tf_times.append(int(log_time))
    if tf_times:
        tf_index = np.searchsorted(np.array(tf_times), raw.log_time, side="right") - 1
        tf_index = np.where(tf_index < 0, 0, tf_index)
    else:
        tf_index = np.full(len(raw.log_time), -1)
    return RecordedScene(np.array(hands)[at], np.array(arms)[at], tf_index, tuple(tf))

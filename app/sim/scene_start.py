"""Where a scene starts when it is not its keyframe: a recording's first moment (joint
angles and the free task objects' poses), placed by ``Simulation.reset(start)``."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np


@dataclass(frozen=True)
class SceneStart:
    """Where a scene starts when it is not its keyframe (a recording's first moment):
    joint angles in the hand's / ARM_JOINTS order and free bodies' world poses (w x y z)."""

    hand_q: np.ndarray | None = None
    arm_q: np.ndarray | None = None
    bodies: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


def free_joint(model: mujoco.MjModel, body: str) -> int | None:
    """The free joint of body ``body`` (a task object), if it has one."""
    try:
        body_id = model.body(body).id
    except KeyError:
        return None
    for joint in range(model.njnt):
        if (
            model.jnt_bodyid[joint] == body_id
            and model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE
        ):
            return joint
    return None


def free_bodies(model: mujoco.MjModel) -> tuple[str, ...]:
    """The bodies with a free joint."""
    return tuple(
        model.body(int(model.jnt_bodyid[j])).name
        for j in range(model.njnt)
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
    )

"""The 10-DoF humanoid hand of the paper: joints, fingers and limits.

This is the one source of truth for joint names, their order and their limits; the
MJCF generator in ``hand_assets/`` reads it, and a test asserts that the compiled
model agrees.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from synergies.errors import UnknownJointError, UnknownNameError

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "pinky")

# (name, lower, upper) in radians. Flexion is positive. thumb_rot is the opposition
# (carpometacarpal rotation) joint: 0 is the thumb in the palm plane beside the
# index, upper is full opposition facing the fingers.
_JOINT_TABLE: tuple[tuple[str, float, float], ...] = (
    ("thumb_rot", 0.0, 1.6),
    ("thumb_mcp", 0.0, 1.0),
    ("index_mcp", 0.0, 1.6),
    ("index_pip", 0.0, 1.75),
    ("middle_mcp", 0.0, 1.6),
    ("middle_pip", 0.0, 1.75),
    ("ring_mcp", 0.0, 1.6),
    ("ring_pip", 0.0, 1.75),
    ("pinky_mcp", 0.0, 1.6),
    ("pinky_pip", 0.0, 1.75),
)


@dataclass(frozen=True)
class HandDescription:
    """Joint names in canonical order, the finger each belongs to, and joint limits."""

    joints: tuple[str, ...]
    fingers: tuple[str, ...]
    finger_of_joint: tuple[str, ...]
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    def joint_index(self, name: str) -> int:
        try:
            return self.joints.index(name)
        except ValueError:
            raise UnknownJointError(name, self.joints) from None

    def finger_joint_indices(self, finger: str) -> tuple[int, ...]:
        if finger not in self.fingers:
            raise UnknownNameError("finger", finger, self.fingers)
        return tuple(i for i, f in enumerate(self.finger_of_joint) if f == finger)

    def clamp(self, postures: np.ndarray) -> np.ndarray:
        """Clip a posture (10,) or a batch (n, 10) to the joint limits."""
        return np.clip(postures, self.lower, self.upper)

    def flat_posture(self) -> np.ndarray:
        """The parallel, flattened open hand the grasp trajectories start from."""
        return np.clip(np.zeros(self.n_joints), self.lower, self.upper)


def _build() -> HandDescription:
    names = tuple(row[0] for row in _JOINT_TABLE)
    lower = np.array([row[1] for row in _JOINT_TABLE], dtype=float)
    upper = np.array([row[2] for row in _JOINT_TABLE], dtype=float)
    lower.setflags(write=False)
    upper.setflags(write=False)
    return HandDescription(
        joints=names,
        fingers=FINGERS,
        finger_of_joint=tuple(name.split("_")[0] for name in names),
        lower=lower,
        upper=upper,
    )


HAND: HandDescription = _build()
JOINTS: tuple[str, ...] = HAND.joints

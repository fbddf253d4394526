"""The 10-DoF humanoid hand of the paper: joints, fingers and limits -- and any other hand.

``HAND`` is the one source of truth for the paper's joint names, their order and their
limits; the MJCF generator in ``hand_assets/`` reads it, and a test asserts that the
compiled model agrees. It is also the **human hand posture**: every input device
(glove, keypoints) produces these ten angles.

Another robot hand is a :class:`HandDescription` too, built from a hand file
(``synergies/handfile.py`` checks it; ``hand_assets/handfile.py`` reads its limits from
the MJCF). Its :class:`HandMapping` turns a human posture into that hand's joints; the
paper's hand has no mapping (the identity). Code that works on "the hand" takes a
``hand: HandDescription = HAND`` argument, so callers that pass none get the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from synergies.errors import FdmsError, UnknownJointError, UnknownNameError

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


HUMAN_FINGERS: tuple[str, ...] = FINGERS


@dataclass(frozen=True, eq=False)
class HandMapping:
    """The human hand posture (the ten ``HAND`` joints) -> a robot hand's joints:
    ``q = clamp(matrix @ h + offset)``, a joint-space map (one row per robot joint)."""

    matrix: np.ndarray  # (n_joints, 10)
    offset: np.ndarray  # (n_joints,)

    def apply(self, postures: np.ndarray) -> np.ndarray:
        """(10,) -> (n,) or (m, 10) -> (m, n), before clamping to the robot's limits."""
        h = np.asarray(postures, dtype=float)
        return h @ self.matrix.T + self.offset


@dataclass(frozen=True)
class HandDescription:
    """Joint names in canonical order, the finger each belongs to, and joint limits.

    ``joints`` are the synergy inputs (actuated joints); a finger's ``coupled`` joints
    follow others in the physics (an equality or a tendon) and are not listed there.
    """

    joints: tuple[str, ...]
    fingers: tuple[str, ...]
    finger_of_joint: tuple[str, ...]
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    name: str = "paper"
    # The human finger each finger stands for (Kamakura's units and the paper's 12 are
    # reduced through it); None: the fingers are the human ones, as on the paper's hand.
    human_fingers: tuple[str, ...] | None = None
    # Per finger, the joints that follow others (not synergy inputs); informative.
    coupled: tuple[tuple[str, ...], ...] = ()
    # Human posture -> this hand's joints; None: the identity (the paper's hand).
    mapping: HandMapping | None = field(default=None, repr=False, compare=False)
    # The flat open hand; None: zeros clipped to the limits.
    flat: np.ndarray | None = field(default=None, repr=False, compare=False)
    palm: str = "palm"

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def n_fingers(self) -> int:
        return len(self.fingers)

    @property
    def is_paper(self) -> bool:
        """The paper's hand itself (hand-file code returns ``HAND`` for its file)."""
        return self is HAND

    def human_finger(self, finger: str) -> str:
        """The human finger that ``finger`` stands for."""
        if finger not in self.fingers:
            raise UnknownNameError("finger", finger, self.fingers)
        if self.human_fingers is None:
            return finger
        return self.human_fingers[self.fingers.index(finger)]

    def from_human(self, postures: np.ndarray) -> np.ndarray:
        """Human hand posture(s) (..., 10) -> this hand's joints (..., n), clamped."""
        h = np.asarray(postures, dtype=float)
        if h.shape[-1:] != (len(HUMAN_JOINTS),):
            raise FdmsError(
                f"a human hand posture has {len(HUMAN_JOINTS)} joints, got shape {h.shape}"
            )
        if self.mapping is None:
            return h
        return self.clamp(self.mapping.apply(h))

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
        if self.flat is not None:
            return np.array(self.flat, dtype=float)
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
# The human hand posture every input device produces: the paper's ten joints.
HUMAN_JOINTS: tuple[str, ...] = HAND.joints

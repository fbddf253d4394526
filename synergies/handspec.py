"""A hand file's contents as data, and their resolution into a HandDescription.

:func:`synergies.handfile.parse_hand_file` reads and checks the YAML into a
:class:`HandSpec` (structure, names, numbers); :func:`resolve_hand` takes it with the
facts of the compiled model (:class:`ModelFacts`: its joints with their limits, its
bodies), which ``hand_assets/handfile.py`` reads with MuJoCo, and returns the
:class:`HandDescription`: the limits from the model, the mapping as a matrix. Every
problem is one line naming the file and the key (:class:`HandFileError`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from synergies.errors import FdmsError
from synergies.hand import HAND, HUMAN_JOINTS, HandDescription, HandMapping


class HandFileError(FdmsError):
    """A hand file is malformed: ``FILE: KEY: problem`` on one line."""

    def __init__(self, path: str | Path, key: str | None, problem: str) -> None:
        self.path = str(path)
        self.key = key
        self.problem = problem
        where = f"{path}: {key}: " if key else f"{path}: "
        super().__init__(where + " ".join(problem.split()))


@dataclass(frozen=True)
class FingerSpec:
    name: str
    human: str  # the human finger it stands for
    joints: tuple[str, ...]  # synergy inputs, in order
    coupled: tuple[str, ...] = ()


@dataclass(frozen=True)
class JointMap:
    """One hand joint from the human posture: sum of weight * human joint, plus offset."""

    weights: tuple[tuple[str, float], ...]
    offset: float = 0.0


@dataclass(frozen=True)
class HandSpec:
    """A parsed, structurally checked hand file (limits still to come from the MJCF)."""

    path: Path
    name: str
    description: str
    mjcf: Path  # absolute
    scene: Path | None  # absolute; None: the MJCF is the bare scene
    palm: str
    fingers: tuple[FingerSpec, ...]
    mapping: dict[str, JointMap] = field(repr=False)
    flat: dict[str, float] = field(default_factory=dict)
    actuators: dict[str, str] = field(default_factory=dict)

    @property
    def joints(self) -> tuple[str, ...]:
        return tuple(j for finger in self.fingers for j in finger.joints)

    @property
    def coupled_joints(self) -> tuple[str, ...]:
        return tuple(j for finger in self.fingers for j in finger.coupled)

    def error(self, key: str | None, problem: str) -> HandFileError:
        return HandFileError(self.path, key, problem)


@dataclass(frozen=True)
class JointFacts:
    """What the compiled model says about one joint."""

    limited: bool
    lower: float
    upper: float
    kind: str = "hinge"  # hinge | slide | ball | free


@dataclass(frozen=True)
class ModelFacts:
    joints: dict[str, JointFacts]
    bodies: frozenset[str]


def resolve_hand(spec: HandSpec, facts: ModelFacts) -> HandDescription:
    """The hand description: limits from the model, the mapping as a matrix.

    A file that describes exactly the paper's hand (its joints, fingers, limits, the
    identity map and the default flat posture) resolves to ``HAND`` itself, so every
    path through a hand file is the paper's own for it.
    """
    mjcf = spec.mjcf.name
    for i, finger in enumerate(spec.fingers):
        for part, names in (("joints", finger.joints), ("coupled", finger.coupled)):
            for joint in names:
                if joint not in facts.joints:
                    raise spec.error(
                        f"fingers[{i}] ({finger.name}).{part}",
                        f"joint {joint!r} is not in {mjcf} (it has {len(facts.joints)} joints: "
                        f"{', '.join(list(facts.joints)[:12])}"
                        f"{', ...' if len(facts.joints) > 12 else ''})",
                    )
    if spec.palm not in facts.bodies:
        raise spec.error("palm", f"body {spec.palm!r} is not in {mjcf}")
    joints = spec.joints
    lower = np.empty(len(joints))
    upper = np.empty(len(joints))
    for k, joint in enumerate(joints):
        jf = facts.joints[joint]
        if jf.kind not in ("hinge", "slide"):
            raise spec.error(
                "fingers", f"joint {joint!r} in {mjcf} is a {jf.kind} joint, not a hinge or slide"
            )
        given = (jf.lower, jf.upper) != (0.0, 0.0)
        if jf.limited and jf.lower < jf.upper and math.isfinite(jf.lower + jf.upper):
            pass
        elif given and not jf.lower < jf.upper:
            # MuJoCo's autolimits leaves an inverted or empty range unlimited.
            raise spec.error(
                "fingers",
                f"joint {joint!r} in {mjcf} has range {jf.lower:g} {jf.upper:g}: "
                "lower must be below upper",
            )
        else:
            raise spec.error(
                "fingers", f"joint {joint!r} in {mjcf} has no limits (give it a range)"
            )
        lower[k], upper[k] = jf.lower, jf.upper
    column = {name: i for i, name in enumerate(HUMAN_JOINTS)}
    matrix = np.zeros((len(joints), len(HUMAN_JOINTS)))
    offset = np.zeros(len(joints))
    for k, joint in enumerate(joints):
        entry = spec.mapping[joint]
        for human, weight in entry.weights:
            matrix[k, column[human]] += weight
        offset[k] = entry.offset
    flat = np.clip(np.zeros(len(joints)), lower, upper)
    for joint, value in spec.flat.items():
        k = joints.index(joint)
        if not lower[k] <= value <= upper[k]:
            raise spec.error(
                f"flat.{joint}", f"{value:g} is outside the joint's range {lower[k]:g} {upper[k]:g}"
            )
        flat[k] = value
    fingers = tuple(f.name for f in spec.fingers)
    humans = tuple(f.human for f in spec.fingers)
    finger_of_joint = tuple(f.name for f in spec.fingers for _ in f.joints)
    identity = joints == HUMAN_JOINTS and np.array_equal(matrix, np.eye(len(joints)))
    if (
        identity
        and fingers == HAND.fingers
        and humans == HAND.fingers
        and finger_of_joint == HAND.finger_of_joint
        and np.array_equal(lower, HAND.lower)
        and np.array_equal(upper, HAND.upper)
        and not offset.any()
        and np.array_equal(flat, HAND.flat_posture())
        and spec.palm == HAND.palm
    ):
        return HAND
    for array in (lower, upper, matrix, offset, flat):
        array.setflags(write=False)
    return HandDescription(
        joints=joints,
        fingers=fingers,
        finger_of_joint=finger_of_joint,
        lower=lower,
        upper=upper,
        name=spec.name,
        human_fingers=None if humans == fingers else humans,
        coupled=tuple(f.coupled for f in spec.fingers),
        mapping=HandMapping(matrix, offset),
        flat=flat,
        palm=spec.palm,
    )

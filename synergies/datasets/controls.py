"""The negative controls of the embedded demonstrations (:mod:`synergies.datasets.demos`).

Each is a demonstration with one part of the task taken away, so that a task (or its
hold) that still succeeds shows the scene, not the hand, did the work:

- ``broken_demo(name)``: the manipulating digits held still (switch and pen: thumb;
  scissors: index and middle; spray: index), which the task must fail;
- ``loosened_demo(name)``: the holding (F) fingers opened by ``LOOSEN_RAD`` from the
  manipulation on (the hold's negative control: the object must slip or drop);
- ``grasp_only_demo(name)``: every digit still from the manipulation on (the free
  actuation it reaches must stay small).

``holding_joints(task)`` names those holding digits (the trial perturbation loosens
them too, ``app/sim/perturb.py``).
"""

from __future__ import annotations

from synergies.datasets.demos import Demo, load_demo, manipulate_span
from synergies.errors import UnknownNameError
from synergies.hand import HAND

# Digits each broken variant holds still.
_BROKEN_HELD: dict[str, tuple[int, ...]] = {
    "switch": HAND.finger_joint_indices("thumb"),
    "scissors": HAND.finger_joint_indices("index") + HAND.finger_joint_indices("middle"),
    "spray": HAND.finger_joint_indices("index"),
    "pen": HAND.finger_joint_indices("thumb"),
}

# The fixed (F) digits that hold the object while the others manipulate.
_HOLDING: dict[str, tuple[int, ...]] = {
    "switch": tuple(
        i for f in ("index", "middle", "ring", "pinky") for i in HAND.finger_joint_indices(f)
    ),
    "scissors": HAND.finger_joint_indices("ring") + HAND.finger_joint_indices("pinky"),
    "spray": tuple(i for f in ("middle", "ring", "pinky") for i in HAND.finger_joint_indices(f)),
    "pen": tuple(
        i for f in ("index", "middle", "ring", "pinky") for i in HAND.finger_joint_indices(f)
    ),
}
LOOSEN_RAD = 0.3


def broken_demo(name: str) -> Demo:
    """The demonstration with the task's manipulating digits frozen at their start values."""
    demo = load_demo(name)
    held = list(_BROKEN_HELD[demo.task])
    postures = demo.postures.copy()
    postures[:, held] = postures[0, held]
    return Demo(f"{name}:broken", demo.task, demo.t, postures, demo.phases, demo.palm_offset)


def holding_joints(task: str) -> tuple[int, ...]:
    """HAND indices of the fixed (F) digits that hold ``task``'s object while the others
    manipulate."""
    if task not in _HOLDING:
        raise UnknownNameError("task", task, tuple(_HOLDING))
    return _HOLDING[task]


def loosened_demo(name: str) -> Demo:
    """The negative control of the hold: the same demonstration with every holding (F)
    finger opened by LOOSEN_RAD from the start of the manipulate phase on (through the
    final hold: a loosened grip does not tighten again by itself). Its object must slip
    or drop, or the scene could hold the object without the grip."""
    demo = load_demo(name)
    begin, _ = manipulate_span(demo)
    postures = demo.postures.copy()
    held = list(_HOLDING[demo.task])
    postures[begin:, held] -= LOOSEN_RAD
    return Demo(
        f"{name}:loosened", demo.task, demo.t, HAND.clamp(postures), demo.phases, demo.palm_offset
    )


def grasp_only_demo(name: str) -> Demo:
    """The grasp alone: every digit still from the manipulate phase on (the arm path
    unchanged). The task signal it reaches is free actuation, which must stay small."""
    demo = load_demo(name)
    begin, _ = manipulate_span(demo)
    postures = demo.postures.copy()
    postures[begin:] = postures[begin]
    return Demo(f"{name}:grasp-only", demo.task, demo.t, postures, demo.phases, demo.palm_offset)

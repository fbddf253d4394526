"""The negative controls of ``fdms sim --perturb``: what is taken from the grip.

* ``loosen`` opens every holding (F) finger by 0.3 rad from the manipulation on
  (``synergies.datasets.controls.loosened_demo``): a test of the grip's geometry.
* ``release[@PHASE][:FINGERS]`` takes the force away from hand servos (force range
  zero, targets unchanged) from the start of PHASE: a test of the grip's force. An
  object that survives it is held by something other than the grip (a cage, a hook).
  FINGERS is ``all`` (default), ``holding`` (the fingers the task's FDMS fixes) or a
  comma-separated list of fingers. PHASE is a phase of the demonstration or
  ``lifted``: the moment the object is lifted off its support (LIFT_CLEARANCE), the
  default for ``all`` and a finger list (from then on, nothing but the grip can carry
  it; ``release@lift``, from the lift's first sample, usually leaves the object on its
  support: ``not_grasped``); ``holding`` defaults to the manipulation's first phase.

The fingers and joint indices are the given hand's (the simulation's, ``sim.hand``):
``release:index`` names that hand's index finger. ``holding`` reads the task's holding
digits, which are the paper's hand's (``synergies.datasets.controls.holding_joints``); on
another hand it is refused (``UnsupportedHandError``).
"""

from __future__ import annotations

from dataclasses import dataclass

from synergies.datasets.controls import holding_joints
from synergies.datasets.demos import MANIPULATE_PHASES, Demo
from synergies.errors import FdmsError, UnknownNameError, UnsupportedHandError
from synergies.hand import HAND, HandDescription

KINDS = ("loosen", "release")
LIFTED = "lifted"


@dataclass(frozen=True)
class Release:
    """Hand servos (indices into the hand's joints) without force from sample ``start``
    on (None: from the sample at which the object is lifted off its support)."""

    phase: str
    fingers: tuple[str, ...]
    joints: tuple[int, ...]
    start: int | None


def parse_release(spec: str, demo: Demo, hand: HandDescription) -> Release:
    """``release[@PHASE][:FINGERS]`` for ``demo`` on ``hand`` (its fingers and joint
    indices); one-line errors name what is wrong."""
    if not spec.startswith("release"):
        raise UnknownNameError("perturbation", spec, KINDS)
    rest = spec[len("release") :]
    fingers_spec = "all"
    if ":" in rest:
        rest, fingers_spec = rest.split(":", 1)
    phase = None
    if rest.startswith("@"):
        phase = rest[1:]
        if not phase:  # "release@": a phase was meant, and none is a typo, not the default
            raise FdmsError(
                f"--perturb {spec}: no phase after @; expected release[@PHASE][:FINGERS]"
            )
    elif rest:
        raise FdmsError(f"--perturb {spec}: expected release[@PHASE][:FINGERS]")
    if fingers_spec == "all":
        fingers, joints = hand.fingers, tuple(range(hand.n_joints))
        default_phase = LIFTED
    elif fingers_spec == "holding":
        if not hand.is_paper:  # the tasks' holding digits are the paper's hand's joints
            raise UnsupportedHandError("release:holding (the task's holding fingers)",
                                       hand.name, (HAND.name,))  # fmt: skip
        joints = holding_joints(demo.task)
        fingers = tuple(f for f in hand.fingers if set(hand.finger_joint_indices(f)) <= set(joints))
        default_phase = MANIPULATE_PHASES[demo.task][0]
    else:
        names = tuple(f.strip() for f in fingers_spec.split(","))
        for name in names:
            if name not in hand.fingers:
                raise UnknownNameError("finger", name, (*hand.fingers, "all", "holding"))
        fingers = names
        joints = tuple(i for f in names for i in hand.finger_joint_indices(f))
        default_phase = LIFTED
    phase = phase or default_phase
    if phase == LIFTED:
        return Release(phase, fingers, joints, None)
    starts = dict(demo.phases)
    if phase not in starts:
        raise UnknownNameError(f"phase of {demo.name}", phase, (*starts, LIFTED))
    return Release(phase, fingers, joints, int(starts[phase]))


def check_kind(spec: str) -> None:
    if spec != "loosen" and not spec.startswith("release"):
        raise UnknownNameError("perturbation", spec, KINDS)

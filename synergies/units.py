"""Function units: which fingers manipulate (M) and which are fixed (F).

A unit is one letter over {M, F} per finger of the hand, in its finger order: five
for the paper's hand (thumb -> pinky, e.g. ``MMFFF``), four for a four-fingered hand
(``MMFF``). The joint subspace J^sub of a unit is the joints of its M fingers, in
canonical joint order. ``FFFFF`` is valid: every finger holds, the synergy has zero PCs.

A hand with other fingers gets the paper's 12 units *reduced* to the fingers it has
(:func:`standard_units`): each finger takes the letter of the human finger it stands
for, units that coincide are kept once, and a unit left with no M finger is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from synergies.errors import InvalidUnitError
from synergies.hand import HAND, HandDescription
from synergies.textfile import shown


def _example(hand: HandDescription) -> str:
    """``MMFFF`` for five fingers, ``MMFF`` for four: the first two manipulate."""
    n = hand.n_fingers
    return "M" * min(2, n) + "F" * max(0, n - 2)


_EXAMPLE = _example(HAND)


@dataclass(frozen=True)
class FunctionUnit:
    """A validated function unit; build it with :func:`parse_unit`."""

    code: str
    # The hand whose fingers the letters name; not part of equality or the hash (a
    # unit is its code; units of two hands are not mixed in one database).
    hand: HandDescription = field(default=HAND, compare=False, repr=False)

    def __post_init__(self) -> None:
        _validate(self.code, self.hand)

    @property
    def manipulating(self) -> tuple[bool, ...]:
        return tuple(letter == "M" for letter in self.code)

    @property
    def manipulating_fingers(self) -> tuple[str, ...]:
        return tuple(f for f, m in zip(self.hand.fingers, self.manipulating, strict=True) if m)

    @property
    def joint_indices(self) -> tuple[int, ...]:
        """J^sub: indices of the joints of the M fingers, ascending."""
        fingers = set(self.manipulating_fingers)
        return tuple(i for i, f in enumerate(self.hand.finger_of_joint) if f in fingers)

    @property
    def fixed_joint_indices(self) -> tuple[int, ...]:
        manipulated = set(self.joint_indices)
        return tuple(i for i in range(self.hand.n_joints) if i not in manipulated)

    @property
    def n_joints(self) -> int:
        return len(self.joint_indices)

    def with_finger(self, finger: str, function: str) -> FunctionUnit:
        """The unit with one finger's function changed (``function`` is "M" or "F")."""
        fingers = self.hand.fingers
        index = fingers.index(finger) if finger in fingers else -1
        if index < 0:
            raise InvalidUnitError(f"unknown finger {finger!r}; valid: {', '.join(fingers)}")
        letters = list(self.code)
        letters[index] = function
        return parse_unit("".join(letters), self.hand)

    def __str__(self) -> str:
        return self.code


def _validate(code: object, hand: HandDescription) -> None:
    example = _example(hand)
    if not isinstance(code, str):
        raise InvalidUnitError(
            f"function unit must be a string like {example!r}, got {shown(code)}"
        )
    n_fingers = hand.n_fingers
    span = f"{hand.fingers[0]}..{hand.fingers[-1]}"
    for position, letter in enumerate(code, start=1):
        if letter not in "MF":
            raise InvalidUnitError(
                f"function unit {code!r}: character {letter!r} at position {position} "
                f"is not M or F (one letter per finger {span}, e.g. {example!r})"
            )
    if len(code) != n_fingers:
        raise InvalidUnitError(
            f"function unit {code!r} has {len(code)} letters, needs {n_fingers} "
            f"(one per finger {span}, e.g. {example!r})"
        )


def parse_unit(code: str | FunctionUnit, hand: HandDescription = HAND) -> FunctionUnit:
    """Parse ``"mmfff"`` / ``"MMFFF"`` into a :class:`FunctionUnit` (case-insensitive)."""
    if isinstance(code, FunctionUnit):
        if code.hand is not hand and code.hand.fingers != hand.fingers:
            raise InvalidUnitError(
                f"function unit {code.code!r} is over the fingers of hand {code.hand.name!r} "
                f"({', '.join(code.hand.fingers)}), not of hand {hand.name!r}"
            )
        return code
    if isinstance(code, str):
        code = code.strip().upper()
    return FunctionUnit(code, hand)


ALL_MANIPULATING = FunctionUnit("MMMMM")

# The paper's table "Units of FDMS", J^sub_1 .. J^sub_12 in that order.
STANDARD_UNITS: tuple[FunctionUnit, ...] = tuple(
    FunctionUnit(code)
    for code in (
        "MMMMM", "MFFFF", "FMMMM", "MMFFF", "FFMMM", "FFFMM",
        "FMFFF", "MMMFF", "FFMFF", "FFMMF", "MMMMF", "FMMMF",
    )
)  # fmt: skip


def all_manipulating(hand: HandDescription = HAND) -> FunctionUnit:
    """Every finger M: the unit of the grasp and task synergies."""
    return ALL_MANIPULATING if hand is HAND else FunctionUnit("M" * hand.n_fingers, hand)


@dataclass(frozen=True)
class ReducedUnit:
    """A hand's unit and the paper's standard units it was reduced from."""

    unit: FunctionUnit
    sources: tuple[str, ...]  # codes of the paper's units (J1..J12 order)


def reduce_code(code: str, hand: HandDescription) -> str:
    """A five-letter code over the human fingers (M/F, or Kamakura's X/Y/Z/O) -> one
    letter per finger of ``hand``: the letter of the human finger each stands for."""
    human = dict(zip(HAND.fingers, code, strict=True))
    return "".join(human[hand.human_finger(f)] for f in hand.fingers)


def reduced_standard_units(hand: HandDescription = HAND) -> tuple[ReducedUnit, ...]:
    """The paper's 12 units reduced to ``hand``'s fingers, in J1..J12 order of first
    appearance; a unit left with no M finger is dropped (it would have no joints)."""
    found: dict[str, list[str]] = {}
    for unit in STANDARD_UNITS:
        code = reduce_code(unit.code, hand)
        if "M" in code:
            found.setdefault(code, []).append(unit.code)
    return tuple(ReducedUnit(FunctionUnit(c, hand), tuple(s)) for c, s in found.items())


def standard_units(hand: HandDescription = HAND) -> tuple[FunctionUnit, ...]:
    """The units a hand supports by default: the paper's 12 for the paper's hand."""
    if hand is HAND:
        return STANDARD_UNITS
    return tuple(r.unit for r in reduced_standard_units(hand))

"""Function units: which fingers manipulate (M) and which are fixed (F).

A unit is five letters over {M, F} in finger order thumb -> pinky, e.g. ``MMFFF``.
The joint subspace J^sub of a unit is the joints of its M fingers, in canonical
joint order. ``FFFFF`` is valid: every finger holds, the synergy has zero PCs.
"""

from __future__ import annotations

from dataclasses import dataclass

from synergies.errors import InvalidUnitError
from synergies.hand import HAND

_EXAMPLE = "MMFFF"


@dataclass(frozen=True)
class FunctionUnit:
    """A validated function unit; build it with :func:`parse_unit`."""

    code: str

    def __post_init__(self) -> None:
        _validate(self.code)

    @property
    def manipulating(self) -> tuple[bool, ...]:
        return tuple(letter == "M" for letter in self.code)

    @property
    def manipulating_fingers(self) -> tuple[str, ...]:
        return tuple(f for f, m in zip(HAND.fingers, self.manipulating, strict=True) if m)

    @property
    def joint_indices(self) -> tuple[int, ...]:
        """J^sub: indices of the joints of the M fingers, ascending."""
        fingers = set(self.manipulating_fingers)
        return tuple(i for i, f in enumerate(HAND.finger_of_joint) if f in fingers)

    @property
    def fixed_joint_indices(self) -> tuple[int, ...]:
        manipulated = set(self.joint_indices)
        return tuple(i for i in range(HAND.n_joints) if i not in manipulated)

    @property
    def n_joints(self) -> int:
        return len(self.joint_indices)

    def with_finger(self, finger: str, function: str) -> FunctionUnit:
        """The unit with one finger's function changed (``function`` is "M" or "F")."""
        index = HAND.fingers.index(finger) if finger in HAND.fingers else -1
        if index < 0:
            raise InvalidUnitError(f"unknown finger {finger!r}; valid: {', '.join(HAND.fingers)}")
        letters = list(self.code)
        letters[index] = function
        return parse_unit("".join(letters))

    def __str__(self) -> str:
        return self.code


def _validate(code: object) -> None:
    if not isinstance(code, str):
        raise InvalidUnitError(f"function unit must be a string like {_EXAMPLE!r}, got {code!r}")
    n_fingers = len(HAND.fingers)
    for position, letter in enumerate(code, start=1):
        if letter not in "MF":
            raise InvalidUnitError(
                f"function unit {code!r}: character {letter!r} at position {position} "
                f"is not M or F (one letter per finger thumb..pinky, e.g. {_EXAMPLE!r})"
            )
    if len(code) != n_fingers:
        raise InvalidUnitError(
            f"function unit {code!r} has {len(code)} letters, needs {n_fingers} "
            f"(one per finger thumb..pinky, e.g. {_EXAMPLE!r})"
        )


def parse_unit(code: str | FunctionUnit) -> FunctionUnit:
    """Parse ``"mmfff"`` / ``"MMFFF"`` into a :class:`FunctionUnit` (case-insensitive)."""
    if isinstance(code, FunctionUnit):
        return code
    if isinstance(code, str):
        code = code.strip().upper()
    return FunctionUnit(code)


ALL_MANIPULATING = FunctionUnit("MMMMM")

# The paper's table "Units of FDMS", J^sub_1 .. J^sub_12 in that order.
STANDARD_UNITS: tuple[FunctionUnit, ...] = tuple(
    FunctionUnit(code)
    for code in (
        "MMMMM", "MFFFF", "FMMMM", "MMFFF", "FFMMM", "FFFMM",
        "FMFFF", "MMMFF", "FFMFF", "FFMMF", "MMMMF", "FMMMF",
    )
)  # fmt: skip

"""The paper's derivation of FDMS units from Kamakura's XYZ notation.

Kamakura's table lists movement units (one symbol per finger, thumb -> pinky):
X, Y, Z are manipulating movements (fingers with the same letter move alike), O is a
finger that does not move. The paper maps X, Y, Z -> M and O -> F, and splits a unit
with several different manipulating symbols into single-function units, one per
symbol (``OXYOO`` -> ``OXOOO`` + ``OOXOO``, i.e. ``FMFFF`` + ``FFMFF``). Frequencies of
units that map to the same FDMS unit are summed.

Applying this literally does *not* give the paper's 12 units exactly; see
:func:`compare_with_paper` and ``docs/kamakura.md``.

For a hand with other fingers (``hand=``), each movement unit is first reduced to the
fingers the hand has -- each finger takes the symbol of the human finger it stands for
(a four-fingered hand without a little finger drops the fifth symbol) -- and then split
the same way; a movement left with no manipulating symbol yields nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

from synergies.hand import HAND, HandDescription
from synergies.units import FunctionUnit, reduce_code, standard_units

# (movement unit, frequency in %) exactly as in the paper's table.
KAMAKURA_TABLE: tuple[tuple[str, float], ...] = (
    ("XXXXX", 8.5), ("XYYYY", 9.0), ("XOOOO", 8.9), ("OXXXX", 3.5),
    ("XXYYY", 1.9), ("XXOOO", 3.2), ("OOXXX", 5.1), ("OOOXX", 2.4),
    ("XYZZZ", 3.5), ("XYOOO", 4.8), ("OXYYY", 2.6), ("OXOOO", 8.9),
    ("XYYOO", 1.9), ("OOXOO", 1.9), ("OOXXO", 1.3), ("XYYYO", 1.0),
)  # fmt: skip


@dataclass(frozen=True)
class DerivedUnit:
    unit: FunctionUnit
    frequency: float  # summed over the movement units that yield it, in %
    sources: tuple[str, ...]  # the Kamakura movement units it came from


def split_movement_unit(movement: str, hand: HandDescription = HAND) -> tuple[FunctionUnit, ...]:
    """One FDMS unit per distinct manipulating symbol, in order of first appearance
    (over ``hand``'s fingers: the movement is reduced to them first)."""
    symbols: list[str] = []
    for letter in movement:
        if letter not in "XYZO":
            raise ValueError(f"movement unit {movement!r}: {letter!r} is not X, Y, Z or O")
    if hand is not HAND:
        movement = reduce_code(movement, hand)
    for letter in movement:
        if letter != "O" and letter not in symbols:
            symbols.append(letter)
    return tuple(
        FunctionUnit("".join("M" if letter == symbol else "F" for letter in movement), hand)
        for symbol in symbols
    )


def derive_units(
    table: tuple[tuple[str, float], ...] = KAMAKURA_TABLE,
    hand: HandDescription = HAND,
) -> tuple[DerivedUnit, ...]:
    """Derived units, highest summed frequency first (ties in order of appearance)."""
    frequency: dict[str, float] = {}
    sources: dict[str, list[str]] = {}
    for movement, percent in table:
        for unit in split_movement_unit(movement, hand):
            frequency[unit.code] = frequency.get(unit.code, 0.0) + percent
            sources.setdefault(unit.code, []).append(movement)
    order = sorted(frequency, key=lambda code: -frequency[code])
    return tuple(
        DerivedUnit(FunctionUnit(code, hand), round(frequency[code], 6), tuple(sources[code]))
        for code in order
    )


@dataclass(frozen=True)
class Comparison:
    derived_only: tuple[str, ...]  # units the derivation yields that the paper's table lacks
    paper_only: tuple[str, ...]  # units in the paper's table the derivation does not yield
    common: tuple[str, ...]


def compare_with_paper(
    derived: tuple[DerivedUnit, ...] | None = None, hand: HandDescription = HAND
) -> Comparison:
    """Against the paper's 12 units (reduced to ``hand``'s fingers for another hand)."""
    if derived is None:
        derived = derive_units(hand=hand)
    derived_codes = [d.unit.code for d in derived]
    paper_codes = [u.code for u in standard_units(hand)]
    return Comparison(
        derived_only=tuple(c for c in derived_codes if c not in paper_codes),
        paper_only=tuple(c for c in paper_codes if c not in derived_codes),
        common=tuple(c for c in paper_codes if c in derived_codes),
    )

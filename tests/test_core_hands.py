"""The synergy core for any hand: units over its fingers, grasp sets mapped through its
hand file, FDMS and switching in its joint space; the paper's hand unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from hand_assets.handfile import builtin_hand_path, load_hand
from synergies.database import SynergyDatabase
from synergies.datasets import grasp_set, hand_grasp_set
from synergies.errors import InvalidUnitError
from synergies.hand import HAND, HandDescription
from synergies.kamakura import compare_with_paper, derive_units
from synergies.switching import SynergySwitcher
from synergies.units import (
    STANDARD_UNITS,
    parse_unit,
    reduced_standard_units,
    standard_units,
)


@pytest.fixture(scope="module")
def four() -> HandDescription:
    return load_hand(builtin_hand_path("four_finger")).description


@pytest.fixture(scope="module")
def five() -> HandDescription:
    return load_hand(builtin_hand_path("five_finger")).description


def test_the_paper_hand_keeps_its_12_units_and_its_grasp_set() -> None:
    assert standard_units(HAND) is STANDARD_UNITS
    assert [r.unit.code for r in reduced_standard_units(HAND)] == [u.code for u in STANDARD_UNITS]
    assert hand_grasp_set(HAND) is grasp_set()


def test_a_four_finger_hand_has_four_letter_units(four: HandDescription) -> None:
    unit = parse_unit("mmff", four)
    assert unit.manipulating_fingers == ("thumb", "index")
    assert unit.n_joints == 8 and unit.fixed_joint_indices == tuple(range(8, 16))
    assert unit.with_finger("ring", "M").code == "MMFM"
    with pytest.raises(
        InvalidUnitError, match=r"needs 4 \(one per finger thumb..ring, e.g. 'MMFF'\)"
    ):
        parse_unit("MMFFF", four)
    with pytest.raises(InvalidUnitError, match="unknown finger 'pinky'"):
        unit.with_finger("pinky", "M")
    # A paper's-hand unit is not silently taken for another hand's.
    with pytest.raises(InvalidUnitError, match="over the fingers of hand 'paper'"):
        parse_unit(parse_unit("MMFF" + "F"), four)


def test_the_paper_units_reduce_to_the_fingers_a_hand_has(four: HandDescription) -> None:
    reduced = {r.unit.code: r.sources for r in reduced_standard_units(four)}
    # The pinky's letter is dropped; units that coincide are kept once, in J order.
    assert list(reduced) == ["MMMM", "MFFF", "FMMM", "MMFF", "FFMM", "FFFM", "FMFF", "MMMF", "FFMF"]
    assert reduced["MMMM"] == ("MMMMM", "MMMMF")
    assert reduced["FFMM"] == ("FFMMM", "FFMMF")


def test_kamakura_on_five_human_fingers_is_the_paper_derivation(five: HandDescription) -> None:
    paper = [(d.unit.code, d.frequency, d.sources) for d in derive_units()]
    other = [(d.unit.code, d.frequency, d.sources) for d in derive_units(hand=five)]
    assert other == paper
    assert compare_with_paper(hand=five) == compare_with_paper()


def test_kamakura_reduced_to_four_fingers_sums_what_merges(four: HandDescription) -> None:
    derived = {d.unit.code: d for d in derive_units(hand=four)}
    # OOOXX and OOXXO and ... lose the pinky; XOOOO and XYYYY's thumb stay MFFF.
    assert derived["FFFM"].sources == ("OOOXX",)
    assert "MMMMF" not in derived and all(len(c) == 4 for c in derived)
    assert sum(d.frequency for d in derived.values()) > 0


def test_the_grasp_set_is_the_feix_set_mapped(four: HandDescription) -> None:
    mapped = hand_grasp_set(four)
    assert mapped.shape[1] == 16
    assert np.all(mapped >= four.lower) and np.all(mapped <= four.upper)
    # Every mapped posture is a mapped human one (overlaps removed, nothing invented).
    human = four.from_human(grasp_set())
    assert len(mapped) <= len(human)
    np.testing.assert_array_equal(mapped[0], human[0])


def test_fdms_and_switching_run_in_the_hand_joint_space(four: HandDescription) -> None:
    db = SynergyDatabase.build(hand_grasp_set(four), hand=four)
    assert db.names[:3] == ("grasp", "fdms:MMMM", "fdms:MFFF")
    syn = db.fdms("FMMF")  # not a standard unit: fitted on demand
    assert syn.joint_names == tuple(j for j in four.joints if not j.startswith(("thumb", "ring")))
    switcher = SynergySwitcher(db, "grasp", pcs=2)
    posture = four.from_human(grasp_set()[500])
    switcher.set_unit("MMFF", posture, 0.0)
    out = switcher.project(four.from_human(grasp_set()[900]), 1.0)
    assert out.target.shape == (16,) and out.coords.shape == (2,)
    fixed = list(switcher.unit.fixed_joint_indices)
    np.testing.assert_array_equal(out.target[fixed], posture[fixed])


def test_a_database_remembers_its_hand(four: HandDescription, tmp_path) -> None:  # type: ignore[no-untyped-def]
    db = SynergyDatabase.build(hand_grasp_set(four), hand=four)
    path = db.save(tmp_path / "db.yaml")
    assert "hand: four_finger" in path.read_text()
    again = SynergyDatabase.load(path, hand=four)
    np.testing.assert_array_equal(again.get("fdms:MMFF").pca.components,
                                  db.get("fdms:MMFF").pca.components)  # fmt: skip
    with pytest.raises(ValueError, match="fitted over other joints than hand 'paper'"):
        SynergyDatabase.load(path)
    with pytest.raises(ValueError, match="not available for hand 'four_finger'"):
        db.auto_selector()


def test_the_paper_database_file_is_unchanged_by_the_hand_field(tmp_path) -> None:  # type: ignore[no-untyped-def]
    text = SynergyDatabase.build(grasp_set()).save(tmp_path / "db.yaml").read_text()
    assert "hand:" not in text and "(n_postures, 10)" in text

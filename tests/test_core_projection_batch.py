"""The projection of many postures at once, and non-finite input.

A batch is projected in blocks of matrix products (``synergies.synergy._BATCH_BLOCK``),
or with broadcasting when every posture has its own lock: each must give what the
postures give one by one, whatever the block size, the input's layout (lists, Fortran
order, strides, float32) and shape (empty, stacked). A NaN or inf reading on a fixed
(F) joint -- a glove sensor dropping out -- must leak into no output, on any of those
paths. The projection's formula and properties are in tests/test_core_projection.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from projection_fixtures import MID, PROPERTY, case, hand_data

import synergies.synergy as synergy_module
from synergies.errors import FdmsError
from synergies.hand import HAND
from synergies.synergy import fit_fdms, fit_grasp_synergy
from synergies.units import STANDARD_UNITS

# -- batch == per sample -----------------------------------------------------------------------------


@PROPERTY
@given(case())
def test_batch_equals_per_sample(c: tuple) -> None:
    syn, postures, lock, k = c
    for clamp in (True, False):
        batch = syn.project(postures, k, lock, clamp=clamp)
        single = np.array([syn.project(p, k, lock, clamp=clamp) for p in postures])
        assert batch.shape == postures.shape
        np.testing.assert_allclose(batch, single, rtol=0, atol=1e-13)
    z = syn.coords(postures, k)
    np.testing.assert_allclose(z, np.array([syn.coords(p, k) for p in postures]), atol=1e-13)
    np.testing.assert_allclose(syn.posture_from_coords(z, lock),
                               np.array([syn.posture_from_coords(r, lock) for r in z]),
                               atol=1e-13)  # fmt: skip


@PROPERTY
@given(case())
def test_each_row_alone_is_the_one_posture_projection_to_the_bit(c: tuple) -> None:
    """``project_each`` (what an evaluation's approximation takes) is exact, not within
    rounding: a replay's physics carries a last-bit difference into knife-edge cells."""
    syn, postures, lock, k = c
    each = syn.project_each(postures, k, lock)
    single = np.array([syn.project(p, k, lock) for p in postures])
    assert each.view(np.uint64).tolist() == single.view(np.uint64).tolist()
    strided = np.asfortranarray(np.repeat(postures, 2, axis=0)[::2])  # not C-contiguous
    assert np.array_equal(syn.project_each(strided, k, lock), single)


def test_each_row_rejects_a_batch_of_the_wrong_shape() -> None:
    syn = fit_grasp_synergy(hand_data(4, 50))
    with pytest.raises(FdmsError, match=r"postures must be \(n, 10\)"):
        syn.project_each(MID, 2, HAND.flat_posture())
    with pytest.raises(FdmsError, match="number of PCs 11"):
        syn.project_each(MID[None], 11, HAND.flat_posture())


@pytest.mark.parametrize("block", [1, 7, 64])
def test_batch_blocks_do_not_change_the_result(block: int, monkeypatch: pytest.MonkeyPatch) -> None:
    syn = fit_grasp_synergy(hand_data(5, 100))
    rng = np.random.default_rng(block)
    postures = rng.uniform(HAND.lower - 0.3, HAND.upper + 0.3, (203, 10))
    lock = HAND.flat_posture()
    whole = syn.project(postures, 3, lock)
    monkeypatch.setattr(synergy_module, "_BATCH_BLOCK", block)
    blocked = syn.project(postures, 3, lock)
    np.testing.assert_allclose(blocked, whole, rtol=0, atol=1e-13)
    np.testing.assert_allclose(
        blocked, np.array([syn.project(p, 3, lock) for p in postures]), rtol=0, atol=1e-13
    )


def test_batch_accepts_lists_non_contiguous_and_float32_input() -> None:
    syn = fit_fdms(hand_data(9, 60), "MMFFF")
    postures = hand_data(10, 40)
    lock = HAND.flat_posture()
    expected = syn.project(postures, 2, lock)
    assert np.array_equal(syn.project(postures.tolist(), 2, lock), expected)
    fortran = np.asfortranarray(postures)
    np.testing.assert_allclose(syn.project(fortran, 2, lock), expected, rtol=0, atol=1e-13)
    strided = np.repeat(postures, 2, axis=0)[::2]
    np.testing.assert_allclose(syn.project(strided, 2, lock), expected, rtol=0, atol=1e-13)
    out32 = syn.project(postures.astype(np.float32), 2, lock)
    assert out32.dtype == np.float64
    # the input is not modified
    copy = postures.copy()
    syn.project(postures, 2, lock)
    assert np.array_equal(postures, copy)


def test_batch_shapes_empty_and_stacked() -> None:
    syn = fit_fdms(hand_data(13, 40), "FMMMM")
    lock = HAND.flat_posture()
    assert syn.project(np.zeros((0, 10)), 3, lock).shape == (0, 10)
    stacked = hand_data(14, 24).reshape(4, 6, 10)
    out = syn.project(stacked, 3, lock)
    assert out.shape == (4, 6, 10)
    np.testing.assert_allclose(
        out.reshape(24, 10), syn.project(stacked.reshape(24, 10), 3, lock), atol=1e-13
    )


def test_batch_with_one_lock_per_posture() -> None:
    syn = fit_fdms(hand_data(16, 60), "MMFFF")
    rng = np.random.default_rng(16)
    postures = rng.uniform(HAND.lower - 0.2, HAND.upper + 0.2, (25, 10))
    locks = rng.uniform(HAND.lower, HAND.upper, (25, 10))
    for clamp in (True, False):
        batch = syn.project(postures, 2, locks, clamp=clamp)
        single = np.array(
            [syn.project(p, 2, q, clamp=clamp) for p, q in zip(postures, locks, strict=True)]
        )
        np.testing.assert_allclose(batch, single, rtol=0, atol=1e-13)
        fixed = list(syn.unit.fixed_joint_indices)
        assert np.array_equal(batch[:, fixed], locks[:, fixed])


# -- non-finite input -------------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_on_an_f_joint_does_not_leak(bad: float) -> None:
    # The projection of the M joints depends on p_sub only and the F joints are the lock
    # values "exactly": a NaN / inf reading on a fixed finger (a glove sensor dropping
    # out) must not turn the whole target into NaN.
    syn = fit_fdms(hand_data(15, 60), "MFFFF")
    lock = HAND.flat_posture() + 0.1
    p = MID.copy()
    expected = syn.project(p, 2, lock)
    p[5] = bad  # middle_pip: a fixed joint of MFFFF
    assert np.array_equal(syn.project(p, 2, lock), expected)
    assert np.array_equal(syn.project(p[None, :], 2, lock)[0], expected)
    # Row by row: the bad row alone is projected again, its neighbours as they were.
    each = syn.project_each(np.stack([MID, p, MID + 0.01]), 2, lock)
    assert np.array_equal(each[1], expected)
    assert np.array_equal(each[2], syn.project(MID + 0.01, 2, lock))


THUMB_FIXED_UNITS = [u.code for u in STANDARD_UNITS if u.code[0] == "F"]


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("unit", THUMB_FIXED_UNITS)
def test_non_finite_input_on_a_fixed_thumb_does_not_leak(unit: str, bad: float) -> None:
    """Every standard unit with a fixed thumb: the first fixed joint is index 0, where
    the guard's sentinel test (``>= 0``) is the only thing that catches the NaN."""
    syn = fit_fdms(hand_data(17, 60), unit)
    assert syn.unit.fixed_joint_indices[0] == 0
    lock = HAND.flat_posture() + 0.1
    clean = MID.copy()
    expected = syn.project(clean, 2, lock)
    for joint in syn.unit.fixed_joint_indices:  # thumb_rot first, and every other F joint
        p = clean.copy()
        p[joint] = bad
        assert np.array_equal(syn.project(p, 2, lock), expected), (unit, joint)
        # batches (matmul: the same values as one by one up to rounding, so compared
        # with the batch of clean postures): one lock for all, the blocked path ...
        batch, clean_batch = np.stack([clean, p, clean, p]), np.stack([clean] * 4)
        assert np.array_equal(syn.project(batch, 2, lock), syn.project(clean_batch, 2, lock)), (
            unit,
            joint,
        )
        locks = np.stack([lock] * 4)  # ... and one lock per posture
        assert np.array_equal(syn.project(batch, 2, locks), syn.project(clean_batch, 2, locks)), (
            unit,
            joint,
        )


def test_the_fixed_thumb_cases_are_the_standard_units_with_an_f_thumb() -> None:
    assert THUMB_FIXED_UNITS == ["FMMMM", "FFMMM", "FFFMM", "FMFFF", "FFMFF", "FFMMF", "FMMMF"]

"""PCA of posture matrices: eigen-decomposition, ratios, sign convention, modes.

Property tests run on seeded random data (the seed and the shape come from
hypothesis) so the data is generic -- distinct eigenvalues -- where a property needs
that, plus raw hypothesis arrays (constant columns, duplicate rows, rank deficiency)
where it does not.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from synergies.errors import FdmsError
from synergies.pca import MODES, PCAFit, fit_pca, fix_signs

PROPERTY = settings(max_examples=60, deadline=None)


def generic_data(seed: int, n: int, d: int) -> np.ndarray:
    """n x d data with well separated variances along a random rotation, mean far from 0."""
    rng = np.random.default_rng(seed)
    scales = 0.4 * 0.6 ** np.arange(d) * rng.uniform(0.9, 1.1, d)
    rotation, _ = np.linalg.qr(rng.standard_normal((d, d)))
    mean = rng.uniform(0.3, 1.3, d)
    return mean + (rng.standard_normal((n, d)) * scales) @ rotation.T


@st.composite
def generic(draw: st.DrawFn, min_d: int = 1, max_d: int = 10) -> np.ndarray:
    d = draw(st.integers(min_d, max_d))
    n = draw(st.integers(max(2, 5 * d), 200))
    return generic_data(draw(st.integers(0, 2**32 - 1)), n, d)


# Bounded floats, any shape from 2 x 1 to 40 x 10: includes constant columns,
# repeated rows and rank-deficient matrices.
raw = hnp.arrays(
    np.float64,
    st.tuples(st.integers(2, 40), st.integers(1, 10)),
    elements=st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False),
)


# -- the decomposition -----------------------------------------------------------------


@PROPERTY
@given(raw, st.sampled_from(MODES))
def test_components_are_orthonormal(data: np.ndarray, mode: str) -> None:
    fit = fit_pca(data, mode)
    d = data.shape[1]
    assert fit.components.shape == (d, d)
    np.testing.assert_allclose(fit.components.T @ fit.components, np.eye(d), atol=1e-10)
    np.testing.assert_allclose(fit.components @ fit.components.T, np.eye(d), atol=1e-10)
    for k in range(d + 1):
        basis = fit.basis(k)
        assert basis.shape == (d, k)
        np.testing.assert_allclose(basis.T @ basis, np.eye(k), atol=1e-10)


@PROPERTY
@given(raw)
def test_eigenpairs_diagonalise_the_sample_covariance(data: np.ndarray) -> None:
    fit = fit_pca(data)
    covariance = np.atleast_2d(np.cov(data, rowvar=False))  # (n - 1) normalisation
    np.testing.assert_allclose(fit.mean, data.mean(axis=0), rtol=0, atol=1e-12)
    scale = max(1.0, float(np.abs(covariance).max()))
    np.testing.assert_allclose(
        covariance @ fit.components, fit.components * fit.eigenvalues, atol=1e-10 * scale
    )
    np.testing.assert_allclose(
        fit.components @ np.diag(fit.eigenvalues) @ fit.components.T, covariance, atol=1e-10 * scale
    )
    assert np.all(fit.eigenvalues >= 0.0)
    assert np.all(np.diff(fit.eigenvalues) <= 0.0), "eigenvalues must be sorted descending"
    assert fit.n_samples == data.shape[0]
    assert fit.n_dims == data.shape[1]


@PROPERTY
@given(raw)
def test_both_modes_have_the_same_spectrum_but_different_centres(data: np.ndarray) -> None:
    centred, paper = fit_pca(data, "centred"), fit_pca(data, "paper")
    assert np.array_equal(centred.eigenvalues, paper.eigenvalues)
    assert np.array_equal(centred.components, paper.components)
    assert np.array_equal(centred.mean, paper.mean)
    assert np.array_equal(centred.center, centred.mean)
    assert np.array_equal(paper.center, np.zeros(data.shape[1]))
    assert centred.mode == "centred" and paper.mode == "paper"


# -- contribution ratios ------------------------------------------------------------------


@PROPERTY
@given(raw)
def test_cumulative_ratio_is_non_decreasing_and_ends_at_one(data: np.ndarray) -> None:
    fit = fit_pca(data)
    assume(fit.eigenvalues.sum() > 0.0)
    ratio, cumulative = fit.contribution_ratio, fit.cumulative_ratio
    assert np.all(ratio >= 0.0)
    np.testing.assert_allclose(ratio.sum(), 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cumulative, np.cumsum(ratio), rtol=0, atol=1e-12)
    assert np.all(np.diff(cumulative) >= 0.0)
    assert np.all(cumulative <= 1.0)
    assert cumulative[-1] == 1.0


def test_ratios_of_zero_variance_data_are_zero() -> None:
    fit = fit_pca(np.ones((5, 3)))
    assert np.array_equal(fit.eigenvalues, np.zeros(3))
    assert np.array_equal(fit.contribution_ratio, np.zeros(3))
    assert np.array_equal(fit.cumulative_ratio, np.zeros(3))


def _fit_with_eigenvalues(values: list[float]) -> PCAFit:
    d = len(values)
    return PCAFit("centred", np.zeros(d), np.array(values, dtype=float), np.eye(d), 100)


@PROPERTY
@given(
    st.lists(st.floats(0.0, 10.0), min_size=1, max_size=10).map(sorted).map(lambda v: v[::-1]),
    st.floats(1e-6, 1.0),
)
def test_pcs_for_ratio_is_the_smallest_k_reaching_the_threshold(
    values: list[float], threshold: float
) -> None:
    assume(sum(values) > 0.0)
    fit = _fit_with_eigenvalues(values)
    cumulative = fit.cumulative_ratio
    k = fit.pcs_for_ratio(threshold)
    assert 1 <= k <= len(values)
    # reaches the threshold (>=; 1e-12 absorbs the round-off of the cumulative sum) ...
    assert cumulative[k - 1] >= threshold - 1e-12
    # ... and no smaller k does
    assert all(cumulative[j] < threshold - 1e-12 for j in range(k - 1))


def test_pcs_for_ratio_hand_computed() -> None:
    # eigenvalues 4, 3, 2, 1 -> ratios 0.4, 0.3, 0.2, 0.1 -> cumulative 0.4, 0.7, 0.9, 1.0
    fit = _fit_with_eigenvalues([4.0, 3.0, 2.0, 1.0])
    np.testing.assert_allclose(fit.cumulative_ratio, [0.4, 0.7, 0.9, 1.0], rtol=0, atol=1e-15)
    assert fit.pcs_for_ratio(0.3) == 1
    assert fit.pcs_for_ratio(0.4) == 1  # exactly reached counts (>=)
    assert fit.pcs_for_ratio(0.41) == 2
    assert fit.pcs_for_ratio(0.7) == 2
    assert fit.pcs_for_ratio(0.8) == 3
    assert fit.pcs_for_ratio(0.9) == 3
    assert fit.pcs_for_ratio(0.9000001) == 4
    assert fit.pcs_for_ratio(1.0) == 4


@pytest.mark.parametrize("threshold", [0.0, -0.1, 1.0000001, 2.0, float("nan")])
def test_pcs_for_ratio_rejects_thresholds_outside_0_1(threshold: float) -> None:
    with pytest.raises(FdmsError, match="threshold"):
        _fit_with_eigenvalues([2.0, 1.0]).pcs_for_ratio(threshold)


# -- sign convention ---------------------------------------------------------------------


@PROPERTY
@given(generic(), st.integers(0, 2**32 - 1))
def test_sign_convention_makes_row_order_irrelevant(data: np.ndarray, seed: int) -> None:
    permuted = data[np.random.default_rng(seed).permutation(data.shape[0])]
    a, b = fit_pca(data), fit_pca(permuted)
    # Same numbers up to summation-order round-off -- and above all the same signs.
    np.testing.assert_allclose(a.eigenvalues, b.eigenvalues, rtol=1e-10, atol=1e-14)
    # (a flipped column would differ by 2 |entry|, i.e. by >= 2 / sqrt(d) somewhere)
    np.testing.assert_allclose(a.components, b.components, rtol=0, atol=1e-9)


@PROPERTY
@given(generic())
def test_negated_data_gives_bit_identical_components(data: np.ndarray) -> None:
    # -X has the bit-identical covariance; its eigenvectors must come out the same.
    a, b = fit_pca(data), fit_pca(-data)
    assert np.array_equal(a.components, b.components)
    assert np.array_equal(a.eigenvalues, b.eigenvalues)
    assert np.array_equal(a.mean, -b.mean)


@PROPERTY
@given(generic())
def test_largest_entry_of_every_component_is_positive(data: np.ndarray) -> None:
    components = fit_pca(data).components
    columns = np.arange(components.shape[1])
    pivot = np.argmax(np.abs(components), axis=0)
    assert np.all(components[pivot, columns] > 0.0)


@PROPERTY
@given(raw, st.integers(0, 2**32 - 1))
def test_fix_signs_ignores_the_sign_the_solver_returned(data: np.ndarray, seed: int) -> None:
    components = fit_pca(data).components
    flips = np.random.default_rng(seed).choice([-1.0, 1.0], components.shape[1])
    assert np.array_equal(fix_signs(components * flips), fix_signs(components))
    assert np.array_equal(fix_signs(components), components)  # already normalised


def test_fix_signs_on_exact_ties_uses_the_first_entry() -> None:
    h = np.sqrt(0.5)
    flipped = fix_signs(np.array([[-h, h], [h, h]]))
    assert np.array_equal(flipped, np.array([[h, h], [-h, h]]))
    assert fix_signs(np.zeros((0, 0))).shape == (0, 0)


# -- hand-computed two-joint example ----------------------------------------------------------


# Four postures of a 2-joint finger around the mean m = (0.8, 0.5): two along the
# direction u = (3, 4)/5 at +-0.5 and two along the perpendicular v = (4, -3)/5 at
# +-0.25:
#   m + 0.5 u  = (1.1, 0.9)     m - 0.5 u  = (0.5, 0.1)
#   m + 0.25 v = (1.0, 0.35)    m - 0.25 v = (0.6, 0.65)
# Sample covariance (n - 1 = 3):  C = (2 * 0.25 u u^T + 2 * 0.0625 v v^T) / 3
#                                   = (1/6) u u^T + (1/24) v v^T
# so the eigenpairs are lambda_1 = 1/6 with u and lambda_2 = 1/24 with v.
# Sign convention (largest |entry| positive): u = (0.6, 0.8) stays, v = (0.8, -0.6) stays.
# Contribution: (1/6) / (1/6 + 1/24) = (4/24) / (5/24) = 0.8 and 0.2; cumulative 0.8, 1.0.
TWO_JOINT = np.array([[1.1, 0.9], [0.5, 0.1], [1.0, 0.35], [0.6, 0.65]])


def test_two_joint_example_by_hand() -> None:
    fit = fit_pca(TWO_JOINT)
    np.testing.assert_allclose(fit.mean, [0.8, 0.5], rtol=0, atol=1e-15)
    np.testing.assert_allclose(fit.eigenvalues, [1 / 6, 1 / 24], rtol=0, atol=1e-15)
    np.testing.assert_allclose(fit.components, [[0.6, 0.8], [0.8, -0.6]], rtol=0, atol=1e-14)
    np.testing.assert_allclose(fit.contribution_ratio, [0.8, 0.2], rtol=0, atol=1e-14)
    np.testing.assert_allclose(fit.cumulative_ratio, [0.8, 1.0], rtol=0, atol=1e-14)
    assert fit.pcs_for_ratio(0.8) == 1
    assert fit.pcs_for_ratio(0.81) == 2
    assert fit.pcs_for_ratio(0.9) == 2


# -- bad input ---------------------------------------------------------------------------


def test_fit_pca_rejects_bad_input() -> None:
    with pytest.raises(FdmsError, match="at least 2 postures, got 1"):
        fit_pca(np.ones((1, 3)))
    with pytest.raises(FdmsError, match="must be 2-D"):
        fit_pca(np.ones(3))
    with pytest.raises(FdmsError, match="NaN or inf"):
        fit_pca(np.array([[0.0, 1.0], [np.nan, 2.0], [1.0, 0.0]]))
    with pytest.raises(FdmsError, match="NaN or inf"):
        fit_pca(np.array([[0.0, 1.0], [np.inf, 2.0], [1.0, 0.0]]))
    with pytest.raises(FdmsError, match="unknown PCA mode 'uncentred'; valid: centred, paper"):
        fit_pca(np.eye(3), "uncentred")
    with pytest.raises(FdmsError, match=r"number of PCs 3 out of range 0\.\.2"):
        fit_pca(TWO_JOINT).basis(3)


@PROPERTY
@given(generic(min_d=2))
def test_fit_does_not_depend_on_memory_layout(data: np.ndarray) -> None:
    # Equal data must give bit-equal fits: a column selection X[:, J] is Fortran-ordered.
    reference = fit_pca(data)
    wide = np.zeros((data.shape[0], 2 * data.shape[1]))
    wide[:, ::2] = data
    for variant in (np.asfortranarray(data), wide[:, ::2], data[:, list(range(data.shape[1]))]):
        fit = fit_pca(variant)
        for name in ("mean", "eigenvalues", "components"):
            assert np.array_equal(getattr(fit, name), getattr(reference, name)), name

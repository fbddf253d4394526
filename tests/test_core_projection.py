"""Synergies and projection with locked fingers: grasp synergy, FDMS, task synergy.

M joints get c + S_k S_k^T (p_sub - c), F joints the lock values exactly, then the
result is clamped to the joint limits. Here: the fits, the projection's properties on
single postures and small batches, the coordinates, and a two-joint example computed
by hand. The batch paths (blocks, layouts, one lock per posture) and non-finite input
are in tests/test_core_projection_batch.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from projection_fixtures import MID, PROPERTY, case, hand_data, modes, seeds, units

from synergies.errors import FdmsError, InvalidUnitError
from synergies.hand import HAND
from synergies.pca import fit_pca
from synergies.synergy import fit_fdms, fit_grasp_synergy, fit_task_synergy
from synergies.units import STANDARD_UNITS, parse_unit

# -- the fitted synergies ----------------------------------------------------------------------


@PROPERTY
@given(seeds, modes)
def test_fdms_mmmmm_is_the_grasp_synergy(seed: int, mode: str) -> None:
    data = hand_data(seed, 50)
    grasp, fdms = fit_grasp_synergy(data, mode), fit_fdms(data, "MMMMM", mode)
    for name in ("mean", "eigenvalues", "components"):
        assert np.array_equal(getattr(grasp.pca, name), getattr(fdms.pca, name)), name
    assert grasp.pca.mode == fdms.pca.mode == mode
    assert grasp.source_hash == fdms.source_hash
    assert grasp.joint_indices == fdms.joint_indices == tuple(range(10))
    assert (grasp.name, grasp.kind, fdms.name, fdms.kind) == (
        "grasp",
        "grasp",
        "fdms:MMMMM",
        "fdms",
    )
    lock, postures = HAND.flat_posture(), data[:7]
    for k in range(11):
        assert np.array_equal(grasp.project(postures, k, lock), fdms.project(postures, k, lock))


@PROPERTY
@given(seeds, units, modes)
def test_fdms_is_pca_over_its_joint_subspace(seed: int, code: str, mode: str) -> None:
    data = hand_data(seed, 40)
    syn = fit_fdms(data, code, mode)
    unit = parse_unit(code)
    sub = [
        j
        for j, finger in enumerate(HAND.finger_of_joint)
        if code[HAND.fingers.index(finger)] == "M"
    ]
    assert list(syn.joint_indices) == sub == list(unit.joint_indices)
    assert syn.max_pcs == len(sub) == 2 * code.count("M")
    assert syn.joint_names == tuple(HAND.joints[j] for j in sub)
    expected = fit_pca(data[:, sub], mode)
    assert np.array_equal(syn.pca.components, expected.components)
    assert np.array_equal(syn.pca.eigenvalues, expected.eigenvalues)
    assert syn.name == f"fdms:{code}" and syn.unit.code == code and syn.mode == mode
    syn.check_pcs(syn.max_pcs)
    with pytest.raises(FdmsError, match=rf"{syn.max_pcs} PCs; number of PCs {syn.max_pcs + 1}"):
        syn.project(data[0], syn.max_pcs + 1, data[0])


def test_task_synergy_stacks_its_demonstrations() -> None:
    demos = [hand_data(1, 30), hand_data(2, 45), hand_data(3, 12)]
    syn = fit_task_synergy("scissors", demos)
    assert (syn.name, syn.kind, syn.unit.code) == ("task:scissors", "task", "MMMMM")
    stacked = np.vstack(demos)
    assert syn.pca.n_samples == 87
    assert np.array_equal(syn.pca.components, fit_pca(stacked).components)
    assert syn.source_hash == fit_task_synergy("scissors", stacked).source_hash
    with pytest.raises(FdmsError, match="no demonstrations"):
        fit_task_synergy("scissors", [])
    with pytest.raises(FdmsError, match=r"must be \(n, 10\)"):
        fit_task_synergy("scissors", [np.ones((20, 9))])


def test_fits_reject_bad_matrices_and_units() -> None:
    with pytest.raises(FdmsError, match=r"must be \(n, 10\), got \(20, 8\)"):
        fit_grasp_synergy(np.ones((20, 8)))
    with pytest.raises(InvalidUnitError, match="position 2"):
        fit_fdms(hand_data(0, 20), "MXFFF")


def test_standard_units_fit_on_any_data() -> None:
    data = hand_data(11, 80)
    for unit in STANDARD_UNITS:
        syn = fit_fdms(data, unit)
        assert syn.max_pcs == unit.n_joints
        assert syn.project(data, syn.max_pcs, data[0]).shape == data.shape


def test_data_hash_is_sha256_of_shape_and_bytes() -> None:
    import hashlib

    from synergies.synergy import data_hash

    data = hand_data(12, 25)
    expected = hashlib.sha256(str(data.shape).encode())
    expected.update(data.tobytes())
    assert data_hash(data) == expected.hexdigest()
    assert data_hash(np.asfortranarray(data)) == data_hash(data) == data_hash(data.tolist())
    assert data_hash(data[:24]) != data_hash(data)
    assert data_hash(data.reshape(50, 5)) != data_hash(data)  # the shape counts
    changed = data.copy()
    changed[3, 4] = np.nextafter(changed[3, 4], 2.0)  # one ulp
    assert data_hash(changed) != data_hash(data)
    assert len(data_hash(np.zeros((0, 10)))) == 64


# -- projection --------------------------------------------------------------------------------


@PROPERTY
@given(case())
def test_f_joints_are_exactly_the_lock_values(c: tuple) -> None:
    syn, postures, lock, k = c
    fixed = list(syn.unit.fixed_joint_indices)
    for clamp in (True, False):
        batch = syn.project(postures, k, lock, clamp=clamp)
        assert np.array_equal(
            batch[:, fixed], np.broadcast_to(lock[fixed], (len(postures), len(fixed)))
        )
        for p in postures:
            assert np.array_equal(syn.project(p, k, lock, clamp=clamp)[fixed], lock[fixed])
        z = syn.coords(postures, k)
        assert np.array_equal(syn.posture_from_coords(z, lock, clamp=clamp)[:, fixed],
                              np.broadcast_to(lock[fixed], (len(postures), len(fixed))))  # fmt: skip


@PROPERTY
@given(case())
def test_projection_is_the_formula(c: tuple) -> None:
    syn, postures, lock, k = c
    sub = list(syn.joint_indices)
    basis, center = syn.pca.components[:, :k], syn.pca.center
    expected = np.tile(lock, (len(postures), 1))
    expected[:, sub] = center + (postures[:, sub] - center) @ basis @ basis.T
    np.testing.assert_allclose(syn.project(postures, k, lock, clamp=False), expected, atol=1e-12)
    np.testing.assert_allclose(syn.project(postures, k, lock), HAND.clamp(expected), atol=1e-12)


@PROPERTY
@given(case())
def test_clamped_projection_is_the_clamped_unclamped_one(c: tuple) -> None:
    syn, postures, lock, k = c
    clamped = syn.project(postures, k, lock)
    assert np.all(clamped >= HAND.lower) and np.all(clamped <= HAND.upper)
    assert np.array_equal(clamped, HAND.clamp(syn.project(postures, k, lock, clamp=False)))
    assert np.array_equal(syn.project(postures[0], k, lock),
                          HAND.clamp(syn.project(postures[0], k, lock, clamp=False)))  # fmt: skip


@PROPERTY
@given(case())
def test_projection_is_idempotent_without_clamp(c: tuple) -> None:
    syn, postures, lock, k = c
    once = syn.project(postures, k, lock, clamp=False)
    twice = syn.project(once, k, lock, clamp=False)
    np.testing.assert_allclose(twice, once, rtol=0, atol=1e-12)


@PROPERTY
@given(seeds, units, modes, st.data())
def test_projection_is_idempotent_with_clamp_inside_the_limits(
    seed: int, code: str, mode: str, data: st.DataObject
) -> None:
    # Training data along the ray t * MID (t in 0.6..1.4, inside the limits) plus a small
    # generic spread, so in both modes (through the mean / through the origin) the
    # projection of a query near the ray stays well inside the limits: the clamp is
    # inactive and the projection must be idempotent with it on.
    rng = np.random.default_rng(seed)
    n = 80
    training = rng.uniform(0.6, 1.4, (n, 1)) * MID + hand_data(seed, n, spread=0.02) - MID
    syn = fit_fdms(training, code, mode)
    k = data.draw(st.integers(1 if syn.max_pcs else 0, syn.max_pcs), label="k")
    postures = rng.uniform(0.8, 1.2, (20, 1)) * MID + rng.uniform(-0.03, 0.03, (20, 10))
    lock = rng.uniform(HAND.lower, HAND.upper)
    once = syn.project(postures, k, lock)
    assert np.array_equal(once, syn.project(postures, k, lock, clamp=False)), "clamp inactive"
    assert np.all((once > HAND.lower) & (once < HAND.upper))
    twice = syn.project(once, k, lock)
    np.testing.assert_allclose(twice, once, rtol=0, atol=1e-12)
    for p, q in zip(postures, once, strict=True):
        np.testing.assert_allclose(syn.project(syn.project(p, k, lock), k, lock), q, atol=1e-12)


@PROPERTY
@given(seeds, units)
def test_all_pcs_centred_projection_is_the_identity(seed: int, code: str) -> None:
    rng = np.random.default_rng(seed)
    syn = fit_fdms(hand_data(seed, 40), code, "centred")
    postures = rng.uniform(HAND.lower - 0.5, HAND.upper + 0.5, (15, 10))
    lock = rng.uniform(HAND.lower, HAND.upper)
    expected = postures.copy()
    expected[:, list(syn.unit.fixed_joint_indices)] = lock[list(syn.unit.fixed_joint_indices)]
    out = syn.project(postures, syn.max_pcs, lock, clamp=False)
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)


@PROPERTY
@given(seeds, units.filter(lambda c: "M" in c))
def test_paper_mode_identity_with_all_pcs_and_differs_with_fewer(seed: int, code: str) -> None:
    rng = np.random.default_rng(seed)
    data = hand_data(seed, 40)
    centred, paper = fit_fdms(data, code, "centred"), fit_fdms(data, code, "paper")
    postures = rng.uniform(HAND.lower, HAND.upper, (15, 10))
    lock = rng.uniform(HAND.lower, HAND.upper)
    sub = list(paper.joint_indices)
    expected = np.tile(lock, (15, 1))
    expected[:, sub] = postures[:, sub]
    full = paper.project(postures, paper.max_pcs, lock, clamp=False)
    np.testing.assert_allclose(full, expected, rtol=0, atol=1e-12)
    for k in range(paper.max_pcs):
        basis = paper.pca.components[:, :k]
        mean = paper.pca.mean
        # centred - paper = (I - S S^T) mu on the M joints, for every posture
        gap = mean - basis @ (basis.T @ mean)
        assert np.linalg.norm(gap) > 1e-6  # generic data: the mean is not in span(S_k)
        diff = centred.project(postures, k, lock, clamp=False) - paper.project(
            postures, k, lock, clamp=False
        )
        np.testing.assert_allclose(diff[:, sub], np.tile(gap, (15, 1)), rtol=0, atol=1e-12)
        assert np.all(diff[:, list(paper.unit.fixed_joint_indices)] == 0.0)


@PROPERTY
@given(case())
def test_zero_pcs_projects_onto_the_centre(c: tuple) -> None:
    syn, postures, lock, _ = c
    expected = np.tile(lock, (len(postures), 1))
    expected[:, list(syn.joint_indices)] = syn.pca.center
    assert np.array_equal(syn.project(postures, 0, lock, clamp=False), expected)


def test_ffff_holds_everything_with_zero_pcs() -> None:
    data = hand_data(7, 30)
    syn = fit_fdms(data, "FFFFF")
    assert syn.max_pcs == 0 and syn.joint_indices == () and syn.pca.n_dims == 0
    lock = np.random.default_rng(1).uniform(HAND.lower, HAND.upper)
    assert np.array_equal(syn.project(data[3], 0, lock), lock)
    assert np.array_equal(syn.project(data, 0, lock), np.tile(lock, (30, 1)))
    assert syn.coords(data[3], 0).shape == (0,)
    assert syn.coords(data, 0).shape == (30, 0)
    assert np.array_equal(syn.posture_from_coords(np.zeros(0), lock), lock)
    assert syn.coord_ranges(0).shape == (0,)
    with pytest.raises(FdmsError, match=r"0 PCs; number of PCs 1 must be an integer in 0\.\.0"):
        syn.project(data[3], 1, lock)


@pytest.mark.parametrize("k", [-1, 11, 2.0, True, "2"])
def test_bad_pc_counts_are_rejected(k: object) -> None:
    syn = fit_grasp_synergy(hand_data(3, 30))
    with pytest.raises(FdmsError, match=r"number of PCs .* must be an integer in 0\.\.10"):
        syn.project(MID, k, MID)  # type: ignore[arg-type]


def test_projection_accepts_numpy_integer_pc_counts() -> None:
    syn = fit_grasp_synergy(hand_data(3, 30))
    assert np.array_equal(syn.project(MID, np.int64(3), MID), syn.project(MID, 3, MID))


# -- coordinates ---------------------------------------------------------------------------------


@PROPERTY
@given(case())
def test_coords_and_posture_round_trip(c: tuple) -> None:
    syn, postures, lock, k = c
    z = syn.coords(postures, k)
    assert z.shape == (len(postures), k)
    rebuilt = syn.posture_from_coords(z, lock, clamp=False)
    np.testing.assert_allclose(rebuilt, syn.project(postures, k, lock, clamp=False), atol=1e-12)
    np.testing.assert_allclose(syn.posture_from_coords(z, lock),
                               syn.project(postures, k, lock), atol=1e-12)  # fmt: skip
    # z -> posture -> z is the identity for any z (S_k^T S_k = I)
    rng = np.random.default_rng(k)
    free = rng.normal(size=(5, k))
    np.testing.assert_allclose(
        syn.coords(syn.posture_from_coords(free, lock, clamp=False), k), free, atol=1e-12
    )


@PROPERTY
@given(case())
def test_coord_ranges_are_three_standard_deviations(c: tuple) -> None:
    syn, _, _, k = c
    np.testing.assert_allclose(syn.coord_ranges(k), 3 * np.sqrt(syn.pca.eigenvalues[:k]))


# -- hand-computed two-joint example ---------------------------------------------------------------


def test_two_joint_thumb_synergy_by_hand() -> None:
    # The thumb (thumb_rot, thumb_mcp) is the 2-joint subspace of unit MFFFF. Its four
    # postures (see test_core_pca.py) have mean m = (0.8, 0.5), PC1 u = (0.6, 0.8) with
    # lambda_1 = 1/6 and PC2 v = (0.8, -0.6) with lambda_2 = 1/24.
    grasps = np.tile(MID, (4, 1))
    grasps[:, 0:2] = [[1.1, 0.9], [0.5, 0.1], [1.0, 0.35], [0.6, 0.65]]
    grasps[:, 2:] += np.arange(4)[:, None] * 0.01  # the other fingers do not matter
    syn = fit_fdms(grasps, "MFFFF")
    np.testing.assert_allclose(syn.pca.mean, [0.8, 0.5], atol=1e-15)
    np.testing.assert_allclose(syn.pca.components, [[0.6, 0.8], [0.8, -0.6]], atol=1e-14)
    np.testing.assert_allclose(
        syn.coord_ranges(2), [3 * np.sqrt(1 / 6), 3 * np.sqrt(1 / 24)], atol=1e-14
    )

    p = MID.copy()
    p[0:2] = [1.0, 0.2]
    lock = HAND.flat_posture() + 0.1
    # centred, k = 1: p - m = (0.2, -0.3); z = u . (p - m) = 0.12 - 0.24 = -0.12
    #   p_hat = m + z u = (0.8 - 0.072, 0.5 - 0.096) = (0.728, 0.404)
    np.testing.assert_allclose(syn.coords(p, 1), [-0.12], atol=1e-15)
    expected = lock.copy()
    expected[0:2] = [0.728, 0.404]
    np.testing.assert_allclose(syn.project(p, 1, lock), expected, atol=1e-15)
    np.testing.assert_allclose(
        syn.posture_from_coords(np.array([-0.12]), lock), expected, atol=1e-15
    )
    # k = 2 reproduces the thumb, k = 0 gives the mean
    expected[0:2] = [1.0, 0.2]
    np.testing.assert_allclose(syn.project(p, 2, lock), expected, atol=1e-15)
    # v . (p - m) = 0.16 + 0.18 = 0.34
    np.testing.assert_allclose(syn.coords(p, 2), [-0.12, 0.34], atol=1e-15)
    expected[0:2] = [0.8, 0.5]
    assert np.array_equal(syn.project(p, 0, lock), expected)

    paper = fit_fdms(grasps, "MFFFF", "paper")
    # paper, k = 1: z = u . p = 0.6 + 0.16 = 0.76; p_hat = z u = (0.456, 0.608)
    np.testing.assert_allclose(paper.coords(p, 1), [0.76], atol=1e-15)
    expected[0:2] = [0.456, 0.608]
    np.testing.assert_allclose(paper.project(p, 1, lock), expected, atol=1e-15)
    # centred - paper = (I - u u^T) m = m - (u . m) u = (0.8, 0.5) - 0.88 (0.6, 0.8) = (0.272, -0.204)
    np.testing.assert_allclose(
        syn.project(p, 1, lock)[0:2] - paper.project(p, 1, lock)[0:2], [0.272, -0.204], atol=1e-15
    )
    # clamping: a thumb far outside projects outside and is clipped to the limits
    far = p.copy()
    far[0:2] = [3.0, 3.0]  # z = 0.6 * 2.2 + 0.8 * 2.5 = 3.32 -> (0.8 + 1.992, 0.5 + 2.656)
    np.testing.assert_allclose(
        syn.project(far, 1, lock, clamp=False)[0:2], [2.792, 3.156], atol=1e-14
    )
    assert np.array_equal(syn.project(far, 1, lock)[0:2], HAND.upper[0:2])

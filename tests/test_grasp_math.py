"""The grasp math against cases with known answers (app/sim/grasp_math.py, issue 18).

Known answers are derived here, in comments, or computed by an independent method:
``brute_epsilon`` enumerates every hyperplane through six wrenches and keeps the
supporting ones (no Qhull), which is exact for the small sets it is used on.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from app.sim import grasp_math as gm

TOL = 1e-6


def brute_epsilon(wrenches: np.ndarray) -> float:
    """Distance from the origin to the nearest supporting hyperplane through six of the
    wrenches (0 when the origin is not strictly inside): the hull's inradius about the
    origin, computed without a hull."""
    w = np.asarray(wrenches, dtype=float)
    subsets = np.array(list(itertools.combinations(range(len(w)), 6)))
    # The plane u . x = c through six points: the null vector of [w_i, -1].
    a = np.concatenate([w[subsets], -np.ones((len(subsets), 6, 1))], axis=2)
    _, sv, vt = np.linalg.svd(a)
    full_rank = sv[:, -1] > 1e-9 * sv[:, 0]
    plane = vt[full_rank, -1, :]
    plane /= np.linalg.norm(plane[:, :6], axis=1, keepdims=True)
    u, c = plane[:, :6], plane[:, 6]
    side = w @ u.T - c  # (points, planes)
    support_below = np.all(side <= 1e-9, axis=0)
    support_above = np.all(side >= -1e-9, axis=0)
    distances = np.concatenate([c[support_below], -c[support_above]])
    best = float(distances.min())
    return best if best > 1e-9 else 0.0


def quality(points, normals, mu, m, torque_scale=1.0, torsion=None, frames=None):
    points = np.asarray(points, dtype=float)
    frames = gm.tangent_frames(normals) if frames is None else np.asarray(frames, dtype=float)
    mu = np.full(len(points), mu, dtype=float)
    wrenches = gm.primitive_wrenches(points, frames, mu, torque_scale, m, torsion)
    return gm.wrench_space_quality(wrenches), wrenches


def cube_face_contacts(half: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A contact at the centre of each face of a cube, pushing inwards; tangents along
    the cube's other two axes."""
    points, frames = [], []
    for axis in range(3):
        others = [k for k in range(3) if k != axis]
        for sign in (1.0, -1.0):
            p = np.zeros(3)
            p[axis] = sign * half
            normal = -p / half
            t1 = np.eye(3)[others[0]]
            frames.append([normal, t1, np.cross(normal, t1)])
            points.append(p)
    return np.array(points), np.array(frames)


def equator(n: int = 3, radius: float = 1.0) -> np.ndarray:
    angles = 2 * np.pi * np.arange(n) / n
    return radius * np.column_stack([np.cos(angles), np.sin(angles), np.zeros(n)])


# -- known answers -----------------------------------------------------------------------


@pytest.mark.parametrize("mu", [0.2, 0.5, 1.0])
@pytest.mark.parametrize(("m", "c_m"), [(4, 1.0), (8, math.sqrt(2.0))])
def test_six_face_contacts_on_a_cube(mu: float, m: int, c_m: float) -> None:
    # Torque scale = the half size a: an edge of the contact on face +-e_i pushes
    # f = -+e_i + mu (cos t e_j + sin t e_k) at +-a e_i, so its torque / a is
    # mu (cos t, sin t) on the two other axes. Along the pure torque direction
    # (0, 0, 0, 1, 1, 1) / sqrt 3 no wrench reaches further than
    # mu max(|cos t| + |sin t|) / sqrt 3 = mu c_m / sqrt 3 (c_4 = 1, c_8 = sqrt 2),
    # and that is the weakest direction: epsilon = mu c_m / sqrt 3.
    points, frames = cube_face_contacts(half=1.0)
    q, wrenches = quality(points, None, mu, m, torque_scale=1.0, frames=frames)
    assert q.force_closure
    assert q.epsilon == pytest.approx(mu * c_m / math.sqrt(3.0), abs=TOL)
    assert gm.epsilon(wrenches).epsilon == pytest.approx(q.epsilon, abs=TOL)
    if m == 4:
        assert brute_epsilon(wrenches) == pytest.approx(q.epsilon, abs=TOL)


@pytest.mark.parametrize("mu", [0.3, 1.0])
@pytest.mark.parametrize("m", [4, 8])
def test_two_antipodal_point_contacts_have_no_force_closure(mu: float, m: int) -> None:
    # Two point contacts with friction on a sphere (or a box's two opposite faces):
    # every contact force passes through the line between them, so no torque about
    # it: the wrenches lie in a hyperplane (a degenerate hull), epsilon 0.
    points = np.array([[0.0, 0.0, 0.04], [0.0, 0.0, -0.04]])
    q, wrenches = quality(points, -points, mu, m, torque_scale=0.03)
    assert q == gm.WrenchSpaceQuality(0.0, 0.0, False)
    assert gm.epsilon(wrenches).epsilon == 0.0
    # G has rank 5: one internal force (the squeeze) in its null space.
    g = gm.grasp_matrix(points, gm.tangent_frames(-points))
    assert np.linalg.matrix_rank(g) == 5
    squeeze = np.array([1.0, 0, 0, 1.0, 0, 0])  # equal normal forces, no tangential
    assert np.allclose(g @ squeeze, 0.0, atol=1e-12)


def test_two_antipodal_soft_fingers_are_force_closure() -> None:
    # Soft fingers add torsional friction about the normal: the twist about the line
    # is resisted by it alone, so epsilon <= torsion / torque_scale (the support in
    # the pure twist direction), and the brute force gives the exact value.
    points = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    torsion = np.array([0.1, 0.1])
    q, wrenches = quality(points, -points, 0.5, 4, torque_scale=1.0, torsion=torsion)
    assert q.force_closure
    assert q.epsilon == pytest.approx(brute_epsilon(wrenches), abs=TOL)
    assert 0.0 < q.epsilon <= 0.1 + TOL
    box_points = np.array([[0.0, 0.02, 0.0], [0.0, -0.02, 0.0]])  # a box's two faces
    box, _ = quality(box_points, -box_points, 0.5, 4, torque_scale=0.02, torsion=0.02 * torsion)
    assert box.epsilon == pytest.approx(q.epsilon, abs=TOL)  # same grasp, rotated + scaled


@pytest.mark.parametrize("mu", [0.3, 0.5, 1.0])
def test_symmetric_three_finger_grasp(mu: float) -> None:
    points = equator(3)
    q, wrenches = quality(points, -points, mu, 4)
    assert q.force_closure and q.epsilon > 0
    assert q.epsilon == pytest.approx(brute_epsilon(wrenches), abs=TOL)
    # The grasp's own symmetry: the same contacts listed in another order.
    again, _ = quality(points[[1, 2, 0]], -points[[1, 2, 0]], mu, 4)
    assert again.epsilon == pytest.approx(q.epsilon, abs=TOL)
    assert again.volume == pytest.approx(q.volume, rel=TOL)
    # G: full rank, three internal forces (the squeezes between finger pairs).
    g = gm.grasp_matrix(points, gm.tangent_frames(-points))
    assert g.shape == (6, 9) and np.linalg.matrix_rank(g) == 6


@pytest.mark.parametrize("removed", [0, 1, 2])
def test_a_contact_removed_loses_force_closure(removed: int) -> None:
    points = np.delete(equator(3), removed, axis=0)
    q, wrenches = quality(points, -points, 0.5, 8)
    assert not q.force_closure and q.epsilon == 0.0
    assert gm.epsilon(wrenches).epsilon == 0.0


def test_contacts_on_one_side_are_full_dimensional_but_not_force_closure() -> None:
    # Four fingers all pushing down on the top half of a sphere: the hull has volume,
    # but nothing pulls the object down, so the origin is outside it.
    tilt = np.deg2rad(45)
    ring = equator(4) * np.sin(tilt) + np.array([0, 0, np.cos(tilt)])
    q, wrenches = quality(ring, -ring, 0.5, 8)
    assert q.volume > 0 and not q.force_closure and q.epsilon == 0.0
    assert gm.epsilon(wrenches).epsilon == 0.0


def test_cross_polytope() -> None:
    # Vertices +-c e_k: inradius c / sqrt 6, volume (2c)^6 / 6!.
    c = 0.7
    w = np.vstack([c * np.eye(6), -c * np.eye(6)])
    q = gm.wrench_space_quality(w)
    assert q.force_closure
    assert q.epsilon == pytest.approx(c / math.sqrt(6.0), abs=TOL)
    assert q.volume == pytest.approx((2 * c) ** 6 / math.factorial(6), rel=TOL)
    assert gm.epsilon(w).epsilon == pytest.approx(q.epsilon, abs=TOL)


def test_too_few_or_non_finite_wrenches() -> None:
    assert gm.wrench_space_quality(np.eye(6)) == gm.WrenchSpaceQuality.none()
    w = np.vstack([np.eye(6), -np.eye(6)])
    w[0, 0] = np.nan
    assert gm.wrench_space_quality(w) == gm.WrenchSpaceQuality.none()
    assert gm.epsilon(np.zeros((0, 6))).epsilon == 0.0


# -- scaling and pose --------------------------------------------------------------------


@pytest.mark.parametrize("s", [0.5, 2.0, 3.7])
def test_volume_ratios_under_scaling(s: float) -> None:
    points = equator(3, radius=0.05)
    base, wrenches = quality(points, -points, 0.5, 8, torque_scale=0.05)
    # Geometry x s, torque scale fixed: the torque coordinates x s, volume x s^3.
    bigger, _ = quality(s * points, -points, 0.5, 8, torque_scale=0.05)
    assert bigger.volume / base.volume == pytest.approx(s**3, rel=TOL)
    # Geometry and torque scale x s: the same wrenches.
    same, _ = quality(s * points, -points, 0.5, 8, torque_scale=0.05 * s)
    assert same.volume == pytest.approx(base.volume, rel=TOL)
    assert same.epsilon == pytest.approx(base.epsilon, abs=TOL)
    # Every wrench x s (normal force s instead of 1): volume x s^6, epsilon x s.
    scaled = gm.wrench_space_quality(s * wrenches)
    assert scaled.volume / base.volume == pytest.approx(s**6, rel=TOL)
    assert scaled.epsilon == pytest.approx(s * base.epsilon, abs=TOL)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), mu=st.floats(0.2, 1.2))
def test_invariant_under_rotating_the_grasp(seed: int, mu: float) -> None:
    points = equator(3, radius=0.04) + np.array([0, 0, 0.01])
    frames = gm.tangent_frames(-equator(3))
    base, _ = quality(points, None, mu, 8, torque_scale=0.04, frames=frames)
    rot = Rotation.random(random_state=seed).as_matrix()
    turned, _ = quality(points @ rot.T, None, mu, 8, torque_scale=0.04, frames=frames @ rot.T)
    assert turned.force_closure == base.force_closure
    assert turned.epsilon == pytest.approx(base.epsilon, abs=TOL)
    assert turned.volume == pytest.approx(base.volume, rel=TOL)


def random_grasp(seed: int, n: int, soft: bool) -> np.ndarray:
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(n, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    # Normals into the object, tilted up to ~30 degrees off the radial direction.
    normals = -points + 0.3 * rng.normal(size=(n, 3))
    frames = gm.tangent_frames(normals)
    mu = rng.uniform(0.1, 1.0, size=n)
    torsion = rng.uniform(0.0, 0.1, size=n) if soft else None
    return gm.primitive_wrenches(points, frames, mu, 1.0, 6, torsion)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 6), soft=st.booleans())
def test_fast_epsilon_is_the_hull_epsilon(seed: int, n: int, soft: bool) -> None:
    wrenches = random_grasp(seed, n, soft)
    full = gm.wrench_space_quality(wrenches)
    fast = gm.epsilon(wrenches)
    assert fast.force_closure == full.force_closure
    assert fast.epsilon == pytest.approx(full.epsilon, abs=TOL)
    # Warm-started from another grasp's answer: the same.
    hint = gm.epsilon(random_grasp(seed + 1, n, soft)).normals
    assert gm.epsilon(wrenches, hint).epsilon == pytest.approx(full.epsilon, abs=TOL)
    if full.force_closure:
        # The ball of radius epsilon is inside: every direction's support reaches it.
        rng = np.random.default_rng(seed)
        u = rng.normal(size=(500, 6))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        assert np.min(np.max(wrenches @ u.T, axis=0)) >= full.epsilon - 1e-9


# -- the other measures ------------------------------------------------------------------


def test_cone_edges() -> None:
    frames = gm.tangent_frames(np.array([[0.0, 0.0, 1.0]]))
    edges = gm.cone_edges(frames, np.array([0.5]), 8)[0]
    assert np.allclose(edges @ frames[0, 0], 1.0)  # unit normal component
    assert np.allclose(np.linalg.norm(edges - frames[0, 0], axis=1), 0.5)  # on the cone
    assert np.allclose(edges.mean(axis=0), frames[0, 0])
    with pytest.raises(ValueError):
        gm.cone_edges(frames, np.array([0.5]), 2)


def test_tangent_frames_are_rotations() -> None:
    rng = np.random.default_rng(3)
    frames = gm.tangent_frames(rng.normal(size=(50, 3)))
    assert np.allclose(frames @ frames.transpose(0, 2, 1), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(frames), 1.0)


def test_grasp_matrix_gives_the_net_wrench() -> None:
    rng = np.random.default_rng(4)
    points = rng.normal(size=(4, 3))
    frames = gm.tangent_frames(rng.normal(size=(4, 3)))
    soft = np.array([False, True, False, True])
    g = gm.grasp_matrix(points, frames, soft)
    assert g.shape == (6, 14)
    forces = rng.normal(size=(4, 3))
    twist = rng.normal(size=4) * soft
    stacked = np.concatenate(
        [np.append(f, t) if s else f for f, t, s in zip(forces, twist, soft, strict=True)]
    )
    world = np.einsum("ni,nij->nj", forces, frames)
    expected = gm.net_wrench(points, world, twist[:, None] * frames[:, 0])
    assert np.allclose(g @ stacked, expected, atol=1e-12)


def test_slip_margins() -> None:
    forces = np.array(
        [
            [2.0, 0.0, 0.0],  # pure push: 1
            [2.0, 0.6, 0.8],  # |f_t| = 1 = mu f_n / 2 with mu 1: 0.5
            [2.0, 2.0, 0.0],  # on the cone: 0
            [0.0, 0.0, 0.0],  # a touch: undefined
        ]
    )
    margins = gm.slip_margins(forces, np.array([1.0, 1.0, 1.0, 1.0]))
    assert margins[:3] == pytest.approx([1.0, 0.5, 0.0], abs=1e-12)
    assert np.isnan(margins[3])
    assert gm.min_slip_margin(margins) == pytest.approx(0.0, abs=1e-12)
    assert gm.min_slip_margin(margins[[0, 1, 3]]) == pytest.approx(0.5)
    assert gm.min_slip_margin(np.array([np.nan])) == 0.0  # nothing pushes: no margin
    # A frictionless contact that pushes slides under any tangential load.
    assert gm.slip_margins(np.array([[1.0, 0.0, 0.0]]), np.array([0.0]))[0] == 0.0
    # A soft finger's elliptic cone: (|f_t| / mu)^2 + (tau / torsion)^2 <= f_n^2.
    soft = gm.slip_margins(
        np.array([[1.0, 0.3, 0.0]]), np.array([1.0]), np.array([0.004]), np.array([0.01])
    )
    assert soft[0] == pytest.approx(0.5, abs=1e-12)


def test_net_wrench_and_weight_share() -> None:
    # Two fingers squeeze a 0.2 kg object at +-x and carry it by friction.
    weight = 0.2 * 9.81
    points = np.array([[0.03, 0, 0], [-0.03, 0, 0]])
    forces = np.array([[-5.0, 0, weight / 2], [5.0, 0, weight / 2]])
    wrench = gm.net_wrench(points, forces)
    assert np.allclose(wrench, [0, 0, weight, 0, 0, 0], atol=1e-12)
    gravity = np.array([0, 0, -9.81])
    assert gm.weight_share(wrench[:3], gravity, 0.2) == pytest.approx(1.0)
    assert gm.weight_share(np.zeros(3), gravity, 0.2) == 0.0


def test_radius_of_gyration() -> None:
    # A solid sphere: I = 2/5 m R^2 about each axis -> sqrt(3/5) R.
    m, r = 0.3, 0.04
    assert gm.radius_of_gyration(m, np.eye(3) * 0.4 * m * r**2) == pytest.approx(math.sqrt(0.6) * r)
    # Two point masses at +-d: the RMS distance from their centre, d.
    d = 0.05
    mass, com, inertia = gm.composite_inertia(
        np.array([0.1, 0.1]), np.array([[d, 0, 0.2], [-d, 0, 0.2]]), np.zeros((2, 3, 3))
    )
    assert mass == pytest.approx(0.2) and np.allclose(com, [0, 0, 0.2])
    assert gm.radius_of_gyration(mass, inertia) == pytest.approx(d)
    with pytest.raises(ValueError):
        gm.primitive_wrenches(np.zeros((1, 3)), gm.tangent_frames(np.eye(3)[:1]), [0.5], 0.0)

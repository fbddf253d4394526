"""Grasp analysis as SynGrasp and GraspIt! compute it; pure numpy/scipy, no MuJoCo.

The object frame: contact points relative to the object's centre of mass (the torque
reference), everything expressed in one frame (the object's, or the world's: every
measure here is invariant under a rotation of both). A contact's *frame* is a 3 x 3
array whose rows are its normal (pointing into the object: the direction the hand
pushes) and two tangents; its force ``(f_n, f_t1, f_t2)`` is the force on the object
in that frame.

* ``grasp_matrix``: G (6 x 3n for point contacts with friction, 4 columns for a soft
  finger) maps the contact forces to the object wrench ``(force, torque)``.
* ``primitive_wrenches``: every contact's friction cone linearised into ``m`` edges
  of unit normal force (GraspIt!'s convention); a soft finger adds its two pure
  torsion edges. Torques are divided by ``torque_scale`` (the object's radius of
  gyration, ``radius_of_gyration``) so forces and torques share one unit.
* ``wrench_space_quality``: the convex hull of those wrenches (the L1 grasp wrench
  space: total normal force at most 1), its Ferrari–Canny epsilon (radius of the
  largest ball about the origin inside it) and its volume; force closure is the
  origin strictly inside. A degenerate hull (all wrenches in a hyperplane: fewer
  contacts than a 6-D hull needs, or two point contacts whose line no force can
  twist about) has epsilon 0 and volume 0.
* ``slip_margins``: per contact, how far the force is from the cone's boundary,
  ``1 - |f_t| / (mu f_n)`` (1: pure normal push, 0: sliding).
* ``net_wrench``: what the contacts' forces add up to on the object.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from scipy.spatial import ConvexHull


def _qhull() -> tuple[type[ConvexHull], type[Exception]]:
    # scipy.spatial takes ~0.3 s to import, and every `fdms sim` imports this module
    # (its --analysis option): only a hull computed needs it.
    from scipy.spatial import ConvexHull, QhullError

    return ConvexHull, QhullError


DEFAULT_EDGES = 8
# A normal force below this (N) is a touch, not a push: its slip margin is undefined.
LOADED_N = 1e-6
# Epsilon at or below this (in the L1 wrench space's units) is no force closure:
# Qhull's facet offsets carry round-off of ~1e-12 for unit-sized wrenches.
CLOSURE_TOL = 1e-9
WRENCH_DIM = 6


def tangent_frames(normals: np.ndarray) -> np.ndarray:
    """(n, 3, 3) frames (rows: normal, t1, t2; right-handed) for unit ``normals`` (n, 3).

    t1 is the normal crossed with the world axis it is least aligned with, so the frame
    is continuous in the normal except where that axis choice changes."""
    normals = np.atleast_2d(np.asarray(normals, dtype=float))
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    axis = np.eye(3)[np.argmin(np.abs(n), axis=1)]
    t1 = np.cross(n, axis)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    return np.stack([n, t1, t2], axis=1)


def skew(v: np.ndarray) -> np.ndarray:
    """(3, 3) matrix with ``skew(v) @ x == cross(v, x)``."""
    x, y, z = (float(c) for c in v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def grasp_matrix(
    points: np.ndarray, frames: np.ndarray, soft: np.ndarray | None = None
) -> np.ndarray:
    """G (6 x sum of 3 or 4 columns): object wrench = G @ stacked contact forces.

    Contact i contributes ``[[R_i^T], [skew(p_i) R_i^T]]`` (R_i: its frame, rows normal
    and tangents), and, where ``soft[i]`` (a soft finger: MuJoCo condim 4), a fourth
    column ``[0; n_i]`` for the torque about its normal."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    frames = np.asarray(frames, dtype=float).reshape(-1, 3, 3)
    soft_flags = np.zeros(len(points), bool) if soft is None else np.asarray(soft, bool)
    blocks = []
    for p, frame, is_soft in zip(points, frames, soft_flags, strict=True):
        basis = frame.T  # columns: normal, t1, t2
        block = np.vstack([basis, skew(p) @ basis])
        if is_soft:
            block = np.hstack([block, np.concatenate([np.zeros(3), frame[0]])[:, None]])
        blocks.append(block)
    return np.hstack(blocks) if blocks else np.zeros((WRENCH_DIM, 0))


def cone_edges(frames: np.ndarray, mu: np.ndarray, m: int = DEFAULT_EDGES) -> np.ndarray:
    """(n, m, 3) edge forces of each linearised friction cone, unit normal component:
    ``n + mu (cos a_j t1 + sin a_j t2)``, ``a_j = 2 pi j / m``. A frictionless
    contact (mu 0) has its normal only (all m edges equal)."""
    if m < 3:
        raise ValueError(f"a friction cone needs at least 3 edges, got {m}")
    frames = np.asarray(frames, dtype=float).reshape(-1, 3, 3)
    mu = np.asarray(mu, dtype=float).reshape(-1)
    angles = 2.0 * np.pi * np.arange(m) / m
    ring = (
        np.cos(angles)[:, None] * frames[:, None, 1] + np.sin(angles)[:, None] * frames[:, None, 2]
    )
    return frames[:, None, 0] + mu[:, None, None] * ring


def primitive_wrenches(
    points: np.ndarray,
    frames: np.ndarray,
    mu: np.ndarray,
    torque_scale: float,
    m: int = DEFAULT_EDGES,
    torsion: np.ndarray | None = None,
) -> np.ndarray:
    """(k, 6) wrenches ``(f, p x f / torque_scale)`` of every cone edge of every contact,
    and for a soft finger (``torsion[i]`` > 0: MuJoCo's torsional friction, a length)
    the two edges ``(n, (p x n +- torsion n) / torque_scale)``."""
    if not torque_scale > 0:
        raise ValueError(f"torque_scale must be > 0, got {torque_scale}")
    points = np.atleast_2d(np.asarray(points, dtype=float)).reshape(-1, 3)
    frames = np.asarray(frames, dtype=float).reshape(-1, 3, 3)
    if not len(points):
        return np.zeros((0, WRENCH_DIM))
    forces = cone_edges(frames, mu, m)  # (n, m, 3)
    torques = np.cross(points[:, None, :], forces) / torque_scale
    wrenches = [np.concatenate([forces, torques], axis=2).reshape(-1, WRENCH_DIM)]
    if torsion is not None:
        torsion = np.asarray(torsion, dtype=float).reshape(-1)
        for i in np.flatnonzero(torsion > 0):
            normal = frames[i, 0]
            moment = np.cross(points[i], normal)
            for sign in (1.0, -1.0):
                twist = (moment + sign * torsion[i] * normal) / torque_scale
                wrenches.append(np.concatenate([normal, twist])[None])
    return np.vstack(wrenches)


@dataclass(frozen=True)
class WrenchSpaceQuality:
    epsilon: float  # Ferrari–Canny L1: largest ball about the origin in the hull
    volume: float  # the hull's 6-D volume
    force_closure: bool  # the origin strictly inside the hull

    @staticmethod
    def none() -> WrenchSpaceQuality:
        return WrenchSpaceQuality(0.0, 0.0, False)


def wrench_space_quality(wrenches: np.ndarray, tol: float = CLOSURE_TOL) -> WrenchSpaceQuality:
    """Epsilon, volume and force closure of the convex hull of ``wrenches`` (k, 6)."""
    wrenches = np.asarray(wrenches, dtype=float).reshape(-1, WRENCH_DIM)
    if len(wrenches) <= WRENCH_DIM or not np.all(np.isfinite(wrenches)):
        return WrenchSpaceQuality.none()
    ConvexHull, QhullError = _qhull()  # noqa: N806
    try:
        hull = ConvexHull(wrenches)
    except (QhullError, ValueError):
        # Flat in 6-D: no ball of positive radius fits, and it has no volume.
        return WrenchSpaceQuality.none()
    # Each facet: normal . x + offset <= 0 inside, unit normal; the origin's distance to
    # the facet's plane is -offset (negative when the origin is outside that facet).
    epsilon = float(np.min(-hull.equations[:, -1]))
    closure = epsilon > tol
    return WrenchSpaceQuality(epsilon if closure else 0.0, float(hull.volume), closure)


@dataclass(frozen=True)
class Epsilon:
    epsilon: float
    force_closure: bool
    # Unit normals of the facets nearest the origin: a warm start for the next call
    # on a similar grasp (the dashboard's next sample).
    normals: np.ndarray


def _directions(hint: np.ndarray | None) -> np.ndarray:
    axes = np.vstack([np.eye(WRENCH_DIM), -np.eye(WRENCH_DIM)])
    return axes if hint is None or not len(hint) else np.vstack([axes, hint])


def epsilon(
    wrenches: np.ndarray,
    hint: np.ndarray | None = None,
    tol: float = CLOSURE_TOL,
    per_round: int = 8,
) -> Epsilon:
    """``wrench_space_quality(wrenches).epsilon`` (to ~1e-10) without the whole hull:
    ~5-10x faster on the task scenes' grasps (8 edges, 5-9 contacts).

    The hull of a subset S of the wrenches lies inside the full hull P, so its epsilon
    is a lower bound. Take S's facet nearest the origin (distance d, normal u): if no
    wrench reaches beyond it (``max w . u <= d``), that plane supports P too and P's
    epsilon is d; otherwise add the wrenches that reach furthest beyond the nearest
    ``per_round`` facets and repeat (the expanding-polytope idea of GJK/EPA). S starts
    as the wrenches furthest along each axis and along ``hint`` (the last answer's
    ``normals``). Each round adds a wrench, so it ends; a subset Qhull cannot take falls
    back to the whole hull."""
    wrenches = np.asarray(wrenches, dtype=float).reshape(-1, WRENCH_DIM)
    none = Epsilon(0.0, False, np.zeros((0, WRENCH_DIM)))
    if len(wrenches) <= WRENCH_DIM or not np.all(np.isfinite(wrenches)):
        return none
    if np.linalg.matrix_rank(wrenches - wrenches.mean(axis=0)) < WRENCH_DIM:
        return none  # flat in 6-D: no ball fits
    chosen = list(dict.fromkeys(np.argmax(wrenches @ _directions(hint).T, axis=0).tolist()))
    ConvexHull, QhullError = _qhull()  # noqa: N806
    while True:
        try:
            if len(chosen) <= WRENCH_DIM:
                raise QhullError("too few points for a 6-D hull")
            # Joggled ("QJ"): half the time of Qhull's exact merging on these small
            # subsets, at ~1e-10 from the exact epsilon; a flat subset cannot fail.
            equations = ConvexHull(wrenches[chosen], qhull_options="QJ").equations
        except (QhullError, ValueError):
            full = wrench_space_quality(wrenches, tol)
            return Epsilon(full.epsilon, full.force_closure, np.zeros((0, WRENCH_DIM)))
        distance = -equations[:, -1]
        nearest = np.argsort(distance)[:per_round]
        normals = equations[nearest, :WRENCH_DIM]
        reach = wrenches @ normals.T  # (k, per_round)
        best = np.argmax(reach, axis=0)
        beyond = reach[best, np.arange(len(nearest))] > distance[nearest] + tol
        new = [int(i) for i in best[beyond] if int(i) not in chosen]
        if not beyond[0] or not new:
            d = float(distance[nearest[0]])
            closure = d > tol
            return Epsilon(d if closure else 0.0, closure, normals)
        chosen += list(dict.fromkeys(new))


def slip_margins(
    forces: np.ndarray,
    mu: np.ndarray,
    torsion_torque: np.ndarray | None = None,
    torsion: np.ndarray | None = None,
) -> np.ndarray:
    """(n,) ``1 - |f_t| / (mu f_n)`` per contact, ``forces`` (n, 3) in its frame.

    A soft finger (``torsion[i]`` > 0, its torque about the normal ``torsion_torque[i]``)
    uses MuJoCo's elliptic soft cone: ``1 - sqrt((|f_t|/mu)^2 + (tau/torsion)^2) / f_n``.
    NaN where the contact does not push (f_n <= LOADED_N): a touch cannot slip; 0 for a
    frictionless contact that pushes (any tangential load slides it)."""
    forces = np.atleast_2d(np.asarray(forces, dtype=float)).reshape(-1, 3)
    mu = np.asarray(mu, dtype=float).reshape(-1)
    normal = forces[:, 0]
    loaded = normal > LOADED_N
    tangential = np.hypot(forces[:, 1], forces[:, 2])
    ratio = np.divide(tangential, mu, out=np.zeros_like(tangential), where=mu > 0) ** 2
    if torsion is not None and torsion_torque is not None:
        torsion = np.asarray(torsion, dtype=float).reshape(-1)
        tau = np.asarray(torsion_torque, dtype=float).reshape(-1)
        ratio = ratio + np.divide(tau, torsion, out=np.zeros_like(tau), where=torsion > 0) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        margin = 1.0 - np.sqrt(ratio) / normal
    margin = np.where(mu > 0, margin, 0.0)
    return np.where(loaded, margin, np.nan)


def min_slip_margin(margins: np.ndarray) -> float:
    """The grasp's slip margin: its loaded contacts' smallest; 0 when none pushes
    (nothing holds the object by friction: no margin at all)."""
    margins = np.asarray(margins, dtype=float)
    loaded = margins[np.isfinite(margins)]
    return float(loaded.min()) if loaded.size else 0.0


def weighted_slip_margin(margins: np.ndarray, normal: np.ndarray) -> float:
    """The loaded contacts' margins weighted by their normal forces: how much of the
    grip's squeeze sits in contacts far from sliding (the minimum is 0 as soon as one
    light contact slides); 0 when none pushes."""
    margins = np.asarray(margins, dtype=float)
    normal = np.asarray(normal, dtype=float)
    loaded = np.isfinite(margins)
    total = float(normal[loaded].sum())
    return float(margins[loaded] @ normal[loaded]) / total if total > 0 else 0.0


def net_wrench(
    points: np.ndarray, forces: np.ndarray, torques: np.ndarray | None = None
) -> np.ndarray:
    """(6,) the sum of point forces (n, 3) at ``points`` (n, 3), and their moments about
    the origin (plus any pure torques (n, 3), a soft finger's)."""
    points = np.atleast_2d(np.asarray(points, dtype=float)).reshape(-1, 3)
    forces = np.atleast_2d(np.asarray(forces, dtype=float)).reshape(-1, 3)
    torque = np.cross(points, forces).sum(axis=0)
    if torques is not None:
        torque = torque + np.asarray(torques, dtype=float).reshape(-1, 3).sum(axis=0)
    return np.concatenate([forces.sum(axis=0), torque])


def weight_share(force: np.ndarray, gravity: np.ndarray, mass: float) -> float:
    """Share of the object's weight the force carries: its component against gravity
    over ``mass |g|`` (1: the hand carries it all; a static hold by the hand alone)."""
    g = np.asarray(gravity, dtype=float)
    weight = mass * float(np.linalg.norm(g))
    if weight <= 0:
        return 0.0
    return float(-np.asarray(force, dtype=float) @ g / np.linalg.norm(g)) / weight


def composite_inertia(
    masses: np.ndarray, coms: np.ndarray, inertias: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass, centre of mass and (3, 3) inertia about it of rigid parts with masses
    (k,), centres (k, 3) and inertias about their own centres (k, 3, 3), one frame."""
    masses = np.asarray(masses, dtype=float).reshape(-1)
    coms = np.asarray(coms, dtype=float).reshape(-1, 3)
    inertias = np.asarray(inertias, dtype=float).reshape(-1, 3, 3)
    total = float(masses.sum())
    if total <= 0:
        raise ValueError("the object has no mass")
    com = masses @ coms / total
    r = coms - com
    # Parallel axis theorem: I + m (|r|^2 E - r r^T) for each part.
    shift = masses[:, None, None] * (
        np.einsum("ki,ki->k", r, r)[:, None, None] * np.eye(3) - r[:, :, None] * r[:, None, :]
    )
    return total, com, (inertias + shift).sum(axis=0)


def radius_of_gyration(mass: float, inertia: np.ndarray) -> float:
    """The torque scale: ``sqrt(trace(I) / (2 m))``, the RMS distance of the object's
    mass from its centre of mass (sqrt(3/5) R for a solid sphere of radius R)."""
    return float(np.sqrt(np.trace(np.asarray(inertia, dtype=float)) / (2.0 * mass)))

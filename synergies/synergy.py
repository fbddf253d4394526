"""Synergies: a PCA over a joint subspace, and projection with locked fingers.

A :class:`Synergy` is fitted over the joints J^sub of its function unit. Projecting a
full 10-joint posture p with k PCs gives

* M joints:  c + S_k S_k^T (p_sub - c)   (c = mean, or 0 in the paper's literal mode)
* F joints:  the lock values (the posture when the unit became active)

and the result is clamped to the joint limits. Grasp and task-specific synergies
are the unit ``MMMMM``; an FDMS is any unit, fitted on the grasp posture set.

Per k the projection is kept as one n x n matrix ``A_k`` (10 x 10 on the paper's hand)
and offset ``b_k`` so a single sample costs one small mat-vec, and a batch one
(m,n)x(n,n) product.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from synergies.errors import FdmsError
from synergies.hand import HAND, HandDescription
from synergies.pca import PCAFit, fit_pca
from synergies.units import FunctionUnit, all_manipulating, parse_unit

Kind = Literal["grasp", "fdms", "task"]

# Batch projection works through the rows in blocks this size so the offset, the lock
# values and the clamp are applied while the block is still in cache (2048 x 10 float64
# = 160 kB per block, in L2 with its input and the tiled vectors below).
_BATCH_BLOCK = 2048


def data_hash(postures: np.ndarray) -> str:
    """SHA-256 of the float64 C-order bytes and shape: identifies the data a fit used."""
    data = np.ascontiguousarray(postures, dtype=np.float64)
    digest = hashlib.sha256(str(data.shape).encode())
    digest.update(data.reshape(-1).view(np.uint8).data)  # data.tobytes() without the copy
    return digest.hexdigest()


@dataclass(frozen=True)
class _Projector:
    matrix: np.ndarray  # (10, 10): rows of F joints are zero
    offset: np.ndarray  # (10,): c - P c on M joints, 0 on F joints
    fixed_mask: np.ndarray  # (10,) 1.0 on F joints
    # An F joint's row of the product is all zeros, and 0 * nan = 0 * inf = nan: so
    # any non-finite input shows up as nan in that one output. Checking it is how a
    # bad input value is kept from leaking into the locked fingers, at the cost of
    # one scalar comparison. -1 when there is no F joint (nothing to protect).
    sentinel: int


@dataclass(frozen=True, eq=False)
class Synergy:
    name: str
    kind: Kind
    unit: FunctionUnit
    pca: PCAFit
    source_hash: str
    _projectors: dict[int, _Projector] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.pca.n_dims != self.unit.n_joints:
            raise FdmsError(
                f"synergy {self.name!r}: PCA has {self.pca.n_dims} dims but unit "
                f"{self.unit.code} has {self.unit.n_joints} joints"
            )

    @property
    def hand(self) -> HandDescription:
        """The hand whose joint space the synergy lives in (its unit's hand)."""
        return self.unit.hand

    @property
    def joint_indices(self) -> tuple[int, ...]:
        return self.unit.joint_indices

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.hand.joints[i] for i in self.joint_indices)

    @property
    def max_pcs(self) -> int:
        return self.pca.n_dims

    @property
    def mode(self) -> str:
        return self.pca.mode

    def check_pcs(self, k: int) -> int:
        if (
            isinstance(k, bool)
            or not isinstance(k, (int, np.integer))
            or not 0 <= k <= self.max_pcs
        ):
            raise FdmsError(
                f"synergy {self.name!r} has {self.max_pcs} PCs; number of PCs {k!r} "
                f"must be an integer in 0..{self.max_pcs}"
            )
        return int(k)

    def basis(self, k: int) -> np.ndarray:
        return self.pca.basis(self.check_pcs(k))

    def coord_ranges(self, k: int) -> np.ndarray:
        """Half-width of each coordinate's slider range: 3 standard deviations."""
        return 3.0 * np.sqrt(self.pca.eigenvalues[: self.check_pcs(k)])

    def _projector(self, k: int) -> _Projector:
        cached = self._projectors.get(k)
        if cached is not None:
            return cached
        basis = self.basis(k)
        sub = np.array(self.joint_indices, dtype=int)
        sub_projection = basis @ basis.T
        center = self.pca.center
        n = self.hand.n_joints
        matrix = np.zeros((n, n))
        offset = np.zeros(n)
        fixed_mask = np.ones(n)
        if sub.size:
            matrix[np.ix_(sub, sub)] = sub_projection
            offset[sub] = center - sub_projection @ center
            fixed_mask[sub] = 0.0
        fixed = np.flatnonzero(fixed_mask)
        projector = _Projector(matrix, offset, fixed_mask, int(fixed[0]) if fixed.size else -1)
        self._projectors[k] = projector
        return projector

    def project_each(self, postures: np.ndarray, k: int, lock_values: np.ndarray) -> np.ndarray:
        """``project`` of each posture of a batch (n, joints) alone, clamped: the same to
        the bit as n one-posture calls, in a few numpy calls.

        The one-posture path's product is BLAS gemv (``np.dot`` of the matrix and a
        vector); a stacked matrix-vector product (``matmul`` over a trailing axis of
        one) makes the same gemv call for each row, while a matrix-matrix product
        (gemm, the batch path of ``project``) sums in another order and can differ in
        the last bit. The element-wise steps are the same operations either way."""
        projector = self._projector(self.check_pcs(k))
        p = np.ascontiguousarray(postures, dtype=float)
        hand = self.hand
        if p.ndim != 2 or p.shape[1] != hand.n_joints:
            raise FdmsError(f"postures must be (n, {hand.n_joints}), got shape {p.shape}")
        lock = np.asarray(lock_values, dtype=float)
        base = projector.offset + projector.fixed_mask * lock
        out = np.matmul(projector.matrix, p[:, :, None])[:, :, 0]
        sentinel = projector.sentinel
        if sentinel >= 0:
            bad = np.flatnonzero(out[:, sentinel] != out[:, sentinel])
            if bad.size:  # as the one-posture path: those rows again, F inputs zeroed
                clean = _zero_fixed_if_not_finite(p[bad], projector)
                out[bad] = np.matmul(projector.matrix, clean[:, :, None])[:, :, 0]
        out += base
        np.maximum(out, hand.lower, out=out)
        np.minimum(out, hand.upper, out=out)
        return out

    def coords(self, postures: np.ndarray, k: int) -> np.ndarray:
        """z = S_k^T (p_sub - c) for a posture (10,) -> (k,) or a batch (n,10) -> (n,k)."""
        p = np.asarray(postures, dtype=float)
        basis = self.basis(k)
        sub = p[..., list(self.joint_indices)]
        return (sub - self.pca.center) @ basis

    def posture_from_coords(
        self, z: np.ndarray, lock_values: np.ndarray, *, clamp: bool = True
    ) -> np.ndarray:
        """Full posture from coordinates: M joints c + S_k z, F joints the lock values."""
        coords = np.asarray(z, dtype=float)
        k = self.check_pcs(int(coords.shape[-1]))
        basis = self.basis(k)
        lock = np.asarray(lock_values, dtype=float)
        hand = self.hand
        out = np.broadcast_to(lock, coords.shape[:-1] + (hand.n_joints,)).copy()
        out[..., list(self.joint_indices)] = self.pca.center + coords @ basis.T
        return hand.clamp(out) if clamp else out

    def project(
        self, postures: np.ndarray, k: int, lock_values: np.ndarray, *, clamp: bool = True
    ) -> np.ndarray:
        """Approximate posture(s) with k PCs; F joints take ``lock_values`` exactly."""
        # Fast path for the per-sample stream: a plain int k with a cached projector
        # (bool and float must not hit the cache: True == 1, 2.0 == 2).
        projector = self._projectors.get(k) if type(k) is int else None
        if projector is None:
            projector = self._projector(self.check_pcs(k))
        p = np.asarray(postures, dtype=float)
        lock = np.asarray(lock_values, dtype=float)
        hand = self.hand
        # F joints are copied, not computed, so they stay bit-identical to the lock.
        # (np.maximum / np.minimum clamp exactly like np.clip, without its overhead.)
        base = projector.offset + projector.fixed_mask * lock
        if p.ndim == 1:
            out = np.dot(projector.matrix, p)
            sentinel = projector.sentinel
            if sentinel >= 0 and out[sentinel] != out[sentinel]:
                out = np.dot(projector.matrix, np.where(projector.fixed_mask > 0, 0.0, p))
            out += base
            if clamp:
                np.maximum(out, hand.lower, out=out)
                np.minimum(out, hand.upper, out=out)
            return out
        if base.ndim != 1:  # one lock per posture: plain broadcasting
            out = np.matmul(_zero_fixed_if_not_finite(p, projector), projector.matrix.T)
            out += base
            return hand.clamp(out) if clamp else out
        rows_in = p.reshape(-1, p.shape[-1])
        n = rows_in.shape[0]
        out = np.empty((n, hand.n_joints))
        rows = max(1, min(n, _BATCH_BLOCK))
        # The element-wise steps run on the flattened block against vectors tiled to the
        # block: numpy's loops over a length-10 last axis with a broadcast (10,) operand
        # are several times slower than one contiguous loop.
        tiled_base = np.tile(base, rows)
        lower, upper = np.tile(hand.lower, rows), np.tile(hand.upper, rows)
        transposed = projector.matrix.T
        for start in range(0, n, rows):
            block = out[start : start + rows]
            np.matmul(rows_in[start : start + rows], transposed, out=block)
            if projector.sentinel >= 0 and np.isnan(block[:, projector.sentinel]).any():
                clean = _zero_fixed_if_not_finite(rows_in[start : start + rows], projector)
                np.matmul(clean, transposed, out=block)
            flat = block.reshape(-1)
            size = flat.shape[0]
            np.add(flat, tiled_base[:size], out=flat)
            if clamp:
                np.maximum(flat, lower[:size], out=flat)
                np.minimum(flat, upper[:size], out=flat)
        return out.reshape(p.shape[:-1] + (hand.n_joints,))


def _zero_fixed_if_not_finite(postures: np.ndarray, projector: _Projector) -> np.ndarray:
    """The input with its F joints zeroed where any value is not finite (F inputs are unused)."""
    if projector.sentinel < 0 or np.isfinite(postures).all():
        return postures
    return np.where(projector.fixed_mask > 0, 0.0, postures)


def _check_matrix(postures: np.ndarray, what: str, hand: HandDescription = HAND) -> np.ndarray:
    data = np.asarray(postures, dtype=float)
    if data.ndim != 2 or data.shape[1] != hand.n_joints:
        raise FdmsError(f"{what}: posture matrix must be (n, {hand.n_joints}), got {data.shape}")
    return data


def fit_fdms(
    grasp_postures: np.ndarray,
    unit: str | FunctionUnit,
    mode: str = "centred",
    *,
    source_hash: str | None = None,
    hand: HandDescription = HAND,
) -> Synergy:
    """FDMS of a unit: PCA over J^sub of the grasp posture set.

    ``source_hash`` is :func:`data_hash` of ``grasp_postures`` when the caller has it
    already (hashing is half the cost of a rebuild; the database hashes its set once).
    A :class:`FunctionUnit` brings its own hand; a code is parsed over ``hand``'s fingers.
    """
    parsed = unit if isinstance(unit, FunctionUnit) else parse_unit(unit, hand)
    data = _check_matrix(grasp_postures, "FDMS", parsed.hand)
    joints = list(parsed.joint_indices)
    # All joints: fit the matrix itself, exactly as the grasp synergy does. Otherwise
    # take() gives the columns C-ordered (X[:, J] is Fortran-ordered, and fit_pca would
    # have to copy it again, slowly).
    pca = fit_pca(data if len(joints) == data.shape[1] else data.take(joints, axis=1), mode)
    digest = source_hash if source_hash is not None else data_hash(data)
    return Synergy(f"fdms:{parsed.code}", "fdms", parsed, pca, digest)


def fit_grasp_synergy(
    grasp_postures: np.ndarray, mode: str = "centred", *, hand: HandDescription = HAND
) -> Synergy:
    """Grasp synergy: PCA over all joints of the grasp posture set (= FDMS MMMMM)."""
    data = _check_matrix(grasp_postures, "grasp synergy", hand)
    pca = fit_pca(data, mode)
    return Synergy("grasp", "grasp", all_manipulating(hand), pca, data_hash(data))


def fit_task_synergy(
    task: str,
    demonstrations: list[np.ndarray] | np.ndarray,
    mode: str = "centred",
    *,
    hand: HandDescription = HAND,
) -> Synergy:
    """Task-specific synergy: PCA over all joints of a task's demonstration sequences."""
    if isinstance(demonstrations, np.ndarray):
        stacked = demonstrations
    else:
        if not demonstrations:
            raise FdmsError(f"task {task!r}: no demonstrations given")
        stacked = np.vstack([_check_matrix(d, f"task {task!r}", hand) for d in demonstrations])
    data = _check_matrix(stacked, f"task {task!r}", hand)
    pca = fit_pca(data, mode)
    return Synergy(f"task:{task}", "task", all_manipulating(hand), pca, data_hash(data))

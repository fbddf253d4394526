"""Principal component analysis of a posture matrix, the way the paper defines it.

The paper obtains the synergy matrix S from the eigenvalue problem of the
covariance matrix of the postures, then writes the approximation as
``p_hat = S S^T p`` -- without the mean. Two modes are offered:

``centred`` (default)
    ``p_hat = mu + S S^T (p - mu)``. This is the orthogonal projection onto the
    affine subspace through the mean that PCA of the covariance matrix describes;
    with all PCs it is the identity.
``paper``
    ``p_hat = S S^T p``, literally as written: the same S (eigenvectors of the
    covariance matrix) but a projection through the origin. Joint angles are not
    zero-mean (a hand is rarely flat), so with few PCs this mode pulls postures
    toward the origin by the part of the mean orthogonal to the span of S. With
    all PCs it is the identity too.

Both modes report the same eigenvalues and contribution ratios (those come from the
covariance matrix in either case).

Sign convention: each eigenvector is flipped so that its entry of largest absolute
value is positive (the first such entry on exact ties). Saved databases and tests
are then reproducible across LAPACK builds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np

from synergies.errors import FdmsError
from synergies.textfile import shown

Mode = Literal["centred", "paper"]
MODES: tuple[str, ...] = ("centred", "paper")


def check_mode(mode: str) -> Mode:
    if mode not in MODES:
        raise FdmsError(f"unknown PCA mode {shown(mode)}; valid: {', '.join(MODES)}")
    return mode  # type: ignore[return-value]


@dataclass(frozen=True)
class PCAFit:
    """Result of :func:`fit_pca` over ``f`` dimensions.

    ``components[:, i]`` is the i-th principal direction (unit length); eigenvalues
    are sorted descending and clipped at zero (round-off can make them -1e-17).
    """

    mode: Mode
    mean: np.ndarray  # (f,)
    eigenvalues: np.ndarray  # (f,)
    components: np.ndarray  # (f, f)
    n_samples: int

    @classmethod
    def from_arrays(
        cls,
        mode: str,
        arrays: Mapping[str, object],
        n_samples: object,
        n_dims: int,
        where: str = "PCA fit",
    ) -> PCAFit:
        """A fit read from a file (``arrays``: ``mean``, ``eigenvalues``, ``components``),
        checked whole: shapes for ``n_dims`` joints, finite numbers, eigenvalues >= 0, a
        positive integer of samples. The constructor checks nothing, as it is built in
        hot paths from what :func:`fit_pca` computed; a file can hold anything."""
        if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 1:
            raise FdmsError(
                f"{where}: n_samples must be a positive integer, got {shown(n_samples)}"
            )
        shapes = {"mean": (n_dims,), "eigenvalues": (n_dims,), "components": (n_dims, n_dims)}
        checked: dict[str, np.ndarray] = {}
        for part, shape in shapes.items():
            value = arrays[part]
            if not isinstance(value, np.ndarray) or value.dtype.kind not in "fiu":
                raise FdmsError(f"{where}: {part} is not a numeric array")
            if value.shape != shape:
                raise FdmsError(f"{where}: {part} has shape {value.shape}, expected {shape}")
            if not np.all(np.isfinite(value)):
                raise FdmsError(f"{where}: {part} has a NaN or infinite value")
            checked[part] = value.astype(float)
        if np.any(checked["eigenvalues"] < 0):
            raise FdmsError(f"{where}: eigenvalues has a negative value")
        return cls(
            check_mode(mode),
            checked["mean"],
            checked["eigenvalues"],
            checked["components"],
            n_samples,
        )

    @property
    def n_dims(self) -> int:
        return int(self.mean.shape[0])

    @property
    def center(self) -> np.ndarray:
        """The point the projection goes through: the mean, or the origin in paper mode."""
        return self.mean if self.mode == "centred" else np.zeros_like(self.mean)

    @property
    def contribution_ratio(self) -> np.ndarray:
        total = float(self.eigenvalues.sum())
        if total <= 0.0:
            return np.zeros_like(self.eigenvalues)
        return self.eigenvalues / total

    @property
    def cumulative_ratio(self) -> np.ndarray:
        cumulative = np.cumsum(self.contribution_ratio)
        if cumulative.size:
            # Round-off must not leave the last entry at 0.9999999999999998.
            cumulative = np.minimum(cumulative, 1.0)
            cumulative[-1] = 1.0 if self.eigenvalues.sum() > 0 else 0.0
        return cumulative

    def pcs_for_ratio(self, threshold: float) -> int:
        """Smallest k whose cumulative contribution ratio reaches ``threshold`` (>=)."""
        if not 0.0 < threshold <= 1.0:
            raise FdmsError(f"cumulative-ratio threshold {threshold} must be in (0, 1]")
        reached = np.nonzero(self.cumulative_ratio >= threshold - 1e-12)[0]
        return int(reached[0]) + 1 if reached.size else self.n_dims

    def basis(self, k: int) -> np.ndarray:
        """S with the first k principal directions as columns, shape (f, k)."""
        if not 0 <= k <= self.n_dims:
            raise FdmsError(f"number of PCs {k} out of range 0..{self.n_dims}")
        return self.components[:, :k]


def fix_signs(components: np.ndarray) -> np.ndarray:
    """Flip columns so each one's largest-magnitude entry is positive."""
    if components.size == 0:
        return components.copy()
    pivot = np.argmax(np.abs(components), axis=0)
    signs = np.sign(components[pivot, np.arange(components.shape[1])])
    signs[signs == 0] = 1.0
    return components * signs


def fit_pca(postures: np.ndarray, mode: str = "centred") -> PCAFit:
    """PCA of an (n, f) posture matrix by the eigenvalue problem of its covariance.

    Needs at least two samples; validation of the data itself (NaN, ragged rows,
    constant columns) is done by the loaders, which know the file and row to name.
    """
    checked_mode = check_mode(mode)
    # C order: the sums then run in one order whatever the input layout (a column
    # selection like X[:, J] is Fortran-ordered), so equal data gives bit-equal fits.
    data = np.ascontiguousarray(postures, dtype=float)
    if data.ndim != 2:
        raise FdmsError(f"posture matrix must be 2-D (n, f), got shape {data.shape}")
    n_samples, n_dims = data.shape
    if n_samples < 2:
        raise FdmsError(f"PCA needs at least 2 postures, got {n_samples}")
    # Column means by einsum: several times faster than numpy's axis-0 reduction over a
    # short last axis, and -- unlike a BLAS mat-vec, which splits long sums over threads
    # -- the same bits whatever the number of cores. Any NaN or inf reaches the column
    # sums, so the data itself is scanned only when a sum is not finite.
    mean = np.einsum("ij->j", data) / n_samples
    if not np.all(np.isfinite(mean)) and not np.all(np.isfinite(data)):
        raise FdmsError("posture matrix contains NaN or inf")
    if n_dims == 0:
        empty = np.zeros((0,))
        return PCAFit(checked_mode, mean, empty, np.zeros((0, 0)), n_samples)
    centred = data - mean
    covariance = centred.T @ centred / (n_samples - 1)
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
    order = np.argsort(eigenvalues)[::-1]
    eigenvalues = np.clip(eigenvalues[order], 0.0, None)
    components = fix_signs(eigenvectors[:, order])
    return PCAFit(checked_mode, mean, eigenvalues, components, n_samples)

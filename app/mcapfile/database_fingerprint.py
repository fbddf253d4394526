"""A synergy database's numbers as a recording keeps them: to tell, on replay, whether
the embedded default rebuilt here is the one the session used.

The embedded default is rebuilt from the software's own data (the Feix grasps, the
generated demonstrations) rather than carried in every file, and a SHA-256 of its
arrays names it exactly. That hash holds on one kind of machine only: the same build
of NumPy and OpenBLAS picks other kernels on another CPU (SIMD paths for the
element-wise maths, OpenBLAS's per-CPU kernels for the products and the
eigendecomposition), and the rebuilt database differs in the last bits (measured: a
database file an earlier host wrote, rebuilt on an AMD EPYC host, eigenvalues within
7.6e-16 relative; docs/data.md). So the recording also keeps the fingerprint: each
synergy's identity and its mean and eigenvalues, compared within ``RTOL``. Rounding
moves them by ~1e-15; a change of the data or of the fit (another demonstration,
scaling, a joint) by far more than ``RTOL``.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from synergies.database import SynergyDatabase

RTOL = 1e-9  # relative, against each array's largest magnitude
VERSION = 1


def database_fingerprint(database: SynergyDatabase) -> str:
    """Compact JSON: the mode, the grasp postures' shape and sums, each synergy's
    identity, sample count, mean and eigenvalues (``repr`` floats: exact in JSON)."""
    postures = np.asarray(database.grasp_postures, dtype=float)
    document: dict[str, Any] = {
        "version": VERSION,
        "mode": str(database.mode),
        "grasp_postures": [list(postures.shape), _floats(postures.sum(axis=0))],
        "synergies": [
            [
                syn.name,
                syn.kind,
                syn.unit.code,
                str(syn.pca.mode),
                int(syn.pca.n_samples),
                _floats(syn.pca.mean),
                _floats(syn.pca.eigenvalues),
            ]
            for syn in database.synergies.values()
        ],
    }
    return json.dumps(document, separators=(",", ":"))


def fingerprints_match(recorded: str, rebuilt: str) -> bool:
    """True if the two fingerprints differ in floating-point rounding at most. A
    recorded text that is not a fingerprint of this version matches nothing."""
    try:
        a, b = json.loads(recorded), json.loads(rebuilt)
        return isinstance(a, dict) and a.get("version") == VERSION and _same(a, b)
    except (TypeError, ValueError, RecursionError):  # not JSON, or nested past reason
        return False


def _floats(array: np.ndarray) -> list[float]:
    return [float(x) for x in np.ravel(array)]


def _same(a: object, b: object) -> bool:
    """Structure, strings and integers equal; lists of floats within RTOL."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        if a and all(isinstance(x, float) for x in a + b):
            return len(a) == len(b) and _close(a, b)
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def _close(a: list[float], b: list[float]) -> bool:
    x, y = np.asarray(a), np.asarray(b)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        return False
    scale = max(float(np.max(np.abs(x))), float(np.max(np.abs(y))), 1e-300)
    return bool(np.max(np.abs(x - y)) <= RTOL * scale)

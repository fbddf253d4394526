"""The synthetic hand data and hypothesis strategies the projection tests draw from
(tests/test_core_projection.py, tests/test_core_projection_batch.py)."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st

from synergies.hand import HAND
from synergies.synergy import Synergy, fit_fdms

PROPERTY = settings(max_examples=60, deadline=None)
MID = (HAND.lower + HAND.upper) / 2
ALL_CODES = tuple("".join(c) for c in itertools.product("MF", repeat=5))


def hand_data(seed: int, n: int, spread: float = 0.3) -> np.ndarray:
    """n postures around the middle of the joint range, correlated, generic spectrum."""
    rng = np.random.default_rng(seed)
    scales = spread * 0.7 ** np.arange(HAND.n_joints) * rng.uniform(0.8, 1.2, HAND.n_joints)
    rotation, _ = np.linalg.qr(rng.standard_normal((HAND.n_joints, HAND.n_joints)))
    return MID + (rng.standard_normal((n, HAND.n_joints)) * scales) @ rotation.T


seeds = st.integers(0, 2**32 - 1)
units = st.sampled_from(ALL_CODES)
modes = st.sampled_from(("centred", "paper"))


@st.composite
def case(draw: st.DrawFn, allow_ffff: bool = True) -> tuple[Synergy, np.ndarray, np.ndarray, int]:
    """(synergy, postures (m, 10), lock values inside the limits, k)."""
    code = draw(units if allow_ffff else units.filter(lambda c: "M" in c))
    mode = draw(modes)
    rng = np.random.default_rng(draw(seeds))
    data = hand_data(int(rng.integers(2**32)), int(rng.integers(20, 120)))
    syn = fit_fdms(data, code, mode)
    k = draw(st.integers(0, syn.max_pcs))
    # Query postures anywhere, also outside the limits.
    postures = rng.uniform(HAND.lower - 0.5, HAND.upper + 0.5, (int(rng.integers(1, 30)), 10))
    lock = rng.uniform(HAND.lower, HAND.upper)
    return syn, postures, lock, k

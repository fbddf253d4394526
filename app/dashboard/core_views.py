"""What the panels draw of the teleop core: consistent snapshots, taken under its lock.

:meth:`~app.dashboard.core.TeleopCore.synergy_view` and
:meth:`~app.dashboard.core.TeleopCore.source_view` build them; the panels read only
these, never the core's live state, so a tab never draws half of a switch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from app.dashboard.auto import AutoView
from app.streams.base import SourceStats


@dataclass(frozen=True)
class SynergyView:
    """What the synergy-related panels draw; a consistent snapshot."""

    selection: str  # "grasp", "fdms:MMFFF", "task:scissors" or BY_PHASE
    active: str  # the active synergy's name
    kind: str
    unit: str
    n_joints: int
    pcs: int
    max_pcs: int
    coord_ranges: np.ndarray  # (pcs,) = 3 sqrt(lambda)
    contribution: np.ndarray  # (max_pcs,) contribution ratios
    cumulative: np.ndarray
    status: str
    phase_text: str | None
    phase_index: int | None
    n_phases: int
    auto: AutoView | None = None  # with automatic selection: unit, posterior, hold
    pending: str = ""  # changes deferred to the replay's next start ("" none)
    pending_unit: str | None = None  # the unit they lead to
    pending_in_s: float | None = None  # replay seconds until they apply
    pending_error: str | None = None
    following: bool = False  # by task phase follows the replayed demonstration


@dataclass(frozen=True)
class SourceView:
    spec: str
    is_stream: bool
    paused: bool
    stats: SourceStats | None
    latency_ms: dict[str, float | None]
    pipeline_drops: dict[str, int]
    error: str | None

"""The synergy core of fdms-teleop: the paper's math, importing numpy, scipy and pyyaml only.

Pipeline pieces, each its own module: :mod:`~synergies.hand` (joints and limits),
:mod:`~synergies.units` (M/F function units), :mod:`~synergies.pca`,
:mod:`~synergies.synergy` (grasp synergy, FDMS, task synergy, projection with locked
fingers), :mod:`~synergies.database` and :mod:`~synergies.tasks` (the Switching
Synergy Framework's database and task plans), :mod:`~synergies.switching` (bumpless
switching at run time), :mod:`~synergies.io` and :mod:`~synergies.glove` (data).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# The names below load on first use (PEP 562): ``import synergies.errors`` -- every
# command's start-up -- then costs the errors module, not the database, PCA, YAML and
# the switcher (a second of CPU under load for ``fdms sim``, which needs none of them).
_WHERE: dict[str, str] = {
    "SynergyDatabase": "synergies.database",
    **dict.fromkeys(
        ("DatabaseError", "DataError", "FdmsError", "InvalidUnitError", "UnknownJointError",
         "UnknownNameError", "UnknownSynergyError"),
        "synergies.errors",
    ),
    **dict.fromkeys(("HAND", "JOINTS", "HandDescription"), "synergies.hand"),
    **dict.fromkeys(("PCAFit", "fit_pca"), "synergies.pca"),
    **dict.fromkeys(("Projection", "SynergySwitcher"), "synergies.switching"),
    **dict.fromkeys(("Synergy", "fit_fdms", "fit_grasp_synergy", "fit_task_synergy"),
                    "synergies.synergy"),
    **dict.fromkeys(("Phase", "TaskPlan"), "synergies.tasks"),
    **dict.fromkeys(("STANDARD_UNITS", "FunctionUnit", "parse_unit"), "synergies.units"),
}  # fmt: skip


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'synergies' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next lookup is a plain global
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})


if TYPE_CHECKING:
    from synergies.database import SynergyDatabase
    from synergies.errors import (
        DatabaseError,
        DataError,
        FdmsError,
        InvalidUnitError,
        UnknownJointError,
        UnknownNameError,
        UnknownSynergyError,
    )
    from synergies.hand import HAND, JOINTS, HandDescription
    from synergies.pca import PCAFit, fit_pca
    from synergies.switching import Projection, SynergySwitcher
    from synergies.synergy import Synergy, fit_fdms, fit_grasp_synergy, fit_task_synergy
    from synergies.tasks import Phase, TaskPlan
    from synergies.units import STANDARD_UNITS, FunctionUnit, parse_unit

__all__ = [
    "HAND",
    "JOINTS",
    "STANDARD_UNITS",
    "DataError",
    "DatabaseError",
    "FdmsError",
    "FunctionUnit",
    "HandDescription",
    "InvalidUnitError",
    "PCAFit",
    "Phase",
    "Projection",
    "Synergy",
    "SynergyDatabase",
    "SynergySwitcher",
    "TaskPlan",
    "UnknownJointError",
    "UnknownNameError",
    "UnknownSynergyError",
    "fit_fdms",
    "fit_grasp_synergy",
    "fit_pca",
    "fit_task_synergy",
    "parse_unit",
]

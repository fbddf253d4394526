"""The synergy core of fdms-teleop: the paper's math, importing numpy, scipy and pyyaml only.

Pipeline pieces, each its own module: :mod:`~synergies.hand` (joints and limits),
:mod:`~synergies.units` (M/F function units), :mod:`~synergies.pca`,
:mod:`~synergies.synergy` (grasp synergy, FDMS, task synergy, projection with locked
fingers), :mod:`~synergies.database` and :mod:`~synergies.tasks` (the Switching
Synergy Framework's database and task plans), :mod:`~synergies.switching` (bumpless
switching at run time), :mod:`~synergies.io` and :mod:`~synergies.glove` (data).
"""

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

"""Reading and checking ``fdms serve``'s inputs before anything binds or starts."""

from __future__ import annotations

from dataclasses import dataclass

from app.dashboard.config import DashboardConfig
from app.recording.recorder import Recorder
from app.sim.model import SCENES
from app.streams.spec import parse_source_spec
from synergies.database import SynergyDatabase
from synergies.errors import UnknownNameError
from synergies.tasks import BUILTIN_PLANS, TaskPlan


@dataclass(frozen=True)
class LoadedInputs:
    database: SynergyDatabase
    plan: TaskPlan

    def make_recorder(self) -> Recorder:
        return Recorder()


def default_plan(scene: str) -> TaskPlan:
    """The scene's own task plan (switch, scissors, ...), else the paper's switch task."""
    return TaskPlan.builtin(scene if scene in BUILTIN_PLANS else "switch")


def load_inputs(config: DashboardConfig) -> LoadedInputs:
    """Raise ``FdmsError`` (exit 2 in the CLI) for any bad argument."""
    if config.scene not in SCENES:
        raise UnknownNameError("scene", config.scene, SCENES)
    parse_source_spec(config.start_source)  # the syntax; availability is checked when opened
    database = (
        SynergyDatabase.load(config.db_path)
        if config.db_path is not None
        else SynergyDatabase.build_default()
    )
    plan = (
        TaskPlan.load(config.task_path)
        if config.task_path is not None
        else default_plan(config.scene)
    )
    return LoadedInputs(database, plan)

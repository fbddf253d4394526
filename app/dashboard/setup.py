"""Reading and checking ``fdms serve``'s inputs before anything binds or starts."""

from __future__ import annotations

from dataclasses import dataclass

from app.dashboard.config import DashboardConfig
from app.recording.recorder import Recorder
from app.sim.model import SCENES
from app.streams.spec import parse_source_spec
from hand_assets.handfile import LoadedHand, check_scene_for_hand, hand_path, load_hand
from synergies.database import SynergyDatabase
from synergies.errors import FdmsError, UnknownNameError
from synergies.hand import HAND
from synergies.tasks import BUILTIN_PLANS, TaskPlan


@dataclass(frozen=True)
class LoadedInputs:
    database: SynergyDatabase
    plan: TaskPlan
    hand: LoadedHand | None = None  # --hand FILE; None: the paper's hand

    @property
    def scene_suffix(self) -> str:
        """What a recording calls the scene: another hand's is named with the hand
        (the recording's 3D drawing of a scene by name is the paper's hand's)."""
        return "" if self.hand is None or self.hand.is_paper else f":{self.hand.name}"

    @property
    def session_extra(self) -> dict[str, str]:
        """A recording's session metadata for another hand: its name and joints."""
        if self.hand is None or self.hand.is_paper:
            return {}
        return {"hand": self.hand.name, "hand_joints": ",".join(self.hand.description.joints)}

    def make_recorder(self) -> Recorder:
        return Recorder()


def default_plan(scene: str) -> TaskPlan:
    """The scene's own task plan (switch, scissors, ...), else the paper's switch task."""
    return TaskPlan.for_scene(scene if scene in BUILTIN_PLANS else "switch")


def load_inputs(config: DashboardConfig) -> LoadedInputs:
    """Raise ``FdmsError`` (exit 2 in the CLI) for any bad argument."""
    if config.scene not in SCENES:
        raise UnknownNameError("scene", config.scene, SCENES)
    parse_source_spec(config.start_source)  # the syntax; availability is checked when opened
    hand = load_hand(hand_path(str(config.hand))) if config.hand is not None else None
    description = HAND if hand is None else hand.description
    if hand is not None:
        check_scene_for_hand(config.scene, hand)
        if config.task_path is not None and description is not HAND:
            raise FdmsError(
                f"--task plans are the paper's hand's (its units); not for hand {hand.name!r}"
            )
    database = (
        SynergyDatabase.load(config.db_path, hand=description)
        if config.db_path is not None
        else SynergyDatabase.build_default(hand=description)
    )
    plan = (
        TaskPlan.load(config.task_path)
        if config.task_path is not None
        else default_plan(config.scene)
    )
    return LoadedInputs(database, plan, hand)

"""Scene names, their MJCF paths, and model loading."""

from __future__ import annotations

from pathlib import Path

import mujoco

import hand_assets
from hand_assets.scenes import SCENE_SPECS
from synergies.errors import UnknownNameError

ASSET_DIR = Path(hand_assets.__file__).resolve().parent
# Scene name -> what it is for, in the order ``fdms scenes`` lists them.
SCENES: dict[str, str] = {spec.name: spec.description for spec in SCENE_SPECS}
START_KEY = "start"


def scene_path(name: str) -> Path:
    if name not in SCENES:
        raise UnknownNameError("scene", name, SCENES)
    return ASSET_DIR / f"scene_{name}.xml"


def hand_arm_path() -> Path:
    return ASSET_DIR / "hand_arm.xml"


def load_model(name: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(scene_path(name)))

"""Load a hand file: parse it (``synergies.handfile``), compile its MJCF, resolve it.

The synergy core never imports MuJoCo, so the facts it needs from the model -- joint
limits, body names -- are read here and handed to :func:`synergies.handspec.resolve_hand`.
The MJCF may live anywhere (a path relative to the hand file, or absolute); MuJoCo
loads it and its meshes as it always does, relative to the MJCF's own folder.

Built-in hands (``hand_assets/hands/``): ``paper`` (the paper's 10-DoF hand on the
UR3e: it resolves to ``synergies.hand.HAND`` itself), ``four_finger`` (16 joints,
Allegro/LEAP proportions, no little finger) and ``five_finger`` (22 joints, 18
actuated, distal joints coupled by tendons in the manner of the Shadow hand).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from synergies.errors import FdmsError
from synergies.hand import HAND, HandDescription
from synergies.handfile import parse_hand_file
from synergies.handspec import HandFileError, HandSpec, JointFacts, ModelFacts, resolve_hand

if TYPE_CHECKING:
    import mujoco

HANDS_DIR = Path(__file__).resolve().parent / "hands"
BUILTIN_HANDS: dict[str, str] = {
    "paper": "the paper's 10-DoF humanoid hand on the UR3e (the default)",
    "four_finger": "four fingers, 16 joints, Allegro/LEAP proportions, no little finger",
    "five_finger": "five fingers, 22 joints (18 actuated), tendon-coupled distal joints",
}
_JOINT_KINDS = ("free", "ball", "slide", "hinge")


@dataclass(frozen=True)
class LoadedHand:
    """A checked hand: its file, the resolved description and how to drive it."""

    spec: HandSpec
    description: HandDescription
    actuators: tuple[str, ...]  # the actuator of each joint, in description order

    @property
    def name(self) -> str:
        return self.description.name

    @property
    def path(self) -> Path:
        return self.spec.path

    @property
    def is_paper(self) -> bool:
        return self.description is HAND

    @property
    def scene_file(self) -> Path:
        """The bare scene: the file's ``scene``, else the MJCF itself."""
        return self.spec.scene or self.spec.mjcf

    def bare_model(self) -> mujoco.MjModel:
        return _compile(self.spec, self.scene_file, "scene" if self.spec.scene else "mjcf")


def builtin_hand_path(name: str) -> Path:
    return HANDS_DIR / f"{name}.yaml"


def hand_path(text: str) -> Path:
    """``--hand`` takes a file, or the name of a built-in hand."""
    if text in BUILTIN_HANDS:
        return builtin_hand_path(text)
    return Path(text)


def _compile(spec: HandSpec, file: Path, key: str) -> mujoco.MjModel:
    import mujoco

    try:
        return mujoco.MjModel.from_xml_path(str(file))
    except ValueError as err:  # MuJoCo's XML and compile errors
        # MuJoCo's message is "Error: ..." and the element on a second line: one line here.
        text = " ".join(str(err).split())[:300] or type(err).__name__
        raise HandFileError(spec.path, key, f"MuJoCo cannot load {file}: {text}") from None


def model_facts(model: mujoco.MjModel) -> ModelFacts:
    joints = {}
    for i in range(model.njnt):
        lo, hi = (float(v) for v in model.jnt_range[i])
        joints[model.joint(i).name] = JointFacts(
            limited=bool(model.jnt_limited[i]),
            lower=lo,
            upper=hi,
            kind=_JOINT_KINDS[int(model.jnt_type[i])],
        )
    bodies = frozenset(model.body(i).name for i in range(model.nbody))
    return ModelFacts(joints=joints, bodies=bodies)


def _actuators(spec: HandSpec, model: mujoco.MjModel) -> tuple[str, ...]:
    """The actuator of each joint: named in the file, else the one acting on the joint."""
    import mujoco

    by_joint: dict[int, list[int]] = {}
    for a in range(model.nu):
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
            by_joint.setdefault(int(model.actuator_trnid[a, 0]), []).append(a)
    names = []
    for joint in spec.joints:
        joint_id = model.joint(joint).id
        given = spec.actuators.get(joint)
        if given is not None:
            try:
                actuator = model.actuator(given)
            except KeyError:
                raise spec.error(
                    f"actuators.{joint}", f"no actuator {given!r} in {spec.mjcf.name}"
                ) from None
            if actuator.trntype[0] != mujoco.mjtTrn.mjTRN_JOINT or actuator.trnid[0] != joint_id:
                raise spec.error(
                    f"actuators.{joint}", f"actuator {given!r} does not drive {joint!r}"
                )
            names.append(given)
            continue
        found = by_joint.get(joint_id, [])
        if len(found) != 1:
            problem = "no actuator drives it" if not found else "several actuators drive it"
            raise spec.error("actuators", f"joint {joint!r}: {problem} (name one under actuators:)")
        name = model.actuator(found[0]).name
        if not name:
            raise spec.error("actuators", f"joint {joint!r}: its actuator has no name")
        names.append(name)
    return tuple(names)


def load_hand(path: str | Path) -> LoadedHand:
    """Parse, compile and resolve a hand file; one-line :class:`HandFileError` if bad."""
    spec = parse_hand_file(path)
    model = _compile(spec, spec.mjcf, "mjcf")
    description = resolve_hand(spec, model_facts(model))
    actuators = _actuators(spec, model)
    if spec.scene is not None:
        # The bare scene must carry the same hand: same joints, limits and actuators.
        scene = _compile(spec, spec.scene, "scene")
        try:
            same = resolve_hand(spec, model_facts(scene))
            scene_actuators = _actuators(spec, scene)
        except HandFileError as err:
            raise spec.error("scene", f"{spec.scene.name}: {err.problem}") from None
        if not (
            same.joints == description.joints
            and np.array_equal(same.lower, description.lower)
            and np.array_equal(same.upper, description.upper)
            and scene_actuators == actuators
        ):
            raise spec.error("scene", f"{spec.scene.name} holds another hand than {spec.mjcf.name}")
    return LoadedHand(spec=spec, description=description, actuators=actuators)


def paper_hand() -> LoadedHand:
    return load_hand(builtin_hand_path("paper"))


def check_scene_for_hand(scene: str, hand: LoadedHand | None) -> None:
    """The task scenes are built around the paper's hand; another hand has ``bare``."""
    if hand is not None and not hand.is_paper and scene != "bare":
        raise FdmsError(
            f"scene {scene!r} is built for the paper's hand; hand {hand.name!r} has only "
            "the bare scene (--scene bare)"
        )

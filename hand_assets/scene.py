"""Scene assembly shared by every ``scene_*.xml``: table, lights, keyframe.

A scene includes ``hand_arm.xml``, adds the world around it and one task object, and
a keyframe ``start`` with the arm and hand posed next to (or, for scissors, above)
the object. Objects are placed in the palm frame of that start pose, which the
generator computes by forward kinematics of the compiled hand+arm model, so the
object sits where the hand is whatever the arm angles.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from hand_assets import hand
from hand_assets.hand_arm import HEADER
from hand_assets.mjcf import fmt, quat_from_matrix, sub, to_text
from hand_assets.ur3e import ARM_JOINTS
from synergies.hand import HAND

TABLE_TOP = 0.0  # world z of the table top; the arm base stands on it
TABLE_HALF = (0.45, 0.45, 0.02)
TABLE_CENTER_XY = (0.25, 0.0)


@dataclass(frozen=True)
class PalmFrame:
    """Pose of the hand frame (body ``palm``) in the world at the start keyframe."""

    pos: np.ndarray
    rot: np.ndarray  # 3x3, columns are the hand's x (radial), y (dorsal), z (distal)
    # Hand-frame position and rotation of every hand body and site at the start pose.
    local_pos: dict[str, np.ndarray] = field(default_factory=dict)
    local_rot: dict[str, np.ndarray] = field(default_factory=dict)

    def point(self, local: tuple[float, float, float] | np.ndarray) -> np.ndarray:
        return self.pos + self.rot @ np.asarray(local, dtype=float)

    def quat(self, local_rot: np.ndarray | None = None) -> np.ndarray:
        rot = self.rot if local_rot is None else self.rot @ local_rot
        return quat_from_matrix(rot)


ObjectBuilder = Callable[[ET.Element, PalmFrame], None]


@dataclass(frozen=True)
class SceneSpec:
    name: str
    description: str
    arm_q: tuple[float, ...]  # six UR3e joint angles of the start pose
    hand_q: tuple[float, ...]  # ten HAND joint angles of the start pose
    build_objects: ObjectBuilder | None = None
    # Top-level sections the object needs (assets, default classes, equalities),
    # added before the world so the file reads in the usual order.
    add_sections: Callable[[ET.Element, PalmFrame], None] | None = None
    object_qpos: dict[str, float] = field(default_factory=dict)
    # Arm pose whose palm frame places the objects (the grasp pose the demonstrations
    # reach); None: the start pose itself.
    object_arm_q: tuple[float, ...] | None = None
    # Hand posture whose finger positions place the objects' parts (the spray trigger
    # sits at the curled index of the grasp); None: the start posture.
    object_hand_q: tuple[float, ...] | None = None


def palm_frame(
    hand_arm_text: str, arm_q: tuple[float, ...], hand_q: tuple[float, ...]
) -> PalmFrame:
    """Forward kinematics of the start pose: palm in the world, hand parts in the palm."""
    model = mujoco.MjModel.from_xml_string(hand_arm_text)
    data = mujoco.MjData(model)
    values = dict(zip(ARM_JOINTS, arm_q, strict=True))
    values.update(full_hand_qpos(hand_q))
    for name, q in values.items():
        data.joint(name).qpos[0] = q
    mujoco.mj_kinematics(model, data)
    palm = data.body("palm")
    pos, rot = palm.xpos.copy(), palm.xmat.reshape(3, 3).copy()
    local_pos: dict[str, np.ndarray] = {}
    local_rot: dict[str, np.ndarray] = {}
    for i in range(model.nbody):
        name = model.body(i).name
        local_pos[name] = rot.T @ (data.xpos[i] - pos)
        local_rot[name] = rot.T @ data.xmat[i].reshape(3, 3)
    for i in range(model.nsite):
        name = model.site(i).name
        local_pos[name] = rot.T @ (data.site_xpos[i] - pos)
        local_rot[name] = rot.T @ data.site_xmat[i].reshape(3, 3)
    return PalmFrame(pos=pos, rot=rot, local_pos=local_pos, local_rot=local_rot)


def _add_world(root: ET.Element) -> ET.Element:
    visual = sub(root, "visual")
    sub(visual, "headlight", diffuse="0.6 0.6 0.6", ambient="0.3 0.3 0.3", specular="0 0 0")
    sub(visual, "global", azimuth=150, elevation=-25)
    asset = sub(root, "asset")
    # 64 px a face: MuJoCo builds a builtin texture at every compile, and at 512 px the
    # gradient was ~85 % of a scene's compile time (27 of 33 ms, twice in every process
    # that replays) and 4.7 of its 5 MB; rendered, it differs by at most 2/255 a pixel.
    sub(
        asset,
        "texture",
        type="skybox",
        builtin="gradient",
        rgb1="0.3 0.5 0.7",
        rgb2="0 0 0",
        width=64,
        height=64,
    )
    sub(
        asset,
        "texture",
        name="floor_grid",
        type="2d",
        builtin="checker",
        rgb1="0.2 0.3 0.4",
        rgb2="0.1 0.2 0.3",
        width=300,
        height=300,
        mark="edge",
        markrgb="0.8 0.8 0.8",
    )
    sub(
        asset,
        "material",
        name="floor",
        texture="floor_grid",
        texuniform="true",
        texrepeat="5 5",
        reflectance=0.1,
    )
    sub(asset, "material", name="table_top", rgba="0.55 0.42 0.30 1")
    world = sub(root, "worldbody")
    sub(world, "light", pos=(0.3, -0.6, 1.6), dir=(0, 0.35, -1), directional="true")
    sub(
        world,
        "geom",
        name="floor",
        type="plane",
        size=(0, 0, 0.05),
        pos=(0, 0, TABLE_TOP - 0.75),
        material="floor",
        contype=1,
        conaffinity=1,
        group=2,
    )
    tx, ty = TABLE_CENTER_XY
    sub(
        world,
        "geom",
        name="table",
        type="box",
        size=TABLE_HALF,
        pos=(tx, ty, TABLE_TOP - TABLE_HALF[2]),
        material="table_top",
        contype=1,
        conaffinity=1,
        group=2,
    )
    return world


def full_hand_qpos(hand_q: tuple[float, ...]) -> dict[str, float]:
    """Actuated joints plus the coupled DIP/IP joints at their coupling ratio."""
    values = {name: float(q) for name, q in zip(HAND.joints, hand_q, strict=True)}
    for spec in hand.FINGERS:
        values[f"{spec.name}_dip"] = values[f"{spec.name}_pip"] / hand.PIP_DIP_RATIO
    values["thumb_ip"] = values["thumb_mcp"] / hand.THUMB_IP_RATIO
    return values


def build_scene(spec: SceneSpec, assets: dict[str, str]) -> str:
    """Scene XML text; ``assets`` maps file names the scene refers to onto their text."""
    hand_arm_text = assets["hand_arm.xml"]
    palm = palm_frame(
        hand_arm_text, spec.object_arm_q or spec.arm_q, spec.object_hand_q or spec.hand_q
    )
    root = ET.Element("mujoco", model=f"scene_{spec.name}")
    sub(root, "include", file="hand_arm.xml")
    sub(root, "statistic", center=fmt(palm.pos), extent=0.6)
    if spec.add_sections is not None:
        spec.add_sections(root, palm)
    world = _add_world(root)
    if spec.build_objects is not None:
        spec.build_objects(world, palm)
    # The keyframe needs the full qpos vector: compile once without it and fill in.
    text = to_text(root, HEADER)
    model = mujoco.MjModel.from_xml_string(text, {k: v.encode() for k, v in assets.items()})
    qpos = model.qpos0.copy()
    joint_values = dict(zip(ARM_JOINTS, spec.arm_q, strict=True))
    joint_values.update(full_hand_qpos(spec.hand_q))
    joint_values.update(spec.object_qpos)
    for name, value in joint_values.items():
        qpos[model.joint(name).qposadr[0]] = value
    ctrl = np.zeros(model.nu)
    for i in range(model.nu):
        joint_id = model.actuator_trnid[i, 0]
        ctrl[i] = qpos[model.jnt_qposadr[joint_id]]
    keyframe = sub(root, "keyframe")
    sub(keyframe, "key", name="start", qpos=_round(qpos), ctrl=_round(ctrl))
    return to_text(root, HEADER)


def _round(values: np.ndarray) -> str:
    return " ".join(fmt(round(float(v), 6)) for v in values)

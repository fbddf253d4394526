"""UR3e arm from Universal Robots' published DH parameters, built from primitives.

Each DH row (d, a, alpha) becomes one body: body ``i`` sits in DH frame ``i-1`` turned
by its joint angle about z, and its child is offset by ``(a, 0, d)`` then turned by
``alpha`` about x. This is the standard DH chain, so joint angles here equal the
robot's own joint angles (zero pose included).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from hand_assets.mjcf import quat_axis_angle, sub

ARM_JOINTS: tuple[str, ...] = (
    "shoulder_pan",
    "shoulder_lift",
    "elbow",
    "wrist_1",
    "wrist_2",
    "wrist_3",
)


@dataclass(frozen=True)
class DHRow:
    d: float
    a: float
    alpha: float
    mass: float  # kg, UR3e published link masses
    torque: float  # N·m, UR3e rated joint torque (size 1 / size 0 joints)
    radius: float  # m, of the primitive link geometry


DH: tuple[DHRow, ...] = (
    DHRow(0.15185, 0.0, math.pi / 2, 1.98, 56.0, 0.045),
    DHRow(0.0, -0.24355, 0.0, 3.4445, 56.0, 0.045),
    DHRow(0.0, -0.2132, 0.0, 1.437, 28.0, 0.037),
    DHRow(0.13105, 0.0, math.pi / 2, 0.871, 12.0, 0.032),
    DHRow(0.08535, 0.0, -math.pi / 2, 0.805, 12.0, 0.032),
    DHRow(0.0921, 0.0, 0.0, 0.261, 12.0, 0.032),
)

# Servo model: stiff position loops (the real arm is a position-controlled robot), a
# joint damping and a reflected rotor inertia (armature) for the harmonic drives.
ARM_KP = (1500.0, 1500.0, 800.0, 250.0, 250.0, 250.0)
ARM_DAMPING = (60.0, 60.0, 30.0, 8.0, 8.0, 8.0)
ARM_ARMATURE = (0.2, 0.2, 0.1, 0.03, 0.03, 0.03)
JOINT_LIMIT = 2 * math.pi  # UR3e joints turn +-360 deg
ELBOW_LIMIT = math.pi  # the elbow is mechanically limited to +-180 deg
ARM_RGBA = "0.62 0.68 0.74 1"
JOINT_RGBA = "0.25 0.45 0.70 1"


def add_defaults(default_root: ET.Element) -> None:
    arm = sub(default_root, "default", class_="arm")
    sub(arm, "joint", type="hinge", axis="0 0 1")
    visual = sub(arm, "default", class_="arm_visual")
    sub(visual, "geom", group=2, contype=0, conaffinity=0, density=0, rgba=ARM_RGBA)
    collision = sub(arm, "default", class_="arm_collision")
    sub(collision, "geom", group=3, contype=1, conaffinity=0, density=0)
    for i, name in enumerate(ARM_JOINTS):
        joint_class = sub(arm, "default", class_=name)
        limit = ELBOW_LIMIT if name == "elbow" else JOINT_LIMIT
        row = DH[i]
        sub(
            joint_class,
            "joint",
            range=(-limit, limit),
            damping=ARM_DAMPING[i],
            armature=ARM_ARMATURE[i],
        )
        sub(
            joint_class,
            "position",
            kp=ARM_KP[i],
            ctrlrange=(-limit, limit),
            forcerange=(-row.torque, row.torque),
        )


def _link_geoms(body: ET.Element, row: DHRow, name: str) -> None:
    """A joint housing cylinder on the joint axis and a capsule along the link offset.

    The shoulder-pan link turns inside the base and never reaches anything, so it has
    no collision geometry (it would only touch the table it stands on).
    """
    r = row.radius
    collide = name != "shoulder_pan"
    housing = dict(type="cylinder", size=(r, r * 1.1), rgba=JOINT_RGBA)
    sub(body, "geom", class_="arm_visual", **housing)
    if collide:
        sub(body, "geom", class_="arm_collision", name=f"{name}_housing_col", **housing)
    if abs(row.a) > 1e-9 or abs(row.d) > 1e-9:
        link = dict(type="capsule", fromto=(0, 0, 0, row.a, 0, row.d), size=r * 0.8)
        sub(body, "geom", class_="arm_visual", **link)
        if collide:
            sub(body, "geom", class_="arm_collision", name=f"{name}_link_col", **link)


def add_arm(worldbody: ET.Element, base_pos: tuple[float, float, float]) -> ET.Element:
    """Add base and the six links; return the tool flange body (DH frame 6)."""
    base = sub(worldbody, "body", name="ur3e_base", pos=base_pos, childclass="arm")
    base_geom = dict(type="cylinder", size=(0.064, 0.03), pos=(0, 0, 0.03))
    sub(base, "geom", class_="arm_visual", rgba=JOINT_RGBA, **base_geom)
    parent = base
    offset = (0.0, 0.0, 0.0)
    turn = (1.0, 0.0, 0.0, 0.0)
    for name, row in zip(ARM_JOINTS, DH, strict=True):
        # gravcomp=1: the controller feeds gravity forward, so the servos only
        # correct errors (the real UR does this too).
        body = sub(parent, "body", name=f"{name}_link", pos=offset, quat=turn, gravcomp=1)
        sub(
            body,
            "inertial",
            pos=(row.a / 2, 0, row.d / 2),
            mass=row.mass,
            diaginertia=_link_inertia(row),
        )
        sub(body, "joint", name=name, class_=name)
        _link_geoms(body, row, name)
        parent = body
        offset = (row.a, 0.0, row.d)
        turn = tuple(quat_axis_angle((1, 0, 0), row.alpha))
    flange = sub(parent, "body", name="tool_flange", pos=offset, quat=turn, gravcomp=1)
    sub(flange, "site", name="flange", size=0.006, rgba="1 1 0 1", group=4)
    flange_geom = dict(type="cylinder", size=(0.032, 0.006), pos=(0, 0, -0.006))
    sub(flange, "geom", class_="arm_visual", rgba=JOINT_RGBA, **flange_geom)
    return flange


def _link_inertia(row: DHRow) -> tuple[float, float, float]:
    """Inertia of a solid rod of the link's length and radius (about its centre)."""
    length = max(math.hypot(row.a, row.d), 2 * row.radius)
    r = row.radius
    axial = 0.5 * row.mass * r * r
    transverse = row.mass * (3 * r * r + length * length) / 12
    return (transverse, transverse, axial) if abs(row.a) < 1e-9 else (axial, transverse, transverse)


def add_actuators(actuator: ET.Element) -> None:
    for name in ARM_JOINTS:
        sub(actuator, "position", name=f"act_{name}", joint=name, class_=name)

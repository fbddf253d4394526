"""The 10-DoF humanoid hand as MJCF: palm, thumb and four fingers, actuators, couplings.

Hand frame (body ``palm``): origin at the wrist crease, x radial (towards the thumb),
y dorsal (out of the back of the hand), z distal (towards the fingertips). Finger
flexion is a positive rotation about +x, which swings a fingertip towards -y (palmar).

Proportions follow an adult hand of about 19 cm from the wrist crease to the tip of
the middle finger (palm 9.6 cm, middle finger 4.7 + 2.8 + 2.0 cm). Only the ten
joints of ``synergies.hand.HAND`` are actuated; each DIP (and the thumb IP) follows its
proximal neighbour through a joint equality, as tendon-coupled humanoid hands do.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from hand_assets.mjcf import frame_from_z, quat_from_matrix, sub
from synergies.hand import HAND

# PIP:DIP ratio of the coupling (DIP = PIP / 1.1), as in tendon-driven humanoid hands.
PIP_DIP_RATIO = 1.1
# Thumb IP follows the thumb MCP at the same ratio.
THUMB_IP_RATIO = 1.1

# Actuator and joint facts (see hand_assets/README.md, "Servo force").
# kp 5 N·m/rad: at kp 1.5 a grasp whose target sits where the object stops the finger
# squeezes with ~0 force and a free handle falls. The force limits are what a small
# humanoid hand's finger drives give (~2 N at a fingertip 5-7 cm from the joint, ~8 N
# at the thumb pad): at the old ±1.5 N·m every grip squeezed 55-390x the object's
# weight, where a person holds these with a few times it.
KP = 5.0  # N·m/rad
FINGER_FORCE_LIMIT = 0.1  # N·m
THUMB_FORCE_LIMIT = 0.4  # N·m (presses the switch button and the pen's knock)
DAMPING = 0.08  # N·m·s/rad
ARMATURE = 5e-4  # kg·m², keeps the light phalanges stable at a 2 ms step

# Skin: sliding 1.0; torsional 0.005 m, a finger pad's contact patch (it acts only where
# an object's geom asks for condim 4, the spray's neck; the old 0.02 m was 4-6x a pad's
# and held the bottle by itself); rolling 0.001.
SKIN_FRICTION = "1 0.005 0.001"

PALM_HALF = (0.042, 0.013, 0.048)  # half extents of the palm box, centred at z = 0.048
PALM_STOP_FROMTO = (-0.035, -0.023, 0.064, 0.035, -0.023, 0.064)
PALM_STOP_RADIUS = 0.010
SKIN = "0.87 0.72 0.62 1"
PAD = "0.55 0.45 0.40 1"


@dataclass(frozen=True)
class FingerSpec:
    """One long finger: MCP position in the hand frame, phalanx lengths and radius."""

    name: str
    mcp_pos: tuple[float, float, float]
    lengths: tuple[float, float, float]  # proximal, middle, distal (m)
    radius: float


FINGERS: tuple[FingerSpec, ...] = (
    FingerSpec("index", (0.027, -0.004, 0.092), (0.043, 0.025, 0.019), 0.0085),
    FingerSpec("middle", (0.009, -0.004, 0.096), (0.047, 0.028, 0.020), 0.0088),
    FingerSpec("ring", (-0.009, -0.004, 0.092), (0.044, 0.027, 0.020), 0.0083),
    FingerSpec("pinky", (-0.026, -0.004, 0.082), (0.035, 0.020, 0.018), 0.0075),
)

# Thumb: carpometacarpal (CMC) point in the hand frame; at thumb_rot = 0 the thumb
# lies in the palm plane, pointing 40 deg radial of distal.
THUMB_CMC = (0.030, -0.006, 0.022)
THUMB_SPLAY = math.radians(48.0)
THUMB_LENGTHS = (0.046, 0.033, 0.028)  # metacarpal, proximal, distal
THUMB_RADII = (0.0115, 0.0095, 0.009)


def add_defaults(default_root: ET.Element) -> None:
    """Default classes: one per actuated joint (range + ctrlrange), plus shared ones."""
    hand = sub(default_root, "default", class_="hand")
    sub(hand, "joint", type="hinge", axis="1 0 0", damping=DAMPING, armature=ARMATURE)
    sub(hand, "position", kp=KP)
    visual = sub(hand, "default", class_="hand_visual")
    sub(visual, "geom", group=2, contype=0, conaffinity=0, density=0, rgba=SKIN)
    collision = sub(hand, "default", class_="hand_collision")
    # Hand geoms collide with the world and task objects (conaffinity 1 there), never
    # with each other or with the arm.
    sub(collision, "geom", group=3, contype=1, conaffinity=0, friction=SKIN_FRICTION, density=1100)
    for i, name in enumerate(HAND.joints):
        joint_class = sub(hand, "default", class_=name)
        bounds = (float(HAND.lower[i]), float(HAND.upper[i]))
        sub(joint_class, "joint", range=bounds)
        limit = THUMB_FORCE_LIMIT if name.startswith("thumb") else FINGER_FORCE_LIMIT
        sub(joint_class, "position", ctrlrange=bounds, forcerange=(-limit, limit))
    coupled = sub(hand, "default", class_="coupled")
    sub(
        coupled,
        "joint",
        range=(0.0, float(HAND.upper[HAND.joint_index("index_pip")]) / PIP_DIP_RATIO + 0.1),
    )


def _capsule_pair(
    body: ET.Element, length: float, radius: float, name: str, rgba: str = SKIN
) -> None:
    """Visual and collision capsule from the body origin along +z."""
    fromto = (0, 0, 0, 0, 0, length)
    sub(body, "geom", class_="hand_visual", type="capsule", fromto=fromto, size=radius, rgba=rgba)
    sub(
        body,
        "geom",
        class_="hand_collision",
        name=f"{name}_col",
        type="capsule",
        fromto=fromto,
        size=radius,
    )


def _add_finger(palm: ET.Element, spec: FingerSpec) -> None:
    prox_len, mid_len, dist_len = spec.lengths
    r = spec.radius
    proximal = sub(palm, "body", name=f"{spec.name}_proximal", pos=spec.mcp_pos)
    sub(proximal, "joint", name=f"{spec.name}_mcp", class_=f"{spec.name}_mcp")
    _capsule_pair(proximal, prox_len, r, f"{spec.name}_proximal")
    middle = sub(proximal, "body", name=f"{spec.name}_middle", pos=(0, 0, prox_len))
    sub(middle, "joint", name=f"{spec.name}_pip", class_=f"{spec.name}_pip")
    _capsule_pair(middle, mid_len, r * 0.95, f"{spec.name}_middle")
    distal = sub(middle, "body", name=f"{spec.name}_distal", pos=(0, 0, mid_len))
    sub(distal, "joint", name=f"{spec.name}_dip", class_="coupled")
    _capsule_pair(distal, dist_len - r * 0.6, r * 0.9, f"{spec.name}_distal")
    sub(
        distal,
        "site",
        name=f"{spec.name}_tip",
        pos=(0, 0, dist_len),
        size=0.004,
        rgba="1 0 0 1",
        group=4,
    )
    sub(
        distal,
        "site",
        name=f"{spec.name}_pad",
        pos=(0, -r * 0.9, dist_len * 0.5),
        size=0.004,
        rgba="0 0 1 1",
        group=4,
    )


def _add_thumb(palm: ET.Element) -> None:
    meta_len, prox_len, dist_len = THUMB_LENGTHS
    r_meta, r_prox, r_dist = THUMB_RADII
    # thumb_rot turns the thumb about the palm's long axis, from the palm plane
    # (0) to opposition facing the fingers (upper limit): axis -z swings it palmar.
    base = sub(palm, "body", name="thumb_base", pos=THUMB_CMC)
    sub(base, "joint", name="thumb_rot", class_="thumb_rot", axis="0 0 -1")
    direction = (math.sin(THUMB_SPLAY), 0.0, math.cos(THUMB_SPLAY))
    # Thumb segment frames: z along the thumb, y dorsal, so a rotation about -y
    # (thumb_mcp flexion) sweeps the tip across the palm at thumb_rot = 0 and towards
    # the palm and fingertips in opposition.
    segment_quat = quat_from_matrix(
        frame_from_z(direction, (math.cos(THUMB_SPLAY), 0.0, -math.sin(THUMB_SPLAY)))
    )
    meta = sub(base, "body", name="thumb_metacarpal", quat=segment_quat)
    _capsule_pair(meta, meta_len, r_meta, "thumb_metacarpal")
    proximal = sub(meta, "body", name="thumb_proximal", pos=(0, 0, meta_len))
    sub(proximal, "joint", name="thumb_mcp", class_="thumb_mcp", axis="0 -1 0")
    _capsule_pair(proximal, prox_len, r_prox, "thumb_proximal")
    distal = sub(proximal, "body", name="thumb_distal", pos=(0, 0, prox_len))
    sub(distal, "joint", name="thumb_ip", class_="coupled", axis="0 -1 0")
    _capsule_pair(distal, dist_len - r_dist * 0.6, r_dist, "thumb_distal")
    sub(distal, "site", name="thumb_tip", pos=(0, 0, dist_len), size=0.004, rgba="1 0 0 1", group=4)
    # The pad faces the flexion direction (-x of the segment frame).
    sub(
        distal,
        "site",
        name="thumb_pad",
        pos=(-r_dist * 0.9, 0, dist_len * 0.55),
        size=0.004,
        rgba="0 0 1 1",
        group=4,
    )


def add_hand(mount: ET.Element) -> ET.Element:
    """Add the hand under ``mount`` (the arm's tool flange); return the palm body."""
    palm = sub(mount, "body", name="palm", childclass="hand")
    sub(palm, "inertial", pos=(0, 0, 0.05), mass=0.35, diaginertia=(3.5e-4, 4.0e-4, 1.5e-4))
    sx, sy, sz = PALM_HALF
    sub(palm, "geom", class_="hand_visual", type="box", size=PALM_HALF, pos=(0, 0, sz))
    sub(
        palm,
        "geom",
        class_="hand_collision",
        name="palm_col",
        type="box",
        size=PALM_HALF,
        pos=(0, 0, sz),
    )
    # Heel pad: a soft bulge at the base of the palm keeps a four-finger grasp from
    # pushing a handle out towards the wrist.
    heel = dict(type="capsule", fromto=(-0.03, -sy, 0.018, 0.02, -sy, 0.018), size=0.009)
    sub(palm, "geom", class_="hand_visual", rgba=PAD, **heel)
    sub(palm, "geom", class_="hand_collision", name="heel_pad_col", **heel)
    # Palm-side stop: a pad across the palm below the MCP line. Without it a closing
    # fist squeezes a free handle out towards the wrist (it tips 76-99 deg).
    stop = dict(type="capsule", fromto=PALM_STOP_FROMTO, size=PALM_STOP_RADIUS)
    sub(palm, "geom", class_="hand_visual", rgba=PAD, **stop)
    sub(palm, "geom", class_="hand_collision", name="palm_stop_col", **stop)
    sub(palm, "site", name="palm_center", pos=(0.0, -sy, 0.06), size=0.005, rgba="0 1 0 1", group=4)
    sub(palm, "site", name="wrist", pos=(0, 0, 0), size=0.005, rgba="0 1 0 1", group=4)
    _add_thumb(palm)
    for spec in FINGERS:
        _add_finger(palm, spec)
    return palm


def add_actuators(actuator: ET.Element) -> None:
    """One position actuator per HAND joint, in HAND order (ctrl index == HAND index)."""
    for name in HAND.joints:
        sub(actuator, "position", name=f"act_{name}", joint=name, class_=name)


def add_couplings(equality: ET.Element) -> None:
    """DIP follows PIP, thumb IP follows thumb MCP (soft joint equalities)."""
    for spec in FINGERS:
        sub(
            equality,
            "joint",
            name=f"{spec.name}_dip_coupling",
            joint1=f"{spec.name}_dip",
            joint2=f"{spec.name}_pip",
            polycoef=(0, 1.0 / PIP_DIP_RATIO, 0, 0, 0),
            solref="0.01 1",
        )
    sub(
        equality,
        "joint",
        name="thumb_ip_coupling",
        joint1="thumb_ip",
        joint2="thumb_mcp",
        polycoef=(0, 1.0 / THUMB_IP_RATIO, 0, 0, 0),
        solref="0.01 1",
    )

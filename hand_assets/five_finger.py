"""A five-fingered hand with 22 joints and tendon-coupled distal joints, Shadow-style.

Written here from the facts below, not copied. Human-sized, laid out in the manner of
the Shadow Dexterous Hand: a palm 10 cm long and 8.4 cm wide; index, middle and ring
fingers 22 mm apart with four joints each -- abduction (±0.35 rad) and MCP flexion at
the knuckle, PIP and DIP flexion, links 45 / 25 / 26 mm -- where the DIP is **coupled**
to the PIP (a fixed tendon DIP - PIP held at zero, as the Shadow hand's J1/J2 share one
tendon), so it is not a synergy input; the little finger has a fifth joint at the base of
its metacarpal (palm cupping, 0-0.785 rad, about an oblique axis); the thumb has five
joints, all actuated: rotation about the palm's long axis and palmar abduction at the
base, a small abduction and the flexion at its MCP, and the IP (links 38 / 32 / 27.5 mm).

22 joints, 18 actuated (position servos), 4 coupled.
"""

from __future__ import annotations

import math

from hand_assets.digits import (
    Coupling,
    Digit,
    HandModel,
    Joint,
    hand_xml,
    scene_xml,
    thumb_frame,
)

NAME = "five_finger"
PALM_HALF = (0.042, 0.011, 0.05)
FINGER_X = {"index": 0.033, "middle": 0.011, "ring": -0.011, "pinky": -0.033}
FINGER_RADIUS = 0.0095
THUMB_CMC = (0.034, -0.01, 0.029)
THUMB_SPLAY = math.radians(45.0)
# The little finger's metacarpal starts here and reaches the knuckle line; it turns
# about an axis tilted from the palm's long axis towards the thumb (Shadow's LFJ5).
PINKY_METACARPAL = (-0.033, 0.0, 0.035)
PINKY_CUP_AXIS = (0.571, 0.0, 0.821)
FLEX = (1.0, 0.0, 0.0)
ABDUCT = (0.0, 1.0, 0.0)


def _finger_joints(name: str, r: float) -> tuple[Joint, ...]:
    return (
        Joint(f"{name}_abd", ABDUCT, (-0.349, 0.349), 0.0, r),
        Joint(f"{name}_mcp", FLEX, (-0.262, 1.571), 0.045, r),
        Joint(f"{name}_pip", FLEX, (0.0, 1.571), 0.025, r * 0.95),
        Joint(f"{name}_dip", FLEX, (0.0, 1.571), 0.026, r * 0.9, actuated=False),
    )


def _finger(name: str) -> Digit:
    knuckle = (FINGER_X[name], 0.0, 2 * PALM_HALF[2])
    return Digit(name, knuckle, _finger_joints(name, FINGER_RADIUS), tip_radius=0.0)


def _pinky() -> Digit:
    metacarpal = 2 * PALM_HALF[2] - PINKY_METACARPAL[2] - 0.005
    cup = Joint("pinky_cup", PINKY_CUP_AXIS, (0.0, 0.785), metacarpal, 0.008)
    return Digit("pinky", PINKY_METACARPAL, (cup, *_finger_joints("pinky", 0.0085)))


def _thumb() -> Digit:
    frame = thumb_frame(THUMB_SPLAY)
    r = 0.0105
    return Digit(
        "thumb",
        THUMB_CMC,
        (
            Joint("thumb_rot", (0.0, 0.0, -1.0), (-0.35, 1.6), 0.0, r, force=0.8),
            Joint(
                "thumb_abd",
                (1.0, 0.0, 0.0),
                (0.0, 1.222),
                0.038,
                r,
                quat=frame,
                force=0.8,
            ),  # fmt: skip
            Joint("thumb_mcp_abd", (1.0, 0.0, 0.0), (-0.209, 0.209), 0.0, r * 0.95, force=0.8),
            Joint("thumb_mcp", (0.0, -1.0, 0.0), (-0.524, 0.698), 0.032, r * 0.95, force=0.8),
            Joint("thumb_ip", (0.0, -1.0, 0.0), (-0.262, 1.571), 0.0275, r * 0.9, force=0.8),
        ),
    )


def model() -> HandModel:
    fingers = ("index", "middle", "ring", "pinky")
    return HandModel(
        name=NAME,
        palm_half=PALM_HALF,
        digits=(_thumb(), *(_finger(f) for f in fingers[:3]), _pinky()),
        couplings=tuple(Coupling(f"{f}_dip", f"{f}_pip", 1.0, "tendon") for f in fingers),
        kp=2.0,
        palm_mass=0.4,
        rgba="0.62 0.64 0.66 1",
    )


def files() -> dict[str, str]:
    """File name (under hand_assets/) -> text."""
    hand = model()
    return {
        f"hands/{NAME}.xml": hand_xml(hand),
        f"hands/{NAME}_scene.xml": scene_xml(hand, f"{NAME}.xml"),
    }

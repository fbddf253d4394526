"""A four-fingered, 16-joint hand of Allegro/LEAP proportions (no little finger).

Written here from the facts below, not copied: a palm 10 cm long and 9.5 cm wide, three
fingers 43.5 mm apart with four joints each -- abduction at the knuckle, then MCP, PIP
and DIP flexion, links 16.4 / 54 / 38.4 / 26.7 mm with a 14 mm fingertip sphere (the
proportions of the Allegro hand, about 1.5x a human hand; the LEAP hand is laid out the
same way) -- and a thumb with four joints: rotation about the palm's long axis,
palmar abduction, MCP and IP flexion (links 55.4 / 51.4 / 42.3 mm). Every joint is
actuated (16 position servos), as on those hands; nothing is coupled.

Joint ranges follow the Allegro hand's published ones rounded (abduction ±0.47 rad,
flexion from slightly hyper-extended to ~1.6-1.7 rad), with the thumb rotation from 0
(in the palm plane) to 1.5 rad (opposed).
"""

from __future__ import annotations

import math

from hand_assets.digits import Digit, HandModel, Joint, hand_xml, scene_xml, thumb_frame

NAME = "four_finger"
FINGER_RADIUS = 0.0115
FINGER_X = {"index": 0.0435, "middle": 0.0, "ring": -0.0435}
PALM_HALF = (0.0475, 0.0125, 0.05)
THUMB_CMC = (0.036, -0.014, 0.022)
THUMB_SPLAY = math.radians(48.0)


def _finger(name: str) -> Digit:
    flex = (1.0, 0.0, 0.0)
    r = FINGER_RADIUS
    return Digit(
        name,
        (FINGER_X[name], 0.0, 2 * PALM_HALF[2]),
        (
            Joint(f"{name}_abd", (0.0, 1.0, 0.0), (-0.47, 0.47), 0.0164, r),
            Joint(f"{name}_mcp", flex, (-0.196, 1.61), 0.054, r),
            Joint(f"{name}_pip", flex, (-0.174, 1.709), 0.0384, r),
            Joint(f"{name}_dip", flex, (-0.227, 1.618), 0.0267, r),
        ),
        tip_radius=0.014,
    )


def _thumb() -> Digit:
    frame = thumb_frame(THUMB_SPLAY)
    r = 0.012
    return Digit(
        "thumb",
        THUMB_CMC,
        (
            Joint("thumb_rot", (0.0, 0.0, -1.0), (0.0, 1.5), 0.0, r, force=0.9),
            Joint(
                "thumb_abd",
                (1.0, 0.0, 0.0),
                (-0.1, 1.16),
                0.0554,
                r,
                quat=frame,
                force=0.9,
            ),  # fmt: skip
            Joint("thumb_mcp", (0.0, -1.0, 0.0), (-0.19, 1.64), 0.0514, r, force=0.9),
            Joint("thumb_ip", (0.0, -1.0, 0.0), (-0.16, 1.72), 0.0423, r, force=0.9),
        ),
        tip_radius=0.014,
    )


def model() -> HandModel:
    return HandModel(
        name=NAME,
        palm_half=PALM_HALF,
        digits=(_thumb(), *(_finger(f) for f in FINGER_X)),
        kp=3.0,
        palm_mass=0.5,
    )


def files() -> dict[str, str]:
    """File name (under hand_assets/) -> text."""
    hand = model()
    return {
        f"hands/{NAME}.xml": hand_xml(hand),
        f"hands/{NAME}_scene.xml": scene_xml(hand, f"{NAME}.xml"),
    }

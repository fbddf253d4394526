"""Click pen: an 11 mm barrel held in a fist, a click button on top for the thumb.

The paper's example of FDMS: the index, middle, ring and little fingers hold the
pen while the thumb clicks its top. The pen stands in a holder on the table (so a
trial tests the fingers and thumb, not a pick-up); its axis runs along the hand's x
(up) just off the palm, and its top sits where the thumb pad arrives when the thumb
MCP flexes at slight opposition (pad motion there is about 20 deg off the axis; the
button slides along the axis). "Clicked" is 90% of the 4 mm button travel.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from hand_assets.mjcf import add_object_classes, sub
from hand_assets.scene import TABLE_TOP, PalmFrame

BARREL_RADIUS = 0.0055
BARREL_TOP_X = 0.060  # hand frame: top of the barrel, 24 mm above the index axis
BARREL_LENGTH = 0.125
AXIS_YZ = (-0.021, 0.099)  # hand frame: the barrel touches the palm at the MCP crease
BUTTON_RADIUS = 0.0035
BUTTON_TRAVEL = 0.004
BUTTON_PROUD = 0.006  # above the barrel top at rest (travel + 2 mm)
BUTTON_PRELOAD = 1.0  # N
BUTTON_FORCE_FULL = 2.0  # N
BUTTON_STIFFNESS = (BUTTON_FORCE_FULL - BUTTON_PRELOAD) / BUTTON_TRAVEL
CLICKED_FRACTION = 0.9

# Pen frame in hand coordinates: z up the barrel (hand +x).
_LOCAL_TO_HAND = np.column_stack([(0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)])


def add_sections(root: ET.Element, palm: PalmFrame) -> None:
    asset = sub(root, "asset")
    sub(asset, "material", name="pen_barrel", rgba="0.1 0.2 0.6 1")
    sub(asset, "material", name="pen_button", rgba="0.9 0.9 0.92 1")
    sub(asset, "material", name="pen_holder", rgba="0.3 0.3 0.3 1")
    add_object_classes(root, "pen", collision={})
    contact = sub(root, "contact")
    sub(contact, "exclude", body1="pen", body2="pen_button")


def build(world: ET.Element, palm: PalmFrame) -> None:
    bottom = np.array([BARREL_TOP_X - BARREL_LENGTH, *AXIS_YZ])
    body = sub(
        world,
        "body",
        name="pen",
        pos=palm.point(bottom),
        quat=palm.quat(_LOCAL_TO_HAND),
        childclass="pen",
    )
    barrel = dict(
        type="capsule", fromto=(0, 0, 0, 0, 0, BARREL_LENGTH - BARREL_RADIUS), size=BARREL_RADIUS
    )
    sub(body, "geom", class_="pen_visual", material="pen_barrel", **barrel)
    sub(body, "geom", class_="pen_collision", name="pen_barrel_col", **barrel)
    top = dict(type="cylinder", size=(BARREL_RADIUS, 0.004), pos=(0, 0, BARREL_LENGTH - 0.004))
    sub(body, "geom", class_="pen_visual", material="pen_barrel", **top)
    sub(body, "geom", class_="pen_collision", name="pen_top_col", **top)
    button = sub(body, "body", name="pen_button", pos=(0, 0, BARREL_LENGTH))
    sub(button, "inertial", pos=(0, 0, 0.003), mass=0.002, diaginertia=(1e-8, 1e-8, 1e-8))
    sub(
        button,
        "joint",
        name="pen_button",
        type="slide",
        axis="0 0 -1",
        range=(0.0, BUTTON_TRAVEL),
        stiffness=BUTTON_STIFFNESS,
        springref=-BUTTON_PRELOAD / BUTTON_STIFFNESS,
        damping=0.3,
        # Light part: extra apparent mass keeps it from sinking into the thumb.
        armature=0.05,
        solreflimit="0.004 1",
        solimplimit="0.99 0.999 0.001",
    )
    cap_length = BUTTON_PROUD + 0.003
    cap = dict(
        type="cylinder",
        size=(BUTTON_RADIUS, cap_length / 2),
        pos=(0, 0, BUTTON_PROUD - cap_length / 2),
    )
    sub(button, "geom", class_="pen_visual", material="pen_button", **cap)
    sub(button, "geom", class_="pen_collision", name="pen_button_col", **cap)
    sub(button, "site", name="pen_button_top", pos=(0, 0, BUTTON_PROUD), size=0.002, group=4)
    # Holder on the table under the pen (world aligned).
    foot = palm.point(bottom)
    height = float(foot[2] - TABLE_TOP)
    holder = dict(
        type="box", size=(0.025, 0.025, height / 2), pos=(foot[0], foot[1], TABLE_TOP + height / 2)
    )
    sub(
        world,
        "geom",
        name="pen_holder",
        class_="pen_collision",
        material="pen_holder",
        group=2,
        **holder,
    )

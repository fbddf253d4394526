"""Click pen: a free pen picked out of its cup in a fist, clicked with the thumb.

The paper's example of FDMS: the index, middle, ring and little fingers hold the pen
while the thumb clicks its knock. The pen (20 g: an 18 g barrel and a 2 g knock)
stands in a cup on the table that holds it from below and the sides; the hand reaches it, the fist closes on the barrel (on
the palm stop), the arm lifts it out of the cup and the thumb clicks. The barrel is
square (13 mm, as hexagonal pens have flats): a round one spun and tilted ~26° in the
fist. "Clicked" is 90% of the knock's 4 mm travel.

The knock is not on the barrel's axis but on the root of the clip (a clip-knock pen):
a lug standing off the barrel's top end on the back of the hand's side, with an 8 mm
knob on top, pressed along the pen's axis. Why (measured, hand_assets/README.md): a
grasp-synergy grasp flexes the thumb MCP to ~0.46-0.57 with the fist, and its thumb
comes to lie over the barrel's top, on the axis (1 PC, opposed to rot ~1.1) or just
above it (2-3 PCs, rot ~0.6). A knock on the axis sits under that thumb and the grasp
alone clicked it (111-115% of the threshold) at every cap height that the click can
still reach. Off the axis, 13 mm towards the back of the hand and the fingertips, the
knock stands clear of those thumbs (4-10 mm at the closest) and of the palm's radial
edge, and only a thumb that flexes far (MCP ~0.85 and beyond) comes down on it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from hand_assets.mjcf import add_object_classes, sub
from hand_assets.scene import TABLE_TOP, PalmFrame
from hand_assets.thumb_button import ThumbButton, add_thumb_button

BARREL_RADIUS = 0.0065  # half the side of the square barrel
# Hand frame: top of the barrel, just above the curled index (the knock stands 10 mm
# higher, on the clip root); the pen sits low in the fist so the knock is at the end
# of the flexing thumb's sweep, out of reach of a half-flexed thumb.
BARREL_TOP_X = 0.039
BARREL_LENGTH = 0.114
AXIS_YZ = (-0.0305, 0.0830)  # hand frame: where the fist holds it, on the palm stop
CLICKED_FRACTION = 0.9
# The knock on the clip root (see hand_assets/thumb_button.py: head, neck, sprung cap),
# in the pen frame (z up the axis from the foot; in the held pen +y points to the back
# of the hand, -x towards the fingertips, the fist spins it 17-27° about z). Placed from
# the thumb's reach measured around the held pen (kinematics, then physics): clear of
# the grasp synergy's thumbs, under the thumb flexed to MCP 0.88-0.97 at rot ~0.6.
BUTTON = ThumbButton(
    name="pen",
    top=(-0.006, 0.012, 0.124),
    axis=(0.0, 0.0, 1.0),
    travel=0.004,
    radius=0.004,
    proud=0.0015,
    preload=1.0,  # N
    force_full=2.0,  # N
    # The lug is narrower than the knob (its corners inside the knob's rim), so the
    # thumb coming down meets the knob, not the lug beside it.
    head_half=(0.0028, 0.0028, 0.004),
    neck_radius=0.003,
    barrel_top=BARREL_LENGTH,
    mass=0.002,
)
PEN_MASS = 0.018  # kg
CUP_GAP = 0.002  # m between the barrel and the cup walls
CUP_WALL = 0.004
CUP_DEPTH = 0.03

# Pen frame in hand coordinates: z up the barrel (hand +x).
_LOCAL_TO_HAND = np.column_stack([(0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)])


def add_sections(root: ET.Element, palm: PalmFrame) -> None:
    asset = sub(root, "asset")
    sub(asset, "material", name="pen_barrel", rgba="0.1 0.2 0.6 1")
    sub(asset, "material", name="pen_button", rgba="0.9 0.9 0.92 1")
    sub(asset, "material", name="pen_holder", rgba="0.3 0.3 0.3 1")
    add_object_classes(root, "pen", collision={"density": 0})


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
    sub(body, "freejoint", name="pen_free")
    sub(
        body,
        "inertial",
        pos=(0, 0, BARREL_LENGTH / 2),
        mass=PEN_MASS,
        diaginertia=(PEN_MASS * BARREL_LENGTH**2 / 12, PEN_MASS * BARREL_LENGTH**2 / 12, 3e-7),
    )
    # A square barrel (as hexagonal pens have flats): a round one spins in the fist,
    # which carries the head away from the thumb.
    barrel = dict(
        type="box",
        size=(BARREL_RADIUS, BARREL_RADIUS, BARREL_LENGTH / 2),
        pos=(0, 0, BARREL_LENGTH / 2),
    )
    sub(body, "geom", class_="pen_visual", material="pen_barrel", **barrel)
    sub(body, "geom", class_="pen_collision", name="pen_barrel_col", **barrel)
    add_thumb_button(body, BUTTON, "pen_barrel", "pen_button")
    # Pen cup on the table (world aligned): a base under the pen's foot and four low
    # walls round it, CUP_GAP from the barrel. It supports from below and the sides.
    foot = palm.point(bottom)
    height = float(foot[2] - TABLE_TOP)
    cup = dict(class_="pen_collision", material="pen_holder", group=2, type="box")
    sub(
        world,
        "geom",
        name="pen_holder",
        size=(0.025, 0.025, height / 2),
        pos=(foot[0], foot[1], TABLE_TOP + height / 2),
        **cup,
    )
    inner = BARREL_RADIUS + CUP_GAP
    wall_z = foot[2] + CUP_DEPTH / 2
    for i, (dx, dy) in enumerate(((1, 0), (-1, 0), (0, 1), (0, -1))):
        half = (
            (CUP_WALL / 2, inner + CUP_WALL, CUP_DEPTH / 2)
            if dx
            else (inner, CUP_WALL / 2, CUP_DEPTH / 2)
        )
        offset = inner + CUP_WALL / 2
        sub(
            world,
            "geom",
            name=f"pen_cup_wall{i}",
            size=half,
            pos=(foot[0] + dx * offset, foot[1] + dy * offset, wall_z),
            **cup,
        )

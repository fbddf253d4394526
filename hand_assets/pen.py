"""Click pen: a free steel pen picked out of its cup in a fist, clicked with the thumb.

The paper's example of FDMS: the fingers hold the pen while the thumb clicks its
knock. The pen (48 g: a 46 g steel barrel with its refill, a 2 g knock) stands in a
shallow cup on the table that holds it from below and the sides; the hand reaches it,
the fist closes round the barrel, the little finger squeezes it against the palm stop,
the arm lifts it out of the cup and the thumb clicks. The barrel is square (13 mm, as
hexagonal pens have flats): a round one spun and tilted ~26° in the fist. "Clicked"
is 90% of the knock's 4 mm travel.

Why it is built so (measured, hand_assets/README.md):

* Nothing stands out of the barrel's square: the knock sits on a short post in the
  back-distal corner of the end face, its axis 4.2 mm off the barrel's. The previous
  knock, on a lug 13 mm off the axis, hung the pen on the index's proximal phalanx
  when the grip let go (still "held" with every servo at zero force); now a released
  pen falls through the fist back into its cup.
* The knock stands 12 mm above the end face: the thumb lies across the pen's top with
  its proximal phalanx, which comes down only ~2 mm per 0.1 rad of thumb MCP there, so
  the click (MCP flexion plus a little more opposition) comes down on a high knock,
  while the grasp synergy's thumbs (MCP 0.46-0.48 at 2-3 PCs) pass 4.5-5 mm above it and
  the 1-PC thumb (opposed to rot 1.17) lies over the barrel's other half, 1.8 mm clear
  of the post. Off the axis rather than on it: on the axis the 1-PC thumb touched it.
* 48 g, and the little finger alone squeezes: the hand's finger servos (±0.1 N·m) give
  a finger in contact its full force as soon as its target is 0.02 rad past the
  contact, ~4 N, and the palm stop answers with as much: ~8 N, 16-22x the weight of a
  48 g steel pen (40x a 20 g plastic one). The other fingers curl round the barrel
  short of touching it (the demonstrations, synergies/datasets/demos.py).
* The cup is 8 mm deep: a pen that touches its support again after leaving it by
  10 mm is dropped (app/sim/hold.py), and a 30 mm cup was still round the pen then. It
  stands where the fist holds the pen (AXIS_YZ), 4 mm clear of the barrel, so the
  closing fist does not press the pen against a wall that drags it down the fist in
  the lift.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from hand_assets.mjcf import add_object_classes, sub
from hand_assets.scene import TABLE_TOP, PalmFrame
from hand_assets.thumb_button import ThumbButton, add_thumb_button

BARREL_RADIUS = 0.0065  # half the side of the square barrel
# Hand frame: top of the barrel, just above the curled index (the knock stands higher).
BARREL_TOP_X = 0.039
BARREL_LENGTH = 0.114
# Hand frame: the barrel's axis where the fist holds it (little finger and palm stop),
# measured on the raw demonstrations; the pen stands there in its cup.
AXIS_YZ = (-0.0335, 0.0800)
CLICKED_FRACTION = 0.9
# The knock: pen frame (z up the axis from the foot; in the held pen +y points to the
# back of the hand, -x towards the fingertips). Its post and cap lie inside the
# barrel's square (corner 6.5 mm from the axis), so nothing overhangs a finger.
KNOCK_XY = (-0.003, 0.003)
KNOCK_TOP = 0.012  # m: the knock's top above the barrel's end face
KNOCK_RADIUS = 0.0028
POST_HALF = 0.003  # half side of the square post the knock slides in
_TRAVEL = 0.004
_PROUD = 0.0015  # the cap stands this far out of the post at full travel
BUTTON = ThumbButton(
    name="pen",
    top=(KNOCK_XY[0], KNOCK_XY[1], BARREL_LENGTH + KNOCK_TOP),
    axis=(0.0, 0.0, 1.0),
    travel=_TRAVEL,
    radius=KNOCK_RADIUS,
    proud=_PROUD,
    preload=1.0,  # N
    force_full=2.0,  # N
    # The "head" is the post, from the end face up to the cap; the neck runs inside it
    # (thin enough that its end, 1.5 mm off the post's centre, stays inside the square).
    head_half=(POST_HALF, POST_HALF, (KNOCK_TOP - _TRAVEL - _PROUD) / 2),
    neck_radius=0.0015,
    barrel_top=BARREL_LENGTH,
    mass=0.002,
)
# A steel barrel: a 13 mm square tube with 1 mm walls, 114 mm long, is 43 g; with the
# refill and spring 46 g (brass would be 50 g, aluminium 18 g).
PEN_MASS = 0.046  # kg, barrel with refill (the knock adds BUTTON.mass)
# Steel on the cup's plastic; against skin the hand's 1.0 applies (MuJoCo takes the
# larger of the two geoms' friction).
PEN_FRICTION = "0.4 0.005 0.0001"
# m between the barrel and the cup's walls: the closing fist moves the pen 1-3 mm, and
# a wall 2 mm off it dragged the pen down the fist during the lift.
CUP_GAP = 0.004
CUP_WALL = 0.004
CUP_DEPTH = 0.008

# Pen frame in hand coordinates: z up the barrel (hand +x).
_LOCAL_TO_HAND = np.column_stack([(0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)])


def add_sections(root: ET.Element, palm: PalmFrame) -> None:
    asset = sub(root, "asset")
    sub(asset, "material", name="pen_barrel", rgba="0.1 0.2 0.6 1")
    sub(asset, "material", name="pen_button", rgba="0.9 0.9 0.92 1")
    sub(asset, "material", name="pen_holder", rgba="0.3 0.3 0.3 1")
    add_object_classes(root, "pen", friction=PEN_FRICTION, collision={"density": 0})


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
        # A thin-walled square tube: about the axis m a^2 / 6 (a the side).
        diaginertia=(
            PEN_MASS * BARREL_LENGTH**2 / 12,
            PEN_MASS * BARREL_LENGTH**2 / 12,
            PEN_MASS * (2 * BARREL_RADIUS) ** 2 / 6,
        ),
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

"""Spray bottle: a bottle standing free on the table, a trigger lever for the index.

The middle, ring and little fingers (and the palm) hold the 32 mm neck; the index
finger, above the neck, rests curled in front of the trigger in the grasp (~17 mm off
it) and pulls it back towards the pump stem. The trigger is modelled as a plate
sliding towards the stem, against a spring of 0.8 N at rest rising to 1.8 N at its
10 mm travel; "pulled" is 80% of that travel. The plate sits deep in the index's curl
(kinematics, bottle at its placed pose): the index's distal phalanx first touches it
at MCP/PIP about 0.9/1.1, 0.8/1.2, 0.7/1.3 or 0.6/1.4 rad and would drive it to its
stop from about 1.0/1.2, 0.9/1.4 or 0.8/1.5 (in the hand, with the bottle yielding,
80% of the travel needs ~0.8/1.45). A fist that closes the index with the other
fingers passes in front of it: a grasp synergy's 1-5 PCs flex the index to at most
0.91/0.92 or 0.69/1.09, 5-15 mm off the plate. The bottle is a free body (0.3 kg,
low centre of mass): a grasp that lets go lets it slide or tip.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from hand_assets.mjcf import add_object_classes, quat_from_matrix, sub
from hand_assets.scene import TABLE_TOP, PalmFrame

NECK_RADIUS = 0.016
NECK_AXIS_YZ = (-0.045, 0.078)  # hand frame: across the palm, proximal of the MCP line
NECK_TOP_X = 0.016  # at the middle finger: the index wraps the trigger above it
STEM_RADIUS = 0.006  # pump stem between the neck and the head, nearer the palm
STEM_OFFSET_Y = 0.006
STEM_TOP_X = 0.047
NECK_BOTTOM_X = -0.050  # below the little finger
BODY_RADIUS = 0.036
HEAD_X = (STEM_TOP_X, 0.078)
# Trigger: a plate that slides towards the pump stem, the way the index pad moves as
# the curl tightens (hand frame y, z: towards the palm and proximally). It is placed
# by the index pad at SPRAY_INDEX_AT_TRIGGER (scenes.py): its face TRIGGER_FACE_BACK
# in front of the pad there. Across hand x it spans TRIGGER_X (the index is 18.5-35.5
# mm): 3 mm clear of the middle finger below, which would otherwise prop the bottle
# on the plate's corner and push the trigger 1-2 mm with the grasp alone.
TRIGGER_SLIDE_YZ = (0.45, -0.89)
TRIGGER_FACE_BACK = 0.0015
TRIGGER_X = (0.021, 0.035)
# Along its face (away from the palm) it spans TRIGGER_SPAN from that pad: the curling
# fingertip meets the face, not the plate's outer edge (where it wrapped behind the
# edge when the bottle sat a few mm off in the fist), and the palm-side end stays out
# of the proximal phalanx's way.
TRIGGER_SPAN = (-0.006, 0.015)
TRIGGER_THICKNESS = 0.004
TRIGGER_HALF = (  # along hand x, along the slide, across
    (TRIGGER_X[1] - TRIGGER_X[0]) / 2,
    TRIGGER_THICKNESS / 2,
    (TRIGGER_SPAN[1] - TRIGGER_SPAN[0]) / 2,
)
TRIGGER_TRAVEL = 0.010
PULLED_FRACTION = 0.8
# A fine-mist sprayer's light trigger: 0.8 N at rest to 1.8 N at full travel. With the
# hand's realistic finger servos (0.1 N·m) the old 1 -> 2.5 N trigger was pulled to only
# 91-93 % of its travel by the raw demos and 55-78 % in randomized trials.
TRIGGER_PRELOAD = 0.8  # N
TRIGGER_FORCE_FULL = 1.8  # N
TRIGGER_STIFFNESS = (TRIGGER_FORCE_FULL - TRIGGER_PRELOAD) / TRIGGER_TRAVEL
BOTTLE_MASS = 0.3
# Torsional friction on the neck (condim 4; the skin's 0.02 m patch, hand.py): with
# point contacts only the round neck pivots in the fist and the bottle tips ~2 deg/s
# until it slips (measured with the trigger off the middle finger; before, the
# trigger's corner propped it there); a skin patch resists that turn.
NECK_CONDIM = 4


def add_sections(root: ET.Element, palm: PalmFrame) -> None:
    asset = sub(root, "asset")
    sub(asset, "material", name="spray_bottle", rgba="0.3 0.65 0.85 0.9")
    sub(asset, "material", name="spray_head", rgba="0.95 0.95 0.95 1")
    sub(asset, "material", name="spray_trigger", rgba="0.9 0.35 0.1 1")
    add_object_classes(root, "spray", collision={"density": 0})


def build(world: ET.Element, palm: PalmFrame) -> None:
    y, z = NECK_AXIS_YZ
    neck_bottom = palm.point((NECK_BOTTOM_X, y, z))
    body_height = float(neck_bottom[2] - TABLE_TOP)
    # Bottle frame: hand-aligned, origin on the neck axis at the table top, so the
    # hand's x is up (the start pose has the palm vertical, thumb up).
    origin = palm.point((NECK_BOTTOM_X - body_height, y, z))
    bottle = sub(world, "body", name="spray", pos=origin, quat=palm.quat(), childclass="spray")
    sub(bottle, "freejoint", name="spray_free")
    sub(
        bottle,
        "inertial",
        pos=(body_height * 0.4, 0, 0),
        mass=BOTTLE_MASS,
        diaginertia=(2.5e-4, 6e-4, 6e-4),
    )

    def part(name: str, material: str, **geom: object) -> None:
        sub(bottle, "geom", class_="spray_visual", material=material, **geom)
        sub(bottle, "geom", class_="spray_collision", name=f"{name}_col", **geom)

    neck_len = NECK_TOP_X - NECK_BOTTOM_X
    part(
        "spray_body",
        "spray_bottle",
        type="cylinder",
        size=(BODY_RADIUS, body_height / 2),
        pos=(body_height / 2, 0, 0),
        zaxis="1 0 0",
    )
    neck = dict(
        type="cylinder",
        size=(NECK_RADIUS, neck_len / 2),
        pos=(body_height + neck_len / 2, 0, 0),
        zaxis="1 0 0",
    )
    sub(bottle, "geom", class_="spray_visual", material="spray_bottle", **neck)
    sub(bottle, "geom", class_="spray_collision", name="spray_neck_col", condim=NECK_CONDIM, **neck)
    stem_len = STEM_TOP_X - NECK_TOP_X
    stem_x = body_height + neck_len + stem_len / 2
    part(
        "spray_stem",
        "spray_head",
        type="cylinder",
        size=(STEM_RADIUS, stem_len / 2),
        pos=(stem_x, STEM_OFFSET_Y, 0),
        zaxis="1 0 0",
    )
    head_len = HEAD_X[1] - HEAD_X[0]
    head_center_x = body_height + (HEAD_X[0] - NECK_BOTTOM_X) + head_len / 2
    # Head: a block over the neck running distally to the nozzle.
    part(
        "spray_head",
        "spray_head",
        type="box",
        size=(head_len / 2, 0.018, 0.032),
        pos=(head_center_x, -0.012, 0.018),
    )
    sub(
        bottle,
        "geom",
        class_="spray_visual",
        material="spray_trigger",
        type="cylinder",
        size=(0.004, 0.004),
        pos=(head_center_x, -0.012, 0.052),
        zaxis="0 0 1",
    )
    sub(
        bottle, "site", name="spray_nozzle", pos=(head_center_x, -0.012, 0.052), size=0.003, group=4
    )

    # Trigger frame: z along the slide (the pull direction), x along hand x.
    slide = np.array([0.0, *TRIGGER_SLIDE_YZ]) / np.hypot(*TRIGGER_SLIDE_YZ)
    face = palm.local_pos["index_pad"] - slide * TRIGGER_FACE_BACK
    across = np.cross(slide, (1.0, 0.0, 0.0))  # along the face, away from the palm
    center = face + slide * TRIGGER_HALF[1] + across * sum(TRIGGER_SPAN) / 2
    center[0] = sum(TRIGGER_X) / 2
    rot = np.column_stack([(1.0, 0.0, 0.0), across, slide])
    local_center = (body_height + (center[0] - NECK_BOTTOM_X), center[1] - y, center[2] - z)
    trigger = sub(
        bottle, "body", name="spray_trigger", pos=local_center, quat=quat_from_matrix(rot)
    )
    sub(trigger, "inertial", pos=(0, 0, 0), mass=0.005, diaginertia=(1e-7, 1e-7, 1e-7))
    sub(
        trigger,
        "joint",
        name="spray_trigger",
        type="slide",
        axis="0 0 1",
        range=(0.0, TRIGGER_TRAVEL),
        stiffness=TRIGGER_STIFFNESS,
        springref=-TRIGGER_PRELOAD / TRIGGER_STIFFNESS,
        damping=0.3,
        # Light part: extra apparent mass keeps it from sinking into the finger.
        armature=0.05,
        solreflimit="0.004 1",
        solimplimit="0.99 0.999 0.001",
    )
    plate = dict(type="box", size=(TRIGGER_HALF[0], TRIGGER_HALF[2], TRIGGER_HALF[1]))
    sub(trigger, "geom", class_="spray_visual", material="spray_trigger", **plate)
    sub(trigger, "geom", class_="spray_collision", name="spray_trigger_col", **plate)
    sub(
        trigger,
        "site",
        name="spray_trigger_face",
        pos=(0, 0, -TRIGGER_HALF[1]),
        size=0.002,
        group=4,
    )

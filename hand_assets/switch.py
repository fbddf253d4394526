"""Push switch: a free 32 mm handle standing on a pedestal, a thumb button on its head.

The handle is a free body (barrel, a head on top, a sprung button on the head). It
stands on a 50 x 50 mm pedestal on the table, which supports it from below only. The
hand reaches it, the four fingers wrap the barrel against the palm stop, the arm lifts
it off the pedestal, and the thumb presses the button while the fingers hold.

A free handle does not stay where the open hand met it: the closing fist pulls it
onto the palm stop, and the thumb pad only sweeps a fixed band along the palm (see
hand_assets/README.md). So the button stands on a head above the barrel top, offset
towards the thumb's path, facing the pad's travel: a flight-stick thumb button. Its
place was measured at the held pose of the raw demonstrations' grasp.

The spring pushes back with 2 N at rest (preload) rising to 4.5 N at full travel
(7 mm), a push button's; "pressed" is 90% of that travel. (At 1 N, the loosely held
handle let the grasp synergy's 3-PC thumb push it 30-37 % of the way.)
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from hand_assets.mjcf import add_object_classes, sub
from hand_assets.scene import TABLE_TOP, PalmFrame
from hand_assets.thumb_button import ThumbButton, add_thumb_button

HANDLE_RADIUS = 0.016
HANDLE_LENGTH = 0.14
# kg, barrel and head (a flight-stick grip with its switch inside; solid plastic alone
# would be 0.12); the button adds 5 g. At the hand's realistic servo force the fist
# squeezes it with ~28 N, 17x its weight.
HANDLE_MASS = 0.16
# Where the handle stands at the grasp pose, in the hand frame of that pose: its axis
# (hand x, up) at this palmar/distal offset, its top at HANDLE_TOP_X.
HANDLE_AXIS_YZ = (-0.040, 0.086)
HANDLE_TOP_X = 0.045
PEDESTAL_HALF = 0.025  # m, half the side of the square pedestal

# Head and button in the handle frame (z along the axis from the foot, +y towards the
# palm, +x proximal). Measured so the thumb pad meets the cap when the held thumb
# flexes at the demonstrations' opposition.
BUTTON_TOP = (-0.0189, 0.0164, 0.1634)
BUTTON_AXIS = (-0.05, -0.49, 0.87)  # outward normal of the cap (unnormalised)
HEAD_HALF = (0.009, 0.009, 0.003)
NECK_RADIUS = 0.004

PRESSED_FRACTION = 0.9
BUTTON = ThumbButton(
    name="switch",
    top=BUTTON_TOP,
    axis=BUTTON_AXIS,
    travel=0.007,
    radius=0.0075,
    proud=0.0015,  # m out of the head at full travel: a round pad still reaches it
    preload=2.0,  # N at rest
    force_full=4.5,  # N at full travel
    head_half=HEAD_HALF,
    neck_radius=NECK_RADIUS,
    barrel_top=HANDLE_LENGTH,
)

# Switch body frame in hand coordinates: z along the handle (hand +x, up), y dorsal
# (towards the palm), x proximal.
_LOCAL_TO_HAND = np.column_stack([(0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)])


def add_assets(root: ET.Element) -> None:
    asset = sub(root, "asset")
    sub(asset, "material", name="switch_body", rgba="0.15 0.15 0.17 1")
    sub(asset, "material", name="switch_button", rgba="0.85 0.1 0.1 1")


def add_defaults(root: ET.Element) -> None:
    add_object_classes(root, "switch", collision={"density": 0})


def build(world: ET.Element, palm: PalmFrame) -> None:
    foot_hand = np.array([HANDLE_TOP_X - HANDLE_LENGTH, *HANDLE_AXIS_YZ])
    foot = palm.point(foot_hand)
    body = sub(
        world,
        "body",
        name="switch",
        pos=foot,
        quat=palm.quat(_LOCAL_TO_HAND),
        childclass="switch",
    )
    sub(body, "freejoint", name="switch_free")
    sub(
        body,
        "inertial",
        pos=(0, 0, HANDLE_LENGTH / 2),
        mass=HANDLE_MASS,
        # Solid 32 mm cylinder, 140 mm long.
        diaginertia=(
            HANDLE_MASS * (3 * HANDLE_RADIUS**2 + HANDLE_LENGTH**2) / 12,
            HANDLE_MASS * (3 * HANDLE_RADIUS**2 + HANDLE_LENGTH**2) / 12,
            HANDLE_MASS * HANDLE_RADIUS**2 / 2,
        ),
    )
    barrel = dict(
        type="cylinder", size=(HANDLE_RADIUS, HANDLE_LENGTH / 2), pos=(0, 0, HANDLE_LENGTH / 2)
    )
    sub(body, "geom", class_="switch_visual", material="switch_body", **barrel)
    sub(body, "geom", class_="switch_collision", name="switch_handle_col", **barrel)
    sub(body, "site", name="switch_top", pos=(0, 0, HANDLE_LENGTH), size=0.004, group=4)

    add_thumb_button(body, BUTTON, "switch_body", "switch_button")

    # Pedestal: a world-aligned block from the table top to the handle's foot. It
    # supports the handle from below only.
    height = float(foot[2] - TABLE_TOP)
    pedestal = dict(
        type="box",
        size=(PEDESTAL_HALF, PEDESTAL_HALF, height / 2),
        pos=(foot[0], foot[1], TABLE_TOP + height / 2),
    )
    sub(
        world,
        "geom",
        name="switch_pedestal",
        class_="switch_collision",
        material="switch_body",
        group=2,
        **pedestal,
    )


def add_sections(root: ET.Element, palm: PalmFrame) -> None:
    add_assets(root)
    add_defaults(root)
    # The cap slides inside the head: parent and child do not collide (MuJoCo filters
    # parent-child pairs of a free body), so no exclude is needed.

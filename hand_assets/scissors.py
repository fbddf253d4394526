"""Scissors: two pieces on a hinge pin, a thumb loop and an index/middle finger loop.

The hand has only flexion joints, so fingers cannot be threaded into loops from
outside; the start keyframe has the thumb and the index/middle fingers already in
the loops, each loop's axis along the phalanx it encircles. Loops are rings of thin
capsules with low friction (mu 0.2, contact priority over the skin's 1.0) so they
slide along the phalanges as the fingers curl: with mu 1.0 they jam.

Pivot support: held by contact alone, scissors slid off the fingers in every variant
a prototype tried. Real scissors also rest on the ring finger and the palm, which
this hand's flexion-only fingers cannot reproduce, so a *soft* point constraint
(``connect`` equality, time constant 30 ms) holds the hinge pin near a point fixed in
the palm. It carries weight and keeps the pin in place, but leaves the scissors free
to turn about it, so opening and closing is done by the thumb and fingers alone.
The "not dropped" check is that the pin stays within PIVOT_TOLERANCE of that point.

Hinge angle: 0 at the start (closed), positive opening. Thresholds were chosen so the
thumb alone (fingers still) cannot pass OPEN_ANGLE, with margin (see the tests).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from hand_assets.hand import TOOL_SUPPORT_IN_HAND
from hand_assets.mjcf import add_object_classes, frame_from_z, quat_from_matrix, sub
from hand_assets.scene import PalmFrame

LOOP_CAPSULE_RADIUS = 0.0022
LOOP_FRICTION = "0.2 0.005 0.0001"
THUMB_LOOP_SEGMENTS = 8
FINGER_LOOP_SEGMENTS = 10
THUMB_LOOP_CLEARANCE = 0.004  # gap between the skin and the ring's inner surface
# Hinge pin in the hand frame: distal of both loops, so each loop's motion when its
# digit curls is roughly tangent to a circle about the pin.
PIVOT_IN_HAND = TOOL_SUPPORT_IN_HAND
PIVOT_TOLERANCE = 0.02  # m, "not dropped" bound on pin-to-support distance
PIVOT_SUPPORT_SOLREF = "0.03 1"
OPEN_ANGLE = 0.30  # rad; thumb alone reaches about 0.21, fingers alone 0.24, both 0.38-0.42
CLOSED_ANGLE = 0.10  # rad
HINGE_RANGE = (-0.3, 1.2)
BLADE_LENGTH = 0.075
PIECE_MASS = 0.035
STEEL = "0.75 0.77 0.8 1"
GRIP = "0.1 0.35 0.75 1"


def add_sections(root: ET.Element, palm: PalmFrame) -> None:
    # No collision class: the scissors' colliding geoms are the loops' capsules.
    obj = add_object_classes(root, "scissors", friction=None)
    loop = sub(obj, "default", class_="scissors_loop")
    sub(
        loop,
        "geom",
        group=3,
        contype=1,
        conaffinity=1,
        friction=LOOP_FRICTION,
        priority=1,
        density=0,
        type="capsule",
        size=LOOP_CAPSULE_RADIUS,
    )
    equality = sub(root, "equality")
    sub(
        equality,
        "connect",
        name="scissors_pivot_support",
        site1="scissors_pivot",
        site2="tool_support",
        solref=PIVOT_SUPPORT_SOLREF,
    )
    contact = sub(root, "contact")
    sub(contact, "exclude", body1="scissors_thumb_piece", body2="scissors_finger_piece")


def _ring(
    center: np.ndarray,
    axis: np.ndarray,
    across: np.ndarray,
    semi: tuple[float, float],
    segments: int,
) -> list[np.ndarray]:
    """Vertices of an ellipse around ``axis``; ``semi`` along ``across`` and the third axis."""
    frame = frame_from_z(axis, across)
    u, v = frame[:, 0], frame[:, 1]
    phis = 2 * np.pi * np.arange(segments) / segments
    return [center + semi[0] * np.cos(p) * u + semi[1] * np.sin(p) * v for p in phis]


def _add_loop(
    body: ET.Element, name: str, vertices: list[np.ndarray], origin: np.ndarray, rgba: str
) -> np.ndarray:
    """Capsules between consecutive vertices (coordinates relative to ``origin``)."""
    n = len(vertices)
    for i in range(n):
        a, b = vertices[i] - origin, vertices[(i + 1) % n] - origin
        seg = dict(fromto=(*a, *b))
        sub(body, "geom", class_="scissors_loop", name=f"{name}_{i}", **seg)
        sub(
            body,
            "geom",
            class_="scissors_visual",
            type="capsule",
            size=LOOP_CAPSULE_RADIUS * 1.4,
            rgba=rgba,
            **seg,
        )
    return np.mean(vertices, axis=0) - origin


def _add_piece(body: ET.Element, loop_center: np.ndarray, pivot: np.ndarray) -> None:
    """Shank from the loop to the pin, blade continuing beyond the pin (visual only)."""
    rel = loop_center - pivot
    direction = -rel / np.linalg.norm(rel)
    blade_end = direction * BLADE_LENGTH
    sub(
        body,
        "geom",
        class_="scissors_visual",
        type="capsule",
        size=0.003,
        fromto=(*rel, 0, 0, 0),
        rgba=GRIP,
    )
    sub(
        body,
        "geom",
        class_="scissors_visual",
        type="box",
        size=(0.0015, 0.006, BLADE_LENGTH / 2),
        pos=blade_end / 2,
        quat=quat_from_matrix(frame_from_z(direction, (1, 0, 0))),
        rgba=STEEL,
    )
    sub(body, "inertial", pos=rel * 0.4, mass=PIECE_MASS, diaginertia=(4e-5, 4e-5, 4e-6))


def build(world: ET.Element, palm: PalmFrame) -> None:
    lp, lr = palm.local_pos, palm.local_rot
    pivot = np.asarray(PIVOT_IN_HAND)
    x_hand = np.array([1.0, 0.0, 0.0])
    # Thumb loop around the middle of the distal phalanx.
    thumb_axis = lr["thumb_distal"][:, 2]
    thumb_center = lp["thumb_distal"] + 0.012 * thumb_axis
    thumb_r = 0.009 + THUMB_LOOP_CLEARANCE + LOOP_CAPSULE_RADIUS
    thumb_ring = _ring(thumb_center, thumb_axis, x_hand, (thumb_r, thumb_r), THUMB_LOOP_SEGMENTS)
    # Finger loop: an oval around the middle phalanges of index and middle.
    mids = []
    axes = []
    for finger in ("index", "middle"):
        axis = lr[f"{finger}_middle"][:, 2]
        mids.append(lp[f"{finger}_middle"] + 0.013 * axis)
        axes.append(axis)
    finger_axis = np.mean(axes, axis=0)
    finger_center = np.mean(mids, axis=0)
    half_span = float(np.linalg.norm(mids[0] - mids[1])) / 2
    finger_ring = _ring(
        finger_center,
        finger_axis,
        x_hand,
        (half_span + 0.0088 + 0.004 + LOOP_CAPSULE_RADIUS, 0.0088 + 0.004 + LOOP_CAPSULE_RADIUS),
        FINGER_LOOP_SEGMENTS,
    )

    thumb_piece = sub(
        world,
        "body",
        name="scissors_thumb_piece",
        pos=palm.point(pivot),
        quat=palm.quat(),
        childclass="scissors",
    )
    sub(thumb_piece, "freejoint", name="scissors_free")
    sub(thumb_piece, "site", name="scissors_pivot", size=0.004, group=4)
    sub(
        thumb_piece,
        "geom",
        class_="scissors_visual",
        type="cylinder",
        size=(0.005, 0.006),
        quat=quat_from_matrix(frame_from_z((1, 0, 0), (0, 1, 0))),
        rgba=STEEL,
    )
    loop_a = _add_loop(thumb_piece, "scissors_thumb_loop", thumb_ring, pivot, GRIP)
    _add_piece(thumb_piece, loop_a, np.zeros(3))
    finger_piece = sub(thumb_piece, "body", name="scissors_finger_piece")
    # Axis +x: opening (thumb loop palmar, finger loop dorsal) is a positive angle.
    sub(
        finger_piece,
        "joint",
        name="scissors_hinge",
        type="hinge",
        axis="1 0 0",
        range=HINGE_RANGE,
        damping=0.002,
        armature=2e-5,
    )
    loop_b = _add_loop(finger_piece, "scissors_finger_loop", finger_ring, pivot, GRIP)
    _add_piece(finger_piece, loop_b, np.zeros(3))

"""Scissors: a free two-piece tool on its own hinge, held by the grip alone.

The thumb piece has the thumb loop and a flat **handle bar** below it, which the ring
and little fingers close on against the palm stop (shears-like: one handle held in the
fist); the finger piece has the index/middle loop and turns about the hinge pin when
those fingers open and close. Nothing but contacts holds the scissors: they start with
their handle's foot on a pedestal, the ring and little fingers grip the bar, the arm
lifts them, index and middle open and close them three times.

The hand has only flexion joints, so fingers cannot be threaded into loops: the start
keyframe has the thumb and the index/middle fingers already in the loops (the paper
does not say how they got there). The thumb loop is a ring of thin capsules around the
thumb's proximal phalanx; the finger loop a rectangle whose bars run across the index
and middle middle phalanges (along the flexion axis, so the phalanges turning faster
than the hinge do not jam it, as an oval ring did). Loop friction is low (mu 0.2, with
contact priority over the skin) so the loops slide along the phalanges.

Facts measured while designing this (hand_assets/README.md): a round handle spins in
the fist under the hinge's reaction (13-22 deg), a flat bar does not; most of each
piece's mass sits in its blade, as in steel scissors, so a grip that lets go of the
handle lets the scissors tip forward on the loops (the loosened-grip control).

A still hand keeps the hinge still: the grasp alone, raw or through the grasp synergy
at 1-3 PCs, opens it < 0.01 rad (issue 9, point 5). What that took, each measured with
the rest as it is now (``scripts/measure_hold.py``; eval demos 0-2 for the ablations):
- the start posture lies on the grasp synergy's first PC (``hand_assets/scenes.py``),
  so a grasp-synergy replay starts where the keyframe does. From the previous start
  (thumb opposed at 1.25) the 1-PC projection de-opposed the thumb by 0.5 rad in the
  first 50 ms with the thumb in its loop: the hinge opened 0.06 rad there and the tool
  then slid 20 mm down the fingers (0.37-0.48 rad in later variants of the geometry);
- the handle bar stands where the closing fist puts it (11 mm proximal and tilted
  against the palm stop): upright, the fist pushes it there and turns the whole tool
  with it (raw demos slip 19-20 mm; the raw grasp alone opens the hinge 0.20-0.23 rad);
- the pin (``PIVOT_IN_HAND``) palmar of the finger loop, where index/middle flexed past
  the grasp (as the grasp synergy's projections flex them) close the hinge rather than
  push the tool round in the hand; at the previous pin the 1-3 PC grasp alone opened
  it 0.13-0.19 rad and the raw demos could not open it to the threshold;
- the blades point distal-palmar from the pin (``BLADE_DIRECTION``); in line with each
  shank they point the thumb piece's blade steeply down, as the thumb loop sits
  25-50 mm above the pin (the raw grasp alone opened the hinge 0.49-0.52 rad);
- the thumb loop on the proximal phalanx: on the distal phalanx of the half-opposed
  thumb, the thumb alone (MCP swept 0-0.6 with the scissors on the stand) opens the
  hinge 0.38 rad; on the proximal phalanx 0.05.

Hinge angle: 0 at the start (closed), positive opening. A cycle is OPEN_ANGLE then
CLOSED_ANGLE.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from hand_assets.mjcf import add_object_classes, frame_from_z, quat_from_matrix, sub
from hand_assets.scene import TABLE_TOP, PalmFrame

LOOP_CAPSULE_RADIUS = 0.0022
LOOP_FRICTION = "0.2 0.005 0.0001"
THUMB_LOOP_SEGMENTS = 8
# Which phalanx each loop encircles, and how far along it (m).
THUMB_LOOP_ON, THUMB_LOOP_AT = "proximal", 0.025  # 8 mm short of the thumb's IP joint
FINGER_LOOP_ON, FINGER_LOOP_AT = "middle", 0.013
THUMB_LOOP_CLEARANCE = 0.004  # gap between the skin and the ring's inner surface
FINGER_LOOP_CLEARANCE = 0.004
# Hinge pin in the hand frame: ~27 mm distal and palmar of the finger loop, near the
# perpendicular bisector of the loop's closed and open (index/middle 0.2-0.28 rad)
# positions, placed by a measured sweep along it (module docstring: why palmar).
PIVOT_IN_HAND = (0.032, -0.050, 0.162)
# Handle of the thumb piece: a bar the ring and little fingers close on against the
# palm stop, standing along the hand's x (up) at this palmar/distal offset; its foot
# stands on the pedestal at the start. Offset and tilt are where the raw grasp holds
# it (measured: the closing fist pushes an upright bar 10-11 mm proximal and tilts it
# 11-15 deg about x, turning the whole tool and the hinge with it).
HANDLE_AXIS_YZ = (-0.042, 0.068)
HANDLE_TILT = -0.2  # rad about the hand's x: its distal edge towards the palm
HANDLE_X = (-0.050, 0.004)  # bottom and top of the gripped (colliding) part
HANDLE_HALF_YZ = (0.010, 0.016)  # flat bar: thin across the palm, wide along it
HANDLE_MASS = 0.028
PEDESTAL_HALF = 0.02
BLADE_SUPPORT_GAP = 0.0025  # post top below the blade's centre: half its thickness, sloped
OPEN_ANGLE = 0.28  # rad; raw demonstrations reach 0.32-0.35, a still hand < 0.01
CLOSED_ANGLE = 0.10  # rad
HINGE_RANGE = (-0.3, 1.2)
BLADE_LENGTH = 0.075
# Both blades point this way from the pin (hand frame), so closed blades lie on each
# other: distal and a little palmar, clear of the extending index. Offset handles, as
# on bent-handle shears: the loops sit off the blades' line (module docstring).
BLADE_DIRECTION = (0.0, -0.3, 0.95)
PIECE_MASS = 0.022
STEEL = "0.75 0.77 0.8 1"
GRIP = "0.1 0.35 0.75 1"


def add_sections(root: ET.Element, palm: PalmFrame) -> None:
    # The loops have their own class; the handle bar takes the common object contacts.
    obj = add_object_classes(root, "scissors", collision={"density": 0})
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
    contact = sub(root, "contact")
    sub(contact, "exclude", body1="scissors_thumb_piece", body2="scissors_finger_piece")
    # The finger loop's 2.2 mm wire runs between the middle and ring fingers, which
    # touch (rigid capsules; real fingers squash aside): the ring finger does not
    # collide with the finger piece, so it can close past the loop onto the handle.
    for segment in ("proximal", "middle", "distal"):
        sub(contact, "exclude", body1=f"ring_{segment}", body2="scissors_finger_piece")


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


def _add_piece(
    body: ET.Element,
    loop_center: np.ndarray,
    pivot: np.ndarray,
    inertial: bool = True,
    blade_collides: bool = False,
) -> np.ndarray:
    """Shank from the loop to the pin (visual), blade continuing beyond the pin (visual,
    and colliding if ``blade_collides``: the blade the stand supports). Returns the
    blade's middle (the steel blade carries most of a piece's mass)."""
    rel = loop_center - pivot
    direction = np.asarray(BLADE_DIRECTION) / np.linalg.norm(BLADE_DIRECTION)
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
    blade = dict(
        type="box",
        size=(0.0015, 0.006, BLADE_LENGTH / 2),
        pos=blade_end / 2,
        quat=quat_from_matrix(frame_from_z(direction, (1, 0, 0))),
    )
    sub(body, "geom", class_="scissors_visual", rgba=STEEL, **blade)
    if blade_collides:
        sub(body, "geom", class_="scissors_collision", name="scissors_blade_col", **blade)
    if inertial:
        sub(body, "inertial", pos=blade_end / 2, mass=PIECE_MASS, diaginertia=(4e-5, 4e-5, 4e-6))
    return blade_end / 2


def build(world: ET.Element, palm: PalmFrame) -> None:
    lp, lr = palm.local_pos, palm.local_rot
    pivot = np.asarray(PIVOT_IN_HAND)
    x_hand = np.array([1.0, 0.0, 0.0])
    # Thumb loop around the middle of the proximal phalanx: the bent IP joint keeps
    # it from sliding off the tip.
    thumb_axis = lr[f"thumb_{THUMB_LOOP_ON}"][:, 2]
    thumb_center = lp[f"thumb_{THUMB_LOOP_ON}"] + THUMB_LOOP_AT * thumb_axis
    thumb_r = 0.009 + THUMB_LOOP_CLEARANCE + LOOP_CAPSULE_RADIUS
    thumb_ring = _ring(thumb_center, thumb_axis, x_hand, (thumb_r, thumb_r), THUMB_LOOP_SEGMENTS)
    # Finger loop: an oval around the middle phalanges of index and middle.
    mids = []
    axes = []
    for finger in ("index", "middle"):
        axis = lr[f"{finger}_{FINGER_LOOP_ON}"][:, 2]
        mids.append(lp[f"{finger}_{FINGER_LOOP_ON}"] + FINGER_LOOP_AT * axis)
        axes.append(axis)
    finger_axis = np.mean(axes, axis=0)
    finger_center = np.mean(mids, axis=0)
    half_span = float(np.linalg.norm(mids[0] - mids[1])) / 2
    # The finger loop is a rectangle: two bars across the phalanges (along the flexion
    # axis x), dorsal and palmar of them, joined beyond the index and middle fingers'
    # sides. The phalanges turn about x as they curl, so bars along x do not jam when
    # the fingers turn more than the hinge does (an oval ring around them did).
    across = np.cross(finger_axis, x_hand)
    across /= np.linalg.norm(across)
    half_x = half_span + 0.0088 + FINGER_LOOP_CLEARANCE + LOOP_CAPSULE_RADIUS
    half_y = 0.0088 + FINGER_LOOP_CLEARANCE + LOOP_CAPSULE_RADIUS
    finger_ring = [
        finger_center + sx * half_x * x_hand + sy * half_y * across
        for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))
    ]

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
    blade_a = _add_piece(thumb_piece, loop_a, np.zeros(3), inertial=False, blade_collides=True)
    # The handle bar (gripped part collides) and a visual strut from its top to the
    # thumb loop, all rigid with the thumb piece.
    bottom = np.array([HANDLE_X[0], *HANDLE_AXIS_YZ]) - pivot
    top = np.array([HANDLE_X[1], *HANDLE_AXIS_YZ]) - pivot
    # A flat bar, not a round one: the hinge's reaction turns the handle about its
    # own axis, and a round handle spins in the fist (measured 13-22 deg).
    c, s = np.cos(HANDLE_TILT), np.sin(HANDLE_TILT)
    bar = dict(
        type="box",
        size=((top[0] - bottom[0]) / 2, *HANDLE_HALF_YZ),
        pos=(bottom + top) / 2,
        quat=quat_from_matrix(np.array([[1, 0, 0], [0, c, -s], [0, s, c]])),
    )
    sub(thumb_piece, "geom", class_="scissors_visual", rgba=GRIP, **bar)
    sub(thumb_piece, "geom", class_="scissors_collision", name="scissors_handle_col", **bar)
    strut = dict(type="capsule", size=0.004, fromto=(*top, *loop_a))
    sub(thumb_piece, "geom", class_="scissors_visual", rgba=GRIP, **strut)
    sub(
        thumb_piece,
        "inertial",
        # Blade and handle bar: the tool is front-heavy, as steel scissors are, so a
        # grip that lets go of the handle lets it tip forward.
        pos=((bottom + top) / 2 * HANDLE_MASS + blade_a * PIECE_MASS) / (HANDLE_MASS + PIECE_MASS),
        mass=HANDLE_MASS + PIECE_MASS,
        diaginertia=(6e-5, 6e-5, 1e-5),
    )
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
        frictionloss=0.03,
        armature=2e-5,
    )
    loop_b = _add_loop(finger_piece, "scissors_finger_loop", finger_ring, pivot, GRIP)
    _add_piece(finger_piece, loop_b, np.zeros(3))

    # Stand: a pedestal under the handle's foot and a post under the blade (the tool
    # is front-heavy and would tip off one pedestal). Both support it from below only.
    foot = palm.point(np.array([HANDLE_X[0], *HANDLE_AXIS_YZ]))
    blade_mid = palm.point(pivot + blade_a)
    for name, top in (("scissors_pedestal", foot), ("scissors_blade_post", blade_mid)):
        height = float(top[2] - TABLE_TOP) - (BLADE_SUPPORT_GAP if "blade" in name else 0.0)
        sub(
            world,
            "geom",
            name=name,
            class_="scissors_collision",
            rgba="0.3 0.3 0.32 1",
            group=2,
            type="box",
            size=(PEDESTAL_HALF, PEDESTAL_HALF, height / 2),
            pos=(top[0], top[1], TABLE_TOP + height / 2),
        )

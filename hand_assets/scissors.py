"""Scissors: a free two-piece tool on its own hinge, picked off a stand by the grip alone.

The hand is thumb-up (the side-grasp orientation of the other scenes): the handle bar
of the thumb piece stands vertical in the fist, where the ring and little fingers close
on it against the palm stop and friction carries the tool (contact normals carry
~1 % of its weight); the thumb sits in a fork on the thumb piece and the index and
middle fingertips in a fork on the finger piece. The forks are open at the top, so
nothing of the tool rests on a phalanx: when the grip lets go the tool falls out of
the hand (with every servo's force taken away, or only the ring and little fingers',
or the loosened grip: dropped, 10 of 10 each). The scissors start on a stand on the
table; the open hand comes down onto them (the shaped fingers drop into the forks, the
bar rises into the palm), closes, lifts them off and opens and closes them with index
and middle. Eval demonstrations 0-9: raw 10/10, squeeze 17-20x the weight.

Design facts, each measured with the rest as it is now (hand_assets/README.md):
- thumb-up, not a hand tilted so that loops round the fingers slide off them when
  limp: a fist holds a bar along the flexion axis by friction only when gravity runs
  along it; tilted 0.75 rad, the contact normals carried 137-250 % of the weight (the
  bar lay in the curled fingers);
- the finger fork is joined round the fingertips, not under the middle finger: the
  ring finger closing on the bar sweeps the space under the middle finger and hit a
  bar there (at ring MCP/PIP 0.47/0.60); closing the ring finger distal joint first
  avoids it but then the fingertips hold the bar and it tipped 39 deg in the lift;
- the pin on the index MCP's axis, below the little finger: the finger fork turns
  with the fingers about it (no sliding along them), and pin and blades stay under
  the fingers while the hand comes down;
- the blades point palmar under the hand: the weight's moment about the grip is
  0.016 N m (0.047 with the blades pointing distal; pointing proximal they hit the
  palm stop);
- the stand: a pedestal under the bar's foot and a rest under the blades' distal
  edge (the steel blades put the centre of mass 2 mm distal of the bar's foot; on the
  pedestal and a post under the blade tips the tool rocked 10 deg).

Hinge angle: 0 at the start (closed), positive opening (index and middle extend, the
fork moves away from the thumb). A cycle is OPEN_ANGLE then CLOSED_ANGLE.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from hand_assets.hand import FINGERS, THUMB_RADII
from hand_assets.mjcf import add_object_classes, frame_from_z, quat_from_matrix, sub
from hand_assets.scene import TABLE_TOP, PalmFrame

WIRE_RADIUS = 0.0022
WIRE_FRICTION = "0.2 0.005 0.0001"
# Thumb fork: round the thumb's proximal phalanx this far along it; gap to the skin on
# either side and under it.
THUMB_FORK_AT = 0.018
THUMB_FORK_CLEARANCE = 0.0025
THUMB_FORK_BELOW = 0.002
# Finger fork: round the index and middle distal phalanges this far along them; gap to
# the skin on either side (plus the two phalanges' offset), and from the fork's line
# to the loop round the fingertips (the middle fingertip is 12.6 mm on).
FINGER_FORK_AT = 0.010
FINGER_FORK_CLEARANCE = 0.0015
FINGER_FORK_BEYOND = 0.016
FORK_TOP = 0.008  # the bars stand this far above the highest finger surface
# Hinge pin: on the index MCP's axis (a line along the hand's x), at this height.
PIVOT_X = -0.045
# Handle bar of the thumb piece, closed on by the ring and little fingers against the
# palm stop: along the hand's x at this palmar/distal offset and tilt (where the fist
# holds it: the raw demonstrations move the tool 1.2-1.9 mm / 4-7 deg), 1 mm clear of
# the palm stop as the hand comes down.
HANDLE_AXIS_YZ = (-0.043, 0.068)
HANDLE_TILT = -0.2  # rad about the hand's x
HANDLE_X = (-0.050, -0.002)
HANDLE_HALF_YZ = (0.010, 0.016)
# 80 g in all: a light handle and two steel blades (real 8-inch scissors: 60-90 g).
HANDLE_MASS = 0.014
BLADE_MASS = 0.033
BLADE_LENGTH = 0.075
BLADE_HALF = (0.0015, 0.006)  # thickness (along the hinge), width
BLADE_DIRECTION = (0.0, -1.0, 0.0)  # hand frame, from the pin: palmar
OPEN_ANGLE = 0.28  # rad; raw demonstrations reach 0.34-0.40, a still hand < 0.01
CLOSED_ANGLE = 0.10  # rad
HINGE_RANGE = (-0.3, 1.2)
PEDESTAL_HALF = 0.02
BLADE_REST_SPAN = (0.012, 0.072)  # along the blades from the pin
BLADE_REST_WIDTH = 0.010  # under the blades' distal edge
STEEL = "0.75 0.77 0.8 1"
GRIP = "0.1 0.35 0.75 1"
HOLDER = "0.3 0.3 0.32 1"
_RADIUS = {spec.name: spec.radius for spec in FINGERS}


def add_sections(root: ET.Element, palm: PalmFrame) -> None:
    obj = add_object_classes(root, "scissors", collision={"density": 0})
    wire = sub(obj, "default", class_="scissors_wire")
    sub(
        wire,
        "geom",
        group=3,
        contype=1,
        conaffinity=1,
        friction=WIRE_FRICTION,
        priority=1,
        density=0,
        type="capsule",
        size=WIRE_RADIUS,
    )
    contact = sub(root, "contact")
    sub(contact, "exclude", body1="scissors_thumb_piece", body2="scissors_finger_piece")


def _wires(body: ET.Element, name: str, points: list[np.ndarray], origin: np.ndarray) -> None:
    """Colliding and visual capsules along the polyline ``points``."""
    for i in range(len(points) - 1):
        seg = dict(fromto=(*(points[i] - origin), *(points[i + 1] - origin)))
        sub(body, "geom", class_="scissors_wire", name=f"{name}_{i}", **seg)
        sub(
            body,
            "geom",
            class_="scissors_visual",
            type="capsule",
            size=WIRE_RADIUS * 1.3,
            rgba=GRIP,
            **seg,
        )


def _fork(
    center_yz: np.ndarray, through_yz: np.ndarray, half_gap: float, x_bottom: float, x_top: float
) -> list[np.ndarray]:
    """Polyline of a fork open at the top: up one bar, across the bottom, up the other.
    The bars stand along x at ``center_yz`` +- ``half_gap`` across ``through_yz`` (the
    direction the phalanx runs through the fork)."""
    t = np.asarray(through_yz, dtype=float) / np.linalg.norm(through_yz)
    n = np.array([-t[1], t[0]])
    a, b = center_yz + half_gap * n, center_yz - half_gap * n
    return [
        np.array([x_top, *a]),
        np.array([x_bottom, *a]),
        np.array([x_bottom, *b]),
        np.array([x_top, *b]),
    ]


def _blade(body: ET.Element, name: str) -> np.ndarray:
    """A colliding steel blade from the pin (the body origin)."""
    direction = np.asarray(BLADE_DIRECTION) / np.linalg.norm(BLADE_DIRECTION)
    blade = dict(
        type="box",
        size=(*BLADE_HALF, BLADE_LENGTH / 2),
        pos=direction * BLADE_LENGTH / 2,
        quat=quat_from_matrix(frame_from_z(direction, (1, 0, 0))),
    )
    sub(body, "geom", class_="scissors_visual", rgba=STEEL, **blade)
    sub(body, "geom", class_="scissors_collision", name=name, **blade)
    return direction * BLADE_LENGTH / 2


def _strut(body: ET.Element, points: list[np.ndarray], origin: np.ndarray) -> None:
    for a, b in zip(points[:-1], points[1:], strict=True):
        sub(
            body,
            "geom",
            class_="scissors_visual",
            type="capsule",
            size=0.0035,
            fromto=(*(a - origin), *(b - origin)),
            rgba=GRIP,
        )


def build(world: ET.Element, palm: PalmFrame) -> None:
    lp, lr = palm.local_pos, palm.local_rot
    mcp = lp["index_proximal"]
    pivot = np.array([PIVOT_X, mcp[1], mcp[2]])

    # Thumb fork round the proximal phalanx.
    t_axis = lr["thumb_proximal"][:, 2]
    t_point = lp["thumb_proximal"] + THUMB_FORK_AT * t_axis
    thumb_radius = THUMB_RADII[1]
    t_half = thumb_radius / np.sqrt(1 - t_axis[0] ** 2)  # the tilted phalanx's x extent
    thumb_fork = _fork(
        t_point[1:],
        t_axis[1:],
        thumb_radius + THUMB_FORK_CLEARANCE + WIRE_RADIUS,
        t_point[0] - t_half - THUMB_FORK_BELOW - WIRE_RADIUS,
        t_point[0] + t_half + FORK_TOP,
    )
    # Finger fork round the index and middle distal phalanges: two bars along x on
    # either side of them, joined by a loop round the fingertips (nothing passes under
    # the middle finger, where the ring finger sweeps as it closes on the handle).
    points = {
        f: lp[f"{f}_distal"] + FINGER_FORK_AT * lr[f"{f}_distal"][:, 2] for f in ("index", "middle")
    }
    # Distal phalanx capsule radii (hand.py: 0.9 of the finger's).
    r_index, r_middle = 0.9 * _RADIUS["index"], 0.9 * _RADIUS["middle"]
    through = lr["index_distal"][1:, 2] + lr["middle_distal"][1:, 2]
    t = through / np.linalg.norm(through)
    n = np.array([-t[1], t[0]])
    offset = points["middle"][1:] - points["index"][1:]
    center = (points["index"][1:] + points["middle"][1:]) / 2
    half_gap = (
        abs(float(offset @ n)) / 2 + max(r_index, r_middle) + FINGER_FORK_CLEARANCE + WIRE_RADIUS
    )
    reach = abs(float(offset @ t)) / 2 + FINGER_FORK_BEYOND + WIRE_RADIUS
    x_low = points["middle"][0] - r_middle
    x_top = points["index"][0] + r_index + FORK_TOP
    x_loop = (points["index"][0] + points["middle"][0]) / 2
    side_a, side_b = center + half_gap * n, center - half_gap * n
    finger_fork = [
        [np.array([x_low, *side_a]), np.array([x_top, *side_a])],
        [np.array([x_low, *side_b]), np.array([x_top, *side_b])],
        [
            np.array([x_loop, *side_a]),
            np.array([x_loop, *(side_a + reach * t)]),
            np.array([x_loop, *(side_b + reach * t)]),
            np.array([x_loop, *side_b]),
        ],
    ]
    tip_corner = np.array([x_loop, *(side_b + reach * t)])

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
        size=(0.005, 0.003),
        quat=quat_from_matrix(frame_from_z((1, 0, 0), (0, 1, 0))),
        rgba=STEEL,
    )
    _wires(thumb_piece, "scissors_thumb_fork", thumb_fork, pivot)
    blade_a = _blade(thumb_piece, "scissors_blade_a")
    c, s = np.cos(HANDLE_TILT), np.sin(HANDLE_TILT)
    bar_bottom = np.array([HANDLE_X[0], *HANDLE_AXIS_YZ])
    bar_top = np.array([HANDLE_X[1], *HANDLE_AXIS_YZ])
    bar = dict(
        type="box",
        size=((HANDLE_X[1] - HANDLE_X[0]) / 2, *HANDLE_HALF_YZ),
        pos=(bar_bottom + bar_top) / 2 - pivot,
        quat=quat_from_matrix(np.array([[1, 0, 0], [0, c, -s], [0, s, c]])),
    )
    sub(thumb_piece, "geom", class_="scissors_visual", rgba=GRIP, **bar)
    sub(thumb_piece, "geom", class_="scissors_collision", name="scissors_handle_col", **bar)
    fork_bottom = (thumb_fork[1] + thumb_fork[2]) / 2
    _strut(thumb_piece, [bar_top, np.array([fork_bottom[0], *bar_top[1:]]), fork_bottom], pivot)
    _strut(
        thumb_piece,
        [bar_bottom + np.array([0.004, 0, 0]), np.array([PIVOT_X, *bar_bottom[1:]]), pivot],
        pivot,
    )
    sub(
        thumb_piece,
        "inertial",
        pos=((bar_bottom + bar_top) / 2 - pivot) * HANDLE_MASS / (HANDLE_MASS + BLADE_MASS)
        + blade_a * BLADE_MASS / (HANDLE_MASS + BLADE_MASS),
        mass=HANDLE_MASS + BLADE_MASS,
        diaginertia=(6e-5, 6e-5, 1e-5),
    )
    finger_piece = sub(thumb_piece, "body", name="scissors_finger_piece")
    # Axis -x: extending index and middle (the fork moves dorsal and distal, away from
    # the thumb) opens the scissors, a positive angle.
    sub(
        finger_piece,
        "joint",
        name="scissors_hinge",
        type="hinge",
        axis="-1 0 0",
        range=HINGE_RANGE,
        damping=0.002,
        frictionloss=0.03,
        armature=2e-5,
    )
    for i, line in enumerate(finger_fork):
        _wires(finger_piece, f"scissors_finger_fork{i}", line, pivot)
    _strut(finger_piece, [tip_corner, np.array([PIVOT_X, *tip_corner[1:]]), pivot], pivot)
    blade_b = _blade(finger_piece, "scissors_blade_b")
    sub(finger_piece, "inertial", pos=blade_b, mass=BLADE_MASS, diaginertia=(4e-5, 4e-5, 4e-6))

    # Stand: a pedestal under the handle bar's foot and a rest under the blades' distal
    # edge (the steel blades put the centre of mass 2 mm distal of the bar's foot: with
    # a post under the blade tips instead, the tool rocked 10 deg). Both support it from
    # below only.
    blade_dir = np.asarray(BLADE_DIRECTION) / np.linalg.norm(BLADE_DIRECTION)
    across = np.cross(blade_dir, (1.0, 0.0, 0.0))  # the blades' width, in the hand's y-z
    rest_center = pivot + blade_dir * (BLADE_REST_SPAN[0] + BLADE_REST_SPAN[1]) / 2
    rest_center = rest_center + across * (BLADE_HALF[1] - BLADE_REST_WIDTH / 2)
    rest_center[0] = PIVOT_X - BLADE_HALF[0]
    rest_axis = palm.rot @ blade_dir
    rest_frame = frame_from_z((0.0, 0.0, 1.0), rest_axis)
    supports = (
        ("scissors_pedestal", palm.point(bar_bottom), (PEDESTAL_HALF, PEDESTAL_HALF), None),
        (
            "scissors_blade_rest",
            palm.point(rest_center),
            ((BLADE_REST_SPAN[1] - BLADE_REST_SPAN[0]) / 2, BLADE_REST_WIDTH / 2),
            quat_from_matrix(rest_frame),
        ),
    )
    for name, top, half, quat in supports:
        height = float(top[2] - TABLE_TOP)
        sub(
            world,
            "geom",
            name=name,
            class_="scissors_collision",
            rgba=HOLDER,
            group=2,
            type="box",
            size=(*half, height / 2),
            pos=(top[0], top[1], TABLE_TOP + height / 2),
            quat=quat,
        )

"""How the camera's hand looks: render-only visual geoms for ``app.sim.hand_camera``.

Every change here is made to the in-memory MJCF of the camera's model and only to
visual geoms (group 2, no contacts, no mass): the committed MJCF, every collision geom,
every joint and every body's inertia stay as ``hand_assets.hand`` builds them.

* ``skin``: the palm's box and its two dark pads become one smooth skin-coloured hull
  with thenar and hypothenar bulges, a thenar web on the thumb; the fingers keep their
  physics capsules (in skin colour).
* ``hand``: ``skin`` plus what fingers have and capsules lack, because MediaPipe
  (trained on photographs of people's hands) places the joints from such cues: a bulge
  over each knuckle (PIP, DIP, the thumb's MCP and IP; the MCPs' are in the palm hull)
  and a lighter, pinker, flattened nail on each distal segment, on the physics
  capsules' surface. :class:`FingerLook` also builds what was measured and not kept
  (tapered mesh phalanges, palm-side creases, other nails; docs/camera.md).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass

from hand_assets import hand
from hand_assets.mjcf import fmt, sub

Point = tuple[float, float, float]
CREASE_RGBA = "0.62 0.45 0.39 1"
# Finger cross-sections are wider (x) than deep (y, dorsal-palmar) by this much.
FLAT = 0.88


@dataclass(frozen=True)
class FingerLook:
    """What the ``hand`` look puts on each digit (sizes in units of its radius).

    The defaults are what measured best on the benchmark's *tune* half (docs/camera.md);
    the other settings are kept so that those measurements can be repeated."""

    knuckles: float = 1.06  # bulge over PIP/DIP (thumb MCP/IP), times the width; 0: none
    nails: bool = True
    nail_size: float = 1.0  # scales the nail's width and length
    nail_rgba: str = "0.93 0.76 0.72 1"
    # The thumb's nail, degrees turned from the side opposite its flexion towards its
    # back; None: no nail on the thumb.
    thumb_nail_deg: float | None = 0.0
    creases: bool = False  # a thin darker line across the palm side of each joint
    # Tapered mesh shafts in place of the physics capsules (True), or the capsules kept,
    # each drawn ``capsule_scale`` times as wide (proximal, middle, distal).
    shafts: bool = False
    taper: float = 1.0  # mesh shafts: 1 the digit's widths; 0 all as wide as its middle
    tip_overshoot: float = 0.0  # mesh shafts: how far the fingertip reaches past the tip
    capsule_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)


FINGER_LOOK = FingerLook()


def _sphere_points(center: Point, radii: Point, rings: int = 7, around: int = 12) -> list[Point]:
    """Points on an ellipsoid; a hull (the palm, a phalanx) is spanned by a few of them."""
    pts = []
    for i in range(rings):
        theta = math.pi * (i + 0.5) / rings
        for j in range(around):
            phi = 2 * math.pi * j / around
            pts.append(
                (
                    center[0] + radii[0] * math.sin(theta) * math.cos(phi),
                    center[1] + radii[1] * math.sin(theta) * math.sin(phi),
                    center[2] + radii[2] * math.cos(theta),
                )
            )
    return pts


def _palm_hull_vertices() -> list[Point]:
    """Knuckles, heel, thenar and hypothenar as ellipsoids; MuJoCo meshes a vertex-only
    mesh as their convex hull, which reads as a palm (the box's edges do not)."""
    blobs: list[tuple[Point, Point]] = []
    for spec in hand.FINGERS:
        x, y, z = spec.mcp_pos
        r = spec.radius * 1.25
        blobs.append(((x, y + 0.001, z - 0.004), (r, r * 1.05, r)))
    blobs += [
        ((0.000, 0.000, 0.008), (0.026, 0.012, 0.010)),  # heel of the hand, at the wrist
        ((0.022, -0.006, 0.032), (0.016, 0.013, 0.020)),  # thenar eminence
        ((-0.026, -0.004, 0.035), (0.012, 0.012, 0.026)),  # hypothenar
        ((0.000, 0.001, 0.055), (0.036, 0.013, 0.030)),  # middle of the palm
    ]
    return [p for center, radii in blobs for p in _sphere_points(center, radii)]


def _mesh(asset: ET.Element, name: str, points: Iterable[Point]) -> str:
    sub(asset, "mesh", name=name, vertex=" ".join(fmt(v) for p in points for v in p))
    return name


def _body(root: ET.Element, name: str) -> ET.Element:
    return next(b for b in root.iter("body") if b.get("name") == name)


def _drop_visuals(body: ET.Element) -> None:
    for geom in list(body.findall("geom")):
        if geom.get("class") == "hand_visual":
            body.remove(geom)


def skin_look(root: ET.Element) -> None:
    """The ``skin`` look (module doc), in place on the camera model's MJCF."""
    asset = root.find("asset")
    assert asset is not None
    _mesh(asset, "palm_skin", _palm_hull_vertices())
    sub(asset, "material", name="skin", rgba=hand.SKIN, specular=0.15, shininess=0.25)
    palm = _body(root, "palm")
    _drop_visuals(palm)  # the box and the two dark pads
    sub(palm, "geom", class_="hand_visual", type="mesh", mesh="palm_skin", material="skin")
    meta = _body(root, "thumb_metacarpal")
    # The flesh between the thumb's metacarpal and the palm (the first web space).
    length = hand.THUMB_LENGTHS[0]
    sub(
        meta,
        "geom",
        class_="hand_visual",
        type="capsule",
        fromto=(-0.006, 0.0, 0.004, -0.004, 0.0, length * 0.75),
        size=0.014,
        material="skin",
    )
    for geom in root.iter("geom"):
        if geom.get("class") == "hand_visual" and geom.get("material") is None:
            geom.attrib.pop("rgba", None)
            geom.set("material", "skin")


def _section(r: float, nail_axis: int) -> Point:
    """Radii of a finger's cross-section of width ``2 r``: flatter along the nail axis."""
    radii = [r, r, r]
    radii[nail_axis] = r * FLAT
    return (radii[0], radii[1], radii[2])


def _shaft(r0: float, r1: float, length: float, nail_axis: int) -> list[Point]:
    """A tapered phalanx from the body origin along +z: the hull of two flattened
    spheroids, radius ``r0`` at the joint and ``r1`` at the far end."""
    a, b = _section(r0, nail_axis), _section(r1, nail_axis)
    return _sphere_points((0.0, 0.0, 0.0), a, 5, 14) + _sphere_points((0.0, 0.0, length), b, 5, 14)


def _offset(axis: int, amount: float, z: float) -> Point:
    p = [0.0, 0.0, z]
    p[axis] += amount
    return (p[0], p[1], p[2])


def _dress_digit(
    root: ET.Element,
    asset: ET.Element,
    bodies: tuple[str, str, str],
    lengths: tuple[float, float, float],
    widths: tuple[float, float, float, float],
    nail_axis: int,
    tip: float,
    capsule: float,
    look: FingerLook,
) -> None:
    """Tapered shafts, knuckle bulges, a nail and palm-side creases on one digit.

    ``bodies``/``lengths``: its three segments (the thumb's: metacarpal, proximal,
    distal); ``widths``: half-widths at the first joint, the second, the third and the
    fingertip; ``nail_axis``: 1 (+y) for the fingers, 0 (+x) for the thumb, the palm side
    being the opposite; ``tip``: where the fingertip ends along the distal segment;
    ``capsule``: the radius of the distal segment's physics capsule.
    """
    visual = dict(class_="hand_visual", material="skin")
    for k, (name, length) in enumerate(zip(bodies, lengths, strict=True)):
        body = _body(root, name)
        plain = widths[1]  # taper 0: every segment this wide
        r0 = plain + look.taper * (widths[k] - plain)
        r1 = plain + look.taper * (widths[k + 1] - plain)
        end = tip + (look.tip_overshoot - 0.8) * r1 if k == 2 else length
        if look.shafts and (k > 0 or nail_axis == 1):  # the thumb's metacarpal keeps its web
            _drop_visuals(body)
        elif not look.shafts and look.capsule_scale[k] != 1.0:
            for geom in body.findall("geom"):
                if geom.get("class") == "hand_visual" and geom.get("type") == "capsule":
                    geom.set("size", fmt(float(geom.get("size", "0")) * look.capsule_scale[k]))
                    break  # the segment's own capsule (the thumb's web comes after it)
        if look.shafts:
            shaft = _shaft(r0 * 0.93, r1 * 0.9, end, nail_axis)
            sub(body, "geom", type="mesh", mesh=_mesh(asset, f"{name}_look", shaft), **visual)
        if k == 2 and look.shafts:
            # Fingertip: fuller on the pad side than the nail side.
            pad = _offset(nail_axis, -0.08 * r1, end)
            radii = _section(r1 * 0.98, nail_axis)
            sub(body, "geom", type="ellipsoid", pos=pad, size=(*radii[:2], r1 * 0.8), **visual)
        if k == 2 and look.nails:
            # On the back of the fingertip, its free edge near the tip: on the tapered
            # shaft, or on the physics capsule (radius ``capsule``, ending 0.3 of it
            # past the tip) when the shafts are kept.
            rz = (tip - r1 * 0.4) * 0.36
            if look.shafts:
                nail = _offset(nail_axis, r1 * FLAT * 0.86, end + 0.35 * r1 - rz)
                size = [r1 * 0.72, r1 * 0.72, rz]
            else:
                nail = _offset(nail_axis, capsule * 0.86, tip - 0.2 * capsule - rz)
                size = [capsule * 0.75, capsule * 0.75, rz]
            size = [v * look.nail_size for v in size]
            size[nail_axis] = r1 * 0.2
            turn = 0.0 if nail_axis == 1 else look.thumb_nail_deg
            if turn is not None:
                # The thumb's nail turned from its flexion plane towards the back (+y).
                c, s_ = math.cos(math.radians(turn)), math.sin(math.radians(turn))
                if nail_axis == 0:
                    nail = (nail[0] * c, nail[0] * s_, nail[2])
                quat = (
                    math.cos(math.radians(turn) / 2),
                    0.0,
                    0.0,
                    math.sin(math.radians(turn) / 2),
                )
                sub(
                    body,
                    "geom",
                    class_="hand_visual",
                    type="ellipsoid",
                    pos=nail,
                    quat=quat,
                    size=size,
                    rgba=look.nail_rgba,
                )
        if k < 2 and look.knuckles > 0:
            # Knuckle bulge over the joint at the segment's far end (the bone's head),
            # a little to the back of the finger, as the condyles stand out.
            bulge = _offset(nail_axis, 0.1 * r1, length)
            bulge_size = _section(r1 * look.knuckles, nail_axis)
            sub(body, "geom", type="ellipsoid", pos=bulge, size=bulge_size, **visual)
        if look.creases and (k > 0 or nail_axis == 1):
            # A crease across the palm side at the joint this segment starts from.
            depth = -(r0 * 0.93 if look.shafts else r0) * FLAT * 0.97
            side = 1 - nail_axis  # the axis across the finger
            a = [0.0, 0.0, 0.002 if k > 0 else length * 0.3]
            b = list(a)
            a[nail_axis] = b[nail_axis] = depth
            a[side], b[side] = -0.6 * r0, 0.6 * r0
            crease = dict(fromto=(*a, *b), size=0.0006, rgba=CREASE_RGBA)
            sub(body, "geom", class_="hand_visual", type="capsule", **crease)


def hand_look(root: ET.Element, look: FingerLook | None = None) -> None:
    """The ``hand`` look (module doc), in place; includes :func:`skin_look`. ``look``
    defaults to the module's ``FINGER_LOOK`` (read at call time)."""
    look = look or FINGER_LOOK
    skin_look(root)
    asset = root.find("asset")
    assert asset is not None
    for spec in hand.FINGERS:
        r = spec.radius
        _dress_digit(
            root,
            asset,
            (f"{spec.name}_proximal", f"{spec.name}_middle", f"{spec.name}_distal"),
            spec.lengths,
            (r * 1.08, r * 0.98, r * 0.88, r * 0.82),
            nail_axis=1,
            tip=spec.lengths[2],
            capsule=r * 0.9,
            look=look,
        )
    r_meta, r_prox, r_dist = hand.THUMB_RADII
    _dress_digit(
        root,
        asset,
        ("thumb_metacarpal", "thumb_proximal", "thumb_distal"),
        hand.THUMB_LENGTHS,
        (r_meta, r_prox * 1.08, r_dist * 1.02, r_dist * 0.92),
        nail_axis=0,
        tip=hand.THUMB_LENGTHS[2],
        capsule=r_dist,
        look=look,
    )

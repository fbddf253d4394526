"""The pen has nothing a finger can hang it on (issue 17, point 2).

The pen's knock once stood on a lug 13 mm off the barrel's axis, over the index's
proximal phalanx: with every hand servo's force taken away the pen slid down until the
lug rested on the index and was carried on. Now every part of the pen lies inside the
13 mm square of its barrel (hand_assets/README.md), so a pen the grip lets go of can
slide through the fist; ``tests/test_physics_grip_force.py`` checks that it does.
"""

from __future__ import annotations

import itertools

import mujoco
import numpy as np

from app.sim.model import START_KEY, load_model

BARREL_HALF_SIDE_M = 0.0065  # the 13 mm square barrel (hand_assets/README.md)
PEN_MASS_KG = 0.048  # a steel pen: barrel with its refill, and the knock


def _pen_geoms_in_barrel_frame(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Corners of every pen collision geom's bounding box, in the barrel's frame."""
    pen = model.body("pen").id
    frame_pos, frame_rot = data.xpos[pen], data.xmat[pen].reshape(3, 3)
    corners = []
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        if int(model.body_rootid[body]) != pen or not model.geom_contype[g]:
            continue
        rot = data.geom_xmat[g].reshape(3, 3)
        if int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_CAPSULE):
            # Its segment's ends, widened by the radius (a slanted capsule's box is larger).
            radius, half_length = model.geom_size[g, 0], model.geom_size[g, 1]
            for end in (-1.0, 1.0):
                local = frame_rot.T @ (
                    data.geom_xpos[g] + rot[:, 2] * end * half_length - frame_pos
                )
                for dx, dy in itertools.product((-radius, radius), repeat=2):
                    corners.append(local + np.array([dx, dy, 0.0]))
            continue
        center, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        for signs in itertools.product((-1.0, 1.0), repeat=3):
            world = data.geom_xpos[g] + rot @ (center + np.array(signs) * half)
            corners.append(frame_rot.T @ (world - frame_pos))
    return np.array(corners)


def test_no_part_of_the_pen_stands_out_of_its_barrels_square() -> None:
    model = load_model("pen")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(START_KEY).id)
    mujoco.mj_forward(model, data)
    corners = _pen_geoms_in_barrel_frame(model, data)
    assert len(corners) >= 3 * 8 + 2 * 4, "barrel, post, neck and knock"
    # Boxes around the parts (a round cap's box is larger than the cap) inside the square.
    assert np.abs(corners[:, :2]).max() <= BARREL_HALF_SIDE_M + 1e-6, corners[:, :2].min(0)


def test_the_pen_weighs_what_a_steel_pen_does() -> None:
    model = load_model("pen")
    pen = model.body("pen").id
    mass = sum(model.body_mass[b] for b in range(model.nbody) if model.body_rootid[b] == pen)
    assert abs(mass - PEN_MASS_KG) < 1e-9

"""A scene for the physics alone: the geoms nothing but a renderer reads, removed.

Half of a task scene's geoms are visual only (contype and conaffinity 0: the looks of
the arm's links, the hand's phalanges and the objects' parts). They touch nothing, yet
every step places them (``mj_kinematics``). An evaluation's replays, never drawn, take
a few per cent less CPU a step without them (``bench/physics_model.py``: 2.1 % and
4.5 % in two quiet runs over the four tasks) and step to the same bits, because
nothing the physics reads changes:

* every body keeps the mass, centre of mass and inertia the full scene compiled for it,
  written back as explicit inertials (MuJoCo would otherwise infer them from the geoms
  that are left: the scenes' visual class has density 0, but an MJCF's visual geoms
  may carry mass);
* the geoms that can collide keep their order and their bodies' collision trees, so
  contacts come in the same order into the same solver;
* a geom that a pair, a sensor or a tendon names stays, whatever its contact bits.

``tests/test_physics_model.py`` steps both models of every task scene side by side
and compares every state and sensor value to the bit. Removing the geoms costs ~10 ms
once per process (``MjSpec.delete``, ~0.3 ms a geom): worth it for an evaluation's
hundreds of replays, not for one (``fdms sim`` keeps the whole scene).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

_GEOM = mujoco.mjtObj.mjOBJ_GEOM
_WRAPS_GEOM = (mujoco.mjtWrap.mjWRAP_SPHERE, mujoco.mjtWrap.mjWRAP_CYLINDER)


def _named_geoms(spec: mujoco.MjSpec, model: mujoco.MjModel) -> set[int]:
    """Ids of the geoms something other than the renderer refers to: contact pairs,
    sensors (``spec``'s, which may be newer than ``model``) and tendon wraps."""
    ids = {int(g) for g in (*model.pair_geom1, *model.pair_geom2)}
    for sensor in spec.sensors:
        if sensor.objtype == _GEOM:
            ids.add(model.geom(sensor.objname).id)
        if sensor.reftype == _GEOM:
            ids.add(model.geom(sensor.refname).id)
    ids.update(
        int(o) for k, o in zip(model.wrap_type, model.wrap_objid, strict=True) if k in _WRAPS_GEOM
    )
    return ids


def drop_visual_geoms(spec: mujoco.MjSpec, model: mujoco.MjModel) -> int:
    """Remove from ``spec`` every geom that cannot collide and nothing names; ``model``
    is ``spec`` compiled (its elements' ids are ``model``'s). Each body's inertia is fixed to
    ``model``'s first. Returns how many geoms went."""
    for body in spec.bodies[1:]:  # the world body has no inertia of its own
        compiled = model.body(body.id)
        body.explicitinertial = True
        body.mass = float(compiled.mass[0])
        body.ipos = np.array(compiled.ipos)
        body.iquat = np.array(compiled.iquat)
        body.inertia = np.array(compiled.inertia)
        body.fullinertia = [math.nan] * 6  # use the principal axes above
    keep = _named_geoms(spec, model)
    drop = [
        geom
        for geom in spec.geoms
        if geom.contype == 0 and geom.conaffinity == 0 and geom.id not in keep
    ]
    for geom in drop:
        spec.delete(geom)
    return len(drop)

"""Which geoms are the hand, which the held object, and how hard the hand squeezes it.

One place for the hand/object split that the hold monitor (is the object still in a
grip?) and the grip-force figure (``grip_normal_N``, ``grip_to_weight`` in ``fdms sim``)
both need. The hand is the subtree of the body ``palm``; each of its geoms belongs to
a *digit*: the palm, or one of the hand's fingers (bodies named ``<finger>_…``). The
object is the whole subtree of the free body above the held part (the scissors'
two pieces, the bottle and its trigger).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from synergies.hand import HAND, HandDescription

PALM_BODY = "palm"


def subtree(model: mujoco.MjModel, root: int) -> set[int]:
    """Body ``root`` and every body below it."""
    bodies = {root}
    for b in range(root + 1, model.nbody):
        if int(model.body_parentid[b]) in bodies:
            bodies.add(b)
    return bodies


def free_root(model: mujoco.MjModel, body: int) -> int:
    """The body with the free joint at or above ``body`` (the object it is part of)."""
    free = int(mujoco.mjtJoint.mjJNT_FREE)
    b = body
    while b != 0:
        start, count = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        if any(int(model.jnt_type[j]) == free for j in range(start, start + count)):
            return b
        b = int(model.body_parentid[b])
    return body


@dataclass(frozen=True)
class GripForce:
    """Total normal force of every hand–object contact, and its ratio to the weight.

    ``normals_lift_n`` is the upward (against gravity) part of those normal forces: what
    the hand carries by the object resting on it. A grip carries the weight by friction
    (a power grasp of an upright handle: ~0); an object that sits on a phalanx, or hangs
    on a finger by a lug, carries it by normals."""

    normal_n: float
    weight_n: float
    contacts: int
    normals_lift_n: float = 0.0
    # The upward part of the whole hand-object contact force, friction included: what
    # the hand carries of the object's weight (in a steady hold, about all of it).
    lift_n: float = 0.0

    @property
    def to_weight(self) -> float:
        return self.normal_n / self.weight_n if self.weight_n > 0 else float("inf")

    @property
    def normals_share(self) -> float:
        """Share of the weight that the contact normals carry (friction carries the rest)."""
        return self.normals_lift_n / self.weight_n if self.weight_n > 0 else 0.0

    @property
    def friction_share(self) -> float:
        """Share of the weight that the contacts' friction carries: a grip's ~1; an
        object fallen out of the hand, or hanging on the fingers by a lug, far less."""
        friction = self.lift_n - self.normals_lift_n
        return friction / self.weight_n if self.weight_n > 0 else 0.0


@dataclass(frozen=True)
class HandObjectForces:
    """The hand–object contacts of one step: their indices in ``data.contact``, the
    hand geom's digit, +1 where the object is geom2 (-1: geom1), and each contact's
    6-D force:torque in its contact frame (normal first), as ``mj_contactForce`` gives
    it: the force geom1 exerts on geom2."""

    index: np.ndarray  # (n,) int
    digit: np.ndarray  # (n,) int
    sign: np.ndarray  # (n,) +1 / -1
    forces: np.ndarray  # (n, 6)


class HandObjectContacts:
    """Classifies a scene's contacts into hand digits touching the held object."""

    def __init__(self, model: mujoco.MjModel, held_body: str, hand: HandDescription = HAND) -> None:
        self.model = model
        held = model.body(held_body).id
        self.object_root = free_root(model, held)
        self.object_bodies = subtree(model, self.object_root)
        self.object_geom = np.isin(model.geom_bodyid, sorted(self.object_bodies))
        self.weight_n = float(
            sum(model.body_mass[b] for b in self.object_bodies) * np.linalg.norm(model.opt.gravity)
        )
        # digit[g]: -1 for a geom that is not the hand's, 0 the palm, 1.. the fingers (the
        # hand's order). A body's finger is that of the nearest of the hand's joints at
        # or above it (a coupled joint is none), so body names need not name fingers;
        # a body with none of them above it (a jointless rig) is the finger its name
        # starts with, else the palm's. Bodies are numbered parents first.
        palm = model.body(hand.palm).id
        finger_of = dict(zip(hand.joints, hand.finger_of_joint, strict=True))
        digit_of_body = np.full(model.nbody, -1, dtype=int)
        for b in sorted(subtree(model, palm)):
            joints = range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b])
            own = [finger_of[n] for n in (model.joint(j).name for j in joints) if n in finger_of]
            named = [f for f in hand.fingers if model.body(b).name.startswith(f"{f}_")]
            parent = 0 if b == palm else int(digit_of_body[model.body_parentid[b]])
            if own:
                digit_of_body[b] = hand.fingers.index(own[0]) + 1
            elif parent or not named:
                digit_of_body[b] = parent
            else:
                digit_of_body[b] = hand.fingers.index(named[-1]) + 1
        self.digit_of_body = digit_of_body
        self.digit = digit_of_body[model.geom_bodyid]

    def _pairs(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Indices of the hand–object contacts, the hand geom's digit of each, and +1
        where the object is the contact's geom2 (its normal points from the hand into
        the object), -1 where it is geom1."""
        n = data.ncon
        empty = np.zeros(0, dtype=int)
        if not n:
            return empty, empty, empty
        g1 = data.contact.geom1[:n]
        g2 = data.contact.geom2[:n]
        d1, d2 = self.digit[g1], self.digit[g2]
        a = (d1 >= 0) & self.object_geom[g2]
        b = (d2 >= 0) & self.object_geom[g1]
        index = np.flatnonzero(a | b)
        return index, np.where(a[index], d1[index], d2[index]), np.where(a[index], 1, -1)

    def digits_touching(self, data: mujoco.MjData) -> int:
        """How many digits (palm, thumb, fingers) touch the object now."""
        _, digits, _ = self._pairs(data)
        return len(set(digits.tolist()))

    def contact_forces(self, data: mujoco.MjData) -> HandObjectForces:
        """Every hand–object contact now with its force (``mj_contactForce``)."""
        index, digits, sign = self._pairs(data)
        forces = np.zeros((len(index), 6))
        for k, i in enumerate(index):
            mujoco.mj_contactForce(self.model, data, int(i), forces[k])
        return HandObjectForces(index, digits, sign, forces)

    def grip_force(self, data: mujoco.MjData) -> GripForce:
        found = self.contact_forces(data)
        up = -np.asarray(self.model.opt.gravity) / max(
            np.linalg.norm(self.model.opt.gravity), 1e-12
        )
        normal = found.forces[:, 0]
        # The frame's first row is the normal, from geom1 to geom2; the force on the
        # object is along it when the object is geom2.
        frames = data.contact.frame[found.index].reshape(-1, 3, 3)
        # The contact force in world axes: its frame's rows times the force's components.
        upward = frames @ up  # (n, 3): each axis' upward part
        lift = float(np.sum(found.sign * upward[:, 0] * normal))
        total = float(np.sum(found.sign * np.einsum("ij,ij->i", upward, found.forces[:, :3])))
        return GripForce(float(np.abs(normal).sum()), self.weight_n, len(found.index), lift, total)

"""Which digits touch the held object, and does it touch its support: as MuJoCo
contact sensors, computed in every step's forward pass.

The hold monitor asks both questions at every look (``app.sim.hold``). The step loop's
data has the contacts of its last step; a rollout replay (``app.sim.rollout_replay``)
has only recorded states, and rebuilding the contacts from them (``mj_collision``) was
most of a look's cost. ``mujoco.rollout`` records sensor values next to the states, so
the answers come out of the rollout itself, from the very contacts the step computed.

One ``contact`` sensor (data ``found``: the number of matching contacts) per digit
part: the object's subtree against a body of the digit, or against a subtree that lies
wholly in the digit (a finger); one more against the world body's geoms (the support).
The digits are ``HandObjectContacts``' (``app.sim.grip``), so both ways of asking give
the same answer (tests/test_touch_sensors.py checks that at every look of a replay).
Sensors change nothing in the physics: a model with them steps to the same bits.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from app.sim.grip import HandObjectContacts, subtree
from synergies.hand import HAND, HandDescription

PREFIX = "touch:"
SUPPORT = f"{PREFIX}support"
_FOUND = 1  # the contact sensor's data spec: bit 0, "found"


def _digit_parts(model: mujoco.MjModel, bodies: set[int]) -> list[tuple[int, bool]]:
    """The fewest (body, whole subtree?) that cover a digit's ``bodies``: a subtree
    where it lies wholly in the digit (a finger from its base), else the body alone."""
    parts: list[tuple[int, bool]] = []
    pending = sorted(b for b in bodies if int(model.body_parentid[b]) not in bodies)
    while pending:
        b = pending.pop(0)
        below = subtree(model, b)
        if below <= bodies:
            parts.append((b, True))
            continue
        if int(model.body_geomnum[b]):
            parts.append((b, False))
        pending.extend(c for c in sorted(below & bodies) if int(model.body_parentid[c]) == b)
    return parts


def add_touch_sensors(
    spec: mujoco.MjSpec, model: mujoco.MjModel, held_body: str, hand: HandDescription = HAND
) -> None:
    """Add the touch sensors of ``held_body``'s object to ``spec`` (``model``: ``spec``
    compiled, for the body tree)."""
    contacts = HandObjectContacts(model, held_body, hand)
    root = model.body(contacts.object_root).name
    xbody, body = mujoco.mjtObj.mjOBJ_XBODY, mujoco.mjtObj.mjOBJ_BODY

    def add(name: str, reftype: mujoco.mjtObj, refname: str) -> None:
        spec.add_sensor(
            name=name, type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=xbody, objname=root,
            reftype=reftype, refname=refname, intprm=[_FOUND, 0, 1],
        )  # fmt: skip

    add(SUPPORT, body, model.body(0).name)
    digits = sorted({int(d) for d in contacts.digit_of_body if d >= 0})
    for d in digits:
        bodies = {b for b in range(model.nbody) if int(contacts.digit_of_body[b]) == d}
        for b, whole in _digit_parts(model, bodies):
            add(f"{PREFIX}{d}:{model.body(b).name}", xbody if whole else body, model.body(b).name)


@dataclass(frozen=True)
class TouchSensors:
    """Where a model's touch sensors are in ``sensordata``."""

    support: int
    digits: tuple[tuple[int, int], ...]  # (sensordata address, digit)

    @classmethod
    def find(cls, model: mujoco.MjModel) -> TouchSensors | None:
        """The model's touch sensors, or None if it has none."""
        support: int | None = None
        digits: list[tuple[int, int]] = []
        for i in range(model.nsensor):
            name = model.sensor(i).name
            if not name.startswith(PREFIX):
                continue
            adr = int(model.sensor_adr[i])
            if name == SUPPORT:
                support = adr
            else:
                digits.append((adr, int(name[len(PREFIX) :].split(":")[0])))
        if support is None:
            return None
        return cls(support, tuple(digits))

    def read(self, sensordata: list[float]) -> tuple[bool, int]:
        """Does the object touch its support, and how many digits touch it."""
        touched = {d for adr, d in self.digits if sensordata[adr] > 0}
        return sensordata[self.support] > 0, len(touched)

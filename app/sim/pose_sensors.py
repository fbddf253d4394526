"""Where the held object is, in the world and in the palm frame: as MuJoCo frame
sensors, computed in every step's forward pass.

The hold monitor reads the object's pose at every look (``app.sim.hold``): its height
and place in the world (lift-off, a knock off its place) and its pose relative to the
palm (drift since the grasp). Read from the data's body poses, a rollout replay
(``app.sim.rollout_replay``) had to rebuild them at every look (``mj_kinematics`` from
the recorded state) and the monitor to multiply small numpy matrices; as sensors they
come out of the rollout itself, next to the touch sensors (``app.sim.touch_sensors``),
from the very forward pass the step computed, and a look reads plain floats.

Five sensors: the object's centre of mass in the world (``framepos`` of the body:
``xipos``), the same point in the palm frame (``palm_rot.T @ (xipos - palm_pos)``),
and the object frame's three axes in the palm frame (``framexaxis`` .. ``framezaxis``
of the body frame against the palm's: the columns of ``palm_rot.T @ object_rot``).
Sensors change nothing in the physics: a model with them steps to the same bits.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from synergies.hand import HAND, HandDescription

PREFIX = "pose:"
WORLD = f"{PREFIX}object_world"
IN_PALM = f"{PREFIX}object_in_palm"
AXES = tuple(f"{PREFIX}object_{a}_axis_in_palm" for a in "xyz")
_AXIS_TYPES = (
    mujoco.mjtSensor.mjSENS_FRAMEXAXIS,
    mujoco.mjtSensor.mjSENS_FRAMEYAXIS,
    mujoco.mjtSensor.mjSENS_FRAMEZAXIS,
)


def add_pose_sensors(spec: mujoco.MjSpec, held_body: str, hand: HandDescription = HAND) -> None:
    """Add the pose sensors of body ``held_body`` (the part the grip holds) to ``spec``."""
    body, xbody = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_XBODY
    frame = mujoco.mjtSensor.mjSENS_FRAMEPOS
    # objtype BODY: the inertial frame's origin (xipos), the point whose drift counts.
    spec.add_sensor(name=WORLD, type=frame, objtype=body, objname=held_body)
    spec.add_sensor(name=IN_PALM, type=frame, objtype=body, objname=held_body,
                    reftype=xbody, refname=hand.palm)  # fmt: skip
    for name, kind in zip(AXES, _AXIS_TYPES, strict=True):
        # objtype XBODY: the body frame's axes (xmat), whose turn in the palm counts.
        spec.add_sensor(name=name, type=kind, objtype=xbody, objname=held_body,
                        reftype=xbody, refname=hand.palm)  # fmt: skip


@dataclass(frozen=True)
class PoseSensors:
    """Where a model's pose sensors are in ``sensordata``."""

    world: int  # 3 values each
    in_palm: int
    axes: tuple[int, int, int]

    @classmethod
    def find(cls, model: mujoco.MjModel, held_body: str) -> PoseSensors | None:
        """The pose sensors of ``held_body`` in ``model``, or None if it has none (or
        they watch another body)."""
        adr: dict[str, int] = {}
        target = model.body(held_body).id
        for i in range(model.nsensor):
            name = model.sensor(i).name
            if name.startswith(PREFIX) and int(model.sensor_objid[i]) == target:
                adr[name] = int(model.sensor_adr[i])
        if not {WORLD, IN_PALM, *AXES} <= set(adr):
            return None
        return cls(adr[WORLD], adr[IN_PALM], (adr[AXES[0]], adr[AXES[1]], adr[AXES[2]]))

    def read(self, sensordata: list[float]) -> tuple[list[float], list[float], list[float]]:
        """The object's world position, its position in the palm frame, and its axes in
        the palm frame (x, y, z: nine floats, the columns of the rotation)."""
        w, p = self.world, self.in_palm
        x, y, z = self.axes
        axes = sensordata[x : x + 3] + sensordata[y : y + 3] + sensordata[z : z + 3]
        return sensordata[w : w + 3], sensordata[p : p + 3], axes

"""Is the task object held by the grip? Lift-off, drop and slip, watched every step.

A trial's object must be lifted off its support (table, pedestal, holder: any geom of
the world body) by LIFT_CLEARANCE. Once it is off the support by PICKED_CLEARANCE it is
in the hand, and from then on it must never touch the support again (``dropped``; a
grasp that never carried it that far is ``not_grasped``, unless it knocked the object
more than DROP_MM from where it stood onto a support: ``dropped``) and move no more than SLIP_MM / SLIP_DEG relative to the palm since its
reference pose (``slipped``). The reference is the object's pose in the palm frame at
the end of the grasp phase when a replay marks it (``mark_grasped``: an evaluation
replay, or the dashboard replaying a demonstration), else at lift-off (an operator's
grasp in the dashboard, where nobody says when it is done).

An object in the air is in a grip only while at least GRIP_DIGITS digits (the palm, the
thumb, a finger) touch it: one resting on a single phalanx, or hanging on one finger,
is carried by a hook, not held. Fewer for longer than ONE_DIGIT_S counts as
``dropped`` (out of the grip), whether or not it has fallen yet.

Success needs the hold to last: the object still held HELD_AFTER_S after the
manipulation ends (``mark_manipulated``, a replay's start of its ``hold`` phase; else
the moment the task signal latched). A run that ends sooner is ``not_held``.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

import mujoco
import numpy as np

from app.sim.engine import legacy
from app.sim.grip import HandObjectContacts
from app.sim.pose_sensors import PoseSensors
from app.sim.touch_sensors import TouchSensors
from synergies.hand import HAND, HandDescription

LIFT_CLEARANCE = 0.05  # m above the start height, off the support
# Off its support and this high, the object is in the hand: lost from here on, it is
# dropped (below it, a grasp that never carried it is not_grasped).
PICKED_CLEARANCE = 0.01  # m
SLIP_MM = 15.0
SLIP_DEG = 15.0
# Further than this from the reference, the object has left the hand even if it has
# not reached the table yet.
DROP_MM = 50.0
GRIP_DIGITS = 2
ONE_DIGIT_S = 0.1
HELD_AFTER_S = 1.0

CAUSES = ("ok", "not_grasped", "dropped", "slipped", "not_actuated", "not_held")
_Views = tuple[mujoco.MjData, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
_Pose = tuple[list[float], list[float], list[float]]


@dataclass(frozen=True)
class HoldState:
    phase: str  # "resting", "held", "slipped", "dropped"
    lifted: bool
    dropped: bool
    slipped: bool
    drift_mm: float  # max since the reference
    drift_deg: float
    lift_mm: float  # max height gained off the support
    held_seconds: float  # in the air since lift-off (until a drop)
    held_until: float | None  # sim time it was last held (lifted, not dropped)
    manipulated_at: float | None  # sim time the manipulation ended, if marked
    out_of_grip: bool  # dropped because fewer than GRIP_DIGITS digits touched it

    @property
    def text(self) -> str:
        if self.dropped:
            return "dropped (out of the grip)" if self.out_of_grip else "dropped"
        if self.slipped:
            return f"slipped {self.drift_mm:.0f} mm / {self.drift_deg:.0f}°"
        if self.lifted:
            return "held"
        return "on its support"

    def held_after(self, since: float | None) -> float:
        """Seconds the object stayed held after sim time ``since``."""
        if since is None or self.held_until is None:
            return 0.0
        return max(0.0, self.held_until - since)

    def cause(self, actuated: bool, signal_at: float | None = None) -> str:
        """``signal_at``: sim time the task signal latched (the reference for the final
        hold when no manipulation end was marked)."""
        if self.dropped:
            return "dropped"
        if not self.lifted:
            return "not_grasped"
        if self.slipped:
            return "slipped"
        if not actuated:
            return "not_actuated"
        since = self.manipulated_at if self.manipulated_at is not None else signal_at
        # A margin below the 10 ms detector period: a run of exactly 1 s passes.
        return "ok" if self.held_after(since) >= HELD_AFTER_S - 1e-6 else "not_held"


class HoldMonitor:
    """Watches one free object (the subtree of body ``root``) against the palm."""

    def __init__(
        self,
        model: mujoco.MjModel,
        root: str,
        symmetry_axis: int | None = None,
        hand: HandDescription = HAND,
    ) -> None:
        """``root``: the object's free body (for a tool with moving parts, the part
        the grip holds); its centre of mass and orientation are what drift.
        ``symmetry_axis`` (0, 1, 2: the body's x, y, z): the object is round about it
        (a pen), so a spin about it is no change of pose and only its tilt counts.
        ``hand``: the hand in ``model`` (its palm, and its fingers for the digits)."""
        self._root = model.body(root).id
        self._axis = symmetry_axis
        self._palm = model.body(hand.palm).id
        self.contacts = HandObjectContacts(model, root, hand)
        self._object_geom = self.contacts.object_geom
        self._support_geom = model.geom_bodyid == 0
        # The same split as sets and a dict of plain ints: a look classifies its dozen
        # contacts in a Python loop, faster than numpy's fancy indexing at this size.
        self._object_ids = frozenset(np.flatnonzero(self._object_geom).tolist())
        self._support_ids = frozenset(np.flatnonzero(self._support_geom).tolist())
        self._digit_of = {g: d for g, d in enumerate(self.contacts.digit.tolist()) if d >= 0}
        # The scenes' models carry touch and pose sensors (app.sim.touch_sensors,
        # app.sim.pose_sensors): what a rollout replay records. A model without them
        # (the baseline's, a test's) has contacts and body poses.
        self._sensors = TouchSensors.find(model)
        self._poses = PoseSensors.find(model, root)
        self._views: _Views | None = None
        self._digits = 0
        # The baseline engine (FDMS_REPLAY=loop) classifies contacts as the project
        # did before, with numpy: bench/evaluate.py measures against it.
        self._numpy_contacts = legacy()
        self.reset()

    def __getstate__(self) -> dict[str, object]:
        # The cached views belong to one MjData; a copy (a replay tree's branch) or a
        # pickle takes the monitor's state without them.
        return {**self.__dict__, "_views": None}

    @property
    def reads_body_poses(self) -> bool:
        """Does a look need the data's body poses (the model has no pose sensors)?"""
        return self._poses is None

    @property
    def reads_contacts(self) -> bool:
        """Does a look need the data's contacts (the model has no touch sensors)?"""
        return self._sensors is None

    def reset(self) -> None:
        self._start_z: float | None = None
        self._start_pos: list[float] | None = None
        # The object's position and axes in the palm frame (see _pose) at the reference.
        self._reference: tuple[list[float], list[float]] | None = None
        self.lifted = False
        self.picked = False
        self.dropped = False
        self.slipped = False
        self.drift_mm = 0.0
        self.drift_deg = 0.0
        self.lift_mm = 0.0
        self.touching_support = True
        self._lifted_at = 0.0
        self.held_seconds = 0.0
        self.held_until: float | None = None
        self.manipulated_at: float | None = None
        self.out_of_grip = False
        self._few_digits_since: float | None = None

    def _view(self, data: mujoco.MjData) -> _Views:
        """``data`` and its xipos, xmat, xpos and sensordata: views into its buffers,
        kept for the data they belong to (each attribute read builds a new view)."""
        if self._views is None or self._views[0] is not data:
            self._views = (data, data.xipos, data.xmat, data.xpos, data.sensordata)
        return self._views

    def _pose(self, data: mujoco.MjData, values: list[float]) -> _Pose:
        """The object's centre of mass in the world, the same point in the palm frame,
        and the object frame's x, y, z axes in the palm frame (nine floats, the columns
        of ``palm_rot.T @ object_rot``): plain floats, from the pose sensors if the model
        has them (computed in the step's forward pass, like the body poses).
        ``values``: ``_values(data)``."""
        if self._poses is not None:
            return self._poses.read(values)
        _, xipos, xmat, xpos, _ = self._view(data)
        palm_rot = xmat[self._palm].reshape(3, 3)
        pos = palm_rot.T @ (xipos[self._root] - xpos[self._palm])
        rot = palm_rot.T @ xmat[self._root].reshape(3, 3)
        return xipos[self._root].tolist(), pos.tolist(), rot.T.ravel().tolist()

    def _values(self, data: mujoco.MjData) -> list[float]:
        """``data``'s sensor values as plain floats (none if the monitor reads none)."""
        if self._sensors is None and self._poses is None:
            return []
        return self._view(data)[4].tolist()

    def _touching(self, data: mujoco.MjData, values: list[float]) -> bool:
        """Does the object touch its support? (Also counts the digits touching it.)"""
        if self._sensors is not None:
            touching, self._digits = self._sensors.read(values)
            return touching
        if not self._numpy_contacts:
            touching, self._digits = self._touches(data)
            return touching
        n = data.ncon
        if not n:
            return False
        g1 = data.contact.geom1[:n]
        g2 = data.contact.geom2[:n]
        return bool(
            (
                (self._object_geom[g1] & self._support_geom[g2])
                | (self._object_geom[g2] & self._support_geom[g1])
            ).any()
        )

    def _digits_touching(self, data: mujoco.MjData) -> int:
        """How many digits touch the object (after ``_touching`` on the same data)."""
        if self._numpy_contacts:
            return self.contacts.digits_touching(data)
        return self._digits

    def _touches(self, data: mujoco.MjData) -> tuple[bool, int]:
        """Does the object touch its support, and how many digits touch the object
        (``HandObjectContacts.digits_touching``)?"""
        n = data.ncon
        if not n:
            return False, 0
        objects, support, digit_of = self._object_ids, self._support_ids, self._digit_of
        touching = False
        digits = set()
        for g1, g2 in data.contact.geom[:n].tolist():
            if g1 in objects:
                other = g2
            elif g2 in objects:
                other = g1
            else:
                continue
            if other in support:
                touching = True
            elif other in digit_of:
                digits.add(digit_of[other])
        return touching, len(digits)

    def mark_grasped(self, data: mujoco.MjData) -> None:
        """The grasp phase ends now: drift is measured from this pose."""
        _, pos, axes = self._pose(data, self._values(data))
        self._reference = (pos, axes)

    def mark_manipulated(self, data: mujoco.MjData) -> None:
        """The manipulation ends now: the final hold counts from here."""
        self.manipulated_at = float(data.time)

    def update(self, data: mujoco.MjData) -> None:
        values = self._values(data)
        world, pos, axes = self._pose(data, values)
        z = world[2]
        if self._start_z is None:
            self._start_z = z
            self._start_pos = world
        touching = self._touching(data, values)
        self.touching_support = touching
        if not touching:
            self.lift_mm = max(self.lift_mm, (z - self._start_z) * 1000.0)
        if not self.picked and not touching and z - self._start_z >= PICKED_CLEARANCE:
            self.picked = True
        if not self.lifted and not touching and z - self._start_z >= LIFT_CLEARANCE:
            self.lifted = True
            self._lifted_at = float(data.time)
            if self._reference is None:
                self._reference = (pos, axes)
        if self._reference is not None:
            ref_pos, ref_axes = self._reference
            # Plain floats: this runs at 100 Hz in every replay.
            drift = math.dist(pos, ref_pos) * 1000.0
            if self._axis is None:  # (trace(ref_rot.T @ rot) - 1) / 2
                cos = (sum(map(operator.mul, ref_axes, axes)) - 1.0) / 2.0
            else:
                a = 3 * self._axis
                cos = sum(map(operator.mul, ref_axes[a : a + 3], axes[a : a + 3]))
            angle = math.degrees(math.acos(min(1.0, max(-1.0, cos))))
            self.drift_mm = max(self.drift_mm, drift)
            self.drift_deg = max(self.drift_deg, angle)
            if self.drift_mm > SLIP_MM or self.drift_deg > SLIP_DEG:
                self.slipped = True
        if self.picked and not self.dropped:
            if self._digits_touching(data) >= GRIP_DIGITS:
                self._few_digits_since = None
            elif self._few_digits_since is None:
                self._few_digits_since = float(data.time)
            elif float(data.time) - self._few_digits_since > ONE_DIGIT_S:
                self.dropped = self.out_of_grip = True
        if self.picked and (touching or self.drift_mm > DROP_MM):
            self.dropped = True
        # Knocked off its place onto the table or floor, picked up or not: what the
        # picture shows is a dropped object (one left where it stood is not_grasped).
        if touching and not self.dropped and self._start_pos is not None:
            moved = math.dist(world, self._start_pos)
            if moved * 1000.0 > DROP_MM:
                self.dropped = True
        if self.lifted and not self.dropped:
            self.held_seconds = float(data.time) - self._lifted_at
            self.held_until = float(data.time)

    def state(self) -> HoldState:
        phase = (
            "dropped"
            if self.dropped
            else "slipped"
            if self.slipped
            else "held"
            if self.lifted
            else "resting"
        )
        return HoldState(
            phase,
            self.lifted,
            self.dropped,
            self.slipped,
            round(self.drift_mm, 2),
            round(self.drift_deg, 2),
            round(self.lift_mm, 1),
            round(self.held_seconds, 3),
            self.held_until,
            self.manipulated_at,
            self.out_of_grip,
        )

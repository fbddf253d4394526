"""Which hand–object contacts the hand's actuation can press: the force side of the grasp
analysis (``app.sim.grasp``).

The Ferrari–Canny epsilon is geometric: the wrenches the contacts *could* resist if the
hand pushed at every one of them. SynGrasp does not stop there: it derives the contact
forces from the hand's actuation (joint torques ``tau = J_h^T lambda`` supplied by the
actuators, synergy by synergy), and a grasp's internal forces count only where the
actuation can control them ("active" internal forces, Bicchi 1995; Prattichizzo et al.
2012). A joint whose actuators have no force can supply no torque, so a contact on a
link beyond it cannot be pressed: it carries load only where a joint limit braces the
link (a limp finger cradling the object, not gripping it).

So a contact is *actuated* when every joint between its body and the palm is *driven*:

* an actuator that moves it (joint, joint-in-parent or fixed-tendon transmission) has
  force available (``actuator_forcerange`` not zero where force-limited, and the
  joint's own ``jnt_actfrcrange`` not zero where that is limited), or
* it has a spring (``jnt_stiffness`` > 0), or
* an active joint equality couples it to a driven joint (the torque passes through the
  coupling, both ways: a DIP joint coupled to its servoed PIP) or pins it.

The palm is the hand's base: what carries it (the arm's servos, a mocap weld) counts as
rigid, so palm contacts are always actuated. ``fdms sim --perturb release`` (servo force
ranges set to zero) leaves the released fingers' joints undriven, and their contacts
drop out of the actuated grasp. Not modelled: the one-sided support a limp joint gives
at its limit (a cradle is not a grasp, which is the point of the measure).
"""

from __future__ import annotations

import mujoco
import numpy as np

from app.sim.grip import PALM_BODY, subtree

_JOINT_TRANSMISSIONS = (
    int(mujoco.mjtTrn.mjTRN_JOINT),
    int(mujoco.mjtTrn.mjTRN_JOINTINPARENT),
)


class HandActuation:
    """Per body of ``model``: can the hand's actuation press a contact on it now?

    Reads the model's actuator force ranges at each call (``release_hand`` changes
    them during a run); the answer is cached until they change."""

    def __init__(self, model: mujoco.MjModel, palm: str = PALM_BODY) -> None:
        self.model = model
        palm_id = model.body(palm).id
        hand = subtree(model, palm_id)
        # chain[b, j]: joint j lies between hand body b and the palm (inclusive of both
        # bodies' own joints); rows of bodies outside the hand stay empty (never asked).
        self._chain = np.zeros((model.nbody, model.njnt), dtype=bool)
        for b in hand:
            body = b
            while True:
                start, count = int(model.body_jntadr[body]), int(model.body_jntnum[body])
                self._chain[b, start : start + count] = True
                if body == palm_id:
                    break
                body = int(model.body_parentid[body])
        self._actuator_joints = [self._joints_moved_by(a) for a in range(model.nu)]
        joint_eq = int(mujoco.mjtEq.mjEQ_JOINT)
        self._couplings = [
            (int(model.eq_obj1id[e]), int(model.eq_obj2id[e]))
            for e in range(model.neq)
            if int(model.eq_type[e]) == joint_eq and bool(model.eq_active0[e])
        ]
        self._key: bytes | None = None
        self._actuated = np.ones(model.nbody, dtype=bool)

    def _joints_moved_by(self, actuator: int) -> np.ndarray:
        model = self.model
        kind = int(model.actuator_trntype[actuator])
        target = int(model.actuator_trnid[actuator, 0])
        if kind in _JOINT_TRANSMISSIONS:
            return np.array([target], dtype=int)
        if kind == int(mujoco.mjtTrn.mjTRN_TENDON):
            start, count = int(model.tendon_adr[target]), int(model.tendon_num[target])
            wraps = range(start, start + count)
            joint_wrap = int(mujoco.mjtWrap.mjWRAP_JOINT)
            return np.array(
                [int(model.wrap_objid[w]) for w in wraps if int(model.wrap_type[w]) == joint_wrap],
                dtype=int,
            )
        return np.zeros(0, dtype=int)  # a site or body transmission: no joint of its own

    def driven_joints(self) -> np.ndarray:
        """(njnt,) bool: the joints that can hold a torque now (the module's rules)."""
        model = self.model
        limited = model.actuator_forcelimited.astype(bool)
        has_force = ~limited | (np.abs(model.actuator_forcerange).max(axis=1) > 0)
        has_force &= np.abs(model.actuator_gear[:, 0]) > 0
        by_actuator = np.zeros(model.njnt, dtype=bool)
        for a in np.flatnonzero(has_force):
            by_actuator[self._actuator_joints[a]] = True
        joint_limited = model.jnt_actfrclimited.astype(bool)
        by_actuator &= ~joint_limited | (np.abs(model.jnt_actfrcrange).max(axis=1) > 0)
        driven = by_actuator | (model.jnt_stiffness > 0)
        # Couplings chain (a joint coupled to a joint coupled to a servo): propagate
        # until nothing changes; each pass adds a joint, so it ends.
        changed = True
        while changed:
            changed = False
            for follower, leader in self._couplings:
                now = True if leader < 0 else bool(driven[follower] or driven[leader])
                for j in (follower, leader):
                    if j >= 0 and now and not driven[j]:
                        driven[j] = changed = True
        return driven

    def actuated_bodies(self) -> np.ndarray:
        """(nbody,) bool: a contact on this hand body can be pressed by the hand now."""
        model = self.model
        key = (
            model.actuator_forcerange.tobytes()
            + model.actuator_forcelimited.tobytes()
            + model.actuator_gear[:, 0].tobytes()
            + model.jnt_actfrcrange.tobytes()
            + model.jnt_stiffness.tobytes()
        )
        if key != self._key:
            undriven = ~self.driven_joints()
            self._actuated = ~(self._chain & undriven).any(axis=1)
            self._key = key
        return self._actuated

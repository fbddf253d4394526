"""The simulation: one scene, servo targets in, physics stepped, state out.

Thread safety: every access to ``data`` goes through one lock, so the dashboard,
the stream pipeline and the physics thread can share a ``Simulation``. The physics
thread is a normal (non-daemon) thread joined by ``stop()``: a daemon thread still
inside ``mj_step`` at interpreter exit crashes the process.

The dashboard's live loop must never wait for that lock: targets and the task marks
go through an inbox (``app.sim.inbox``), and ``poses`` / ``task`` return what the
last step published when a step is running.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from app.sim.grip import GripForce
from app.sim.inbox import Inbox
from app.sim.model import START_KEY, load_model
from app.sim.realtime_loop import RealtimeLoop
from app.sim.scene_start import SceneStart, free_bodies, free_joint
from app.sim.sim_state import SimPoses, SimState
from app.sim.tasks import TaskDetector, TaskStatus, make_detector
from hand_assets.ur3e import ARM_JOINTS
from synergies.errors import FdmsError
from synergies.hand import HAND

if TYPE_CHECKING:
    from app.sim.ik import ArmIK, IKResult
    from hand_assets.handfile import LoadedHand

# The task detectors look at the physics at 100 Hz (every 10 ms, the glove's rate) and
# after the last step of every ``step()`` call, not after every 2 ms step: they cost
# as much as the physics, and a drop, slip or press lasts far longer than 10 ms.
DETECT_PERIOD = 0.01


class Simulation(RealtimeLoop):
    """One scene. ``hand`` (a loaded hand file) puts another hand in: its bare scene
    only (the task scenes are built around the paper's hand), with or without an arm;
    the paper's own hand file is the paper's hand, in every scene. ``visuals=False``
    (a replay never drawn): the paper's scenes without their visual-only geoms, the
    same physics to the bit, a few per cent faster (``app.sim.physics_model``)."""

    def __init__(self, scene: str, hand: LoadedHand | None = None, *, visuals: bool = True) -> None:
        self.scene = scene
        self.hand_file = hand
        self.hand = HAND if hand is None else hand.description
        if hand is None or hand.is_paper:
            self.model = load_model(scene, visuals=visuals)
            actuators: tuple[str, ...] = tuple(f"act_{n}" for n in HAND.joints)
        else:
            # Here, not at the top: the paper's hand (every replay) reads no hand file.
            from hand_assets.handfile import check_scene_for_hand

            check_scene_for_hand(scene, hand)
            self.model = hand.bare_model()
            actuators = hand.actuators
        self.data = mujoco.MjData(self.model)
        self._lock = threading.RLock()
        self._inbox = Inbox()  # targets and marks set while the physics holds the lock
        self._published: SimPoses | None = None  # after each step, once poses() is used
        self._hand_ctrl = np.array([self.model.actuator(a).id for a in actuators], dtype=int)
        self._hand_qadr = np.array(
            [self.model.joint(n).qposadr[0] for n in self.hand.joints], dtype=int
        )
        # A hand on a fixed mount has no arm: the arm's arrays are then empty.
        self.has_arm = all(_has_actuator(self.model, f"act_{n}") for n in ARM_JOINTS)
        arm = ARM_JOINTS if self.has_arm else ()
        self._arm_ctrl = np.array([self.model.actuator(f"act_{n}").id for n in arm], dtype=int)
        self._arm_qadr = np.array([self.model.joint(n).qposadr[0] for n in arm], dtype=int)
        self._arm_lo = self.model.actuator_ctrlrange[self._arm_ctrl, 0].copy()
        self._arm_hi = self.model.actuator_ctrlrange[self._arm_ctrl, 1].copy()
        self.detector: TaskDetector = make_detector(scene, self.model, self.hand)
        self._body_names = tuple(self.model.body(i).name for i in range(self.model.nbody))
        RealtimeLoop.__init__(self, f"sim-{scene}")
        self._ik: ArmIK | None = None
        # Called with the data wherever the task detectors look (every DETECT_PERIOD and
        # after each step() call's last step), after them: per-step analyses that are
        # not the task's success (grasp quality, probes). Keep them cheap, or sample.
        self.observers: list[Callable[[mujoco.MjData], None]] = []
        self.reset()

    # -- state -----------------------------------------------------------------
    def reset(self, start: SceneStart | None = None) -> None:
        """Back to the scene's start keyframe, servo targets at the keyframe pose; with
        ``start``, then its joint angles (targets too) and free bodies' poses."""
        with self._lock:
            self._inbox.clear()  # targets set before the reset are older than it
            try:
                key = self.model.key(START_KEY).id
            except KeyError:  # a user's hand MJCF: its qpos0, the hand at its flat posture
                mujoco.mj_resetData(self.model, self.data)
                flat = self.hand.flat_posture()
                self.data.qpos[self._hand_qadr] = flat
                self.data.ctrl[self._hand_ctrl] = flat
            else:
                mujoco.mj_resetDataKeyframe(self.model, self.data, key)
            if start is not None:
                self._apply_start(start)
            mujoco.mj_forward(self.model, self.data)
            self.detector.reset()
            self.detector.update(self.data)
            self._publish()
        # The keyframe's time is 0: the real-time loop must not race to catch up with
        # the simulated time it had before.
        self._repace.set()

    def _apply_start(self, start: SceneStart) -> None:
        d = self.data
        if start.hand_q is not None and len(start.hand_q) == self.hand.n_joints:
            d.qpos[self._hand_qadr] = start.hand_q
            d.ctrl[self._hand_ctrl] = self.hand.clamp(start.hand_q)
        if start.arm_q is not None and len(start.arm_q) == len(self._arm_qadr):
            d.qpos[self._arm_qadr] = start.arm_q
            d.ctrl[self._arm_ctrl] = np.clip(start.arm_q, self._arm_lo, self._arm_hi)
        for body, (pos, quat) in start.bodies.items():
            joint = free_joint(self.model, body)
            if joint is not None:
                adr = int(self.model.jnt_qposadr[joint])
                d.qpos[adr : adr + 3] = pos
                d.qpos[adr + 3 : adr + 7] = np.asarray(quat) / np.linalg.norm(quat)
        d.qvel[:] = 0.0

    @property
    def free_bodies(self) -> tuple[str, ...]:
        """The bodies with a free joint (the task objects a scene start places)."""
        return free_bodies(self.model)

    def mark_grasped(self) -> None:
        """The grasp phase ends now: the held object's drift counts from here (or from
        the end of the physics slice running now)."""
        self._inbox.mark_grasped()
        self._apply_if_free()

    # -- the inbox ---------------------------------------------------------------
    def _apply_if_free(self) -> None:
        """Apply the inbox now if no step is running; otherwise the next step does."""
        if self._lock.acquire(blocking=False):
            try:
                self._apply_pending()
            finally:
                self._lock.release()

    def _apply_pending(self) -> None:
        """Move the inbox into ``data`` (the caller holds ``_lock``)."""
        pending = self._inbox.take()
        if pending.hand is not None:
            self.data.ctrl[self._hand_ctrl] = pending.hand
        if pending.arm is not None:
            self.data.ctrl[self._arm_ctrl] = pending.arm
        if pending.grasp_mark:  # a grasp marked before the manipulation's end comes first
            self.detector.mark_grasped(self.data)
        if pending.manipulated_mark:
            self.detector.mark_manipulated(self.data)
        if pending.grasp_mark or pending.manipulated_mark:
            self._publish()

    def _publish(self) -> None:
        """Keep the poses of this state for readers that must not wait (the caller
        holds ``_lock``); only once someone reads them."""
        if self._published is not None:
            self._published = self._read_poses()

    def mark_manipulated(self) -> None:
        """The manipulation ends now: the final hold counts from here (or from the end
        of the physics slice running now)."""
        self._inbox.mark_manipulated()
        self._apply_if_free()

    def release_hand(self, joints: Sequence[int]) -> None:
        """Take the force away from these hand servos (indices into ``hand.joints``):
        their force range becomes zero, targets unchanged (the negative control of the
        grip: without the servos' force the object must be lost). Changes this
        simulation's model only."""
        with self._lock:
            ids = self._hand_ctrl[list(joints)]
            self.model.actuator_forcerange[ids] = 0.0
            self.model.actuator_forcelimited[ids] = 1

    def object_lifted(self) -> bool:
        """Is the task object lifted off its support (by the hold monitor's rule)?"""
        with self._lock:
            hold = self.detector.hold
            return hold is not None and hold.lifted

    def grip_force(self) -> GripForce | None:
        """Total hand–object normal force now, if the scene has a held object."""
        with self._lock:
            hold = self.detector.hold
            return None if hold is None else hold.contacts.grip_force(self.data)

    @property
    def body_names(self) -> tuple[str, ...]:
        return self._body_names

    @property
    def lock(self) -> threading.RLock:
        """The lock every access to ``data`` holds (a replay holds it throughout)."""
        return self._lock

    @property
    def hand_actuators(self) -> np.ndarray:
        """Actuator ids of the hand's joints, in its order (sim.hand.joints)."""
        return self._hand_ctrl

    @property
    def arm_actuators(self) -> np.ndarray:
        """Actuator ids of the arm's joints, ARM_JOINTS order."""
        return self._arm_ctrl

    @property
    def task(self) -> TaskStatus:
        """The task status now, or, while a physics slice runs, after the last one."""
        published = self._published
        if published is not None and not self._lock.acquire(blocking=False):
            return published.task
        if published is None:
            self._lock.acquire()
        try:
            self._apply_pending()
            return self.detector.status()
        finally:
            self._lock.release()

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far (instability, contact overflow, ...)."""
        with self._lock:
            return {
                mujoco.mjtWarning(i).name: int(w.number)
                for i, w in enumerate(self.data.warning)
                if w.number
            }

    def snapshot(self) -> SimState:
        with self._lock:
            self._apply_pending()
            d = self.data
            pairs = []
            for c in d.contact[: d.ncon]:
                b1 = self._body_names[self.model.geom_bodyid[c.geom1]]
                b2 = self._body_names[self.model.geom_bodyid[c.geom2]]
                pairs.append((b1, b2))
            return SimState(
                time=float(d.time),
                hand_q=d.qpos[self._hand_qadr].copy(),
                arm_q=d.qpos[self._arm_qadr].copy(),
                hand_target=d.ctrl[self._hand_ctrl].copy(),
                arm_target=d.ctrl[self._arm_ctrl].copy(),
                xpos=d.xpos.copy(),
                xquat=d.xquat.copy(),
                contacts=tuple(dict.fromkeys(pairs)),
                task=self.detector.status(),
                realtime_factor=self._realtime_factor,
                hand_joints=self.hand.joints,
            )

    def poses(self) -> SimPoses:
        """The light per-frame read for a 3D view: ~5 us, against ~140 us for
        ``snapshot`` with a dozen contacts (it builds one Python object per contact).

        The poses, arm angles and task status are of one physics step; the arrays are
        copies the caller may keep. While a physics slice runs this does not wait for
        it: it returns the state after the previous slice (published by ``step``
        from the first call on).
        """
        published = self._published
        if published is not None and not self._lock.acquire(blocking=False):
            return published
        if published is None:
            self._lock.acquire()
        try:
            self._apply_pending()
            self._published = poses = self._read_poses()
            return poses
        finally:
            self._lock.release()

    def _read_poses(self) -> SimPoses:
        d = self.data
        return SimPoses(
            time=float(d.time),
            # Fancy indexing already copies.
            hand_q=d.qpos[self._hand_qadr],
            arm_q=d.qpos[self._arm_qadr],
            xpos=d.xpos.copy(),
            xquat=d.xquat.copy(),
            task=self.detector.status(),
            hand_joints=self.hand.joints,
        )

    # -- targets ---------------------------------------------------------------
    def set_hand_target(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        n = self.hand.n_joints
        if q.shape != (n,) or not np.all(np.isfinite(q)):
            raise FdmsError(f"hand target must be {n} finite angles, got shape {q.shape}")
        self._inbox.put_hand(self.hand.clamp(q))
        self._apply_if_free()

    def set_arm_target(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        if not self.has_arm:
            raise FdmsError(f"hand {self.hand.name!r} is on a fixed mount: there is no arm")
        if q.shape != (len(ARM_JOINTS),) or not np.all(np.isfinite(q)):
            raise FdmsError(
                f"arm target must be {len(ARM_JOINTS)} finite angles, got shape {q.shape}"
            )
        self._inbox.put_arm(np.clip(q, self._arm_lo, self._arm_hi))
        self._apply_if_free()

    def checked_targets(
        self, hand: np.ndarray, arm: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """A whole replay's targets (n, 10) and (n, 6), checked and clamped once, for
        :meth:`step_to`."""
        hand = np.asarray(hand, dtype=float)
        n = self.hand.n_joints
        if hand.ndim != 2 or hand.shape[1] != n or not np.all(np.isfinite(hand)):
            raise FdmsError(f"hand targets must be (n, {n}) finite angles")
        if arm is not None:
            arm = np.asarray(arm, dtype=float)
            if arm.shape != (len(hand), len(ARM_JOINTS)) or not np.all(np.isfinite(arm)):
                raise FdmsError(f"arm targets must be ({len(hand)}, {len(ARM_JOINTS)}) finite")
            arm = np.clip(arm, self._arm_lo, self._arm_hi)
        return self.hand.clamp(hand), arm

    def step_to(self, hand: np.ndarray, arm: np.ndarray | None, n: int) -> None:
        """Set targets from :meth:`checked_targets` and step ``n`` times, in one lock:
        a replay's 100 Hz path, where checking each sample again would cost as much as
        the detectors."""
        with self._lock:
            self._apply_pending()  # older than these targets
            self.data.ctrl[self._hand_ctrl] = hand
            if arm is not None:
                self.data.ctrl[self._arm_ctrl] = arm
            self.step(n)

    def set_ee_target(self, pos: np.ndarray, quat_wxyz: np.ndarray) -> IKResult:
        """Move the palm to a world pose: mink IK from the current arm target.

        The IK (and mink's import) is set up on first use only.
        """
        from app.sim.ik import ArmIK

        if self._ik is None:
            self._ik = ArmIK()
        with self._lock:
            self._apply_pending()
            start = self.data.ctrl[self._arm_ctrl].copy()
        result = self._ik.solve(start, pos, quat_wxyz)
        self.set_arm_target(result.arm_q)
        return result

    # -- stepping --------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        with self._lock:
            self._apply_pending()
            every = max(1, int(round(DETECT_PERIOD / self.model.opt.timestep)))
            # MuJoCo steps each detector period in one call; the detectors look after
            # each period and after the last step.
            done = 0
            while done < n:
                chunk = min(every, n - done)
                mujoco.mj_step(self.model, self.data, nstep=chunk)
                done += chunk
                self.detector.update(self.data)
                for observe in self.observers:
                    observe(self.data)
            self._physics_seconds += n * self.model.opt.timestep
            self._publish()

    def run_for(self, seconds: float) -> None:
        self.step(int(round(seconds / self.model.opt.timestep)))

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _has_actuator(model: mujoco.MjModel, name: str) -> bool:
    try:
        model.actuator(name)
    except KeyError:
        return False
    return True

"""The simulation: one scene, servo targets in, physics stepped, state out.

Thread safety: every access to ``data`` goes through one lock, so the dashboard,
the stream pipeline and the physics thread can share a ``Simulation``. The physics
thread is a normal (non-daemon) thread joined by ``stop()``: a daemon thread still
inside ``mj_step`` at interpreter exit crashes the process.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from app.sim.grip import GripForce
from app.sim.model import START_KEY, load_model
from app.sim.tasks import TaskDetector, TaskStatus, make_detector
from hand_assets.ur3e import ARM_JOINTS
from synergies.errors import FdmsError
from synergies.hand import HAND

if TYPE_CHECKING:
    from app.sim.ik import ArmIK, IKResult

# In real-time mode physics advances in slices of this much simulated time, then the
# thread sleeps until the wall clock catches up.
REALTIME_SLICE = 0.01
# The task detectors look at the physics at 100 Hz (every 10 ms, the glove's rate) and
# after the last step of every ``step()`` call, not after every 2 ms step: they cost
# as much as the physics, and a drop, slip or press lasts far longer than 10 ms.
DETECT_PERIOD = 0.01


@dataclass(frozen=True)
class SimState:
    time: float
    hand_q: np.ndarray  # (10,) HAND order
    arm_q: np.ndarray  # (6,)
    hand_target: np.ndarray  # (10,)
    arm_target: np.ndarray  # (6,)
    xpos: np.ndarray  # (nbody, 3)
    xquat: np.ndarray  # (nbody, 4) w x y z
    contacts: tuple[tuple[str, str], ...]  # body-name pairs in contact
    task: TaskStatus
    realtime_factor: float | None


@dataclass(frozen=True)
class SimPoses:
    """What a viewer draws (and records) each frame: body poses, the joint angles (the
    dashboard's ghost hand rides on the simulated arm) and the task status. A subset of
    ``SimState``; above all it leaves out the contacts' body names, which cost more
    than the rest together and are neither drawn nor recorded."""

    time: float
    hand_q: np.ndarray  # (10,) HAND order
    arm_q: np.ndarray  # (6,)
    xpos: np.ndarray  # (nbody, 3)
    xquat: np.ndarray  # (nbody, 4) w x y z
    task: TaskStatus


class Simulation:
    def __init__(self, scene: str) -> None:
        self.scene = scene
        self.model = load_model(scene)
        self.data = mujoco.MjData(self.model)
        self._lock = threading.RLock()
        self._hand_ctrl = np.array([self.model.actuator(f"act_{n}").id for n in HAND.joints])
        self._arm_ctrl = np.array([self.model.actuator(f"act_{n}").id for n in ARM_JOINTS])
        self._hand_qadr = np.array([self.model.joint(n).qposadr[0] for n in HAND.joints])
        self._arm_qadr = np.array([self.model.joint(n).qposadr[0] for n in ARM_JOINTS])
        self._arm_lo = self.model.actuator_ctrlrange[self._arm_ctrl, 0].copy()
        self._arm_hi = self.model.actuator_ctrlrange[self._arm_ctrl, 1].copy()
        self.detector: TaskDetector = make_detector(scene, self.model)
        self._body_names = tuple(self.model.body(i).name for i in range(self.model.nbody))
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._realtime_factor: float | None = None
        self._ik: ArmIK | None = None
        # Called with the data wherever the task detectors look (every DETECT_PERIOD and
        # after each step() call's last step), after them: per-step analyses that are
        # not the task's success (grasp quality, probes). Keep them cheap, or sample.
        self.observers: list[Callable[[mujoco.MjData], None]] = []
        self.reset()

    # -- state -----------------------------------------------------------------
    def reset(self) -> None:
        """Back to the scene's start keyframe, servo targets at the keyframe pose."""
        with self._lock:
            key = self.model.key(START_KEY).id
            mujoco.mj_resetDataKeyframe(self.model, self.data, key)
            mujoco.mj_forward(self.model, self.data)
            self.detector.reset()
            self.detector.update(self.data)

    def mark_grasped(self) -> None:
        """The grasp phase ends now: the held object's drift counts from here."""
        with self._lock:
            self.detector.mark_grasped(self.data)

    def mark_manipulated(self) -> None:
        """The manipulation ends now: the final hold counts from here."""
        with self._lock:
            self.detector.mark_manipulated(self.data)

    def release_hand(self, joints: Sequence[int]) -> None:
        """Take the force away from these hand servos (HAND indices): their force range
        becomes zero, targets unchanged (the negative control of the grip: without the
        servos' force the object must be lost). Changes this simulation's model only."""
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
        """Actuator ids of the hand's joints, HAND order."""
        return self._hand_ctrl

    @property
    def arm_actuators(self) -> np.ndarray:
        """Actuator ids of the arm's joints, ARM_JOINTS order."""
        return self._arm_ctrl

    @property
    def task(self) -> TaskStatus:
        with self._lock:
            return self.detector.status()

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
            )

    def poses(self) -> SimPoses:
        """The light per-frame read for a 3D view: ~5 us, against ~140 us for
        ``snapshot`` with a dozen contacts (it builds one Python object per contact).

        Same lock, so the poses, arm angles and task status are of one physics step;
        the arrays are copies the caller may keep.
        """
        with self._lock:
            d = self.data
            return SimPoses(
                time=float(d.time),
                # Fancy indexing already copies.
                hand_q=d.qpos[self._hand_qadr],
                arm_q=d.qpos[self._arm_qadr],
                xpos=d.xpos.copy(),
                xquat=d.xquat.copy(),
                task=self.detector.status(),
            )

    # -- targets ---------------------------------------------------------------
    def set_hand_target(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        if q.shape != (HAND.n_joints,) or not np.all(np.isfinite(q)):
            raise FdmsError(
                f"hand target must be {HAND.n_joints} finite angles, got shape {q.shape}"
            )
        with self._lock:
            self.data.ctrl[self._hand_ctrl] = HAND.clamp(q)

    def set_arm_target(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        if q.shape != (len(ARM_JOINTS),) or not np.all(np.isfinite(q)):
            raise FdmsError(
                f"arm target must be {len(ARM_JOINTS)} finite angles, got shape {q.shape}"
            )
        with self._lock:
            self.data.ctrl[self._arm_ctrl] = np.clip(q, self._arm_lo, self._arm_hi)

    def checked_targets(
        self, hand: np.ndarray, arm: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """A whole replay's targets (n, 10) and (n, 6), checked and clamped once, for
        :meth:`step_to`."""
        hand = np.asarray(hand, dtype=float)
        if hand.ndim != 2 or hand.shape[1] != HAND.n_joints or not np.all(np.isfinite(hand)):
            raise FdmsError(f"hand targets must be (n, {HAND.n_joints}) finite angles")
        if arm is not None:
            arm = np.asarray(arm, dtype=float)
            if arm.shape != (len(hand), len(ARM_JOINTS)) or not np.all(np.isfinite(arm)):
                raise FdmsError(f"arm targets must be ({len(hand)}, {len(ARM_JOINTS)}) finite")
            arm = np.clip(arm, self._arm_lo, self._arm_hi)
        return HAND.clamp(hand), arm

    def step_to(self, hand: np.ndarray, arm: np.ndarray | None, n: int) -> None:
        """Set targets from :meth:`checked_targets` and step ``n`` times, in one lock:
        a replay's 100 Hz path, where checking each sample again would cost as much as
        the detectors."""
        with self._lock:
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
            start = self.data.ctrl[self._arm_ctrl].copy()
        result = self._ik.solve(start, pos, quat_wxyz)
        self.set_arm_target(result.arm_q)
        return result

    # -- stepping --------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        with self._lock:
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

    def run_for(self, seconds: float) -> None:
        self.step(int(round(seconds / self.model.opt.timestep)))

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self, realtime: bool = True) -> None:
        if self.running:
            return
        self._stop.clear()
        self._thread = threading.Thread(
            target=self._loop, args=(realtime,), name=f"sim-{self.scene}"
        )
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    def _loop(self, realtime: bool) -> None:
        steps = max(1, int(round(REALTIME_SLICE / self.model.opt.timestep)))
        wall0 = time.perf_counter()
        sim0 = self.data.time
        while not self._stop.is_set():
            self.step(steps)
            wall = time.perf_counter() - wall0
            simulated = self.data.time - sim0
            if wall > 0:
                self._realtime_factor = simulated / wall
            if realtime:
                ahead = simulated - wall
                if ahead > 0:
                    self._stop.wait(ahead)

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

"""Arm driving for the Arm panel: end-effector targets solved by the simulation's IK.

An IK solve takes tens of milliseconds while a gizmo drag sends many poses per second,
so requests are coalesced: a worker thread always solves the *latest* requested pose
and drops the ones it did not get to. The worker is joined on ``stop()``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import mujoco
import numpy as np

JOG_STEP_M = 0.01


@dataclass(frozen=True)
class EETarget:
    position: np.ndarray  # (3,) world, m
    wxyz: np.ndarray  # (4,)


class ArmDriver:
    def __init__(self, sim: object, ee_body: str = "palm") -> None:
        self._sim = sim
        model = sim.model  # type: ignore[attr-defined]
        self._ee_body = model.body(ee_body).id
        key = model.key("start").id
        arm_qadr = [model.joint(n).qposadr[0] for n in _arm_joints()]
        self.home_q = np.array(model.key_qpos[key][arm_qadr], dtype=float)
        # Where Home puts the palm: forward kinematics of the start keyframe.
        data = mujoco.MjData(model)
        data.qpos[:] = model.key_qpos[key]
        mujoco.mj_kinematics(model, data)
        self.home_pose = EETarget(data.xpos[self._ee_body].copy(), data.xquat[self._ee_body].copy())
        self._cond = threading.Condition()
        self._pending: EETarget | None = None
        self._stop = False
        self.last_target: EETarget | None = None
        self.last_error: str | None = None
        self.solves = 0
        self._thread = threading.Thread(target=self._run, name="fdms-arm-ik")
        self._thread.start()

    def ee_pose(self) -> EETarget:
        """The end effector's current simulated pose."""
        state = self._sim.snapshot()  # type: ignore[attr-defined]
        return EETarget(state.xpos[self._ee_body].copy(), state.xquat[self._ee_body].copy())

    def request(self, position: np.ndarray, wxyz: np.ndarray) -> None:
        target = EETarget(np.asarray(position, dtype=float), np.asarray(wxyz, dtype=float))
        with self._cond:
            self._pending = target
            self.last_target = target
            self._cond.notify()

    def jog(self, delta: np.ndarray) -> EETarget:
        base = self.last_target or self.ee_pose()
        self.request(base.position + np.asarray(delta, dtype=float), base.wxyz)
        assert self.last_target is not None
        return self.last_target

    def home(self) -> EETarget:
        with self._cond:
            self._pending = None
            self.last_target = None
        self._sim.set_arm_target(self.home_q)  # type: ignore[attr-defined]
        return self.home_pose

    def stop(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._thread.join()

    def _run(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._stop or self._pending is not None)
                if self._stop:
                    return
                target, self._pending = self._pending, None
            assert target is not None
            try:
                result = self._sim.set_ee_target(target.position, target.wxyz)  # type: ignore[attr-defined]
                self.solves += 1
                self.last_error = (
                    None if getattr(result, "converged", True) else "target out of reach"
                )
            except Exception as err:  # a bad pose must not kill the worker
                self.last_error = str(err)


def _arm_joints() -> tuple[str, ...]:
    from hand_assets.ur3e import ARM_JOINTS

    return tuple(ARM_JOINTS)

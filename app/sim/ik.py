"""End-effector targets for the arm, solved with mink (differential IK on MuJoCo).

The IK runs on the hand+arm model alone (no task objects), with the hand's joints
frozen, so only the six arm joints move; the result is handed to the arm's servos.
"""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from app.sim.model import hand_arm_path
from hand_assets.ur3e import ARM_JOINTS


@dataclass(frozen=True)
class IKResult:
    arm_q: np.ndarray  # (6,)
    position_error: float  # m
    orientation_error: float  # rad
    converged: bool


class ArmIK:
    """Solve the six arm angles that put a frame (default: the palm) at a pose."""

    def __init__(self, frame: str = "palm", frame_type: str = "body") -> None:
        self.model = mujoco.MjModel.from_xml_path(str(hand_arm_path()))
        self.configuration = mink.Configuration(self.model)
        self.arm_qadr = np.array([self.model.joint(n).qposadr[0] for n in ARM_JOINTS])
        arm_dofs = {int(self.model.joint(n).dofadr[0]) for n in ARM_JOINTS}
        frozen = [i for i in range(self.model.nv) if i not in arm_dofs]
        self.task = mink.FrameTask(frame, frame_type, position_cost=1.0, orientation_cost=0.5)
        self.posture = mink.PostureTask(self.model, cost=1e-3)
        self.constraints = [mink.DofFreezingTask(self.model, dof_indices=frozen)]
        self.limits = [mink.ConfigurationLimit(self.model)]

    def solve(
        self,
        start_arm_q: np.ndarray,
        pos: np.ndarray,
        quat_wxyz: np.ndarray,
        *,
        iterations: int = 200,
        tolerance: float = 1e-4,
    ) -> IKResult:
        q = self.model.qpos0.copy()
        q[self.arm_qadr] = start_arm_q
        self.configuration.update(q)
        self.posture.set_target_from_configuration(self.configuration)
        target = mink.SE3.from_rotation_and_translation(
            mink.SO3(np.asarray(quat_wxyz, dtype=float) / np.linalg.norm(quat_wxyz)),
            np.asarray(pos, dtype=float),
        )
        self.task.set_target(target)
        dt = 0.02
        error = np.full(6, np.inf)
        for _ in range(iterations):
            velocity = mink.solve_ik(
                self.configuration,
                [self.task, self.posture],
                dt,
                "daqp",
                damping=1e-3,
                limits=self.limits,
                constraints=self.constraints,
            )
            self.configuration.integrate_inplace(velocity, dt)
            error = self.task.compute_error(self.configuration)
            if np.linalg.norm(error[:3]) < tolerance and np.linalg.norm(error[3:]) < 10 * tolerance:
                break
        pos_err = float(np.linalg.norm(error[:3]))
        rot_err = float(np.linalg.norm(error[3:]))
        return IKResult(
            self.configuration.q[self.arm_qadr].copy(),
            pos_err,
            rot_err,
            pos_err < 10 * tolerance and rot_err < 100 * tolerance,
        )

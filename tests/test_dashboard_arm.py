"""The Arm panel's driver: coalesced end-effector requests solved by the simulation's IK."""

from __future__ import annotations

import threading

import numpy as np

from app.dashboard.arm import ArmDriver
from app.sim.simulation import Simulation


def test_jog_moves_the_arm_target_and_home_restores_it() -> None:
    sim = Simulation("bare")
    arm = ArmDriver(sim)
    try:
        start = sim.snapshot().arm_target.copy()
        np.testing.assert_allclose(start, arm.home_q)
        palm = arm.ee_pose()
        solved = threading.Event()
        original = sim.set_ee_target

        def solve_and_flag(pos: np.ndarray, quat: np.ndarray) -> object:
            result = original(pos, quat)
            solved.set()
            return result

        sim.set_ee_target = solve_and_flag  # type: ignore[method-assign]
        target = arm.jog(np.array([0.0, 0.0, 0.03]))
        np.testing.assert_allclose(target.position, palm.position + [0, 0, 0.03])
        assert solved.wait(120)
        assert arm.last_error is None
        assert np.abs(sim.snapshot().arm_target - start).max() > 1e-3
        # The solved arm angles put the palm 3 cm higher (forward kinematics check).
        sim.data.qpos[[sim.model.joint(n).qposadr[0] for n in _arm()]] = sim.snapshot().arm_target
        import mujoco

        mujoco.mj_kinematics(sim.model, sim.data)
        np.testing.assert_allclose(
            sim.data.xpos[sim.model.body("palm").id], target.position, atol=2e-3
        )
        home = arm.home()
        np.testing.assert_allclose(sim.snapshot().arm_target, arm.home_q)
        np.testing.assert_allclose(home.position, palm.position, atol=1e-9)  # sim at its keyframe
    finally:
        arm.stop()


def _arm() -> tuple[str, ...]:
    from hand_assets.ur3e import ARM_JOINTS

    return tuple(ARM_JOINTS)

"""Task detectors, both ways: demonstrations succeed, broken ones fail.

The demonstrations are whole tasks with the arm (reach, grasp, lift, manipulate,
hold); success is the task signal and the object still held.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from app.sim.posture_sequence import replay_postures, run_demo
from app.sim.simulation import Simulation
from app.sim.tasks import ScissorsDetector, SwitchDetector
from hand_assets import scissors as scissors_asset
from synergies.datasets.controls import broken_demo
from synergies.datasets.demos import EVAL_COUNT, load_demo
from synergies.errors import FdmsError
from synergies.hand import HAND

TASK_SCENES = ("switch", "scissors", "spray", "pen")
HOLD_TASKS = TASK_SCENES


@pytest.mark.parametrize("task", HOLD_TASKS)
def test_raw_demos_succeed_nine_in_ten_and_broken_ones_never(task: str) -> None:
    names = [f"{task}-eval-{i}" for i in range(EVAL_COUNT)]
    raw = [run_demo(task, load_demo(name)) for name in names]
    broken = [run_demo(task, broken_demo(name)) for name in names]
    assert sum(s.success for s in raw) >= 9, [s.cause for s in raw]
    assert not any(s.success for s in broken), [s.cause for s in broken]
    # The broken ones keep the object but do not do the task.
    assert {s.cause for s in broken} <= {"not_actuated", "slipped"}


def test_switch_status_text_and_detail() -> None:
    status = run_demo("switch", load_demo("switch-eval-0"))
    assert status.text == "switch pressed ✓ · held"
    assert status.cause == "ok" and status.detail["hold"] == "held"
    assert status.detail["max_travel_fraction"] >= 0.9


def test_holding_the_keyframe_does_nothing() -> None:
    for task in TASK_SCENES:
        sim = Simulation(task)
        sim.run_for(1.0)
        assert not sim.task.success
        assert sim.warnings() == {}


def _sweep(
    sim: Simulation, moving: tuple[int, ...], low: float, high: float, cycles: int = 2
) -> None:
    start = sim.model.key_ctrl[0][:10].copy()
    for _ in range(cycles):
        for value in (low, high):
            target = start.copy()
            target[list(moving)] = value
            for k in range(1, 201):
                sim.set_hand_target(start + (target - start) * k / 200)
                sim.step(1)
            start = target


def test_thumb_alone_cannot_open_the_scissors_past_the_threshold_with_margin() -> None:
    sim = Simulation("scissors")
    thumb_mcp = HAND.joint_index("thumb_mcp")
    _sweep(sim, (thumb_mcp,), float(HAND.lower[thumb_mcp]), 0.6)
    status = sim.task
    assert status.detail["cycles"] == 0
    assert status.detail["max_angle"] < scissors_asset.OPEN_ANGLE - 0.05


def _lift(model: mujoco.MjModel, data: mujoco.MjData, joint: str, dz: float) -> None:
    data.qpos[model.joint(joint).qposadr[0] + 2] += dz
    mujoco.mj_forward(model, data)


def test_scissors_detector_counts_cycles_and_needs_the_scissors_held() -> None:
    sim = Simulation("scissors")
    detector = ScissorsDetector(sim.model)
    data = mujoco.MjData(sim.model)
    mujoco.mj_resetDataKeyframe(sim.model, data, 0)
    mujoco.mj_forward(sim.model, data)
    hinge = sim.model.joint("scissors_hinge").qposadr[0]
    for angle in [0.0, 0.35, 0.2, 0.05, 0.35, 0.05, 0.25, 0.0, 0.35, 0.0]:
        data.qpos[hinge] = angle
        detector.update(data)
    status = detector.status()
    # Three cycles on the stand: the task signal, but the scissors were never lifted.
    assert status.detail["cycles"] == 3 and status.cause == "not_grasped"
    _lift(sim.model, data, "scissors_free", 0.1)
    detector.update(data)
    # Lifted with the signal, but success needs 1 s of hold after it.
    assert detector.status().cause == "not_held"
    assert detector.status().detail["hold"] == "held"
    _lift(sim.model, data, "scissors_free", -0.1)  # back on the stand: a drop
    detector.update(data)
    assert not detector.status().success and detector.status().cause == "dropped"
    # A teleported object is in no grip (test_hold_rules.py has the grip's rules).


def test_switch_detector_latches_at_ninety_percent_travel() -> None:
    sim = Simulation("switch")
    detector = SwitchDetector(sim.model)
    data = mujoco.MjData(sim.model)
    mujoco.mj_resetDataKeyframe(sim.model, data, 0)
    mujoco.mj_forward(sim.model, data)
    adr = sim.model.joint("switch_button").qposadr[0]
    travel = float(sim.model.joint("switch_button").range[1])
    detector.update(data)  # on the pedestal: where a lift counts from
    _lift(sim.model, data, "switch_free", 0.1)
    data.qpos[adr] = 0.89 * travel
    detector.update(data)
    assert not detector.status().success and detector.status().cause == "not_actuated"
    data.qpos[adr] = 0.91 * travel
    detector.update(data)
    data.qpos[adr] = 0.0
    detector.update(data)
    status = detector.status()
    assert status.cause == "not_held"  # the signal, not yet the 1 s hold
    assert status.text.startswith("switch pressed ✓")
    # Floating 10 cm up with no hand on it is no grip: out of it after 0.1 s.
    for _ in range(11):
        data.time += 0.01
        detector.update(data)
    assert detector.status().cause == "dropped"


def test_replay_rejects_malformed_sequences() -> None:
    sim = Simulation("switch")
    with pytest.raises(FdmsError):
        replay_postures(sim, np.arange(3) * 0.01, np.zeros((3, 9)))
    with pytest.raises(FdmsError):
        replay_postures(sim, np.zeros(3), np.zeros((3, 10)))

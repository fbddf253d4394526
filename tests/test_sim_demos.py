"""Embedded demonstrations: names, shapes, limits, determinism, start at the keyframe."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from app.sim.model import load_model
from synergies.datasets.controls import broken_demo, grasp_only_demo, loosened_demo
from synergies.datasets.demos import LIFT_HEIGHT, demo_names, load_demo, manipulate_span
from synergies.errors import UnknownNameError
from synergies.hand import HAND


def test_names_cover_ten_train_and_ten_eval_per_task() -> None:
    names = demo_names()
    for task in ("switch", "scissors", "spray", "pen"):
        for split in ("train", "eval"):
            assert [n for n in names if n.startswith(f"{task}-{split}-")] == [
                f"{task}-{split}-{i}" for i in range(10)
            ]


@pytest.mark.parametrize("name", demo_names())
def test_demo_is_a_100hz_trajectory_within_the_joint_limits(name: str) -> None:
    demo = load_demo(name)
    assert demo.postures.shape == (len(demo.t), HAND.n_joints)
    np.testing.assert_allclose(np.diff(demo.t), 0.01)
    assert np.all(demo.postures >= HAND.lower - 1e-12) and np.all(
        demo.postures <= HAND.upper + 1e-12
    )
    indices = [i for _, i in demo.phases]
    assert indices == sorted(indices) and indices[0] == 0 and indices[-1] < len(demo.t)
    # Human-like: no jumps between samples (finger joints stay under 6 rad/s).
    assert np.max(np.abs(np.diff(demo.postures, axis=0))) < 0.06


@pytest.mark.parametrize("task", ["switch", "scissors", "spray", "pen"])
def test_demos_start_at_their_scene_keyframe(task: str) -> None:
    key_hand = load_model(task).key_ctrl[0][:10]
    for name in demo_names():
        if name.startswith(f"{task}-"):
            np.testing.assert_allclose(load_demo(name).postures[0], key_hand, atol=1e-9)


def test_demos_are_deterministic_and_vary_between_names() -> None:
    a, b = load_demo("switch-eval-0"), load_demo("switch-eval-0")
    np.testing.assert_array_equal(a.postures, b.postures)
    c = load_demo("switch-eval-1")
    assert len(a.t) != len(c.t) or not np.allclose(a.postures, c.postures)


def test_switch_phases_and_broken_variant_hold_the_thumb() -> None:
    demo = load_demo("switch-train-3")
    assert [p for p, _ in demo.phases] == ["reach", "grasp", "lift", "press", "hold"]
    broken = broken_demo(demo.name)
    thumb = list(HAND.finger_joint_indices("thumb"))
    assert np.ptp(broken.postures[:, thumb], axis=0).max() == 0
    others = [i for i in range(10) if i not in thumb]
    np.testing.assert_array_equal(broken.postures[:, others], demo.postures[:, others])


def test_scissors_broken_variant_holds_index_and_middle() -> None:
    broken = broken_demo("scissors-eval-2")
    held = list(HAND.finger_joint_indices("index") + HAND.finger_joint_indices("middle"))
    assert np.ptp(broken.postures[:, held], axis=0).max() == 0


def test_the_scissors_are_reached_from_the_open_hand_above_them() -> None:
    """Issue 17 point 5: the scissors start on their stand, the hand open 7 cm above
    them (no contact); the demonstration shapes the hand for the forks, comes down,
    grasps, lifts, opens and closes them three times and holds."""
    from hand_assets.scenes import OPEN_HAND, SCISSORS_IN_FORKS
    from synergies.datasets.demos import SCISSORS_IN_FORKS as DEMO_IN_FORKS

    np.testing.assert_array_equal(DEMO_IN_FORKS, SCISSORS_IN_FORKS[:6])
    model = load_model("scissors")
    np.testing.assert_allclose(model.key_ctrl[0][:10], OPEN_HAND)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    tool = {model.body("scissors_thumb_piece").id, model.body("scissors_finger_piece").id}
    palm = model.body("palm").id
    hand = {b for b in range(model.nbody) if b == palm or model.body_parentid[b] >= palm}
    for c in data.contact[: data.ncon]:
        pair = {int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])}
        assert not (pair & tool and pair & hand)
    for name in ("scissors-eval-3", "scissors-train-7"):
        demo = load_demo(name)
        assert [p for p, _ in demo.phases] == [
            "reach", "grasp", "lift", "cycle1", "cycle2", "cycle3", "hold"
        ]  # fmt: skip
        grasp = dict(demo.phases)["grasp"]
        np.testing.assert_allclose(demo.arm_path[grasp], [0.0, 0.0, -0.07])
        # Shaped for the forks as the hand comes down (the demo's human variability).
        np.testing.assert_allclose(demo.postures[grasp, :6], SCISSORS_IN_FORKS[:6], atol=0.1)


def test_unknown_demo_lists_valid_names() -> None:
    with pytest.raises(UnknownNameError, match="switch-train-0"):
        load_demo("switch-train-99")


def test_spray_and_pen_broken_variants_hold_index_and_thumb() -> None:
    spray = broken_demo("spray-eval-0")
    assert np.ptp(spray.postures[:, list(HAND.finger_joint_indices("index"))], axis=0).max() == 0
    pen = broken_demo("pen-eval-0")
    assert np.ptp(pen.postures[:, list(HAND.finger_joint_indices("thumb"))], axis=0).max() == 0
    assert [p for p, _ in load_demo("spray-eval-0").phases] == [
        "reach", "grasp", "lift", "pull", "hold"
    ]  # fmt: skip
    assert [p for p, _ in load_demo("pen-eval-0").phases] == [
        "reach", "grasp", "lift", "click", "hold"
    ]  # fmt: skip


@pytest.mark.parametrize("task", ["switch", "scissors", "spray", "pen"])
def test_demos_carry_an_arm_path_that_lifts_the_object_and_holds_it(task: str) -> None:
    demo = load_demo(f"{task}-eval-4")
    path = demo.arm_path
    assert path.shape == (len(demo.t), 3)
    np.testing.assert_array_equal(path[0], 0.0)
    phases = dict(demo.phases)
    # Still while grasping, up by LIFT_HEIGHT by the manipulation, then still.
    lift, end = phases["lift"], phases["hold"]
    assert np.all(path[phases["grasp"] : lift] == path[lift - 1])
    np.testing.assert_allclose(path[lift:end, 2].max() - path[lift - 1, 2], LIFT_HEIGHT)
    assert np.all(path[end:] == path[end])
    assert demo.t[-1] - demo.t[end] >= 1.0  # the hold phase lasts a second at least
    assert np.max(np.abs(np.diff(path, axis=0))) < 0.003  # smooth: < 0.3 m/s


def test_loosened_demo_opens_only_the_holding_fingers_from_the_manipulation_on() -> None:
    demo = load_demo("switch-eval-1")
    loose = loosened_demo(demo.name)
    begin, _ = manipulate_span(demo)
    fingers = [i for i in range(10) if i not in HAND.finger_joint_indices("thumb")]
    np.testing.assert_array_equal(loose.postures[:begin], demo.postures[:begin])
    np.testing.assert_allclose(
        loose.postures[begin:, fingers], HAND.clamp(demo.postures[begin:] - 0.3)[:, fingers]
    )
    thumb = list(HAND.finger_joint_indices("thumb"))
    np.testing.assert_array_equal(loose.postures[:, thumb], demo.postures[:, thumb])
    np.testing.assert_array_equal(loose.arm_path, demo.arm_path)


def test_grasp_only_demo_freezes_every_digit_from_the_manipulation_on() -> None:
    demo = load_demo("scissors-eval-0")
    still = grasp_only_demo(demo.name)
    begin, _ = manipulate_span(demo)
    np.testing.assert_array_equal(still.postures[:begin], demo.postures[:begin])
    assert np.ptp(still.postures[begin:], axis=0).max() == 0

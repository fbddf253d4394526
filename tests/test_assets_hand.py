"""hand_assets: generated files are current, and the MJCF agrees with synergies.hand."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from app.sim.model import ASSET_DIR, SCENES, hand_arm_path, load_model
from hand_assets import hand as hand_spec
from hand_assets.generate import generated_files
from hand_assets.ur3e import ARM_JOINTS, DH
from synergies.hand import HAND


@pytest.fixture(scope="module")
def hand_arm() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(hand_arm_path()))


def test_committed_files_equal_a_fresh_generation() -> None:
    files = generated_files()
    assert set(files) >= {"hand_arm.xml", *(f"scene_{s}.xml" for s in SCENES)}
    stale = [name for name, text in files.items() if (ASSET_DIR / name).read_text() != text]
    assert stale == [], f"run `python -m hand_assets.generate`; stale: {stale}"


def test_hand_joints_order_and_limits_equal_the_hand_description(hand_arm: mujoco.MjModel) -> None:
    hinge_names = [hand_arm.joint(i).name for i in range(hand_arm.njnt)]
    actuated = [n for n in hinge_names if n in HAND.joints]
    assert actuated == list(HAND.joints)
    for i, name in enumerate(HAND.joints):
        joint = hand_arm.joint(name)
        assert joint.limited[0] == 1
        np.testing.assert_allclose(joint.range, [HAND.lower[i], HAND.upper[i]], atol=1e-6)


def test_hand_actuators_come_first_in_hand_order_with_matching_ctrlrange(
    hand_arm: mujoco.MjModel,
) -> None:
    for i, name in enumerate(HAND.joints):
        actuator = hand_arm.actuator(i)
        assert actuator.name == f"act_{name}"
        assert hand_arm.joint(actuator.trnid[0]).name == name
        np.testing.assert_allclose(actuator.ctrlrange, [HAND.lower[i], HAND.upper[i]], atol=1e-6)
        # Literal figures from hand_assets/README.md ("Servo force").
        limit = 0.4 if name.startswith("thumb") else 0.1
        np.testing.assert_allclose(actuator.forcerange, [-limit, limit])
        assert actuator.gainprm[0] == pytest.approx(hand_spec.KP)
    assert [hand_arm.actuator(10 + i).name for i in range(6)] == [f"act_{n}" for n in ARM_JOINTS]


def test_physics_options_are_the_ones_that_held_up(hand_arm: mujoco.MjModel) -> None:
    opt = hand_arm.opt
    assert opt.timestep == pytest.approx(0.002)
    assert opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert opt.impratio == pytest.approx(10)
    assert 'angle="radian"' in hand_arm_path().read_text()


@pytest.mark.parametrize("scene", list(SCENES))
def test_visual_and_collision_geoms_are_kept_apart(scene: str) -> None:
    model = load_model(scene)
    for i in range(model.ngeom):
        group, contype, conaffinity = (
            model.geom_group[i],
            model.geom_contype[i],
            model.geom_conaffinity[i],
        )
        # Static world geoms (floor, table, bases) are both seen and touched.
        if group == 2 and model.geom_bodyid[i] != 0:
            assert contype == 0 and conaffinity == 0, model.geom(i).name
        if contype or conaffinity:
            assert group in (2, 3), model.geom(i).name
    assert model.nkey == 1 and model.key(0).name == "start"


def test_hand_has_adult_proportions(hand_arm: mujoco.MjModel) -> None:
    data = mujoco.MjData(hand_arm)
    mujoco.mj_kinematics(hand_arm, data)
    length = np.linalg.norm(data.site("middle_tip").xpos - data.site("wrist").xpos)
    assert 0.18 <= length <= 0.20


def _dh_flange(q: np.ndarray) -> np.ndarray:
    """Independent DH forward kinematics: base -> flange homogeneous transform."""
    transform = np.eye(4)
    for theta, row in zip(q, DH, strict=True):
        ct, st = math.cos(theta), math.sin(theta)
        ca, sa = math.cos(row.alpha), math.sin(row.alpha)
        step = np.array(
            [
                [ct, -st * ca, st * sa, row.a * ct],
                [st, ct * ca, -ct * sa, row.a * st],
                [0, sa, ca, row.d],
                [0, 0, 0, 1],
            ]
        )
        transform = transform @ step
    return transform


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_arm_kinematics_equal_the_published_dh_chain(hand_arm: mujoco.MjModel, seed: int) -> None:
    q = np.random.default_rng(seed).uniform(-math.pi, math.pi, 6)
    data = mujoco.MjData(hand_arm)
    for name, value in zip(ARM_JOINTS, q, strict=True):
        data.joint(name).qpos[0] = value
    mujoco.mj_kinematics(hand_arm, data)
    expected = _dh_flange(q)
    flange = data.body("tool_flange")
    base = data.body("ur3e_base").xpos
    np.testing.assert_allclose(flange.xpos - base, expected[:3, 3], atol=1e-6)
    np.testing.assert_allclose(flange.xmat.reshape(3, 3), expected[:3, :3], atol=1e-6)


def test_dip_follows_pip_through_the_coupling(hand_arm: mujoco.MjModel) -> None:
    data = mujoco.MjData(hand_arm)
    data.ctrl[HAND.joint_index("index_pip")] = 1.2
    data.ctrl[HAND.joint_index("thumb_mcp")] = 0.8
    data.ctrl[10:] = 0
    for _ in range(500):
        mujoco.mj_step(hand_arm, data)
    pip, dip = data.joint("index_pip").qpos[0], data.joint("index_dip").qpos[0]
    assert dip == pytest.approx(pip / hand_spec.PIP_DIP_RATIO, abs=0.02)
    mcp, ip = data.joint("thumb_mcp").qpos[0], data.joint("thumb_ip").qpos[0]
    assert ip == pytest.approx(mcp / hand_spec.THUMB_IP_RATIO, abs=0.02)

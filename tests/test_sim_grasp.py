"""Grasp analysis of MuJoCo contacts (app/sim/grasp.py) on small models of its own.

Three upright capsule fingertips (bodies ``thumb_tip``, ``index_tip``, ``middle_tip`` under a
``palm``, each on a slide joint toward the centre) press on a free ball at its equator
120 degrees apart: the symmetric three-finger grasp of tests/test_grasp_math.py, now
from ``MjData``. Known from the geometry: the contact points at R - depth / 2 from the
ball's centre, the normals radial, mu the geoms' 0.5, the torque scale the solid
ball's radius of gyration sqrt(3/5) R.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from app.sim import grasp_math as gm
from app.sim.grasp import GraspAnalyzer, GraspObserver

RADIUS, TIP, DEPTH, MU = 0.03, 0.01, 0.0005, 0.5
NAMES = ("thumb", "index", "middle")


def directions(n: int) -> np.ndarray:
    angles = 2 * np.pi * np.arange(n) / 3
    return np.column_stack([np.cos(angles), np.sin(angles), np.zeros(n)])


def ball_grasp(
    fingers: int = 3,
    *,
    object_first: bool = False,
    rotation: np.ndarray | None = None,
    shift: tuple[float, float, float] = (0.0, 0.0, 0.0),
    gravity: bool = True,
    actuated: bool = False,
) -> mujoco.MjModel:
    """``object_first``: the ball's body (and geom) before the hand's, so MuJoCo makes it
    each contact's geom1 instead of geom2 (the normals and forces flip)."""
    rot = np.eye(3) if rotation is None else rotation
    x, y, z, w = Rotation.from_matrix(rot).as_quat()
    pose = f'pos="{shift[0]} {shift[1]} {shift[2]}" quat="{w} {x} {y} {z}"'
    tips, actuators = [], []
    for name, u in zip(NAMES[:fingers], directions(fingers), strict=True):
        c = (RADIUS + TIP - DEPTH) * u
        tips.append(
            f'<body name="{name}_tip" pos="{c[0]} {c[1]} {c[2]}">'
            f'<joint name="{name}_slide" type="slide" axis="{-u[0]} {-u[1]} {-u[2]}" damping="5"/>'
            f'<geom type="capsule" size="{TIP} 0.02" friction="{MU} 0.005 0.0001" mass="0.01"/>'
            "</body>"
        )
        actuators.append(f'<position joint="{name}_slide" kp="2000" ctrlrange="0 0.01"/>')
    palm = (
        f'<body name="palm" {pose}><geom type="box" size="0.005 0.005 0.005" '
        f'pos="0 0 -0.05" contype="0" conaffinity="0"/>{"".join(tips)}</body>'
    )
    ball = (
        f'<body name="ball" {pose}><freejoint/>'
        f'<geom type="sphere" size="{RADIUS}" mass="0.1" friction="{MU} 0.005 0.0001"/></body>'
    )
    world = ball + palm if object_first else palm + ball
    g = "0 0 -9.81" if gravity else "0 0 0"
    return mujoco.MjModel.from_xml_string(
        f'<mujoco><option gravity="{g}" timestep="0.001" cone="elliptic" impratio="10"/>'
        f"<worldbody>{world}</worldbody>"
        f"<actuator>{''.join(actuators) if actuated else ''}</actuator></mujoco>"
    )


def forward(model: mujoco.MjModel) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return data


@pytest.mark.parametrize("object_first", [False, True])
def test_contacts_in_the_object_frame(object_first: bool) -> None:
    model = ball_grasp(object_first=object_first)
    analyzer = GraspAnalyzer(model, "ball")
    assert analyzer.torque_scale_m == pytest.approx(math.sqrt(0.6) * RADIUS, rel=1e-9)
    contacts = analyzer.read(forward(model))
    assert contacts.count == 3
    u = directions(3)
    assert np.allclose(contacts.points, (RADIUS - DEPTH / 2) * u, atol=1e-9)
    assert np.allclose(contacts.frames[:, 0], -u, atol=1e-9)  # into the ball
    assert np.allclose(contacts.mu, MU)
    assert sorted(contacts.digits.tolist()) == [1, 2, 3]
    # Pushing, not pulling: every normal force positive.
    assert np.all(contacts.forces[:, 0] > 0)


def test_epsilon_of_the_ball_grasp_is_the_analytic_grasp() -> None:
    model = ball_grasp()
    analyzer = GraspAnalyzer(model, "ball", volume=True)
    sample = analyzer.sample(forward(model))
    u = directions(3)
    frames = gm.tangent_frames(-u)  # the analyzer's tangents, in the object frame
    wrenches = gm.primitive_wrenches(
        (RADIUS - DEPTH / 2) * u, frames, np.full(3, MU), math.sqrt(0.6) * RADIUS
    )
    expected = gm.wrench_space_quality(wrenches)
    assert expected.force_closure and sample.force_closure
    assert sample.epsilon == pytest.approx(expected.epsilon, abs=1e-6)
    assert sample.volume == pytest.approx(expected.volume, rel=1e-6)
    assert sample.contacts == 3 and sample.digits == 3


def test_a_finger_removed_loses_force_closure() -> None:
    model = ball_grasp(fingers=2)
    sample = GraspAnalyzer(model, "ball", volume=True).sample(forward(model))
    assert sample.contacts == 2
    assert sample.epsilon == 0.0 and not sample.force_closure


@pytest.mark.parametrize("object_first", [False, True])
def test_invariant_to_the_object_pose(object_first: bool) -> None:
    base = GraspAnalyzer(ball_grasp(gravity=False), "ball", volume=True)
    reference = base.sample(forward(base.model))
    for seed in range(4):
        rot = Rotation.random(random_state=seed).as_matrix()
        model = ball_grasp(
            object_first=object_first, rotation=rot, shift=(0.1 * seed, -0.2, 0.3), gravity=False
        )
        sample = GraspAnalyzer(model, "ball", volume=True).sample(forward(model))
        assert sample.force_closure
        assert sample.epsilon == pytest.approx(reference.epsilon, abs=1e-6)
        assert sample.volume == pytest.approx(reference.volume, rel=1e-6)
        assert sample.grip_force_n == pytest.approx(reference.grip_force_n, rel=1e-6)
        assert sample.slip_margin == pytest.approx(reference.slip_margin, abs=1e-6)


def test_a_still_grip_carries_the_weight_by_friction() -> None:
    model = ball_grasp(actuated=True)
    data = mujoco.MjData(model)
    data.ctrl[:] = 0.002  # squeeze: each tip 2 mm further in
    for _ in range(1500):
        mujoco.mj_step(model, data)
    analyzer = GraspAnalyzer(model, "ball")
    sample = analyzer.sample(data)
    assert sample.weight_share == pytest.approx(1.0, abs=0.02)
    # Horizontal squeeze, vertical load: the tips' friction carries it, below the cone.
    assert 0.0 < sample.slip_margin < 1.0
    assert sample.grip_force_n > analyzer.weight_n / MU
    assert np.allclose(sample.net_wrench[:2], 0.0, atol=0.02 * analyzer.weight_n)


def test_hand_jacobian_along_the_slides() -> None:
    model = ball_grasp()
    data = forward(model)
    analyzer = GraspAnalyzer(model, "ball")
    assert analyzer.hand_joints == tuple(f"{n}_slide" for n in NAMES)
    jac = analyzer.hand_jacobian(data)
    assert jac.shape == (9, 3)
    # Each slide moves its own tip straight into the ball: +1 along that contact's
    # normal, nothing tangential, nothing at the other contacts.
    order = analyzer.read(data).digits - 1  # contact k is on finger order[k]
    expected = np.zeros((9, 3))
    for k, finger in enumerate(order):
        expected[3 * k, finger] = 1.0
    assert np.allclose(jac, expected, atol=1e-9)


def test_observer_samples_at_its_rate() -> None:
    model = ball_grasp(gravity=False)
    data = mujoco.MjData(model)
    analyzer = GraspAnalyzer(model, "ball")
    for rate, expected in ((100.0, 100), (30.0, 30)):
        mujoco.mj_resetData(model, data)
        samples: list = []
        observer = GraspObserver(analyzer, samples.append, rate)
        for _ in range(1000):  # 1 s, looked at after every 1 ms step
            mujoco.mj_step(model, data)
            observer(data)
        assert abs(len(samples) - expected) <= 1
        gaps = np.diff([s.time for s in samples])
        assert gaps.min() >= 1 / rate - 1.5e-3
    with pytest.raises(ValueError):
        GraspObserver(analyzer, samples.append, 0.0)


def test_observer_after_a_reset_and_when_inactive() -> None:
    model = ball_grasp(gravity=False)
    data = mujoco.MjData(model)
    analyzer = GraspAnalyzer(model, "ball")
    copies: list = []
    active = [True]
    observer = GraspObserver(
        analyzer, copies.append, 100.0, analyse=False, active=lambda: active[0]
    )
    for _ in range(500):
        mujoco.mj_step(model, data)
        observer(data)
    assert abs(len(copies) - 50) <= 1 and copies[-1].count == 3  # ContactSets, not samples
    # Time goes back (a scene reset): sampling resumes at once, no burst.
    mujoco.mj_resetData(model, data)
    before = len(copies)
    for _ in range(100):
        mujoco.mj_step(model, data)
        observer(data)
    assert abs(len(copies) - before - 10) <= 1
    assert copies[before].time <= 0.002
    active[0] = False
    for _ in range(100):
        mujoco.mj_step(model, data)
        observer(data)
    assert len(copies) - before <= 11

"""Which contacts the hand's actuation can press (app/sim/actuation.py), and the grasp's
epsilon of those contacts alone (``GraspSample.epsilon_actuated``).

On the three-finger ball grasp of tests/test_sim_grasp.py (each fingertip on a slide
joint with a position servo) and on the paper hand of the task scenes (servoed MCP/PIP
joints, the DIP joints coupled to the PIPs by joint equalities).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from test_sim_grasp import ball_grasp, forward

from app.sim.actuation import HandActuation
from app.sim.grasp import GraspAnalyzer
from app.sim.grip import subtree
from app.sim.simulation import Simulation


def release(model: mujoco.MjModel, actuator: str) -> None:
    """What ``Simulation.release_hand`` does to a servo: no force, target unchanged."""
    a = model.actuator(actuator).id
    model.actuator_forcelimited[a] = 1
    model.actuator_forcerange[a] = 0.0


def tip(model: mujoco.MjModel, name: str) -> int:
    return model.body(f"{name}_tip").id


def test_servoed_fingers_press_every_contact() -> None:
    model = ball_grasp(actuated=True)
    sample = GraspAnalyzer(model, "ball").sample(forward(model))
    assert sample.actuated_contacts == sample.contacts == 3
    assert sample.force_closure_actuated and sample.force_closure
    assert sample.epsilon_actuated == sample.epsilon > 0


def test_unactuated_fingers_press_nothing() -> None:
    # The same geometry with no servos: in force closure as a shape, but nothing can
    # push at any contact (a cradle).
    model = ball_grasp(actuated=False)
    sample = GraspAnalyzer(model, "ball").sample(forward(model))
    assert sample.force_closure and sample.epsilon > 0
    assert sample.actuated_contacts == 0
    assert sample.epsilon_actuated == 0.0 and not sample.force_closure_actuated


def test_a_released_servo_takes_its_finger_out() -> None:
    model = ball_grasp(actuated=True)
    analyzer = GraspAnalyzer(model, "ball")
    data = forward(model)
    before = analyzer.sample(data)
    release(model, "thumb_servo")  # the model changes under a live analyzer
    actuated = analyzer.actuation.actuated_bodies()
    assert not actuated[tip(model, "thumb")]
    assert actuated[tip(model, "index")] and actuated[tip(model, "middle")]
    assert actuated[model.body("palm").id]
    after = analyzer.sample(data)
    # The geometry is unchanged; two opposed-at-120-degrees tips do not close a ball.
    assert after.epsilon == pytest.approx(before.epsilon, abs=1e-9)  # joggled Qhull
    assert after.actuated_contacts == 2
    assert after.epsilon_actuated == 0.0 and not after.force_closure_actuated
    # A spring on the released joint can push again.
    model.jnt_stiffness[model.joint("thumb_slide").id] = 50.0
    assert analyzer.sample(data).epsilon_actuated == pytest.approx(before.epsilon, abs=1e-9)


def test_a_joint_coupling_carries_the_drive() -> None:
    # The middle tip has no servo of its own; a joint equality ties it to the thumb's.
    model = mujoco.MjModel.from_xml_string(_coupled_xml())
    actuation = HandActuation(model)
    assert actuation.actuated_bodies()[tip(model, "middle")]
    release(model, "thumb_servo")
    actuated = actuation.actuated_bodies()
    assert not actuated[tip(model, "thumb")] and not actuated[tip(model, "middle")]
    assert actuated[tip(model, "index")]


def _coupled_xml() -> str:
    import test_sim_grasp as t

    tips, actuators = [], []
    for name, u in zip(t.NAMES, t.directions(3), strict=True):
        c = (t.RADIUS + t.TIP - t.DEPTH) * u
        tips.append(
            f'<body name="{name}_tip" pos="{c[0]} {c[1]} {c[2]}">'
            f'<joint name="{name}_slide" type="slide" axis="{-u[0]} {-u[1]} {-u[2]}"/>'
            f'<geom type="capsule" size="{t.TIP} 0.02" mass="0.01"/></body>'
        )
        if name != "middle":
            actuators.append(
                f'<position name="{name}_servo" joint="{name}_slide" kp="2000" '
                'forcelimited="true" forcerange="-5 5"/>'
            )
    return (
        '<mujoco><worldbody><body name="palm">'
        '<geom type="box" size="0.005 0.005 0.005" pos="0 0 -0.05"/>'
        f"{''.join(tips)}</body>"
        f'<body name="ball"><freejoint/><geom type="sphere" size="{t.RADIUS}"/></body>'
        '</worldbody><equality><joint joint1="middle_slide" joint2="thumb_slide"/></equality>'
        f"<actuator>{''.join(actuators)}</actuator></mujoco>"
    )


@pytest.fixture(scope="module")
def hand_model() -> mujoco.MjModel:
    with Simulation("switch") as sim:
        return sim.model


def test_the_paper_hand_along_its_chains(hand_model: mujoco.MjModel) -> None:
    model = hand_model
    actuation = HandActuation(model)
    names = ("palm", "index_proximal", "index_middle", "index_distal")
    body = {name: model.body(name).id for name in names}
    everything = actuation.actuated_bodies()
    hand_bodies = sorted(subtree(model, body["palm"]))
    assert len(hand_bodies) == 17  # the palm and 16 phalanges / thumb links
    assert everything[hand_bodies].all()  # the DIPs by their coupling to the PIPs
    release(model, "act_index_pip")
    try:
        actuated = actuation.actuated_bodies()
        # The PIP without force: the middle and distal phalanges (the DIP follows the
        # PIP) cannot be pressed; the proximal phalanx and the other fingers can.
        assert actuated[body["palm"]] and actuated[body["index_proximal"]]
        assert not actuated[body["index_middle"]] and not actuated[body["index_distal"]]
        others = [b for b in hand_bodies if not model.body(b).name.startswith("index")]
        assert actuated[others].all()
        assert np.count_nonzero(~actuated[hand_bodies]) == 2
    finally:
        a = model.actuator("act_index_pip").id
        model.actuator_forcerange[a] = (-0.1, 0.1)
    assert actuation.actuated_bodies()[hand_bodies].all()

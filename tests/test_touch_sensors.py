"""The scenes' touch sensors (app/sim/touch_sensors.py) answer what the contacts answer:
does the held object touch its support, and how many digits touch it, at every look of
a replay; and a model with them (and the pose sensors, tests/test_pose_sensors.py)
steps to the same bits as the scene without them."""

from __future__ import annotations

import mujoco
import mujoco.rollout
import numpy as np
import pytest

from app.sim.grip import HandObjectContacts, subtree
from app.sim.hold import HoldMonitor
from app.sim.model import load_model, scene_path
from app.sim.posture_sequence import replay_demo
from app.sim.simulation import Simulation
from app.sim.tasks import DETECTORS
from app.sim.touch_sensors import PREFIX, TouchSensors
from synergies.datasets.demos import load_demo

TASKS = ("switch", "scissors", "pen", "spray")


@pytest.mark.parametrize("scene", TASKS)
def test_every_hand_geom_is_watched_by_one_sensor_of_its_digit(scene: str) -> None:
    model = load_model(scene)
    sensors = TouchSensors.find(model)
    assert sensors is not None
    contacts = HandObjectContacts(model, DETECTORS[scene].held_object or "")
    watched: dict[int, int] = {}  # hand body -> its sensor's digit
    for i in range(model.nsensor):
        name = model.sensor(i).name
        if not name.startswith(PREFIX) or name == f"{PREFIX}support":
            continue
        ref = int(model.sensor_refid[i])
        whole = model.sensor_reftype[i] == mujoco.mjtObj.mjOBJ_XBODY
        for b in subtree(model, ref) if whole else {ref}:
            assert b not in watched, f"{model.body(b).name} is watched twice"
            watched[b] = int(name[len(PREFIX) :].split(":")[0])
    with_geoms = {b for b in range(model.nbody) if contacts.digit_of_body[b] >= 0
                  and model.body_geomnum[b]}  # fmt: skip
    assert with_geoms <= set(watched)
    assert all(watched[b] == contacts.digit_of_body[b] for b in watched)
    assert TouchSensors.find(load_model("bare")) is None


@pytest.mark.parametrize(("scene", "demo_name"), [("switch", "switch-eval-0"),
                                                  ("scissors", "scissors-eval-1")])  # fmt: skip
def test_the_sensors_read_what_the_contacts_say_at_every_look(scene: str, demo_name: str) -> None:
    seen: list[tuple[tuple[bool, int], tuple[bool, int]]] = []
    with Simulation(scene) as sim:
        hold = sim.detector.hold
        assert isinstance(hold, HoldMonitor)
        sensors = TouchSensors.find(sim.model)
        assert sensors is not None
        sim.observers.append(
            lambda data: seen.append((sensors.read(data.sensordata.tolist()), hold._touches(data)))
        )
        replay_demo(sim, load_demo(demo_name))
    assert seen and all(a == b for a, b in seen)
    # Neither answer is constant: the object rests, is lifted, is held by several digits.
    assert {touching for (touching, _), _ in seen} == {True, False}
    assert max(digits for (_, digits), _ in seen) >= 3
    assert min(digits for (_, digits), _ in seen) == 0


def random_rollout(model: mujoco.MjModel, seed: int, steps: int) -> tuple[np.ndarray, ...]:
    """(states, sensor values) of ``steps`` uniformly random controls from the start
    keyframe: a model change meant to leave the physics alone must give the same."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    mujoco.mj_forward(model, data)
    state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    low, high = model.actuator_ctrlrange.T
    ctrl = low + (high - low) * np.random.default_rng(seed).random((steps, model.nu))
    return mujoco.rollout.rollout(model, data, state[None], ctrl[None])


@pytest.mark.parametrize("scene", TASKS)
def test_a_model_with_touch_and_pose_sensors_steps_to_the_same_bits(scene: str) -> None:
    plain = mujoco.MjModel.from_xml_path(str(scene_path(scene)))
    sensed = load_model(scene)
    assert plain.nsensor == 0 and sensed.nsensor > 0
    states = [random_rollout(model, 7, 400)[0] for model in (plain, sensed)]
    assert np.array_equal(states[0], states[1])

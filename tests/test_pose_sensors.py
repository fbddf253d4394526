"""The scenes' pose sensors (app/sim/pose_sensors.py) read what the body poses say: the
held object's centre of mass in the world and in the palm frame, and its axes in the
palm frame, at every look of a replay; a rollout's looks then need no kinematics."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from app.sim.hold import HoldMonitor
from app.sim.model import load_model, scene_path
from app.sim.pose_sensors import PoseSensors
from app.sim.posture_sequence import replay_demo
from app.sim.rollout_replay import LookData
from app.sim.simulation import Simulation
from app.sim.tasks import DETECTORS, make_detector
from synergies.datasets.demos import load_demo

TASKS = ("switch", "scissors", "pen", "spray")


def body_pose(model: mujoco.MjModel, data: mujoco.MjData, held: str) -> tuple[np.ndarray, ...]:
    """The same three quantities from the data's body poses (the definition)."""
    root, palm = model.body(held).id, model.body("palm").id
    palm_rot = data.xmat[palm].reshape(3, 3)
    in_palm = palm_rot.T @ (data.xipos[root] - data.xpos[palm])
    axes = (palm_rot.T @ data.xmat[root].reshape(3, 3)).T.ravel()  # columns x, y, z
    return data.xipos[root].copy(), in_palm, axes


@pytest.mark.parametrize("scene", TASKS)
def test_each_task_scene_has_the_pose_sensors_of_its_held_object(scene: str) -> None:
    held = DETECTORS[scene].held_object
    assert held is not None
    assert PoseSensors.find(load_model(scene), held) is not None
    assert PoseSensors.find(load_model(scene, visuals=False), held) is not None
    # Another body's pose is not this one's.
    assert PoseSensors.find(load_model(scene), "palm") is None


@pytest.mark.parametrize(("scene", "demo_name"), [("switch", "switch-eval-0"),
                                                  ("pen", "pen-eval-2")])  # fmt: skip
def test_the_sensors_read_what_the_body_poses_say_at_every_look(scene: str, demo_name: str) -> None:
    gaps: list[float] = []
    moved: list[float] = []
    with Simulation(scene) as sim:
        held = DETECTORS[scene].held_object or ""
        sensors = PoseSensors.find(sim.model, held)
        assert sensors is not None

        def look(data: mujoco.MjData) -> None:
            read = sensors.read(data.sensordata.tolist())
            truth = body_pose(sim.model, data, held)
            gaps.append(max(float(np.max(np.abs(np.subtract(a, b))))
                            for a, b in zip(read, truth, strict=True)))  # fmt: skip
            moved.append(float(np.linalg.norm(truth[1])))

        sim.observers.append(look)
        replay_demo(sim, load_demo(demo_name))
    assert len(gaps) > 100 and max(gaps) <= 1e-12
    # The object moves in the palm frame during the replay: the check is not vacuous.
    assert max(moved) - min(moved) > 0.01


def test_a_monitor_on_sensors_and_one_on_body_poses_see_the_same_hold() -> None:
    with Simulation("scissors") as sim:
        held = DETECTORS["scissors"].held_object or ""
        plain = HoldMonitor(sim.model, held)
        plain._poses = None  # the body-pose path, as on a model without the sensors
        sensed = sim.detector.hold
        assert sensed is not None
        assert plain.reads_body_poses and not sim.detector.reads_body_poses
        # The plain monitor looks at every look and is marked where the replay marks.
        sim.observers.append(plain.update)
        for mark in ("mark_grasped", "mark_manipulated"):
            own = getattr(sensed, mark)
            setattr(
                sensed,
                mark,
                lambda data, own=own, mark=mark: (own(data), getattr(plain, mark)(data)),
            )
        replay_demo(sim, load_demo("scissors-eval-1"))
        a, b = sensed.state(), plain.state()
    assert a.lifted and a.drift_mm > 1.0 and a.manipulated_at is not None
    assert replace(a, drift_mm=0.0, drift_deg=0.0) == replace(b, drift_mm=0.0, drift_deg=0.0)
    assert abs(a.drift_mm - b.drift_mm) <= 0.01 and abs(a.drift_deg - b.drift_deg) <= 0.01


def test_a_look_rebuilds_the_kinematics_only_for_a_model_without_the_sensors() -> None:
    sensed = load_model("switch")
    plain = mujoco.MjModel.from_xml_path(str(scene_path("switch")))
    for model, needs in ((sensed, False), (plain, True)):
        detector = make_detector("switch", model)
        assert detector.reads_body_poses is needs and detector.reads_contacts is needs
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
        mujoco.mj_forward(model, data)
        state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
        mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        look = LookData(model, detector).at(state, state, data.sensordata.copy())
        # Rebuilt where the detector reads them, left at the fresh data's zeros elsewhere.
        assert np.array_equal(look.xipos, data.xipos) is needs
        assert np.array_equal(look.qpos, data.qpos)

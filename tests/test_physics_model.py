"""A scene without its visual geoms (app/sim/physics_model.py) is the same physics to
the bit: the same bodies, inertias and colliding geoms in the same order, and a whole
demonstration replay and random controls step to the same states and sensor values."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from test_touch_sensors import random_rollout

from app.sim.model import SCENES, load_model
from app.sim.physics_model import drop_visual_geoms
from app.sim.posture_sequence import prepare_replay
from app.sim.rollout_replay import get_state, roll, step_plan
from app.sim.simulation import Simulation
from synergies.datasets.demos import load_demo

TASKS = ("switch", "scissors", "pen", "spray")


def _visual_only(model: mujoco.MjModel) -> np.ndarray:
    return (model.geom_contype == 0) & (model.geom_conaffinity == 0)


def _colliding(model: mujoco.MjModel) -> list[tuple[object, ...]]:
    return [
        (model.geom(g).name, int(model.geom_type[g]), int(model.geom_bodyid[g]),
         tuple(model.geom_size[g]), tuple(model.geom_pos[g]), tuple(model.geom_quat[g]),
         tuple(model.geom_friction[g]), float(model.geom_margin[g]))
        for g in np.flatnonzero(~_visual_only(model))
    ]  # fmt: skip


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_the_physics_model_keeps_what_the_physics_reads(scene: str) -> None:
    full, bare = load_model(scene), load_model(scene, visuals=False)
    assert _visual_only(full).sum() > 20 and _visual_only(bare).sum() == 0
    for size in ("nbody", "nq", "nv", "nu", "na", "neq", "nsensor", "nsite", "njnt"):
        assert getattr(bare, size) == getattr(full, size), size
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "body_subtreemass",
                  "dof_invweight0", "actuator_acc0", "sensor_type", "sensor_objid"):  # fmt: skip
        assert np.array_equal(getattr(bare, field), getattr(full, field)), field
    assert bare.stat.meaninertia == full.stat.meaninertia  # scales the solver's tolerance
    assert _colliding(bare) == _colliding(full)  # the same geoms, in the same order


@pytest.mark.parametrize("scene", TASKS)
def test_a_demonstration_replay_steps_to_the_same_bits(scene: str) -> None:
    demo = load_demo(f"{scene}-eval-0")
    rolled = []
    for sim in (Simulation(scene), Simulation(scene, visuals=False)):
        with sim:
            replay = prepare_replay(sim, demo.t, demo.postures, palm_offset=demo.palm_offset)
            plan = step_plan(sim, replay)
            state, warmstart = get_state(sim.model, sim.data), sim.data.qacc_warmstart.copy()
            rolled.append(roll(sim.model, mujoco.MjData(sim.model), state, warmstart, plan.ctrl))
    (states, sensors), (bare_states, bare_sensors) = rolled
    assert len(states) > 2000
    assert np.array_equal(states, bare_states)
    assert np.array_equal(sensors, bare_sensors)
    assert sensors.any()  # the touch sensors saw contacts: the comparison means something


@pytest.mark.parametrize("scene", TASKS)
def test_random_controls_step_to_the_same_bits(scene: str) -> None:
    full, physics = (
        random_rollout(m, 11, 600) for m in (load_model(scene), load_model(scene, visuals=False))
    )
    assert np.array_equal(full[0], physics[0]) and np.array_equal(full[1], physics[1])


_HEAVY_LOOK = """
<mujoco>
  <worldbody>
    <body name="box" pos="0 0 0.1">
      <freejoint/>
      <geom name="hull" type="box" size="0.02 0.02 0.02" density="500"/>
      <geom name="look" type="sphere" size="0.03" pos="0.02 0 0" contype="0" conaffinity="0"
            density="900"/>
      <geom name="probe" type="sphere" size="0.01" pos="0 0.02 0" contype="0" conaffinity="0"
            density="900"/>
    </body>
    <geom name="floor" type="plane" size="1 1 0.1"/>
  </worldbody>
  <sensor><framepos objtype="geom" objname="probe"/></sensor>
</mujoco>
"""


def test_mass_carried_by_a_visual_geom_stays_with_its_body() -> None:
    spec = mujoco.MjSpec.from_string(_HEAVY_LOOK)
    full = spec.compile()
    assert drop_visual_geoms(spec, full) == 1  # "look"; "probe" is named by a sensor
    bare = spec.compile()
    assert [bare.geom(g).name for g in range(bare.ngeom)] == ["floor", "hull", "probe"]
    for field in ("body_mass", "body_inertia", "body_ipos", "body_iquat"):
        assert np.allclose(getattr(bare, field), getattr(full, field), rtol=1e-12), field
    # Without the explicit inertia the box would lose the sphere's mass: what the
    # rewrite is for.
    naive = mujoco.MjSpec.from_string(_HEAVY_LOOK)
    naive.delete(naive.geom("look"))
    assert naive.compile().body_mass[1] < 0.9 * full.body_mass[1]


@pytest.mark.parametrize("task", ["pen", "scissors"])
def test_a_randomized_trial_has_the_same_outcome(
    task: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A trial perturbs the model first (friction of every geom, the object's mass, the
    # servos, the object moved with its holder's world geoms): the perturbed physics
    # model must still be the perturbed full scene's.
    from app.evaluation import trials

    condition = trials.Condition(task, "grasp synergy", 2)
    seed = trials.TrialSeed(seed=4, index=1)
    physics = trials.run_trial(condition, seed)
    full = Simulation
    monkeypatch.setattr(trials, "Simulation", lambda scene, **_: full(scene, visuals=True))
    drawn = trials.run_trial(condition, seed)
    assert physics.same_outcome(drawn)
    assert physics.perturbation == drawn.perturbation and physics.drift_mm is not None

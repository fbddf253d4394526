"""Physics that fix the scenes before any evaluation (issue 9, point 5).

Every task object is a free body held by the grip alone; the raw demonstrations hold it
in the air while they manipulate; a loosened grip loses it (the failure mode exists);
the grasp alone does not actuate the task (for the raw grasp and its grasp-synergy
projections at 1-3 PCs). The figures are in hand_assets/README.md.

Each scene was changed until these held (hand_assets/README.md says how and why): the
pen's knock sits on a post in a corner of its end face, clear of the grasp synergy's
thumb; the spray trigger sits deep in the index's curl; the scissors' forks and handle
bar sit clear of the ring and little fingers' sweep, with the pin on the index MCP's
axis.
"""

from __future__ import annotations

import mujoco
import pytest

from app.sim.model import SCENES, load_model
from app.sim.posture_sequence import run_demo
from synergies.approximation import ScheduleEntry, approximate_sequence
from synergies.database import SynergyDatabase
from synergies.datasets.controls import grasp_only_demo, loosened_demo
from synergies.datasets.demos import load_demo

# The slip limits as published (README, docs/reproduction.md): literals, so raising the
# code's threshold cannot loosen this test.
SLIP_MM = 15.0
SLIP_DEG = 15.0
HOLD_TASKS = ("switch", "scissors", "spray", "pen")
FREE_ACTUATION_LIMIT = 0.3  # share of the task's actuation threshold


@pytest.fixture(scope="module")
def database() -> SynergyDatabase:
    return SynergyDatabase.build_default()


def _robot_bodies(model: mujoco.MjModel) -> set[int]:
    root = int(model.jnt_bodyid[model.joint("shoulder_pan").id])
    while model.body_parentid[root] != 0:
        root = int(model.body_parentid[root])
    return {b for b in range(model.nbody) if model.body_rootid[b] == root}


@pytest.mark.parametrize("scene", [s for s in SCENES if s != "bare"])
def test_every_task_object_is_a_free_body_held_by_nothing_but_contacts(scene: str) -> None:
    model = load_model(scene)
    robot = _robot_bodies(model)
    free = int(mujoco.mjtJoint.mjJNT_FREE)
    objects = [b for b in range(1, model.nbody) if b not in robot]
    assert objects, "a task scene has an object"
    for body in objects:
        root = int(model.body_rootid[body])
        root_joints = range(
            model.body_jntadr[root], model.body_jntadr[root] + model.body_jntnum[root]
        )
        assert any(int(model.jnt_type[j]) == free for j in root_joints), model.body(body).name
        assert model.body_mocapid[body] < 0 and model.body_gravcomp[body] == 0
    site = int(mujoco.mjtObj.mjOBJ_SITE)
    for e in range(model.neq):
        a, b = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        if int(model.eq_objtype[e]) == site:
            a, b = int(model.site_bodyid[a]), int(model.site_bodyid[b])
        if int(model.eq_type[e]) == int(mujoco.mjtEq.mjEQ_JOINT):
            a = int(model.jnt_bodyid[a])
            b = int(model.jnt_bodyid[b]) if b >= 0 else a
        # Only the hand's own couplings: both ends on the robot.
        assert a in robot and b in robot, f"equality {e} ties an object"


@pytest.mark.parametrize("task", HOLD_TASKS)
def test_raw_demo_holds_the_object_three_seconds_in_the_air_while_manipulating(task: str) -> None:
    status = run_demo(task, load_demo(f"{task}-eval-0"))
    assert status.cause == "ok", status
    assert status.detail["held_seconds"] >= 3.0
    assert status.detail["lift_mm"] >= 50.0
    assert status.detail["object_drift_mm"] <= SLIP_MM
    assert status.detail["object_drift_deg"] <= SLIP_DEG


@pytest.mark.parametrize("task", HOLD_TASKS)
@pytest.mark.parametrize("index", range(3))
def test_loosened_grip_loses_the_object(task: str, index: int) -> None:
    status = run_demo(task, loosened_demo(f"{task}-eval-{index}"))
    assert not status.success
    assert status.cause in ("dropped", "slipped"), status


@pytest.mark.parametrize("pcs", [None, 1, 2, 3], ids=lambda k: f"{k or 'raw'}")
@pytest.mark.parametrize("task", HOLD_TASKS)
@pytest.mark.parametrize("index", range(3))
def test_the_grasp_alone_does_not_actuate_the_task(
    database: SynergyDatabase, task: str, pcs: int | None, index: int
) -> None:
    demo = grasp_only_demo(f"{task}-eval-{index}")
    postures = None
    if pcs is not None:
        schedule = (ScheduleEntry(0, "grasp", pcs),)
        postures = approximate_sequence(database, demo.t, demo.postures, schedule)
    status = run_demo(task, demo, postures)
    assert status.detail["actuation"] < FREE_ACTUATION_LIMIT, status

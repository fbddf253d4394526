"""The plan a scene's demonstration plays under in the dashboard succeeds in simulation;
the paper's plan, at its 2-PC grasp, does not (the reason the scene's differs).

Real physics: each scene's own demonstration (``synthetic:TASK`` plays ``TASK-eval-0``)
approximated by the plan and replayed as a whole task, as ``fdms evaluate`` does.
"""

from __future__ import annotations

import pytest

from app.evaluation.auto import plan_schedule
from app.evaluation.success import worker_database
from app.sim.posture_sequence import run_demos
from synergies.approximation import approximate_sequences
from synergies.datasets.demos import load_demo
from synergies.tasks import BUILTIN_PLANS, SCENE_GRASP_PCS, TaskPlan


def cause(plan: TaskPlan, demo_name: str) -> str:
    demo = load_demo(demo_name)
    schedule = plan_schedule(plan, None)(demo_name)
    postures = approximate_sequences(worker_database(), demo.t, demo.postures, [schedule])
    return run_demos(plan.scene or plan.task, demo, postures)[0].cause


@pytest.mark.parametrize("task", list(BUILTIN_PLANS))
def test_each_scene_plan_succeeds_on_the_scene_demonstration(task: str) -> None:
    assert cause(TaskPlan.for_scene(task), f"{task}-eval-0") == "ok"


@pytest.mark.parametrize(("task", "fails"), [("scissors", "slipped"), ("pen", "not_actuated")])
def test_the_paper_plan_fails_where_the_scene_plan_differs(task: str, fails: str) -> None:
    paper = TaskPlan.builtin(task)
    assert (
        paper.phases[0].pcs == 2 and TaskPlan.for_scene(task).phases[0].pcs == SCENE_GRASP_PCS[task]
    )
    assert cause(paper, f"{task}-eval-0") == fails


def test_only_the_grasp_phase_differs_from_the_paper_plan() -> None:
    for task in BUILTIN_PLANS:
        paper, scene = TaskPlan.builtin(task), TaskPlan.for_scene(task)
        assert [(p.name, p.synergy) for p in paper.phases] == [
            (p.name, p.synergy) for p in scene.phases
        ]
        for a, b in zip(paper.phases, scene.phases, strict=True):
            assert a.pcs == b.pcs or a.synergy == "grasp"

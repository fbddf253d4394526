"""One phase vocabulary for the Synergy and Task panels.

A task's phases are its demonstration's: ``reach``, ``grasp``, ``lift``, the
manipulation (``press``, ``cycle 1..3``, ``pull``, ``click``), ``hold``, and ``return``
while a looping replay goes back to its start. A task plan (the Switching Synergy
Framework, ``synergies.tasks``) has fewer steps, each in force over a run of those
phases, as an evaluation replay applies it (``TaskPlan.phases_for``): the switch plan's
step 1 (grasp synergy) covers reach, grasp and lift, step 2 (FDMS MFFFF) press and
hold. Both panels name the phase with these words and a plan step by its number and
the phases it covers, so "lift" in the Task panel is "step 1/2 (reach, grasp, lift)"
in the Synergy panel, never a different word for the same moment.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from synergies.tasks import TaskPlan

RETURN_PHASE = "return"  # a looping replay on its way back to its start
BY_PHASE = "phase"  # the synergy selection "by task phase" (the plan's steps)


def phase_word(name: str) -> str:
    """``cycle2`` -> ``cycle 2``; other names as they are."""
    match = re.fullmatch(r"([a-z_]+?)(\d+)", name)
    return f"{match.group(1)} {match.group(2)}" if match else name


def demo_phase_names(scene: str) -> tuple[str, ...]:
    """The phases of the scene's embedded demonstration, in order; () without one."""
    from app.streams.base import StreamError
    from app.streams.sources.motions import scenario_phases
    from app.streams.spec import SCENARIOS

    if scene not in SCENARIOS or scene == "grasps":
        return ()
    try:
        return tuple(name for name, _ in scenario_phases(scene))
    except StreamError:
        return ()


@dataclass(frozen=True)
class PhaseMap:
    """Which plan step is in force during each phase of the demonstration."""

    plan: TaskPlan
    demo: tuple[str, ...]  # the demonstration's phases, in order (may be empty)
    steps: tuple[int, ...]  # the plan step of each of them

    @classmethod
    def build(cls, plan: TaskPlan, scene: str) -> PhaseMap:
        demo = demo_phase_names(scene) if plan.task == scene else ()
        phases = plan.phases_for(demo) if demo else []
        steps = tuple(plan.phases.index(p) for p in phases)
        return cls(plan, demo, steps)

    @property
    def n_steps(self) -> int:
        return len(self.plan.phases)

    def step_of(self, phase: str | None) -> int | None:
        """The plan step in force during demonstration phase ``phase`` (None: not a
        phase of the demonstration, e.g. the return to the start)."""
        if phase is None or phase not in self.demo:
            return None
        return self.steps[self.demo.index(phase)]

    def covers(self, step: int) -> tuple[str, ...]:
        """The phase words of plan step ``step`` (``cycle 1..3`` once, as ``cycle``)."""
        words = [
            re.sub(r"\d+$", "", p) for p, s in zip(self.demo, self.steps, strict=True) if s == step
        ]
        if not words:
            return (self.plan.phases[step].name,)
        return tuple(dict.fromkeys(words))

    @property
    def manipulation(self) -> str:
        """The word of the task's manipulation: the last step's first phase."""
        return self.covers(self.n_steps - 1)[0]

    def step_text(self, step: int) -> str:
        """``step 1/2 (reach, grasp, lift)``."""
        return f"step {step + 1}/{self.n_steps} ({', '.join(self.covers(step))})"


def object_phase(detail: dict[str, object], phases: PhaseMap) -> str:
    """The operator's phase read off the object's state (a task status's ``detail``),
    in the same words: nobody says which phase a slider or glove operator is in."""
    hold = detail.get("hold")
    if hold in ("dropped", "slipped"):
        return f"grip lost ({hold})"
    if hold == "resting":
        return "reach / grasp"
    if detail.get("cause") == "ok":
        return "hold"
    return f"lift / {phases.manipulation}"

"""Task plans of the Switching Synergy Framework: a task is a sequence of phases.

A phase names the synergy to use and its number of PCs. Task files are YAML::

    task: switch
    scene: switch            # optional: the simulation scene it belongs to
    phases:
      - {name: grasp, synergy: grasp, pcs: 2}
      - {name: press, synergy: "fdms:MFFFF", pcs: 2}

The built-in plans follow the paper (switch, scissors) and its demonstrations
(spray, pen). A scene's dashboard starts on :meth:`TaskPlan.for_scene`: the built-in
plan, with more PCs for the grasp where the paper's two fail this simulation's task.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from synergies.errors import DatabaseError, InvalidUnitError, UnknownNameError
from synergies.textfile import read_yaml_file, shown
from synergies.units import parse_unit


def _text(value: object) -> str:
    """A name from a task file: a string or a number, not a structure (whose str() is
    its full repr, endless for an alias tree)."""
    if isinstance(value, (list, dict)):
        raise DatabaseError(f"expected a name, got {shown(value)}")
    return str(value)


@dataclass(frozen=True)
class Phase:
    name: str
    synergy: str
    pcs: int

    def __post_init__(self) -> None:
        if not self.name:
            raise DatabaseError("phase name must not be empty")
        if not (self.synergy in ("grasp",) or self.synergy.startswith(("fdms:", "task:"))):
            raise DatabaseError(
                f"phase {self.name!r}: synergy {self.synergy!r} must be 'grasp', "
                "'fdms:UNIT' or 'task:NAME'"
            )
        if self.synergy.startswith("fdms:"):
            try:
                parse_unit(self.synergy.split(":", 1)[1])
            except InvalidUnitError as err:
                raise InvalidUnitError(f"phase {self.name!r}: {err}") from None
        if isinstance(self.pcs, bool) or not isinstance(self.pcs, int) or self.pcs < 0:
            raise DatabaseError(
                f"phase {self.name!r}: pcs {shown(self.pcs)} must be an integer >= 0"
            )


@dataclass(frozen=True)
class TaskPlan:
    task: str
    phases: tuple[Phase, ...]
    scene: str | None = None

    def __post_init__(self) -> None:
        if not self.phases:
            raise DatabaseError(f"task {self.task!r} has no phases")

    @classmethod
    def from_dict(cls, document: object, source: str = "task file") -> TaskPlan:
        if not isinstance(document, dict):
            raise DatabaseError(f"{source}: expected a mapping with 'task' and 'phases'")
        try:
            phases = tuple(
                Phase(_text(p["name"]), _text(p["synergy"]), p["pcs"]) for p in document["phases"]
            )
            return cls(_text(document["task"]), phases, document.get("scene"))
        except (KeyError, TypeError) as err:
            raise DatabaseError(f"{source}: missing or malformed field {err}") from None
        except DatabaseError as err:
            raise DatabaseError(f"{source}: {err}") from None
        except InvalidUnitError as err:  # the file and the phase named, the type kept
            raise InvalidUnitError(f"{source}: {err}") from None

    @classmethod
    def load(cls, path: str | Path) -> TaskPlan:
        file = Path(path)
        if not file.is_file():
            raise DatabaseError(f"{file}: no such task file")
        # not /dev/zero, nor a FIFO, nor nested too deeply
        document = read_yaml_file(file, lambda problem: DatabaseError(f"{file}: {problem}"))
        return cls.from_dict(document, str(file))

    def phases_for(self, demo_phases: Sequence[str]) -> list[Phase]:
        """The plan phase in force during each of a demonstration's phases.

        A demo phase takes the plan phase of its name, or of its name without trailing
        digits (``cycle2`` -> ``cycle``); any other phase (``reach``, ``lift``, ``hold``)
        keeps the plan phase in force before it, and a leading one takes the first."""
        by_name = {phase.name: phase for phase in self.phases}
        current = self.phases[0]
        result = []
        for name in demo_phases:
            current = by_name.get(name, by_name.get(name.rstrip("0123456789"), current))
            result.append(current)
        return result

    def to_dict(self) -> dict[str, object]:
        return {
            "task": self.task,
            "scene": self.scene,
            "phases": [{"name": p.name, "synergy": p.synergy, "pcs": p.pcs} for p in self.phases],
        }

    @classmethod
    def builtin(cls, task: str) -> TaskPlan:
        try:
            return cls.from_dict(BUILTIN_PLANS[task], f"built-in task {task!r}")
        except KeyError:
            raise UnknownNameError("task", task, BUILTIN_PLANS) from None

    @classmethod
    def for_scene(cls, task: str) -> TaskPlan:
        """The plan a scene's demonstration plays under in the dashboard: the built-in
        plan, its grasp phase at :data:`SCENE_GRASP_PCS` where that is given."""
        plan = cls.builtin(task)
        pcs = SCENE_GRASP_PCS.get(task)
        if pcs is None:
            return plan
        phases = tuple(replace(p, pcs=pcs) if p.synergy == "grasp" else p for p in plan.phases)
        return replace(plan, phases=phases)


# The paper: switch = grasp synergy (2 PCs) then FDMS MFFFF (2 PCs); scissors =
# grasp then FDMS over thumb, index, middle (MMMFF, 4 PCs gave 90%); spray = 2-PC
# grasp then 1-PC FDMS of the index; pen = grasp then the thumb clicks.
BUILTIN_PLANS: dict[str, dict[str, object]] = {
    "switch": {
        "task": "switch",
        "scene": "switch",
        "phases": [
            {"name": "grasp", "synergy": "grasp", "pcs": 2},
            {"name": "press", "synergy": "fdms:MFFFF", "pcs": 2},
        ],
    },
    "scissors": {
        "task": "scissors",
        "scene": "scissors",
        "phases": [
            {"name": "grasp", "synergy": "grasp", "pcs": 2},
            {"name": "cycle", "synergy": "fdms:MMMFF", "pcs": 4},
        ],
    },
    "spray": {
        "task": "spray",
        "scene": "spray",
        "phases": [
            {"name": "grasp", "synergy": "grasp", "pcs": 2},
            {"name": "pull", "synergy": "fdms:FMFFF", "pcs": 1},
        ],
    },
    "pen": {
        "task": "pen",
        "scene": "pen",
        "phases": [
            {"name": "grasp", "synergy": "grasp", "pcs": 2},
            {"name": "click", "synergy": "fdms:MFFFF", "pcs": 2},
        ],
    },
}

# At the paper's 2 PCs the grasp fails two of this simulation's tasks (docs/results/
# auto.md, "scripted task plan": scissors 0 of 10 evaluation demos, pen 1 of 10): the
# scissors slip or drop in the two-PC fingers within 0.2 s of the first cycle, and the
# pen, held, is not clicked by the thumb (``not_actuated``). Measured on the 10
# evaluation demos (each replayed as ``fdms evaluate`` does, ``run_demos``), grasp k then
# the plan's FDMS at its PCs: scissors k = 2 / 4 / 6 / 8 / 10 -> 0 / 1 / 9 / 6 / 10
# successes, pen k = 2 / 3 / 4 -> 1 / 2 / 10; a scene's dashboard starts on the smallest
# of these k that succeeds (the paper's plan stays the built-in one, which ``fdms
# evaluate`` compares; ``--task`` with its YAML plays it in the dashboard).
SCENE_GRASP_PCS: dict[str, int] = {"scissors": 6, "pen": 4}

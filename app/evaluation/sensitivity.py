"""How much the key results depend on the physics: the same trials under changed models.

Each variant changes one physical parameter of every scene, in memory, before a replay:

* ``friction x0.5`` -- every geom's sliding friction halved (skin and objects);
* ``pyramidal cone`` -- MuJoCo's pyramidal friction cone instead of the elliptic one;
* ``servo force x0.5`` -- the hand servos' force limits halved (the simulation's hand:
  each variant gets the model and its hand's actuator ids, ``Simulation.hand_actuators``);
* ``1 ms step`` -- half the 2 ms time step.

The trials are the raw evaluation demonstrations and the paper's two key lines per task
at its k: the grasp synergy alone, and the grasp synergy then the task's FDMS (switch:
grasp 2 -> MFFFF 2; spray: grasp 2 -> FMFFF 1; scissors: grasp 4 -> MMMFF 4, where the
paper reports 90 %; pen: grasp 2 -> MFFFF 2). Each cell is a success rate with its
causes (``fdms evaluate --sensitivity``; docs/reproduction.md has the table).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from app.sim.engine import legacy
from app.sim.hold import CAUSES
from synergies.approximation import ScheduleEntry
from synergies.datasets.demos import Demo

if TYPE_CHECKING:  # the replay's modules load with the first replay, not here
    from app.sim.posture_sequence import ModelAdjust


def _friction_half(model: mujoco.MjModel, hand_actuators: np.ndarray) -> None:
    model.geom_friction[:, 0] *= 0.5


def _pyramidal(model: mujoco.MjModel, hand_actuators: np.ndarray) -> None:
    model.opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL


def _servo_half(model: mujoco.MjModel, hand_actuators: np.ndarray) -> None:
    model.actuator_forcerange[np.asarray(hand_actuators, dtype=int)] *= 0.5


def _step_1ms(model: mujoco.MjModel, hand_actuators: np.ndarray) -> None:
    model.opt.timestep = 0.001


VARIANTS: dict[str, ModelAdjust | None] = {
    "nominal": None,
    "friction x0.5": _friction_half,
    "pyramidal cone": _pyramidal,
    "servo force x0.5": _servo_half,
    "1 ms step": _step_1ms,
}


@dataclass(frozen=True)
class KeyLine:
    label: str
    # None: the raw demonstration; else the schedule for a demo.
    schedule: Callable[[Demo], tuple[ScheduleEntry, ...]] | None


def _phase(demo: Demo, name: str) -> int:
    return int(dict(demo.phases)[name])


def _key_lines(grasp_k: int, fdms: str, fdms_k: int, phase: str) -> tuple[KeyLine, ...]:
    return (
        KeyLine("raw demonstration", None),
        KeyLine(f"grasp synergy ({grasp_k} PCs)", lambda d: (ScheduleEntry(0, "grasp", grasp_k),)),
        KeyLine(
            f"grasp {grasp_k} -> FDMS {fdms} ({fdms_k} PC{'s' if fdms_k > 1 else ''})",
            lambda d: (
                ScheduleEntry(0, "grasp", grasp_k),
                ScheduleEntry(_phase(d, phase), f"fdms:{fdms}", fdms_k),
            ),
        ),
    )


KEY_LINES: dict[str, tuple[KeyLine, ...]] = {
    "switch": _key_lines(2, "MFFFF", 2, "press"),
    "scissors": _key_lines(4, "MMMFF", 4, "cycle1"),
    "spray": _key_lines(2, "FMFFF", 1, "pull"),
    "pen": _key_lines(2, "MFFFF", 2, "click"),
}


@dataclass
class SensitivityCell:
    task: str
    line: str
    variant: str
    causes: dict[str, int] = field(default_factory=dict)

    @property
    def trials(self) -> int:
        return sum(self.causes.values())

    @property
    def success_rate(self) -> float:
        return self.causes.get("ok", 0) / self.trials if self.trials else 0.0

    def to_dict(self) -> dict[str, object]:
        return {
            "task": self.task,
            "line": self.line,
            "variant": self.variant,
            "trials": self.trials,
            "success_rate": self.success_rate,
            "causes": {c: self.causes.get(c, 0) for c in CAUSES},
        }


def cell_text(cell: SensitivityCell) -> str:
    """``70 % (3 slipped)``: the success rate and the failures by cause."""
    failures = ", ".join(f"{n} {cause}" for cause, n in cell.causes.items() if cause != "ok" and n)
    return f"{100 * cell.success_rate:.0f} %" + (f" ({failures})" if failures else "")


def collect(
    outcomes: list[tuple[str, str, str, str]],
) -> list[SensitivityCell]:
    """Cells from (task, line, variant, cause) outcomes, in first-seen order."""
    cells: dict[tuple[str, str, str], Counter[str]] = {}
    for task, line, variant, cause in outcomes:
        cells.setdefault((task, line, variant), Counter())[cause] += 1
    return [SensitivityCell(t, ln, v, dict(c)) for (t, ln, v), c in cells.items()]


def table_markdown(cells: list[SensitivityCell]) -> str:
    """One row per task and line, one column per variant."""
    variants = list(VARIANTS)
    rows = ["| task | line | " + " | ".join(variants) + " |",
            "|---|---|" + "---|" * len(variants)]  # fmt: skip
    by_key = {(c.task, c.line, c.variant): c for c in cells}
    seen: list[tuple[str, str]] = []
    for c in cells:
        if (c.task, c.line) not in seen:
            seen.append((c.task, c.line))
    for task, line in seen:
        texts = [
            cell_text(by_key[(task, line, v)]) if (task, line, v) in by_key else "–"
            for v in variants
        ]
        rows.append(f"| {task} | {line} | " + " | ".join(texts) + " |")
    return "\n".join(rows) + "\n"


Job = tuple[str, str, int, str, str]  # task, demo name, key line index, line label, variant


def _postures(job: Job) -> np.ndarray | None:
    """The hand postures of a job's replay (None: the raw demonstration's)."""
    from app.evaluation.success import worker_database
    from synergies.approximation import approximate_sequence
    from synergies.datasets.demos import load_demo

    task, demo_name, line_index, _, _ = job
    line = KEY_LINES[task][line_index]
    if line.schedule is None:
        return None
    demo = load_demo(demo_name)
    return approximate_sequence(worker_database(), demo.t, demo.postures, line.schedule(demo))


def _sensitivity_trial(job: Job) -> str:
    from app.sim.posture_sequence import run_demo
    from synergies.datasets.demos import load_demo

    task, demo_name, _, _, variant = job
    return run_demo(task, load_demo(demo_name), _postures(job), adjust=VARIANTS[variant]).cause


def _sensitivity_group(jobs: list[Job], threads: int) -> list[str]:
    """The key lines of one demo in one variant: one tree of rollouts (``run_demos``),
    where the grasp synergy and grasp -> FDMS share their grasp."""
    from app.sim.posture_sequence import run_demos
    from synergies.datasets.demos import load_demo

    task, demo_name, _, _, variant = jobs[0]
    statuses = run_demos(
        task, load_demo(demo_name), [_postures(j) for j in jobs], VARIANTS[variant], threads
    )
    return [status.cause for status in statuses]


def run_sensitivity(
    tasks: Sequence[str],
    *,
    n_demos: int,
    workers: int,
    progress: Callable[[int, int], None] | None = None,
) -> list[SensitivityCell]:
    """Every key line of ``tasks`` on the first ``n_demos`` eval demos, in each variant."""
    from app.evaluation.success import run_grouped, run_jobs

    jobs: list[Job] = [
        (task, f"{task}-eval-{i}", index, line.label, variant)
        for task in tasks
        for index, line in enumerate(KEY_LINES[task])
        for variant in VARIANTS
        for i in range(n_demos)
    ]
    if legacy():
        causes = run_jobs(jobs, workers, progress, _sensitivity_trial)
    else:
        causes = run_grouped(jobs, lambda j: (j[0], j[1], j[4]), _sensitivity_group, workers,
                             progress)  # fmt: skip
    return collect([(j[0], j[3], j[4], c) for j, c in zip(jobs, causes, strict=True)])

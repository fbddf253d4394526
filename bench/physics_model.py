"""The scenes without their visual geoms (``app.sim.physics_model``) against the full
scenes: the same control sequences stepped in both, CPU time and bits.

Prints ONE JSON line. For each task scene and each of its first ``--demos`` evaluation
demonstrations, the control sequence a replay applies (``bench/sim.py``'s
``control_sequence``, from the scene's start) is rolled out with ``mujoco.rollout`` on the full model and on the physics
model, in turn, ``--repeat`` times each (each sequence's best CPU time counts: other
processes' load hits both alike). ``speedup`` is full CPU / physics CPU over all
sequences (the baseline is the full model, measured in the same run); ``same_bits``
says whether every state and sensor value of every sequence was equal.

    python bench/physics_model.py [--demos 3] [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import mujoco
import numpy as np
from sim import control_sequence

from app.sim.model import load_model
from app.sim.rollout_replay import roll

TASKS = ("switch", "scissors", "pen", "spray")


def _cpu(model: mujoco.MjModel, start: tuple[np.ndarray, ...]) -> float:
    data = mujoco.MjData(model)
    cpu = time.process_time()
    roll(model, data, *start)
    return time.process_time() - cpu


def bench_scene(scene: str, demos: int, repeat: int) -> dict[str, object]:
    full, physics = load_model(scene), load_model(scene, visuals=False)
    cpu = {"full": 0.0, "physics": 0.0}
    steps, same = 0, True
    for i in range(demos):
        start = control_sequence(scene, f"{scene}-eval-{i}")
        a = roll(full, mujoco.MjData(full), *start)
        b = roll(physics, mujoco.MjData(physics), *start)
        same = same and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
        times: dict[str, list[float]] = {"full": [], "physics": []}
        for _ in range(repeat):  # in turn, so a change of load weighs on both
            times["full"].append(_cpu(full, start))
            times["physics"].append(_cpu(physics, start))
        for kind, spent in times.items():
            cpu[kind] += min(spent)
        steps += len(start[2])
    return {
        "geoms_full": full.ngeom,
        "geoms_physics": physics.ngeom,
        "steps": steps,
        "us_per_step_full": round(cpu["full"] / steps * 1e6, 2),
        "us_per_step_physics": round(cpu["physics"] / steps * 1e6, 2),
        "speedup": round(cpu["full"] / cpu["physics"], 3),
        "same_bits": same,
        "_cpu": cpu,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--demos", type=int, default=3, help="evaluation demos per task")
    parser.add_argument("--repeat", type=int, default=5, help="rollouts of each sequence and model")
    args = parser.parse_args()
    load = round(os.getloadavg()[0], 2)
    scenes = {scene: bench_scene(scene, args.demos, args.repeat) for scene in TASKS}
    cpu = [s.pop("_cpu") for s in scenes.values()]
    full = sum(c["full"] for c in cpu)  # type: ignore[index]
    physics = sum(c["physics"] for c in cpu)  # type: ignore[index]
    print(
        json.dumps(
            {
                "scenes": scenes,
                "cpu_s_full": round(full, 3),
                "cpu_s_physics": round(physics, 3),
                "speedup": round(full / physics, 3),
                "same_bits": all(s["same_bits"] for s in scenes.values()),
                "loadavg_1min": load,
                "loadavg_1min_end": round(os.getloadavg()[0], 2),
            }
        )
    )


if __name__ == "__main__":
    main()

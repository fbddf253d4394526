"""Simulation speed: steps/s and real-time factor per scene, headless, one core.

Prints ONE JSON line. For each scene, ``hold`` steps raw MuJoCo from the start
keyframe with the servos holding it; ``demo_loop`` is the full loop (Simulation
object, per-sample hand and arm targets, task detector with the hold monitor)
replaying the scene's first eval demonstration as a whole task, reach to hold (its
arm path's IK is solved before the clock starts and reported as ``ik_seconds``).
Ratios are against the goal (20x real time) and against the bare hand+arm scene's raw
step rate, measured just before and after each scene's runs (issue 9 asks each task's
full replay for >= 0.3x).

    python bench/sim.py [--seconds 2.0]
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco

from app.sim.arm_path import arm_joint_path
from app.sim.model import SCENES, load_model
from app.sim.posture_sequence import replay_demo
from app.sim.simulation import Simulation
from synergies.datasets.demos import demo_names, load_demo

GOAL_REALTIME_FACTOR = 20.0
# Issue 9: a task's full demonstration replay at >= this share of the bare scene's
# raw step rate.
GOAL_RATIO_TO_BARE = 0.3


def bench_hold(scene: str, seconds: float) -> dict[str, float]:
    model = load_model(scene)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    steps = int(round(seconds / model.opt.timestep))
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    wall = time.perf_counter() - start
    return _figures(steps, steps * model.opt.timestep, wall)


def bench_demo_loop(scene: str) -> dict[str, object] | None:
    name = f"{scene}-eval-0"
    if name not in demo_names():
        return None
    demo = load_demo(name)
    sim = Simulation(scene)
    ik_start = time.perf_counter()
    if demo.palm_offset is not None:
        arm_joint_path(scene, demo.palm_offset)  # cached: the replay reuses it
    ik_seconds = time.perf_counter() - ik_start
    start = time.perf_counter()
    result = replay_demo(sim, demo)
    wall = time.perf_counter() - start
    steps = int(round(result.sim_seconds / sim.model.opt.timestep))
    figures: dict[str, object] = dict(_figures(steps, result.sim_seconds, wall))
    figures["success"] = result.status.success
    figures["cause"] = result.status.cause
    figures["ik_seconds"] = round(ik_seconds, 3)
    return figures


def _figures(steps: int, sim_seconds: float, wall: float) -> dict[str, float]:
    factor = sim_seconds / wall
    return {
        "steps_per_s": round(steps / wall, 1),
        "realtime_factor": round(factor, 2),
        "ratio_to_goal": round(factor / GOAL_REALTIME_FACTOR, 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per hold run")
    args = parser.parse_args()
    report: dict[str, object] = {"goal_realtime_factor": GOAL_REALTIME_FACTOR, "timestep": 0.002}
    scenes: dict[str, dict[str, object]] = {}
    for scene in SCENES:
        # The bare scene's raw rate just before and after each scene's runs: on a
        # shared machine the load changes within a run, so each ratio is taken
        # against the baseline measured beside it.
        before = bench_hold("bare", args.seconds)
        scenes[scene] = {
            "hold": bench_hold(scene, args.seconds),
            "demo_loop": bench_demo_loop(scene),
        }
        after = bench_hold("bare", args.seconds)
        bare_steps = (before["steps_per_s"] + after["steps_per_s"]) / 2
        baseline = (before["realtime_factor"] + after["realtime_factor"]) / 2
        entry = scenes[scene]
        entry["bare_steps_per_s_beside"] = round(bare_steps, 1)
        entry["hold"]["ratio_to_bare"] = round(entry["hold"]["realtime_factor"] / baseline, 3)  # type: ignore[index]
        if entry["demo_loop"] is not None:
            loop = entry["demo_loop"]
            loop["ratio_to_bare_raw_steps"] = round(loop["steps_per_s"] / bare_steps, 3)  # type: ignore[index,operator]
    ratios = [
        e["demo_loop"]["ratio_to_bare_raw_steps"]  # type: ignore[index]
        for name, e in scenes.items()
        if name != "bare" and e["demo_loop"] is not None
    ]
    task_factors = [
        min(e["hold"]["realtime_factor"], e["demo_loop"]["realtime_factor"])  # type: ignore[index]
        for name, e in scenes.items()
        if name != "bare" and e["demo_loop"] is not None
    ]
    report["scenes"] = scenes
    report["slowest_task_realtime_factor"] = min(task_factors) if task_factors else None
    report["meets_goal"] = bool(task_factors) and min(task_factors) >= GOAL_REALTIME_FACTOR
    report["goal_ratio_to_bare"] = GOAL_RATIO_TO_BARE
    report["slowest_task_replay_ratio_to_bare"] = min(ratios) if ratios else None  # type: ignore[type-var]
    report["meets_ratio_goal"] = bool(ratios) and min(ratios) >= GOAL_RATIO_TO_BARE  # type: ignore[operator]
    print(json.dumps(report))


if __name__ == "__main__":
    main()

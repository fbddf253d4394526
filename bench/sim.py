"""Simulation speed: steps/s and real-time factor per scene, headless, one core.

Prints ONE JSON line. For each scene, ``hold`` steps raw MuJoCo from the start
keyframe with the servos holding it. For each task scene, its first eval
demonstration replayed as a whole task, reach to hold (its arm path's IK is solved
before the clock starts and reported as ``ik_seconds``), three ways, in turn, each
``--repeat`` times (the best time counts; load from other processes hits all alike):

* ``replay``: ``replay_demo`` as ``fdms sim`` runs it: the rollout path, the task
  detector and hold monitor at 100 Hz and the grip probe included (issue 22's figure);
* ``rollout``: ``mujoco.rollout`` of the very control sequence the replay applies,
  from the same start state: the physics alone, stepped in C -- the limit;
* ``loop``: the same replay in the step loop (``engine="loop"``).

``replay_vs_rollout`` is the replay's steps/s over the rollout's (issue 22 asks >= 0.8
on every task); ``replay_vs_rollout_cpu`` the same in CPU time of the process (on a
machine shared with other runs the fairer figure: waits for a core do not count). The older figures stay: the full loop against the goal (20x real time)
and against the bare hand+arm scene's raw step rate, measured just before and after
each scene's runs (issue 9 asks >= 0.3x).

    python bench/sim.py [--seconds 2.0] [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import mujoco
import numpy as np

from app.sim.arm_path import arm_joint_path
from app.sim.model import SCENES, load_model
from app.sim.posture_sequence import prepare_replay, replay_demo
from app.sim.rollout_replay import get_state, roll, step_plan
from app.sim.simulation import Simulation
from synergies.datasets.demos import demo_names, load_demo

GOAL_REALTIME_FACTOR = 20.0
# Issue 9: a task's full demonstration replay at >= this share of the bare scene's
# raw step rate.
GOAL_RATIO_TO_BARE = 0.3
# Issue 22: the full replay at >= this share of the rollout of its control sequence.
GOAL_REPLAY_VS_ROLLOUT = 0.8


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


def _replay(scene: str, demo_name: str, engine: str) -> tuple[float, float, object]:
    """(wall s, CPU s of this process, result)."""
    demo = load_demo(demo_name)
    with Simulation(scene) as sim:
        start, cpu = time.perf_counter(), time.process_time()
        result = replay_demo(sim, demo, engine=engine)
        return time.perf_counter() - start, time.process_time() - cpu, result


def control_sequence(scene: str, demo_name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(start state, solver warm start, the control of every step) of the demo's replay
    from the scene's start: what ``roll`` needs to step it as the replay does."""
    demo = load_demo(demo_name)
    with Simulation(scene) as sim:
        replay = prepare_replay(sim, demo.t, demo.postures, palm_offset=demo.palm_offset)
        plan = step_plan(sim, replay)
        return get_state(sim.model, sim.data), sim.data.qacc_warmstart.copy(), plan.ctrl


def _rollout(scene: str, demo_name: str) -> tuple[float, float, int]:
    """The replay's control sequence (what it applies at each step), rolled out."""
    model = load_model(scene)
    state, warmstart, ctrl = control_sequence(scene, demo_name)
    data = mujoco.MjData(model)
    start, cpu = time.perf_counter(), time.process_time()
    roll(model, data, state, warmstart, ctrl)  # in this thread (nthread 0)
    return time.perf_counter() - start, time.process_time() - cpu, len(ctrl)


def bench_demo(scene: str, repeat: int) -> dict[str, object] | None:
    name = f"{scene}-eval-0"
    if name not in demo_names():
        return None
    demo = load_demo(name)
    ik_start = time.perf_counter()
    if demo.palm_offset is not None:
        arm_joint_path(scene, demo.palm_offset)  # cached: the replays reuse it
    ik_seconds = time.perf_counter() - ik_start
    kinds = ("replay", "rollout", "loop")
    best = dict.fromkeys(kinds, float("inf"))
    best_cpu = dict.fromkeys(kinds, float("inf"))
    results = {}
    steps = 0
    for _ in range(repeat):
        wall, cpu, results["replay"] = _replay(scene, name, "rollout")
        best["replay"], best_cpu["replay"] = min(best["replay"], wall), min(best_cpu["replay"], cpu)
        wall, cpu, steps = _rollout(scene, name)
        best["rollout"] = min(best["rollout"], wall)
        best_cpu["rollout"] = min(best_cpu["rollout"], cpu)
        wall, cpu, results["loop"] = _replay(scene, name, "loop")
        best["loop"], best_cpu["loop"] = min(best["loop"], wall), min(best_cpu["loop"], cpu)
    sim_seconds = steps * load_model(scene).opt.timestep
    figures: dict[str, object] = {
        kind: _figures(steps, sim_seconds, wall) for kind, wall in best.items()
    }
    status = results["replay"].status  # type: ignore[attr-defined]
    figures["replay_vs_rollout"] = round(best["rollout"] / best["replay"], 3)
    figures["loop_vs_rollout"] = round(best["rollout"] / best["loop"], 3)
    # CPU time of this process: what a machine shared with other runs does not blur
    # (a wait for a core is not counted); the same best-of-N.
    figures["replay_vs_rollout_cpu"] = round(best_cpu["rollout"] / best_cpu["replay"], 3)
    figures["loop_vs_rollout_cpu"] = round(best_cpu["rollout"] / best_cpu["loop"], 3)
    figures["same_result"] = results["replay"] == results["loop"]
    figures["success"] = status.success
    figures["cause"] = status.cause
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
    parser.add_argument("--repeat", type=int, default=5, help="runs of each replay; best counts")
    args = parser.parse_args()
    report: dict[str, object] = {
        "goal_realtime_factor": GOAL_REALTIME_FACTOR,
        "timestep": 0.002,
        "loadavg_1min": round(os.getloadavg()[0], 2),
    }
    scenes: dict[str, dict[str, object]] = {}
    for scene in SCENES:
        # The bare scene's raw rate just before and after each scene's runs: on a
        # shared machine the load changes within a run, so each ratio is taken
        # against the baseline measured beside it.
        before = bench_hold("bare", args.seconds)
        scenes[scene] = {
            "hold": bench_hold(scene, args.seconds),
            "demo": bench_demo(scene, args.repeat),
        }
        after = bench_hold("bare", args.seconds)
        bare_steps = (before["steps_per_s"] + after["steps_per_s"]) / 2
        baseline = (before["realtime_factor"] + after["realtime_factor"]) / 2
        entry = scenes[scene]
        entry["bare_steps_per_s_beside"] = round(bare_steps, 1)
        entry["hold"]["ratio_to_bare"] = round(entry["hold"]["realtime_factor"] / baseline, 3)  # type: ignore[index]
        if entry["demo"] is not None:
            demo = entry["demo"]
            for kind in ("replay", "loop"):
                demo[kind]["ratio_to_bare_raw_steps"] = round(
                    demo[kind]["steps_per_s"] / bare_steps, 3
                )  # type: ignore[index]
    tasks = {name: e["demo"] for name, e in scenes.items() if e["demo"] is not None}
    replay_ratios = [d["replay_vs_rollout"] for d in tasks.values()]  # type: ignore[index]
    cpu_ratios = [d["replay_vs_rollout_cpu"] for d in tasks.values()]  # type: ignore[index]
    bare_ratios = [d["replay"]["ratio_to_bare_raw_steps"] for d in tasks.values()]  # type: ignore[index]
    task_factors = [
        min(scenes[name]["hold"]["realtime_factor"], d["replay"]["realtime_factor"])  # type: ignore[index]
        for name, d in tasks.items()
    ]
    report["scenes"] = scenes
    report["goal_replay_vs_rollout"] = GOAL_REPLAY_VS_ROLLOUT
    report["slowest_replay_vs_rollout"] = min(replay_ratios) if replay_ratios else None  # type: ignore[type-var]
    report["meets_rollout_goal"] = (
        bool(replay_ratios) and min(replay_ratios) >= GOAL_REPLAY_VS_ROLLOUT
    )  # type: ignore[type-var, operator]
    report["slowest_replay_vs_rollout_cpu"] = min(cpu_ratios) if cpu_ratios else None  # type: ignore[type-var]
    report["meets_rollout_goal_cpu"] = (
        bool(cpu_ratios) and min(cpu_ratios) >= GOAL_REPLAY_VS_ROLLOUT
    )  # type: ignore[type-var, operator]
    report["loadavg_1min_end"] = round(os.getloadavg()[0], 2)
    report["same_results"] = all(d["same_result"] for d in tasks.values())  # type: ignore[index]
    report["slowest_task_realtime_factor"] = min(task_factors) if task_factors else None
    report["meets_goal"] = bool(task_factors) and min(task_factors) >= GOAL_REALTIME_FACTOR
    report["goal_ratio_to_bare"] = GOAL_RATIO_TO_BARE
    report["slowest_task_replay_ratio_to_bare"] = min(bare_ratios) if bare_ratios else None  # type: ignore[type-var]
    report["meets_ratio_goal"] = bool(bare_ratios) and min(bare_ratios) >= GOAL_RATIO_TO_BARE  # type: ignore[operator, type-var]
    print(json.dumps(report))


if __name__ == "__main__":
    main()

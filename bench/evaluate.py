"""Sweep throughput: trials/s of the local process pool and of Ray against the
single-process loop, on the same jobs in the same run.

Prints ONE JSON line. Goals: pool >= 1.8x the single-process loop on 2 cores, and
Ray (a local instance of as many CPUs as the pool has workers) >= 0.8x the pool.
Ray is timed warm, as a cluster that is already up runs a sweep: ``ray.init`` and one
round of trials that starts its worker processes are measured apart
(``ray_init_s``, ``ray_warmup_s``) and left out of its rate. Every backend must give
the same records (``same_records``). The machine may be shared: each backend runs
``--repeat`` times, interleaved, and its best time counts; the 1-minute load average
at the start is printed beside the figures.

    python bench/evaluate.py [--task spray] [--pcs 2] [--trials 8] [--workers N] [--no-ray]

``--engines``: the paper's evaluation (``fdms evaluate``) with the step loop that
replayed it before (``FDMS_REPLAY=loop``: one replay per job, models compiled and arm
paths solved in every process) and with the rollout path (the default), task by task,
the two in turn: replays/s of each, the speed-up in wall and in CPU time (the CPU time
of the command's process tree; on a shared machine the fairer figure), and whether
each task's two ``results.json`` are byte for byte the same. Goal: >= 2x. ``--whole``
runs the whole ``fdms evaluate`` (all tasks, one command and one ``results.json`` per
engine, the step loop first) instead of task by task.

    python bench/evaluate.py --engines [--whole] [--task all] [--demos 10] [--workers N]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from app.evaluation.backends import Job, PoolBackend, RayBackend, SerialBackend
from app.evaluation.store import SweepSettings
from app.evaluation.sweep import plan
from app.evaluation.trials import TrialRecord

GOAL_POOL = 1.8
GOAL_RAY = 0.8


def _timed(backend: object, jobs: list[Job]) -> tuple[float, list[TrialRecord]]:
    start = time.perf_counter()
    records = list(backend.run(jobs))  # type: ignore[attr-defined]
    return time.perf_counter() - start, records


def _key(r: TrialRecord) -> tuple[str, str, int, int]:
    return (r.task, r.line, r.k, r.index)


def _same(a: list[TrialRecord], b: list[TrialRecord]) -> bool:
    return len(a) == len(b) and all(
        x.same_outcome(y) for x, y in zip(sorted(a, key=_key), sorted(b, key=_key), strict=True)
    )


GOAL_ENGINES = 2.0
ROOT = Path(__file__).resolve().parents[1]


EVALUATION_TASKS = ("scissors", "switch", "spray", "pen")


def _evaluate(engine: str, task: str, out: Path, args: argparse.Namespace) -> tuple[float, float]:
    """``fdms evaluate --task task -o out`` with ``engine``: (wall s, CPU s of its
    process tree)."""
    command = [sys.executable, "-m", "app.cli", "evaluate", "--task", task,
               "--demos", str(args.demos), "-o", str(out), "--format", "json"]  # fmt: skip
    if args.workers:
        command += ["--workers", str(args.workers)]
    env = {**os.environ, "FDMS_REPLAY": engine}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _replays(results: dict[str, Any]) -> int:
    return sum(
        len(line["pcs"]) * line["trials"]
        for experiment in results["experiments"]
        for line in experiment["lines"]
    )


def engines(args: argparse.Namespace) -> None:
    """Task by task, the two engines in turn (the first one alternating), so that a
    load that changes during the run weighs on both alike."""
    load = os.getloadavg()[0]
    tasks = EVALUATION_TASKS if args.task == "all" else (args.task,)
    if args.whole:
        tasks = ("all",)  # one `fdms evaluate --task all` per engine
    totals = {"loop": [0.0, 0.0], "rollout": [0.0, 0.0]}
    per_task: dict[str, dict[str, object]] = {}
    same = True
    replays = 0
    with tempfile.TemporaryDirectory() as tmp:
        for n, task in enumerate(tasks):
            order = ("loop", "rollout") if n % 2 == 0 else ("rollout", "loop")
            figures: dict[str, tuple[float, float]] = {}
            documents: dict[str, bytes] = {}
            for engine in order:
                out = Path(tmp) / engine / task
                figures[engine] = _evaluate(engine, task, out, args)
                documents[engine] = (out / "results.json").read_bytes()
                totals[engine][0] += figures[engine][0]
                totals[engine][1] += figures[engine][1]
            task_replays = _replays(json.loads(documents["loop"]))
            replays += task_replays
            same = same and documents["loop"] == documents["rollout"]
            per_task[task] = {
                "replays": task_replays,
                "order": list(order),
                "loop_seconds": round(figures["loop"][0], 2),
                "rollout_seconds": round(figures["rollout"][0], 2),
                "speedup": round(figures["loop"][0] / figures["rollout"][0], 3),
                "speedup_cpu": round(figures["loop"][1] / figures["rollout"][1], 3),
                "same_results": documents["loop"] == documents["rollout"],
                "same_results_parsed": json.loads(documents["loop"])
                == json.loads(documents["rollout"]),
                "results_bytes": len(documents["loop"]),
            }
    (loop_wall, loop_cpu), (new_wall, new_cpu) = totals["loop"], totals["rollout"]
    out: dict[str, object] = {
        "bench": "evaluate-engines",
        "task": args.task,
        "whole": bool(args.whole),
        "demos": args.demos,
        "replays": replays,
        "cores": os.cpu_count(),
        "workers": args.workers or os.cpu_count(),
        "loadavg_1min_start": round(load, 2),
        "loadavg_1min_end": round(os.getloadavg()[0], 2),
        "loop_seconds": round(loop_wall, 2),
        "rollout_seconds": round(new_wall, 2),
        "loop_replays_per_s": round(replays / loop_wall, 3),
        "rollout_replays_per_s": round(replays / new_wall, 3),
        "speedup": round(loop_wall / new_wall, 3),
        "loop_cpu_seconds": round(loop_cpu, 1),
        "rollout_cpu_seconds": round(new_cpu, 1),
        "speedup_cpu": round(loop_cpu / new_cpu, 3),
        "goal_speedup": GOAL_ENGINES,
        "meets_goal": loop_wall / new_wall >= GOAL_ENGINES,
        "same_results": same,
        "tasks": per_task,
    }
    print(json.dumps(out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engines", action="store_true",
                        help="fdms evaluate with the step loop, then the rollout path")  # fmt: skip
    parser.add_argument("--whole", action="store_true",
                        help="with --engines: the whole fdms evaluate per engine, not task by task")  # fmt: skip
    parser.add_argument("--demos", type=int, default=10, help="with --engines: demos per task")
    parser.add_argument("--task", help="default: spray (all with --engines)")
    parser.add_argument("--pcs", default="2", help="comma-separated numbers of PCs")
    parser.add_argument("--trials", type=int, default=6, help="trials per condition")
    parser.add_argument("--repeat", type=int, default=3, help="runs per backend; best counts")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    parser.add_argument("--no-ray", action="store_true", help="leave Ray out")
    args = parser.parse_args()
    if args.engines:
        args.task = args.task or "all"
        engines(args)
        return
    args.task = args.task or "spray"
    pcs = tuple(int(k) for k in args.pcs.split(","))
    args.workers = args.workers or os.cpu_count() or 1
    jobs = plan(SweepSettings(1, args.trials, (args.task,), pcs))

    load = os.getloadavg()[0]
    ray: Any = None
    if not args.no_ray:
        import ray

        t0 = time.perf_counter()
        ray.init(num_cpus=args.workers, include_dashboard=False, logging_level="error")
        ray_init_s = time.perf_counter() - t0
        ray_backend = RayBackend("local", args.workers)
        ray_warmup_s, _ = _timed(ray_backend, jobs[: args.workers])
    best: dict[str, float] = {}
    records: dict[str, list[TrialRecord]] = {}
    for _ in range(args.repeat):
        backends: list[tuple[str, object]] = [
            ("serial", SerialBackend()),
            ("pool", PoolBackend(args.workers)),
        ]
        if ray is not None:
            backends.append(("ray", ray_backend))
        for name, backend in backends:
            seconds, records[name] = _timed(backend, jobs)
            best[name] = min(best.get(name, float("inf")), seconds)
    out: dict[str, object] = {
        "bench": "evaluate",
        "task": args.task,
        "trials": len(jobs),
        "repeat": args.repeat,
        "cores": os.cpu_count(),
        "workers": args.workers,
        "loadavg_1min": round(load, 2),
        "serial_trials_per_s": round(len(jobs) / best["serial"], 3),
        "pool_trials_per_s": round(len(jobs) / best["pool"], 3),
        "pool_vs_serial": round(best["serial"] / best["pool"], 3),
        "goal_pool_vs_serial": GOAL_POOL,
    }
    same = _same(records["serial"], records["pool"])
    if ray is not None:
        ray.shutdown()
        same = same and _same(records["serial"], records["ray"])
        out.update(
            ray_init_s=round(ray_init_s, 3),
            ray_warmup_s=round(ray_warmup_s, 3),
            ray_trials_per_s=round(len(jobs) / best["ray"], 3),
            ray_vs_pool=round(best["pool"] / best["ray"], 3),
            goal_ray_vs_pool=GOAL_RAY,
        )
    out["same_records"] = same
    print(json.dumps(out))


if __name__ == "__main__":
    main()

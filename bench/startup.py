"""Start-up overhead of ``fdms sim``: a second ``fdms sim --scene switch --demo
switch-eval-0`` (arm path's IK cache warm) against the replay itself.

Prints ONE JSON line. Each run is a fresh process (``python -m app.cli sim ...
--format json``); its wall time and its CPU time (``RUSAGE_CHILDREN``) are measured
from here, and the replay's own wall and CPU time are the ``wall_seconds`` and
``cpu_seconds`` it reports. A baseline older than ``cpu_seconds`` is charged the
current runs' median replay CPU: the replay is the same work in both. Overheads:

* ``overhead_wall_s`` = process wall - the replay's reported wall (issue 22 asks
  <= 1.5 s, quiet and under load);
* ``overhead_cpu_s`` = process CPU - the replay's CPU (on a shared machine the
  figure that decides the wall time: under load a process gets about
  cores / load of a core, so its wall is about CPU x load / cores).

For scale, the floor: ``python -c "import numpy, mujoco"`` (with ``MUJOCO_GL=disable``
and one OpenBLAS thread, as ``fdms sim`` loads them), run in turn with the others:
``floor`` is what any fresh process that replays pays before the project's own code.

The baseline is the code of ``--baseline REV`` (default: the commit before the
start-up work), extracted into a temporary directory and run the same way,
interleaved with the working tree's runs so that a changing load weighs on both
alike; ``ratio_cpu`` / ``ratio_wall`` are baseline overhead / current overhead (the
medians). The 1-minute load average at the start and the end is printed beside
the figures.

``PYTHONDONTWRITEBYTECODE`` (set in some environments) makes every start compile the
project's modules from source; ``--bytecode`` lets both runs cache bytecode (in a
temporary ``PYTHONPYCACHEPREFIX``), as an installed package does.

    python bench/startup.py [--repeat 7] [--baseline REV] [--bytecode]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from baseline_revision import extract_revision

ROOT = Path(__file__).resolve().parents[1]
# The commit before issue 22's start-up work (lazy imports, --version on demand).
BASELINE_REV = "00b810c"
GOAL_OVERHEAD_S = 1.5
COMMAND = ("sim", "--scene", "switch", "--demo", "switch-eval-0", "--format", "json")


def _run(root: Path, env: dict[str, str]) -> tuple[float, float, float, float | None]:
    """One ``fdms sim`` from ``root``: (process wall, process CPU, replay wall, replay
    CPU if it reports it)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", *COMMAND],
        cwd=root,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    report = json.loads(done.stdout)
    replay_cpu = report.get("cpu_seconds")
    return wall, cpu, float(report["wall_seconds"]), replay_cpu


def _floor(env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU of a bare ``import numpy, mujoco`` in a fresh process."""
    floor_env = {**env, "MUJOCO_GL": "disable", "OPENBLAS_NUM_THREADS": "1"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import numpy, mujoco"], env=floor_env, check=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _median(values: list[float]) -> float:
    return round(statistics.median(values), 3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs of each code")
    parser.add_argument("--baseline", default=BASELINE_REV, help="git revision to compare with")
    parser.add_argument("--bytecode", action="store_true",
                        help="let Python cache bytecode (a temporary PYTHONPYCACHEPREFIX)")  # fmt: skip
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        base = extract_revision(args.baseline, Path(tmp) / "baseline")
        env = dict(os.environ)
        if args.bytecode:
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            env["PYTHONPYCACHEPREFIX"] = str(Path(tmp) / "pycache")
        roots = {"current": ROOT, "baseline": base}
        for root in roots.values():  # warm: IK cache, page cache, bytecode
            _run(root, env)
        runs: dict[str, list[tuple[float, float, float, float | None]]] = {n: [] for n in roots}
        floor: list[tuple[float, float]] = []
        for _ in range(args.repeat):
            for name, root in roots.items():
                runs[name].append(_run(root, env))
            floor.append(_floor(env))
    reported = [f[3] for f in runs["current"] if f[3] is not None]
    replay_cpu = statistics.median(reported)
    out: dict[str, object] = {
        "bench": "startup",
        "command": "fdms " + " ".join(COMMAND),
        "repeat": args.repeat,
        "baseline_rev": args.baseline,
        "bytecode": bool(args.bytecode) or not os.environ.get("PYTHONDONTWRITEBYTECODE"),
        "cores": os.cpu_count(),
        "loadavg_1min_start": round(load_start, 2),
    }
    medians: dict[str, tuple[float, float]] = {}
    for name, figures in runs.items():
        wall_over = [f[0] - f[2] for f in figures]
        cpu_over = [f[1] - (replay_cpu if f[3] is None else f[3]) for f in figures]
        medians[name] = (statistics.median(wall_over), statistics.median(cpu_over))
        out[name] = {
            "process_wall_s": _median([f[0] for f in figures]),
            "process_cpu_s": _median([f[1] for f in figures]),
            "replay_wall_s": _median([f[2] for f in figures]),
            "replay_cpu_s": _median([replay_cpu if f[3] is None else f[3] for f in figures]),
            "overhead_wall_s": _median(wall_over),
            "overhead_wall_s_max": round(max(wall_over), 3),
            "overhead_cpu_s": _median(cpu_over),
            "overhead_cpu_s_min": round(min(cpu_over), 3),
        }
    out["floor"] = {
        "what": "python -c 'import numpy, mujoco'",
        "wall_s": _median([f[0] for f in floor]),
        "cpu_s": _median([f[1] for f in floor]),
    }
    out["ratio_wall"] = round(medians["baseline"][0] / medians["current"][0], 3)
    out["ratio_cpu"] = round(medians["baseline"][1] / medians["current"][1], 3)
    out["goal_overhead_wall_s"] = GOAL_OVERHEAD_S
    out["meets_goal"] = medians["current"][0] <= GOAL_OVERHEAD_S
    out["loadavg_1min_end"] = round(os.getloadavg()[0], 2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()

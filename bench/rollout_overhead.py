"""The rollout path's own overhead: ``fdms evaluate`` with the step loop and the rollout
path of a baseline revision, and the rollout path of the working tree, interleaved.

Prints ONE JSON line. ``bench/evaluate.py --engines --whole`` runs each engine once,
the step loop first, so on a shared machine a load that changes between the two
phases decides the ratio (both wall and CPU time: waiting for a core does not count,
but sharing caches with other processes does). Here the three run in turn, the order
reversed every round, on a subset (``--demos`` per task, all tasks), ``--repeat``
rounds; medians of wall and CPU time (the command's process tree), their ratios, and
whether every run's ``results.json`` is the same byte for byte.

``--today REV`` adds the evaluation of revision REV as it was (``today``; its engine,
whatever it was: for ``f1116ba``, the last main before the rollout path, the step
loop), for issue 22's own measure: ``fdms evaluate`` against "today's loop", the code
of the day the issue was filed, rather than the loop engine kept beside the rollout
path (``FDMS_REPLAY=loop``), which shares the later cuts of the code the two engines
have in common. ``--no-baseline-rollout`` leaves the baseline's rollout path out (with
``--baseline HEAD``, ``loop`` is then the working tree's own loop engine, committed).

    python bench/rollout_overhead.py [--demos 1] [--repeat 3] [--baseline REV] [--workers 2]
        [--today REV] [--no-baseline-rollout]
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
BASELINE_REV = "00b810c"  # before the overhead cuts of issue 22's follow-up


def _evaluate(root: Path, engine: str, out: Path, args: argparse.Namespace) -> tuple[float, float]:
    command = [sys.executable, "-m", "app.cli", "evaluate", "--demos", str(args.demos),
               "--workers", str(args.workers), "-o", str(out), "--format", "json"]  # fmt: skip
    env = {**os.environ, "FDMS_REPLAY": engine}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, cwd=root, env=env, check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


# (name, numerator, denominator) of each ratio printed, when both ran.
RATIOS = (
    ("loop_vs_rollout", "loop", "rollout"),
    ("loop_vs_baseline_rollout", "loop", "baseline_rollout"),
    ("baseline_vs_rollout", "baseline_rollout", "rollout"),
    ("today_vs_rollout", "today", "rollout"),
    ("today_vs_loop", "today", "loop"),
)


def _ratios(med: dict[str, tuple[float, float]]) -> dict[str, float]:
    """Each ratio of medians in CPU and in wall time, for the runs that ran."""
    out: dict[str, float] = {}
    for name, a, b in RATIOS:
        if a in med and b in med:
            out[f"{name}_cpu"] = round(med[a][1] / med[b][1], 3)
            out[f"{name}_wall"] = round(med[a][0] / med[b][0], 3)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", type=int, default=1, help="demos per task")
    parser.add_argument("--repeat", type=int, default=3, help="rounds")
    parser.add_argument("--workers", type=int, default=2, help="fdms evaluate --workers")
    parser.add_argument("--baseline", default=BASELINE_REV, help="git revision to compare with")
    parser.add_argument("--today", metavar="REV", help="also the evaluation of REV as it was")
    parser.add_argument("--no-baseline-rollout", action="store_true",
                        help="leave out the baseline's rollout path")  # fmt: skip
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        base = extract_revision(args.baseline, Path(tmp) / "baseline")
        runs = {"loop": (base, "loop"), "baseline_rollout": (base, "rollout"),
                "rollout": (ROOT, "rollout")}  # fmt: skip
        if args.no_baseline_rollout:
            del runs["baseline_rollout"]
        if args.today:
            runs["today"] = (extract_revision(args.today, Path(tmp) / "today"), "loop")
        figures: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
        documents: set[bytes] = set()
        for r in range(args.repeat):
            names = list(runs) if r % 2 == 0 else list(reversed(runs))
            for name in names:
                root, engine = runs[name]
                out = Path(tmp) / f"{name}-{r}"
                figures[name].append(_evaluate(root, engine, out, args))
                documents.add((out / "results.json").read_bytes())
    med = {
        name: (statistics.median(w for w, _ in f), statistics.median(c for _, c in f))
        for name, f in figures.items()
    }
    result: dict[str, object] = {
        "bench": "rollout-overhead",
        "demos_per_task": args.demos,
        "repeat": args.repeat,
        "workers": args.workers,
        "baseline_rev": args.baseline,
        "cores": os.cpu_count(),
        "loadavg_1min_start": round(load_start, 2),
        **{f"{name}_wall_s": round(w, 2) for name, (w, _) in med.items()},
        **{f"{name}_cpu_s": round(c, 2) for name, (_, c) in med.items()},
        "today_rev": args.today,
        **_ratios(med),
        "same_results": len(documents) == 1,
        "loadavg_1min_end": round(os.getloadavg()[0], 2),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()

"""Measure the hold figures of hand_assets/README.md: per task, the raw, loosened and
broken demonstrations' causes and drifts, and the grasp alone's free actuation over the ten (raw
and grasp-synergy projections at 1-3 PCs). Prints one JSON line per task.

    PYTHONPATH=. python scripts/measure_hold.py [task ...]
"""

from __future__ import annotations

import json
import sys
from collections import Counter

from app.sim.posture_sequence import run_demo
from synergies.approximation import ScheduleEntry, approximate_sequence
from synergies.database import SynergyDatabase
from synergies.datasets.controls import broken_demo, grasp_only_demo, loosened_demo
from synergies.datasets.demos import EVAL_COUNT, load_demo


def main(tasks: list[str]) -> None:
    database = SynergyDatabase.build_default()
    for task in tasks:
        names = [f"{task}-eval-{i}" for i in range(EVAL_COUNT)]
        row: dict[str, object] = {"task": task}
        for kind, make in (
            ("raw", load_demo),
            ("loosened", loosened_demo),
            ("broken", broken_demo),
        ):
            statuses = [run_demo(task, make(name)) for name in names]
            row[kind] = {
                "causes": dict(Counter(s.cause for s in statuses)),
                "drift_mm": [min(s.detail["object_drift_mm"] for s in statuses),
                             max(s.detail["object_drift_mm"] for s in statuses)],
                "drift_deg": [min(s.detail["object_drift_deg"] for s in statuses),
                              max(s.detail["object_drift_deg"] for s in statuses)],
                "actuation": [min(s.detail["actuation"] for s in statuses),
                              max(s.detail["actuation"] for s in statuses)],
                "held_seconds_min": min(s.detail["held_seconds"] for s in statuses),
            }  # fmt: skip
        free: dict[str, list[float]] = {}
        for pcs in (None, 1, 2, 3):
            values = []
            for name in names:
                demo = grasp_only_demo(name)
                postures = None
                if pcs is not None:
                    schedule = (ScheduleEntry(0, "grasp", pcs),)
                    postures = approximate_sequence(database, demo.t, demo.postures, schedule)
                values.append(run_demo(task, demo, postures).detail["actuation"])
            free["raw" if pcs is None else f"{pcs}pc"] = [min(values), max(values)]
        row["grasp_alone_actuation"] = free
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or ["switch", "scissors", "spray"])

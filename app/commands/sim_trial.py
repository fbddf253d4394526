"""``fdms sim --trial-seed S:I``: one randomized trial of a sweep, by itself.

Registered by ``app/commands/sim.py``. The demo is perturbed exactly as trial ``I``
of the sweep seeded ``S`` (``app/evaluation/trials.py``) and, with ``--line`` and
``--pcs``, approximated by that synergy line first; the printed record is the one the
sweep stored for that trial (all but the wall time).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict

from app.evaluation.success import EXPERIMENTS
from app.evaluation.trials import TrialSeed, find_line, reproduce_command, run_demo_trial
from synergies.datasets.controls import broken_demo
from synergies.datasets.demos import load_demo
from synergies.errors import FdmsError, UnknownNameError


def run(args: argparse.Namespace) -> int:
    if args.trial_seed is None:
        raise FdmsError("--line and --pcs need --trial-seed SEED:INDEX")
    trial = TrialSeed.parse(args.trial_seed)
    task = next((name for name, e in EXPERIMENTS.items() if e.scene == args.scene), None)
    if task is None:
        raise UnknownNameError("task scene for --trial-seed", args.scene, EXPERIMENTS)
    if not args.demo:
        raise FdmsError("--trial-seed needs --demo")
    if args.seconds is not None or args.realtime:
        raise FdmsError(
            "--trial-seed replays as the sweep does; it takes no --seconds or --realtime"
        )
    if args.perturb is not None:
        # The trial's perturbation is the one its seed draws (printed with the record).
        raise FdmsError(f"--perturb {args.perturb}: --trial-seed perturbs as the sweep does")
    if (args.line is None) != (args.pcs is None):
        raise FdmsError("--line and --pcs go together")
    line = None
    if args.line is not None:
        line = find_line(task, args.line)
        if args.pcs not in line.pcs:
            raise FdmsError(f"--pcs {args.pcs}: {line.label!r} has {list(line.pcs)}")
    demo = broken_demo(args.demo) if args.broken else load_demo(args.demo)
    if demo.task != task:
        raise FdmsError(
            f"demo {args.demo!r} is a {demo.task} demonstration; use --scene {demo.task}"
        )
    record = run_demo_trial(task, demo, line, args.pcs or 0, trial)
    if args.format == "json":
        print(json.dumps(asdict(record), ensure_ascii=False))
        return 0
    print(f"scene {args.scene}  demo {record.demo}  trial {trial}  {record.line} k={record.k}")
    print(f"{record.text}  success={record.success}  cause={record.cause}")
    print(f"object drift {record.drift_mm:.1f} mm / {record.drift_deg:.1f} deg")
    print(f"simulated {record.sim_seconds:.2f} s in {record.wall_seconds:.2f} s")
    print(f"perturbation {record.perturbation}")
    if line is not None:
        print(f"reproduce: {reproduce_command(record)}")
    return 0

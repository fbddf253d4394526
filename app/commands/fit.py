"""``fdms fit``: build a synergy database (grasp synergy, 12 FDMS, task synergies)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from app.commands.common import (
    add_data_arguments,
    add_hand_argument,
    hand_description,
    load_grasp_data,
    load_hand_argument,
    print_json,
)
from synergies.atomicfile import check_targets
from synergies.database import SynergyDatabase, database_paths
from synergies.errors import FdmsError
from synergies.hand import HAND
from synergies.io import load_postures


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "fit",
        help="fit a synergy database: grasp synergy, the 12 FDMS, task synergies and the "
        "automatic unit selector",
        description="Fit the grasp synergy and the 12 standard FDMS on grasp data, and one "
        "task-specific synergy per --demos TASK=FILE, and save the database as "
        "DB.yaml (or DB.yml) with its arrays in DB.npz beside it. Without --data and --demos "
        "the embedded grasps and task demonstrations are used. The automatic unit selector "
        "(--synergy auto) is fitted on the embedded labelled demonstrations and saved too. "
        "With --hand, the database of another robot hand: grasps and demonstrations (human "
        "postures) mapped through its hand file, its units the 12 reduced to its fingers; "
        "the automatic selector is the paper's hand's only and is left out.",
    )
    add_data_arguments(parser)
    add_hand_argument(parser)
    parser.add_argument(
        "--demos",
        action="append",
        default=[],
        metavar="TASK=FILE",
        help="demonstrations of a task (repeatable; several files per task allowed)",
    )
    parser.add_argument(
        "-o", "--output", required=True, metavar="DB.yaml", help="database to write (+ .npz beside)"
    )
    parser.add_argument("--format", choices=("text", "json"), default="text", help="output format")
    parser.set_defaults(func=run)


def _parse_demos(specs: list[str], args: argparse.Namespace) -> dict[str, list[np.ndarray]]:
    demos: dict[str, list[np.ndarray]] = {}
    for spec in specs:
        task, sep, file = spec.partition("=")
        if not sep or not task or not file:
            raise FdmsError(f"--demos {spec!r}: expected TASK=FILE, e.g. scissors=demo.csv")
        if not task.replace("-", "").replace("_", "").isalnum():
            raise FdmsError(f"--demos {spec!r}: task name {task!r} must be letters, digits, - or _")
        data = load_postures(file, args.columns, degrees=args.degrees)
        demos.setdefault(task, []).append(data.postures)
    return demos


def run(args: argparse.Namespace) -> int:
    output = Path(args.output)
    if output.suffix.lower() not in (".yaml", ".yml"):
        raise FdmsError(f"-o {output}: the database file must end in .yaml or .yml")
    # Both files, before the fit: a directory in the way of either is refused at once,
    # and nothing is written (save() checks them again before its first byte).
    check_targets(database_paths(output))
    hand = hand_description(load_hand_argument(args))
    source, postures = load_grasp_data(args, hand)
    if args.data is None and not args.demos:
        from synergies.datasets import default_task_training_sets

        demos = default_task_training_sets()
    else:
        demos = _parse_demos(args.demos, args)
    if hand is not HAND:  # demonstrations are human postures, like the grasps
        demos = {task: [hand.from_human(d) for d in runs] for task, runs in demos.items()}
    # Everything is read and fitted before anything is written.
    database = SynergyDatabase.build(postures, demos, args.mode, hand=hand)
    # The automatic unit selector is fitted on the embedded demonstrations, whose
    # phase labels give the true unit per sample (user demo files carry no labels);
    # they are the paper's hand's, so another hand's database has none.
    if hand is HAND:
        database.auto_selector()
    saved = database.save(output)
    summary = {
        "database": str(saved),
        "arrays": str(saved.with_suffix(".npz")),
        "data": source,
        "mode": args.mode,
        "synergies": list(database.names),
        "selector_units": list(database.auto_selector().units) if hand is HAND else [],
    }
    if hand is not HAND:
        summary["hand"] = hand.name
    if args.format == "json":
        print_json(summary)
    else:
        print(
            f"wrote {saved} (+ {saved.with_suffix('.npz').name}): {len(database.names)} synergies"
        )
        print("  " + ", ".join(database.names))
    return 0

"""Argument helpers shared by several subcommands."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from synergies.database import SynergyDatabase
from synergies.datasets import grasp_set
from synergies.io import load_postures
from synergies.pca import MODES

EMBEDDED_GRASPS = "embedded:feix-33"


def add_data_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data",
        metavar="FILE",
        help="grasp postures (.csv/.mat/.npz); default: the embedded 33 Feix grasps",
    )
    parser.add_argument("--columns", metavar="MAP.yaml", help="YAML map of file columns to joints")
    parser.add_argument("--degrees", action="store_true", help="the file's angles are in degrees")
    parser.add_argument(
        "--mode",
        choices=MODES,
        default="centred",
        help="centred: p_hat = mu + S S^T (p - mu) (default); paper: p_hat = S S^T p as the "
        "paper writes it. Both share S and the eigenvalues, so contribution ratios agree",
    )


def load_grasp_data(args: argparse.Namespace) -> tuple[str, np.ndarray]:
    if args.data is None:
        if args.columns or args.degrees:
            from synergies.errors import FdmsError

            raise FdmsError("--columns and --degrees apply to --data FILE only")
        return EMBEDDED_GRASPS, np.asarray(grasp_set())
    data = load_postures(args.data, args.columns, degrees=args.degrees)
    return data.source, data.postures


def load_database(path: str | None) -> SynergyDatabase:
    """``--db FILE`` or, when not given, the database built on the embedded data."""
    if path is None:
        return SynergyDatabase.build_default()
    return SynergyDatabase.load(Path(path))


def print_json(document: object) -> None:
    json.dump(document, sys.stdout)
    sys.stdout.write("\n")

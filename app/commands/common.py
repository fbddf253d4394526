"""Argument helpers shared by several subcommands."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from synergies.atomicfile import check_directory_target
from synergies.datasets import grasp_set, hand_grasp_set
from synergies.errors import FdmsError
from synergies.hand import HAND, HandDescription
from synergies.pca import MODES

if TYPE_CHECKING:
    from hand_assets.handfile import LoadedHand
    from synergies.database import SynergyDatabase

EMBEDDED_GRASPS = "embedded:feix-33"


def add_hand_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--hand",
        metavar="FILE",
        help="the robot hand: a hand file (YAML, see docs/hands.md) or a built-in hand "
        "(paper, four_finger, five_finger); default: the paper's 10-DoF hand",
    )


def load_hand_argument(args: argparse.Namespace) -> LoadedHand | None:
    """``--hand FILE`` loaded and checked (MuJoCo reads its MJCF), or None."""
    text = getattr(args, "hand", None)
    if text is None:
        return None
    from hand_assets.handfile import hand_path, load_hand

    return load_hand(hand_path(text))


def hand_description(loaded: LoadedHand | None) -> HandDescription:
    return HAND if loaded is None else loaded.description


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


def load_grasp_data(
    args: argparse.Namespace, hand: HandDescription = HAND
) -> tuple[str, np.ndarray]:
    """The grasp postures in ``hand``'s joint space: the file's (or the embedded) human
    postures, mapped through the hand's mapping for another hand than the paper's."""
    if args.data is None:
        if args.columns or args.degrees:
            raise FdmsError("--columns and --degrees apply to --data FILE only")
        if hand is not HAND:
            return f"{EMBEDDED_GRASPS} mapped to hand {hand.name}", hand_grasp_set(hand)
        return EMBEDDED_GRASPS, np.asarray(grasp_set())
    from synergies.io import load_postures  # here: `fdms sim` starts without it

    data = load_postures(args.data, args.columns, degrees=args.degrees)
    if hand is not HAND:
        return f"{data.source} mapped to hand {hand.name}", hand.from_human(data.postures)
    return data.source, data.postures


def load_database(path: str | None, hand: HandDescription = HAND) -> SynergyDatabase:
    """``--db FILE`` or, when not given, the database built on the embedded data."""
    from synergies.database import SynergyDatabase  # here: `fdms sim` starts without it

    if path is None:
        return SynergyDatabase.build_default(hand=hand)
    return SynergyDatabase.load(Path(path), hand=hand)


def print_json(document: object) -> None:
    json.dump(document, sys.stdout)
    sys.stdout.write("\n")


def output_dir(text: str | None, flag: str = "-o") -> Path | None:
    """``-o DIR``, checked before a command's work so that a run of minutes does not end
    in "Not a directory": DIR is a directory files can be created in, or one that can be
    made (``check_directory_target``; nothing is left behind). The command makes DIR
    when it writes its results."""
    if text is None:
        return None
    path = Path(text)
    check_directory_target(path, refused=FdmsError, what=flag)
    return path

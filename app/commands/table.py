"""``fdms table``: the paper's table of PCs needed for 80% / 90% cumulative contribution."""

from __future__ import annotations

import argparse

from app.commands.common import (
    add_data_arguments,
    add_hand_argument,
    hand_description,
    load_grasp_data,
    load_hand_argument,
    print_json,
)
from synergies.hand import HAND, HandDescription
from synergies.synergy import fit_fdms
from synergies.units import STANDARD_UNITS, reduced_standard_units

# The paper's table "number of PCs to reach cumulative contribution ratio 80% / 90%".
PAPER_TABLE: dict[str, tuple[int, int]] = {
    "MMMMM": (3, 4), "MFFFF": (1, 2), "FMMMM": (2, 3), "MMFFF": (2, 3),
    "FFMMM": (1, 2), "FFFMM": (1, 2), "FMFFF": (1, 2), "MMMFF": (3, 4),
    "FFMFF": (3, 4), "FFMMF": (1, 2), "MMMMF": (3, 4), "FMMMF": (2, 3),
}  # fmt: skip


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "table",
        help="PCs to reach 80%% / 90%% cumulative contribution for the 12 FDMS units",
        description="Reproduce the paper's table: for each of the 12 standard FDMS units "
        "(J1..J12), the number of PCs whose cumulative contribution ratio reaches "
        "80% and 90%, on the given grasp data (default: the embedded Feix grasps). With "
        "--hand, the same for another robot hand: its grasp set is the grasp data mapped "
        "through the hand file's mapping, its units the 12 reduced to its fingers.",
    )
    add_data_arguments(parser)
    add_hand_argument(parser)
    parser.add_argument(
        "--format", choices=("text", "markdown", "json"), default="text", help="output format"
    )
    parser.set_defaults(func=run)


def compute_rows(postures, mode: str) -> list[dict[str, object]]:  # type: ignore[no-untyped-def]
    rows = []
    for unit in STANDARD_UNITS:
        synergy = fit_fdms(postures, unit, mode)
        paper_80, paper_90 = PAPER_TABLE[unit.code]
        rows.append(
            {
                "unit": unit.code,
                "joints": list(synergy.joint_names),
                "n_joints": unit.n_joints,
                "pcs_80": synergy.pca.pcs_for_ratio(0.8),
                "pcs_90": synergy.pca.pcs_for_ratio(0.9),
                "cumulative": [round(float(c), 6) for c in synergy.pca.cumulative_ratio],
                "paper": {"pcs_80": paper_80, "pcs_90": paper_90},
            }
        )
    return rows


def compute_hand_rows(postures, mode: str, hand: HandDescription) -> list[dict[str, object]]:  # type: ignore[no-untyped-def]
    """The table of another hand: its units (the paper's reduced to its fingers)."""
    rows = []
    for reduced in reduced_standard_units(hand):
        synergy = fit_fdms(postures, reduced.unit, mode)
        rows.append(
            {
                "unit": reduced.unit.code,
                "from": list(reduced.sources),
                "joints": list(synergy.joint_names),
                "n_joints": reduced.unit.n_joints,
                "pcs_80": synergy.pca.pcs_for_ratio(0.8),
                "pcs_90": synergy.pca.pcs_for_ratio(0.9),
                "cumulative": [round(float(c), 6) for c in synergy.pca.cumulative_ratio],
            }
        )
    return rows


def run(args: argparse.Namespace) -> int:
    hand = hand_description(load_hand_argument(args))
    source, postures = load_grasp_data(args, hand)
    if hand is not HAND:
        return _print_hand_table(args, source, postures, hand)
    rows = compute_rows(postures, args.mode)
    if args.format == "json":
        print_json({"data": source, "mode": args.mode, "rows": rows})
        return 0
    header = (
        "J",
        "unit",
        "joints",
        ">80%",
        ">90%",
        "paper >80%",
        "paper >90%",
        "cumulative (PC1..)",
    )
    lines = []
    for index, row in enumerate(rows, start=1):
        paper = row["paper"]
        assert isinstance(paper, dict)
        cumulative = " ".join(f"{c:.3f}" for c in row["cumulative"])  # type: ignore[attr-defined]
        lines.append(
            (f"J{index}", row["unit"], row["n_joints"], row["pcs_80"], row["pcs_90"],
             paper["pcs_80"], paper["pcs_90"], cumulative)
        )  # fmt: skip
    if args.format == "markdown":
        print(f"Data: `{source}` · mode: {args.mode}\n")
        _print_markdown(header, lines)
        return 0
    print(f"data: {source}   mode: {args.mode}")
    _print_text(header, lines)
    print(
        "note: the paper's J9 (FFMFF, 2 joints) lists 3 / 4 PCs, more than its 2 joints "
        "allow; see docs/reproduction.md"
    )
    return 0


def _print_hand_table(
    args: argparse.Namespace, source: str, postures, hand: HandDescription
) -> int:  # type: ignore[no-untyped-def]
    rows = compute_hand_rows(postures, args.mode, hand)
    fingers = " ".join(hand.fingers)
    about = f"hand: {hand.name} ({hand.n_fingers} fingers: {fingers}; {hand.n_joints} joints)"
    if args.format == "json":
        print_json(
            {
                "data": source,
                "mode": args.mode,
                "hand": {
                    "name": hand.name,
                    "fingers": list(hand.fingers),
                    "joints": list(hand.joints),
                },
                "rows": rows,
            }
        )
        return 0
    header = ("J", "unit", "joints", ">80%", ">90%", "reduced from", "cumulative (PC1..)")
    lines = [
        (f"J{i}", row["unit"], row["n_joints"], row["pcs_80"], row["pcs_90"],
         ",".join(row["from"]),  # type: ignore[arg-type]
         " ".join(f"{c:.3f}" for c in row["cumulative"]))  # type: ignore[attr-defined]
        for i, row in enumerate(rows, start=1)
    ]  # fmt: skip
    supported = ", ".join(str(row["unit"]) for row in rows)
    if args.format == "markdown":
        print(f"Data: `{source}` · mode: {args.mode} · {about}\n")
        _print_markdown(header, lines)
        print(f"\nUnits the hand supports: {supported}")
        return 0
    print(f"data: {source}   mode: {args.mode}")
    print(about)
    _print_text(header, lines)
    print(
        f"units the hand supports: {supported} (the paper's 12 reduced to its fingers; "
        "any other unit is fitted on demand, docs/hands.md)"
    )
    return 0


def _print_markdown(header: tuple[str, ...], lines: list[tuple[object, ...]]) -> None:
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for line in lines:
        print("| " + " | ".join(str(v) for v in line) + " |")


def _print_text(header: tuple[str, ...], lines: list[tuple[object, ...]]) -> None:
    """Columns padded to their widest cell, two spaces apart."""
    widths = [max(len(str(v)) for v in column) for column in zip(header, *lines, strict=True)]
    for line in (header, *lines):
        print("  ".join(str(v).ljust(w) for v, w in zip(line, widths, strict=True)).rstrip())

"""``fdms units``: the 12 standard FDMS units, or their derivation from Kamakura's table."""

from __future__ import annotations

import argparse

from app.commands.common import (
    add_hand_argument,
    hand_description,
    load_hand_argument,
    print_json,
)
from synergies.hand import HAND, HandDescription
from synergies.kamakura import KAMAKURA_TABLE, compare_with_paper, derive_units
from synergies.units import STANDARD_UNITS, reduced_standard_units


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "units",
        help="list the 12 standard FDMS units (or derive them from Kamakura's table)",
        description="List the paper's 12 FDMS units J1..J12. With --from-kamakura, apply "
        "the paper's derivation to Kamakura's XYZ-notation table (X,Y,Z -> M, O -> F, "
        "split units with several manipulating symbols) and show the summed "
        "frequencies and how the result differs from the paper's table. With --hand, the "
        "units of another hand: the paper's (or Kamakura's) reduced to the fingers it has.",
    )
    add_hand_argument(parser)
    parser.add_argument("--from-kamakura", action="store_true", help="derive from Kamakura's table")
    parser.add_argument("--format", choices=("text", "json"), default="text", help="output format")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    hand = hand_description(load_hand_argument(args))
    if hand is not HAND:
        return _run_hand(args, hand)
    if not args.from_kamakura:
        units = [
            {"subspace": f"J{i}", "unit": u.code, "n_joints": u.n_joints}
            for i, u in enumerate(STANDARD_UNITS, start=1)
        ]
        if args.format == "json":
            print_json({"units": units})
        else:
            for row in units:
                print(f"{row['subspace']:<4} {row['unit']}  {row['n_joints']} joints")
        return 0
    derived = derive_units()
    comparison = compare_with_paper(derived)
    if args.format == "json":
        print_json(
            {
                "kamakura": [{"movement": m, "frequency": f} for m, f in KAMAKURA_TABLE],
                "derived": [
                    {"unit": d.unit.code, "frequency": d.frequency, "from": list(d.sources)}
                    for d in derived
                ],
                "derived_not_in_paper": list(comparison.derived_only),
                "paper_not_derived": list(comparison.paper_only),
            }
        )
        return 0
    print(f"{'unit':<6} {'freq %':>6}  from Kamakura movement units")
    for d in derived:
        print(f"{d.unit.code:<6} {d.frequency:>6.1f}  {' '.join(d.sources)}")
    print(f"\n{len(derived)} units derived; the paper's table has {len(STANDARD_UNITS)}.")
    print(
        "derived but not in the paper's table: "
        + (", ".join(comparison.derived_only) or "none")
        + "  (XYYOO split literally gives MFFFF + FMMFF)"
    )
    print(
        "in the paper's table but not derived: "
        + (", ".join(comparison.paper_only) or "none")
        + "  (no Kamakura unit moves thumb+index+middle(+ring) with one symbol)"
    )
    return 0


def _run_hand(args: argparse.Namespace, hand: HandDescription) -> int:
    """Another hand: units over its fingers (each the letter of its human finger)."""
    about = {"name": hand.name, "fingers": list(hand.fingers), "joints": hand.n_joints}
    if not args.from_kamakura:
        units = [
            {"subspace": f"J{i}", "unit": r.unit.code, "n_joints": r.unit.n_joints,
             "from": list(r.sources)}
            for i, r in enumerate(reduced_standard_units(hand), start=1)
        ]  # fmt: skip
        if args.format == "json":
            print_json({"hand": about, "units": units})
            return 0
        print(f"hand {hand.name}: fingers {' '.join(hand.fingers)}")
        for row in units:
            print(
                f"{row['subspace']:<4} {row['unit']}  {row['n_joints']} joints"
                f"  (from {', '.join(row['from'])})"  # type: ignore[arg-type]
            )
        return 0
    derived = derive_units(hand=hand)
    comparison = compare_with_paper(derived, hand)
    if args.format == "json":
        print_json(
            {
                "hand": about,
                "derived": [
                    {"unit": d.unit.code, "frequency": d.frequency, "from": list(d.sources)}
                    for d in derived
                ],
                "derived_not_in_reduced_paper": list(comparison.derived_only),
                "reduced_paper_not_derived": list(comparison.paper_only),
            }
        )
        return 0
    print(f"hand {hand.name}: fingers {' '.join(hand.fingers)}")
    print(f"{'unit':<6} {'freq %':>6}  from Kamakura movement units")
    for d in derived:
        print(f"{d.unit.code:<6} {d.frequency:>6.1f}  {' '.join(d.sources)}")
    print(
        f"\n{len(derived)} units derived; the paper's 12 reduced to these fingers are "
        f"{len(comparison.common) + len(comparison.paper_only)}."
    )
    print("derived but not in the reduced table: " + (", ".join(comparison.derived_only) or "none"))
    print("in the reduced table but not derived: " + (", ".join(comparison.paper_only) or "none"))
    return 0

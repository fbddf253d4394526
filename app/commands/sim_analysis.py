"""``fdms sim --analysis [--analysis-csv FILE]``: the grasp's quality over the replay.

Registered by ``app/commands/sim.py``. A ``GraspObserver`` on the simulation samples
the hand–object contacts at 100 Hz of simulated time (``app.sim.grasp``); the report
gains an ``analysis`` object: per phase of the demonstration the min / median
Ferrari–Canny epsilon, the share of samples in force closure (of all contacts, and of
the contacts the hand's actuation can press: ``app.sim.actuation``), the min / median
slip margin, the contact count and the grip force, and the last sample; after
``--perturb release`` also ``after_release``, the same summary from the release on. ``--analysis-csv``
writes every sample (with the hull volume, which needs the whole hull).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from synergies.atomicfile import check_target, write_files
from synergies.errors import FdmsError, FdmsRuntimeError

if TYPE_CHECKING:  # loaded by attach/finish: a replay without --analysis needs neither
    from app.sim.grasp_series import GraspSeries, PhaseSpan
    from app.sim.simulation import Simulation


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--analysis",
        action="store_true",
        help="grasp analysis at 100 Hz: per phase the Ferrari-Canny epsilon, force "
        "closure, slip margin, contact count and grip force (JSON: the analysis object)",
    )
    parser.add_argument(
        "--analysis-csv",
        metavar="FILE",
        help="also write the 100 Hz grasp series to FILE as CSV (implies --analysis)",
    )


def wanted(args: argparse.Namespace) -> bool:
    return bool(args.analysis or args.analysis_csv)


def csv_path(args: argparse.Namespace) -> Path | None:
    """``--analysis-csv FILE``, checked before the run so a bad path fails at once; the
    file itself is written only when the run has finished (:func:`finish`): a run that
    fails or is interrupted leaves a FILE that was there as it was (its partial series
    under FILE's name would pass for a whole replay's)."""
    if not args.analysis_csv:
        return None
    path = Path(args.analysis_csv)
    check_target(path, what="--analysis-csv")
    return path


def attach(sim: Simulation, with_volume: bool) -> GraspSeries:
    from app.sim.grasp import ANALYSIS_HZ, analyzer_for
    from app.sim.grasp_series import GraspSeries

    analyzer = analyzer_for(sim, volume=with_volume)
    if analyzer is None:
        raise FdmsError(f"--analysis: scene {sim.scene!r} has no held object to analyse")
    series = GraspSeries(analyzer, start=float(sim.data.time))
    sim.observers.append(series.observer(ANALYSIS_HZ))
    return series


def finish(
    series: GraspSeries,
    spans: tuple[PhaseSpan, ...],
    csv: Path | None,
    released_at: float | None = None,
) -> dict[str, Any]:
    from app.sim.grasp import ANALYSIS_HZ
    from app.sim.grasp_series import analysis_report, write_csv

    if csv is not None:

        def fill(temporary: Path) -> None:
            with open(temporary, "w", encoding="utf-8", newline="") as stream:
                write_csv(stream, series, spans)

        # Checked when the run began: a file system error now is the world failing
        # (a full disk, the directory gone), exit 1.
        write_files(
            [(csv, fill)], refused=FdmsRuntimeError, failed=FdmsRuntimeError, what="--analysis-csv"
        )
    return analysis_report(series, spans, ANALYSIS_HZ, released_at)


def print_text(report: dict[str, Any]) -> None:
    print(
        f"grasp analysis ({report['rate_hz']:g} Hz, {report['friction_cone_edges']} cone "
        f"edges, torque scale {1000 * report['torque_scale_m']:.1f} mm):"
    )
    segments = dict(report["phases"])
    if "after_release" in report:
        segments["after release"] = report["after_release"]
    for name, phase in segments.items():
        if not phase["samples"]:
            continue
        print(
            f"  {name:<13} eps min {phase['epsilon_min']:.4f} median "
            f"{phase['epsilon_median']:.4f}  closure {100 * phase['force_closure_share']:.0f} % "
            f"(actuated {100 * phase['force_closure_actuated_share']:.0f} %)  "
            f"slip margin median {phase['slip_margin_median']:.2f} (weighted "
            f"{phase['slip_margin_weighted_median']:.2f})  contacts {phase['contacts_median']:g}  "
            f"grip {phase['grip_force_median_n']:.1f} N"
        )

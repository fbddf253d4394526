"""``fdms evaluate``: reproduce the paper's tables and figures in one command.

Runs the success-rate experiments (scissors, switch, spray, pen; see
``app.evaluation.success``) in the simulation: every trial a whole task with the arm,
success = task signal with the object still held, one failure cause per trial. With
``-o DIR`` it writes ``DIR/report.md`` (the contribution-ratio table, the success and
cause tables, the grasp-vs-FDMS comparison at the same k), ``DIR/results.json`` and two
SVG figures per task (success rate; cause breakdown).

Progress goes to stderr (a tqdm bar on a terminal, a line every 10% otherwise).
Ctrl-C or SIGTERM cancels the pending replays and ends the worker processes; the
command then exits 130 (SIGINT) or 143 (SIGTERM) without writing results.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from contextlib import redirect_stdout
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.commands.common import output_dir, print_json
from app.commands.evaluate_modes import check_mode
from app.evaluation.plot import CauseSeries, Series, cause_chart_svg, line_chart_svg
from synergies.errors import FdmsError

if TYPE_CHECKING:
    from app.evaluation.success import ExperimentResult

# Kept here so `fdms --help` does not import the simulation.
EVALUATION_TASKS = ("scissors", "switch", "spray", "pen")
N_EVAL_DEMOS = 10


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "evaluate",
        help="the paper's figures: task success rate against the number of PCs",
        description="Approximate each evaluation demonstration by each synergy with 1..N "
        "PCs, replay it as a whole task (the demonstration's arm path, the approximated "
        "hand postures) in the task's MuJoCo scene, and report the success rate and the "
        "failure causes (the paper's scissors- and switch-task figures, the spray and pen "
        "demonstrations, and grasp synergy against FDMS at the same k). With -o DIR, also "
        "write report.md (with the contribution-ratio table), results.json and SVG figures. "
        "Ctrl-C / SIGTERM stop cleanly (exit 130 / 143).",
    )
    # --task, --demos and --seed: no argparse default, so that a mode that does not use
    # one can tell it was given (evaluate_modes); the defaults are in DEFAULTS.
    parser.add_argument("--task", choices=(*EVALUATION_TASKS, "all"),
                        help="the task to evaluate (default: all)")  # fmt: skip
    parser.add_argument("--demos", type=int, metavar="N",
                        help=f"evaluation demos per task (1..{N_EVAL_DEMOS}, default {N_EVAL_DEMOS})")  # fmt: skip
    parser.add_argument("--pcs", metavar="LIST", help="only these numbers of PCs, e.g. 1,2,4")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    parser.add_argument("--format", choices=("text", "markdown", "json"), default="text",
                        help="output format")  # fmt: skip
    parser.add_argument("-o", "--output", metavar="DIR", help="write report.md, results.json, SVGs")
    parser.add_argument(
        "--auto",
        action="store_true",
        help="evaluate automatic FDMS selection instead (writes DIR/auto.md)",
    )
    parser.add_argument("--no-sim", action="store_true",
                        help="with --auto: skip the simulated task success")  # fmt: skip
    parser.add_argument("--sensitivity", action="store_true",
                        help="the raw demos and the paper's key lines under friction x0.5, "
                        "the pyramidal cone, servo force x0.5 and a 1 ms step "
                        "(writes DIR/sensitivity.md and .json)")  # fmt: skip
    parser.add_argument("--analysis", action="store_true",
                        help="grasp quality (Ferrari-Canny epsilon, slip margin) during the "
                        "manipulation for the paper's key lines at its k "
                        "(writes DIR/grasp-quality.md, .json and SVGs)")  # fmt: skip
    _add_trial_arguments(parser)
    parser.set_defaults(func=run)


DEFAULT_STORE = "fdms-trials.sqlite"
DEFAULTS: dict[str, object] = {"task": "all", "demos": N_EVAL_DEMOS, "seed": 0}


def _add_trial_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("randomized trials (see docs/sweeps.md)")
    group.add_argument("--trials", type=int, metavar="N",
                       help="randomized trials per condition (physics and input perturbed; "
                            "trial i replays eval demo i mod 10, so --demos does not apply)")  # fmt: skip
    group.add_argument("--seed", type=int, help="the sweep's seed; trial i is S:i (default: 0)")
    group.add_argument("--store", metavar="PATH",
                       help=f"SQLite result store (default: DIR/trials.sqlite with -o, else {DEFAULT_STORE})")  # fmt: skip
    group.add_argument("--resume", action="store_true",
                       help="continue the sweep in --store, running only its missing trials")  # fmt: skip
    group.add_argument("--ray", metavar="ADDRESS",
                       help="run trials as Ray tasks: auto, local, HOST:PORT or ray://HOST:PORT")  # fmt: skip
    group.add_argument("--compare", nargs=2, metavar=("A", "B"),
                       help="compare two result stores condition by condition")  # fmt: skip


def _parse_pcs(text: str | None) -> list[int] | None:
    if text is None:
        return None
    try:
        values = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise FdmsError(f"--pcs {text!r}: expected comma-separated integers, e.g. 1,2,4") from None
    if not values or any(v < 1 or v > 10 for v in values):
        raise FdmsError(f"--pcs {text!r}: each number of PCs must be in 1..10")
    return values


def success_table_markdown(result: ExperimentResult) -> str:
    all_pcs = sorted({k for line in result.lines for k in line.pcs})
    lines = [
        f"**{result.task}** task, {len(result.demos)} evaluation demos, success rate [%]\n",
        "| synergy | " + " | ".join(f"{k} PC" for k in all_pcs) + " |",
        "|---|" + "---|" * len(all_pcs),
    ]
    for line in result.lines:
        rates = dict(zip(line.pcs, line.success_rate, strict=True))
        cells = [f"{100 * rates[k]:.0f}" if k in rates else "–" for k in all_pcs]
        lines.append(f"| {line.label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def cause_table_markdown(result: ExperimentResult) -> str:
    """Trials per failure cause, per line and k (only the causes that occur)."""
    from app.sim.hold import CAUSES

    failures = [c for c in CAUSES if c != "ok"]
    lines = [f"Failure causes, {result.task} task (trials of {len(result.demos)} per cell: "
             f"{' / '.join(failures)}):\n",
             "| synergy | " + " | ".join(f"{k} PC" for k in _all_pcs(result)) + " |",
             "|---|" + "---|" * len(_all_pcs(result))]  # fmt: skip
    for line in result.lines:
        by_k = dict(zip(line.pcs, line.causes, strict=True))
        cells = [
            "/".join(str(by_k[k].get(c, 0)) for c in failures) if k in by_k else "–"
            for k in _all_pcs(result)
        ]
        lines.append(f"| {line.label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def same_k_table_markdown(result: ExperimentResult) -> str:
    """The paper's comparison: grasp synergy with k PCs against grasp k -> FDMS k."""
    grasp = next((line for line in result.lines if line.label == "grasp synergy"), None)
    same = next((line for line in result.lines if "(same k)" in line.label), None)
    if grasp is None or same is None:
        return ""
    rates = dict(zip(grasp.pcs, grasp.success_rate, strict=True))
    rows = [f"Grasp synergy against {same.label} ({result.task}), success rate [%]:\n",
            "| k | grasp synergy | FDMS (same k) | FDMS higher? |", "|---|---|---|---|"]  # fmt: skip
    for k, rate in zip(same.pcs, same.success_rate, strict=True):
        if k in rates:
            verdict = "yes" if rate > rates[k] else "equal" if rate == rates[k] else "no"
            rows.append(f"| {k} | {100 * rates[k]:.0f} | {100 * rate:.0f} | {verdict} |")
    return "\n".join(rows) + "\n"


def _all_pcs(result: ExperimentResult) -> list[int]:
    return sorted({k for line in result.lines for k in line.pcs})


def success_table_text(result: ExperimentResult) -> str:
    all_pcs = sorted({k for line in result.lines for k in line.pcs})
    label_width = max(len(line.label) for line in result.lines)
    rows = [
        f"{result.task} task, {len(result.demos)} evaluation demos: success rate [%] by number of PCs",
        " " * label_width + "".join(f"{k:>5}" for k in all_pcs),
    ]
    for line in result.lines:
        rates = dict(zip(line.pcs, line.success_rate, strict=True))
        cells = "".join(f"{100 * rates[k]:>5.0f}" if k in rates else f"{'-':>5}" for k in all_pcs)
        rows.append(f"{line.label:<{label_width}}{cells}")
    return "\n".join(rows) + "\n"


def _contribution_table() -> str:
    from app.commands import table

    buffer = io.StringIO()
    args = argparse.Namespace(
        data=None, columns=None, degrees=False, mode="centred", format="markdown"
    )
    with redirect_stdout(buffer):
        table.run(args)
    return buffer.getvalue()


def _run_task(
    task: str, args: argparse.Namespace, pcs: list[int] | None, run_experiment: Any
) -> ExperimentResult:
    """One experiment with progress on stderr: a tqdm bar on a terminal, else a line
    at every 10% (a log file or CI gets a few lines, not a bar's carriage returns)."""
    from tqdm import tqdm

    tty = sys.stderr.isatty()
    bar = tqdm(desc=f"{task}", unit="replay", file=sys.stderr, disable=not tty, leave=True)
    reported = [-1]

    def progress(done: int, total: int) -> None:
        if tty:
            bar.total = total
            bar.n = done
            bar.refresh()
            return
        decile = done * 10 // total
        if decile != reported[0]:
            reported[0] = decile
            print(f"fdms evaluate: {task} {done}/{total} replays", file=sys.stderr, flush=True)

    try:
        return run_experiment(  # type: ignore[no-any-return]
            task, n_demos=args.demos, pcs=pcs, workers=args.workers, progress=progress
        )
    finally:
        bar.close()


def run(args: argparse.Namespace) -> int:
    mode = check_mode(args, DEFAULTS)
    if mode in ("trials", "compare"):
        from app.commands.evaluate_trials import run as run_trials

        return run_trials(args, EVALUATION_TASKS, _parse_pcs(args.pcs), DEFAULT_STORE)
    if not 1 <= args.demos <= N_EVAL_DEMOS:
        raise FdmsError(f"--demos {args.demos}: must be in 1..{N_EVAL_DEMOS}")
    if args.workers is not None and args.workers < 1:
        raise FdmsError(f"--workers {args.workers}: must be >= 1")
    if mode == "auto":
        from app.commands.evaluate_auto import run_auto

        return run_auto(args)
    if mode == "sensitivity":
        return _run_sensitivity(args)
    if mode == "analysis":
        from app.commands.evaluate_grasp import run_grasp

        return run_grasp(args, list(EVALUATION_TASKS) if args.task == "all" else [args.task])
    pcs = _parse_pcs(args.pcs)
    output = output_dir(args.output)
    from app.evaluation.success import run_experiment

    tasks = list(EVALUATION_TASKS) if args.task == "all" else [args.task]
    # Ctrl-C and SIGTERM arrive as KeyboardInterrupt (app/cli.py): the pool cancels its
    # pending replays and ends its workers on the way out, and nothing is written.
    try:
        results = [_run_task(task, args, pcs, run_experiment) for task in tasks]
    except KeyboardInterrupt:
        print("fdms evaluate: interrupted; no results written", file=sys.stderr)
        raise
    document = {"experiments": [r.to_dict() for r in results]}
    if output is not None:
        write_report(results, output)
    if args.format == "json":
        print_json(document)
    else:
        render = success_table_markdown if args.format == "markdown" else success_table_text
        for result in results:
            print(render(result))
            print(same_k_table_markdown(result))
            print(cause_table_markdown(result))
        if output is not None:
            print(f"wrote {output / 'report.md'}, results.json and SVG figures")
    return 0


def write_report(results: list[ExperimentResult], output: Path) -> None:
    """``output``/results.json, report.md and two SVG figures per task."""
    document = {"experiments": [r.to_dict() for r in results]}
    output.mkdir(parents=True, exist_ok=True)
    (output / "results.json").write_text(json.dumps(document, indent=2) + "\n")
    report = ["# Reproduction of the paper's tables and figures\n",
              "Generated by `fdms evaluate -o DIR` on the embedded synthetic data. Every "
              "trial is a whole task with the arm (reach, grasp, lift, manipulate, hold) in "
              "scenes whose objects are held by the grip alone; success = the task signal "
              "with the object still held. docs/reproduction.md compares with the paper.\n",
              "## PCs to reach 80% / 90% cumulative contribution\n", _contribution_table()]  # fmt: skip
    for result in results:
        series = tuple(
            Series(line.label, tuple(line.pcs), tuple(line.success_rate)) for line in result.lines
        )
        svg_name = f"{result.task}.svg"
        (output / svg_name).write_text(
            line_chart_svg(f"{result.task} task: success rate vs number of PCs", series, 10)
        )
        causes_svg = f"{result.task}-causes.svg"
        cause_series = tuple(
            CauseSeries(line.label, tuple(line.pcs), tuple(line.causes)) for line in result.lines
        )
        (output / causes_svg).write_text(
            cause_chart_svg(f"{result.task} task: outcome of each trial", cause_series, 10)
        )
        report += [f"\n## {result.task} task\n", f"![{result.task}]({svg_name})\n",
                   success_table_markdown(result), same_k_table_markdown(result),
                   f"![{result.task} causes]({causes_svg})\n",
                   cause_table_markdown(result)]  # fmt: skip
    (output / "report.md").write_text("\n".join(report))


def _run_sensitivity(args: argparse.Namespace) -> int:
    import os

    from app.evaluation.sensitivity import run_sensitivity, table_markdown

    tasks = list(EVALUATION_TASKS) if args.task == "all" else [args.task]
    output = output_dir(args.output)

    def progress(done: int, total: int) -> None:
        if done == total or done % max(1, total // 10) == 0:
            print(f"fdms evaluate --sensitivity: {done}/{total} replays", file=sys.stderr)

    cells = run_sensitivity(
        tasks, n_demos=args.demos, workers=args.workers or os.cpu_count() or 1, progress=progress
    )
    document = {"demos": args.demos, "cells": [c.to_dict() for c in cells]}
    table = table_markdown(cells)
    if output is not None:
        output.mkdir(parents=True, exist_ok=True)
        (output / "sensitivity.json").write_text(json.dumps(document, indent=2) + "\n")
        (output / "sensitivity.md").write_text(
            "# Sensitivity of the key results to the physics\n\n"
            "Generated by `fdms evaluate --sensitivity -o DIR`: each cell is the success "
            f"rate over {args.demos} evaluation demos with the failures by cause "
            "(app/evaluation/sensitivity.py says what each variant changes).\n\n" + table
        )
    if args.format == "json":
        print_json(document)
    else:
        print(table)
    return 0

"""``fdms evaluate --trials N``: randomized trials into a result store, and a report
with intervals; ``fdms evaluate --compare A B``: two stores side by side.

The flags are registered by ``app/commands/evaluate.py`` (which stays light to import),
and it hands over here when ``--trials``, ``--resume`` or ``--compare`` is given.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

from app.commands.common import output_dir, print_json
from app.evaluation.backends import make_backend
from app.evaluation.plot import Series, line_chart_svg
from app.evaluation.stats import (
    TEST_NAME,
    Comparison,
    ConditionSummary,
    PairTest,
    compare,
    fdms_vs_grasp,
    summarize,
)
from app.evaluation.store import ResultStore, SweepSettings
from app.evaluation.success import EXPERIMENTS
from app.evaluation.sweep import Progress, plan, run_sweep, scene_fingerprint
from synergies.errors import FdmsError


def _pct(value: float) -> str:
    return f"{100 * value:.0f}"


def _interval(s: ConditionSummary) -> str:
    return f"{_pct(s.rate)} [{_pct(s.low)}–{_pct(s.high)}]"


def conditions_markdown(task: str, summaries: list[ConditionSummary]) -> str:
    rows = [
        f"**{task}** task: success rate [%] with its 95 % Wilson interval\n",
        "| synergy | PCs | successes / trials | rate [95 % CI] | causes |",
        "|---|---|---|---|---|",
    ]
    for s in summaries:
        causes = ", ".join(f"{name} {count}" for name, count in sorted(s.causes.items()))
        rows.append(
            f"| {s.line} | {s.k} | {s.successes} / {s.trials} | {_interval(s)} | {causes} |"
        )
    return "\n".join(rows) + "\n"


def tests_markdown(tests: list[PairTest]) -> str:
    if not tests:
        return "No FDMS line with a grasp-synergy line at the same PCs to test.\n"
    rows = [
        f"Does FDMS beat the grasp synergy? Test: {TEST_NAME}; "
        "Fisher's exact test (one-sided, unpaired) for reference.\n",
        "| FDMS line | PCs | pairs | only FDMS ok | only grasp ok | p McNemar | p Holm "
        "| p Fisher | FDMS beats grasp |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for t in tests:
        rows.append(
            f"| {t.line} | {t.k} | {t.pairs} | {t.line_wins} | {t.baseline_wins} "
            f"| {t.p_mcnemar:.3g} | {t.p_holm:.3g} | {t.p_fisher:.3g} "
            f"| {'yes' if t.beats else 'no'} |"
        )
    return "\n".join(rows) + "\n"


def _by_task(summaries: list[ConditionSummary]) -> dict[str, list[ConditionSummary]]:
    out: dict[str, list[ConditionSummary]] = {}
    order = {line.label: i for e in EXPERIMENTS.values() for i, line in enumerate(e.lines)}
    for s in sorted(summaries, key=lambda s: (s.task, order.get(s.line, 99), s.line, s.k)):
        out.setdefault(s.task, []).append(s)
    return out


def figure(task: str, summaries: list[ConditionSummary], trials: int) -> str:
    series = []
    for label in dict.fromkeys(s.line for s in summaries):
        points = [s for s in summaries if s.line == label]
        series.append(
            Series(
                label,
                tuple(s.k for s in points),
                tuple(s.rate for s in points),
                tuple(s.low for s in points),
                tuple(s.high for s in points),
            )
        )
    title = f"{task} task: success rate, {trials} randomized trials, 95 % CI"
    return line_chart_svg(title, tuple(series), 10)


def _report(store: ResultStore, settings: SweepSettings, args: argparse.Namespace) -> int:
    records = list(store.records())
    summaries = summarize(records)
    tests = fdms_vs_grasp(records)
    by_task = _by_task(summaries)
    document = {
        "store": str(store.path),
        "settings": asdict(settings),
        "trials_stored": len(records),
        "test": TEST_NAME,
        "conditions": [{**asdict(s), "rate": s.rate} for s in summaries],
        "fdms_vs_grasp": [asdict(t) for t in tests],
    }
    sections = []
    for task, rows in by_task.items():
        sections.append((task, conditions_markdown(task, rows),
                         tests_markdown([t for t in tests if t.task == task])))  # fmt: skip
    output = Path(args.output) if args.output else None
    if output is not None:
        output.mkdir(parents=True, exist_ok=True)
        (output / "trials.json").write_text(json.dumps(document, indent=2) + "\n")
        report = [
            "# Randomized trials\n",
            f"Seed {settings.seed}, {settings.trials} trials per condition; store "
            f"`{store.path.name}` ({len(records)} trials). Each trial perturbs friction "
            "±30 %, object mass ±30 %, object start pose ±10 mm / ±10°, hand actuator gains "
            "±10 %, the operator's timing ±15 % and adds CyberGlove-level noise "
            "(`app/evaluation/trials.py`). Re-run one trial: `fdms sim --scene S --demo D "
            "--trial-seed SEED:I --line LINE --pcs K`.\n",
        ]
        for task, conditions_md, tests_md in sections:
            (output / f"{task}-trials.svg").write_text(figure(task, by_task[task], settings.trials))
            report += [f"\n## {task} task\n", f"![{task}]({task}-trials.svg)\n",
                       conditions_md, tests_md]  # fmt: skip
        (output / "trials.md").write_text("\n".join(report))
    if args.format == "json":
        print_json(document)
    else:
        for _, conditions_md, tests_md in sections:
            print(conditions_md)
            print(tests_md)
        if output is not None:
            print(f"wrote {output / 'trials.md'}, trials.json and SVG figures")
    return 0


def _compare(args: argparse.Namespace) -> int:
    path_a, path_b = (Path(p) for p in args.compare)
    with ResultStore.open_existing(path_a) as a, ResultStore.open_existing(path_b) as b:
        rows = compare(list(a.records()), list(b.records()))
        settings = (a.settings(), b.settings())
    if args.format == "json":
        print_json(
            {
                "a": {
                    "store": str(path_a),
                    "settings": asdict(settings[0]) if settings[0] else None,
                },
                "b": {
                    "store": str(path_b),
                    "settings": asdict(settings[1]) if settings[1] else None,
                },
                "test": "two-sided Fisher exact test, B against A",
                "conditions": [asdict(c) for c in rows],
            }
        )
        return 0
    print(f"A = {path_a}, B = {path_b}; p: two-sided Fisher exact test, B against A\n")
    print("| task | synergy | PCs | A rate [95 % CI] (n) | B rate [95 % CI] (n) | B − A | p |")
    print("|---|---|---|---|---|---|---|")
    for c in rows:
        cells = [
            _cell(c.a),
            _cell(c.b),
            _diff(c),
            "–" if c.p_fisher is None else f"{c.p_fisher:.3g}",
        ]
        print(f"| {c.task} | {c.line} | {c.k} | " + " | ".join(cells) + " |")
    return 0


def _cell(s: ConditionSummary | None) -> str:
    return "–" if s is None else f"{_interval(s)} ({s.trials})"


def _diff(c: Comparison) -> str:
    if c.a is None or c.b is None:
        return "–"
    return f"{100 * (c.b.rate - c.a.rate):+.0f}"


def run(
    args: argparse.Namespace,
    all_tasks: tuple[str, ...],
    pcs: list[int] | None,
    default_store: str,
) -> int:
    """``fdms evaluate --trials/--resume/--compare``; ``evaluate.run`` parses what the two
    modes share (``all_tasks`` for ``--task all``, ``pcs`` from ``--pcs``)."""
    if args.compare is not None:  # evaluate_modes refused every other option
        return _compare(args)
    if args.trials is None:
        raise FdmsError("--resume needs --trials N (and the sweep's --seed)")
    output = output_dir(args.output)
    if args.store:
        store_path = Path(args.store)
    elif output is not None:
        store_path = output / "trials.sqlite"
    else:
        store_path = Path(default_store)
    if store_path.exists() and not store_path.is_file():
        raise FdmsError(f"--store {store_path}: exists and is not a file")
    tasks = tuple(all_tasks) if args.task == "all" else (args.task,)
    settings = SweepSettings(
        args.seed, args.trials, tasks, None if pcs is None else tuple(pcs),
        scene_fingerprint(tasks),
    )  # fmt: skip
    backend = make_backend(args.ray, args.workers)
    # The sweep's checks and the backend's start (Ray's connection) before the store
    # is made: a sweep that cannot run leaves no empty store (nor DIR) behind.
    plan(settings)
    if hasattr(backend, "start"):
        backend.start()
    if output is not None:
        output.mkdir(parents=True, exist_ok=True)
    progress = Progress()
    with ResultStore(store_path) as store:
        try:
            sweep = run_sweep(store, settings, backend, resume=args.resume, progress=progress)
        except KeyboardInterrupt:
            progress.finish()
            print(
                f"interrupted: {store.count()} trials are in {store_path}; "
                "continue with the same command and --resume",
                file=sys.stderr,
            )
            raise
        progress.finish()
        print(
            f"{sweep.ran} trials run on {backend.name}, {sweep.already} were already in "
            f"{store_path} ({sweep.planned} planned)",
            file=sys.stderr,
        )
        return _report(store, settings, args)

"""``fdms evaluate --analysis``: grasp quality during the manipulation, per task and line.

Registered by ``app/commands/evaluate.py``. The paper's key lines at its k replay the
evaluation demonstrations with the grasp observed (``app.evaluation.grasp_quality``);
with ``-o DIR`` it writes ``DIR/grasp-quality.md``, ``.json`` and one SVG per task.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from app.commands.common import output_dir, print_json


def run_grasp(args: argparse.Namespace, tasks: list[str]) -> int:
    from app.evaluation.grasp_quality import run_grasp_quality
    from app.evaluation.grasp_report import (
        figure_svg,
        findings_markdown,
        report_markdown,
        table_markdown,
        verdicts,
    )

    output = output_dir(args.output)

    def progress(done: int, total: int) -> None:
        if done == total or done % max(1, total // 10) == 0:
            print(f"fdms evaluate --analysis: {done}/{total} replays", file=sys.stderr)

    try:
        cells = run_grasp_quality(
            tasks,
            n_demos=args.demos,
            workers=args.workers or os.cpu_count() or 1,
            progress=progress,
        )
    except KeyboardInterrupt:
        print("fdms evaluate: interrupted; no results written", file=sys.stderr)
        raise
    document = {
        "demos": args.demos,
        "cells": [c.to_dict() for c in cells],
        "verdicts": verdicts(cells),
    }
    if output is not None:
        output.mkdir(parents=True, exist_ok=True)
        (output / "grasp-quality.json").write_text(json.dumps(document, indent=2) + "\n")
        (output / "grasp-quality.md").write_text(report_markdown(cells, args.demos))
        for task in dict.fromkeys(c.task for c in cells):
            (output / f"grasp-quality-{task}.svg").write_text(figure_svg(task, cells))
    if args.format == "json":
        print_json(document)
    else:
        print(table_markdown(cells))
        print(findings_markdown(cells))
        if output is not None:
            print(f"wrote {output / 'grasp-quality.md'}, grasp-quality.json and SVG figures")
    return 0

"""``fdms evaluate --auto``: the automatic FDMS selector against its goals.

Writes, with ``-o DIR``, ``DIR/auto.md`` and ``DIR/auto.json`` (the paper figures'
``report.md`` is left alone). ``--no-sim`` skips the simulated task success.
Regenerate the committed report with::

    fdms evaluate --auto -o docs/results
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from app.commands.common import output_dir, print_json
from app.evaluation import auto
from synergies.errors import FdmsError
from synergies.selection import SelectorModel
from synergies.switching import DEFAULT_BLEND_SECONDS

GLOVE_SECONDS = 60.0
SWEEP_PCS = (1, 2, 3, 4, 6)
ABLATION_BLEND_S = 0.05
SAMPLE_RECORDING = Path(__file__).resolve().parents[2] / "recordings" / "sample-switch.mcap"


def recording_postures(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Stream times and retargeted postures (``/hand/posture``) of a recording."""
    from app.mcapfile.reader import load_recording

    channel = load_recording(path)["/hand/posture"]
    return np.asarray(channel["t"], dtype=float), np.asarray(channel["position"], dtype=float)


LABELS_NOTE = """\
The true unit of a sample is its demo phase's synergy in the task's plan (grasp and
task synergies span all fingers: MMMMM; a phase the plan does not name, such as `reach`,
`lift` or `hold`, keeps the plan phase in force before it, and scissors' `cycle1..3` are
the plan's `cycle`). Emissions (Student-t per unit and finger on the log of
each finger's displacement over the window) are fitted on the 40 training demos; stay
probability, emission temperature and the penalty of units without training samples by
a grid search on the same training demos. The penalty matters: in the spray and pen
grasp phases the thumb and index barely move while the plan labels them MMMMM, and
without it (the grid refitted with the penalty fixed at 0) the selector picks FFMMM /
FMMMM there (on the earlier, arm-less demonstrations: 88.3 % frame accuracy and 10 false
switches on the evaluation demos; not measured again on the whole-task ones). Units no demo uses stay reachable
where the motion is clear (thumb + index alone -> MMFFF, ring + pinky -> FFFMM; tests).
"""


def glove_stream_scores(
    model: SelectorModel, tasks: list[str], seconds: float
) -> dict[str, dict[str, object]]:
    """The selector behind the real pipeline on the synthetic CyberGlove (22 sensors,
    sensor noise, 8-bit counts, cross-talk, invalid bytes dropped), as fast as it goes.
    Labels: the source's phase at each sample through the plan; the glove's return to
    the start between loops counts as the next loop's first phase (all fingers move)."""
    from app.streams.pipeline import Pipeline
    from app.streams.registry import open_source
    from app.streams.spec import parse_source_spec
    from synergies.auto import AutoSwitcher
    from synergies.database import SynergyDatabase
    from synergies.hand import HAND
    from synergies.selection_fit import phase_units, selection_metrics
    from synergies.switching import SynergySwitcher
    from synergies.tasks import TaskPlan

    db = SynergyDatabase.build_default()
    out: dict[str, dict[str, object]] = {}
    for task in tasks:
        source = open_source(parse_source_spec(f"synthetic:{task}?realtime=0"))
        try:
            switcher = SynergySwitcher(db, "grasp", posture=HAND.flat_posture())
            pipeline = Pipeline.for_source(source, switcher)
            pipeline.auto = AutoSwitcher(switcher, model)
            t: list[float] = []
            decided: list[str] = []
            phases: list[str | None] = []
            while not t or t[-1] < seconds:
                sample = source.read(timeout=1.0)
                if sample is None:
                    continue
                result = pipeline.process(sample)
                if result is not None and result.unit is not None:
                    t.append(result.t)
                    decided.append(result.unit)
                    phases.append(source.phase_at(result.t))  # type: ignore[attr-defined]
        finally:
            source.close()
        names = list(dict.fromkeys(p for p in phases if p is not None))
        units = phase_units(names, TaskPlan.builtin(task))
        first = units[names[0]]
        labels = [units[p] if p is not None else first for p in phases]
        out[task] = auto.score_dict(selection_metrics(np.array(t), labels, decided))
    return out


def _model_text(model: SelectorModel) -> str:
    fitted = [u for u, f in zip(model.units, model.fitted, strict=True) if f]
    return (
        f"{len(model.units)} units ({', '.join(model.units)}); emissions fitted on the "
        f"embedded training demos for {', '.join(fitted)}, pooled finger roles for the rest; "
        f"stay {model.stay} per 10 ms, temperature {model.temperature}, penalty of unfitted "
        f"units {model.unfitted_penalty}, window {1000 * model.window_s:.0f} ms, activity "
        f"threshold {model.activity_rad} rad, dwell {1000 * model.dwell_s:.0f} ms, switch "
        f"posterior >= {model.switch_p}"
    )


def markdown(document: dict) -> str:
    lines = ["# Automatic FDMS selection (Markov model over the units)\n",
             "Generated by `fdms evaluate --auto -o DIR` on the embedded synthetic data "
             f"({document['demos']} evaluation demos per task, never used for fitting).\n",
             f"Model: {document['model']}.\n", "## Goals\n",
             "| goal | target | measured | met |", "|---|---|---|---|"]  # fmt: skip
    for row in document["goals"]:
        met = {True: "yes", False: "**no**", None: "not run"}[row["met"]]
        lines.append(f"| {row['goal']} | {row['target']} | {row['measured']} | {met} |")
    lines += ["\n## Selection on the evaluation demonstrations\n",
              "| task | frame accuracy | median latency [ms] | missed changes | false switches"
              " | per min |", "|---|---|---|---|---|---|"]  # fmt: skip
    selection = document["selection"]
    for task, s in [*selection["tasks"].items(), ("all", selection["all"])]:
        latency = "–" if s["median_latency_ms"] is None else f"{s['median_latency_ms']:.0f}"
        lines.append(f"| {task} | {100 * s['frame_accuracy']:.1f} % | {latency} | "
                     f"{s['missed_changes']} | {s['false_switches']} | "
                     f"{s['false_switches_per_min']:.2f} |")  # fmt: skip
    s = document["selection_on_training_demos"]
    latency = "–" if s["median_latency_ms"] is None else f"{s['median_latency_ms']:.0f}"
    lines.append(f"| *training demos (the fit's data)* | {100 * s['frame_accuracy']:.1f} % | "
                 f"{latency} | {s['missed_changes']} | {s['false_switches']} | "
                 f"{s['false_switches_per_min']:.2f} |")  # fmt: skip
    lines.append("\nLatency: from the labelled phase change to the first sample where the "
                 "selector has the labelled unit (the 150 ms causal window is part of it).\n")  # fmt: skip
    lines += _style_tables(selection, document.get("selection_by_style") or {})
    glove = document["glove_stream"]
    lines += ["## Selection behind the pipeline on the synthetic CyberGlove\n",
              f"`synthetic:TASK` ({glove['seconds']:.0f} s of stream time per task: the "
              "task's eval-0 demo looped, through 22 noisy 8-bit sensors with cross-talk, "
              "calibration and retargeting; a robustness check of the same motion, not new "
              "demonstrations):\n",
              "| task | frame accuracy | median latency [ms] | missed changes | false switches"
              " | per min |", "|---|---|---|---|---|---|"]  # fmt: skip
    for task, s in glove["tasks"].items():
        latency = "–" if s["median_latency_ms"] is None else f"{s['median_latency_ms']:.0f}"
        lines.append(f"| {task} | {100 * s['frame_accuracy']:.1f} % | {latency} | "
                     f"{s['missed_changes']} | {s['false_switches']} | "
                     f"{s['false_switches_per_min']:.2f} |")  # fmt: skip
    lines.append("")
    success = document.get("success")
    if success:
        lines += ["## Task success in simulation (paper's PCs)\n",
                  "| task | " + " | ".join(auto.CONDITIONS) + " |",
                  "|---|" + "---|" * len(auto.CONDITIONS)]  # fmt: skip
        for task, row in success["successes"].items():
            cells = [f"{100 * row[c] / success['demos']:.0f} %" for c in auto.CONDITIONS]
            lines.append(f"| {task} | " + " | ".join(cells) + " |")
        lines.append(
            "\nPCs: MMMMM/grasp 2, MFFFF 2, MMMFF 4, FMFFF 1 (the built-in plans), 2 for any "
            "other unit; automatic selection starts on the grasp synergy.\n"
        )
        # Equal and above zero: where nothing succeeds there is nothing to compare.
        same = [t for t, row in success["successes"].items()
                if row[auto.CONDITIONS[1]] == row[auto.CONDITIONS[2]] > 0]  # fmt: skip
        if same:
            lines.append(
                f"On {', '.join(same)} the grasp synergy alone does as well as the plan in "
                "this simulation, so there the comparison cannot tell a good selection from "
                "a bad one; what it shows is that automatic selection loses nothing.\n"
            )
        lines.append(
            "The negative control (tests/test_auto_cli.py): the broken switch demo (thumb "
            "held still) makes the selector stay on the grasp synergy, and the task fails.\n"
        )
        sweep = document.get("success_by_pcs") or {}
        lines += _sweep_findings(success, sweep)
        if sweep:
            ks = list(sweep)
            lines += ["### The same with one PC count K for every synergy\n",
                      "Success rate [%]; a unit with fewer PCs than K uses all it has.\n",
                      "| task | way | " + " | ".join(f"K={k}" for k in ks) + " |",
                      "|---|---|" + "---|" * len(ks)]  # fmt: skip
            for task in success["successes"]:
                for condition in auto.CONDITIONS:
                    cells = [f"{100 * sweep[k][task][condition] / success['demos']:.0f}"
                             for k in ks]  # fmt: skip
                    lines.append(f"| {task} | {condition} | " + " | ".join(cells) + " |")
            lines.append("")
        blend = document.get("switch_blend_ablation") or {}
        rows = blend.get("successes_by_pcs") or {}
        if rows and sweep:
            ks = list(rows)
            demos = success["demos"]
            behind = [k for k in ks if sweep[k]["switch"][auto.CONDITIONS[1]]
                      - sweep[k]["switch"][auto.CONDITIONS[0]] > demos // 10]  # fmt: skip
            if behind:
                lines.append(
                    f"On the switch task at K={', '.join(behind)} automatic selection is more "
                    "than 10 points below the plan. What we saw on switch-eval-0 at K=4: the "
                    "selector switches later than the plan (median "
                    f"{document['selection']['tasks']['switch']['median_latency_ms']:.0f} ms "
                    "after the press phase starts), when the thumb has begun to press under "
                    "the grasp "
                    "synergy, whose approximation holds it rotated short of the button and "
                    f"pre-flexed; the {blend['default_blend_s']} s bumpless blend to the FDMS "
                    "then runs while it presses.\n"
                )
            lines += [
                f"Ablation: a {blend['blend_s']} s blend for every switch (not the default; "
                "chosen after seeing these demos, so it is an observation, not a result):\n",
                "| way (switch task) | blend | " + " | ".join(f"K={k}" for k in ks) + " |",
                "|---|---|" + "---|" * len(ks),
            ]
            for condition in auto.CONDITIONS[:2]:
                default = [f"{100 * sweep[k]['switch'][condition] / success['demos']:.0f}"
                           for k in ks]  # fmt: skip
                short = [f"{100 * rows[k][condition] / success['demos']:.0f}" for k in ks]
                lines.append(f"| {condition} | {blend['default_blend_s']} s | "
                             + " | ".join(default) + " |")  # fmt: skip
                lines.append(f"| {condition} | {blend['blend_s']} s | " + " | ".join(short)
                             + " |")  # fmt: skip
            lines.append("")
    else:
        lines.append("## Task success in simulation\n\nNot run (`--no-sim`).\n")
    lines += ["## How the labels and the fit work\n", LABELS_NOTE]
    lines += ["## What it chose on the sample recording\n",
              f"`{document['recording']['file']}` (`/hand/posture`, the stream before "
              "projection; the recording itself was made with the grasp synergy):\n",
              "| from [s] | to [s] | unit | mean posterior |", "|---|---|---|---|"]  # fmt: skip
    for seg in document["recording"]["segments"]:
        lines.append(f"| {seg['from_s']:.2f} | {seg['to_s']:.2f} | {seg['unit']} | "
                     f"{seg['mean_p']:.2f} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def run_auto(args: argparse.Namespace) -> int:
    pcs = None
    if args.pcs is not None:
        values = [v.strip() for v in args.pcs.split(",") if v.strip()]
        if len(values) != 1 or not values[0].isdigit() or not 1 <= int(values[0]) <= 10:
            raise FdmsError(f"--pcs {args.pcs!r}: with --auto, one number of PCs in 1..10")
        pcs = int(values[0])
    output = output_dir(args.output)
    tasks = list(auto.TASKS) if args.task == "all" else [args.task]
    from synergies.database import SynergyDatabase

    model = SynergyDatabase.build_default().auto_selector()
    selection = auto.selection_results(model, args.demos, tasks)
    training = auto.selection_results(model, args.demos, tasks, split="train")["all"]
    by_style = auto.style_selection_results(model, args.demos, tasks)
    success = None
    sweep: dict[int, dict[str, dict[str, int]]] = {}
    ablation: dict[int, dict[str, int]] = {}
    if not args.no_sim:

        def progress(done: int, total: int) -> None:
            if sys.stderr.isatty():
                print(f"\r  {done}/{total} replays", end="", file=sys.stderr, flush=True)

        success = auto.success_results(
            model, args.demos, tasks=tasks, pcs=pcs, workers=args.workers, progress=progress
        )
        if pcs is None:  # the same three ways at one PC count for every synergy
            sweep = {
                k: auto.success_results(
                    model, args.demos, tasks=tasks, pcs=k, workers=args.workers, progress=progress
                ).successes
                for k in SWEEP_PCS
            }
            if "switch" in tasks:  # ablation: a shorter blend after the (later) switch
                ablation = {
                    k: auto.success_results(
                        model, args.demos, tasks=["switch"], pcs=k, workers=args.workers,
                        conditions=auto.CONDITIONS[:2], blend_seconds=ABLATION_BLEND_S,
                    ).successes["switch"]
                    for k in SWEEP_PCS
                }  # fmt: skip
    glove = glove_stream_scores(model, tasks, GLOVE_SECONDS)
    t, postures = recording_postures(SAMPLE_RECORDING)
    document = {
        "demos": args.demos,
        "model": _model_text(model),
        "goals": auto.goals(selection, success),
        "selection": selection,
        "selection_on_training_demos": training,
        "selection_by_style": by_style,
        "glove_stream": {"seconds": GLOVE_SECONDS, "tasks": glove},
        "success": None
        if success is None
        else {"demos": success.demos, "successes": success.successes},
        "success_by_pcs": {str(k): table for k, table in sweep.items()},
        "switch_blend_ablation": {
            "blend_s": ABLATION_BLEND_S,
            "default_blend_s": DEFAULT_BLEND_SECONDS,
            "successes_by_pcs": {str(k): row for k, row in ablation.items()},
        },
        "recording": {
            "file": f"recordings/{SAMPLE_RECORDING.name}",
            "segments": auto.sequence_choices(model, t, postures),
        },
    }
    if output is not None:
        output.mkdir(parents=True, exist_ok=True)
        (output / "auto.json").write_text(json.dumps(document, indent=2) + "\n")
        (output / "auto.md").write_text(markdown(document))
    if args.format == "json":
        print_json(document)
    else:
        print(markdown(document))
        if output is not None:
            print(f"wrote {output / 'auto.md'} and auto.json")
    return 0


def _cell(s: dict[str, Any]) -> str:
    latency = "–" if s["median_latency_ms"] is None else f"{s['median_latency_ms']:.0f} ms"
    return f"{100 * s['frame_accuracy']:.1f} % · {latency} · {s['false_switches_per_min']:.2f}"


def _style_tables(selection: dict[str, Any], by_style: dict[str, Any]) -> list[str]:
    """The same-generator figure beside the other operator styles': all tasks, then per
    task (frame accuracy · median latency · false switches per minute)."""
    if not by_style:
        return []
    rows = [("same generator (evaluation demos)", "none", selection),
            *((name, s["description"], s) for name, s in by_style.items())]  # fmt: skip
    tasks = list(selection["tasks"])
    lines = ["## Selection on other operator styles (held out from the generator)\n",
             "The evaluation demos above come from the generator of the training demos. "
             "Here the same demos (the same random draws) are performed in other styles "
             "(`synergies/datasets/styles.py`; demo names `TASK-style-STYLE-I`), which "
             "the fit never saw. The styles are parametric changes of one generator, not a "
             "different script or a real second person.\n",
             "| style | what differs | frame accuracy | median latency [ms] | missed changes "
             "| false switches | per min |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, what, s in rows:
        a = s["all"]
        latency = "–" if a["median_latency_ms"] is None else f"{a['median_latency_ms']:.0f}"
        lines.append(f"| {name} | {what} | {100 * a['frame_accuracy']:.1f} % | {latency} | "
                     f"{a['missed_changes']} | {a['false_switches']} | "
                     f"{a['false_switches_per_min']:.2f} |")  # fmt: skip
    lines += ["\nPer task: frame accuracy · median latency · false switches per minute.\n",
              "| style | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]  # fmt: skip
    for name, _, s in rows:
        lines.append(f"| {name} | " + " | ".join(_cell(s["tasks"][t]) for t in tasks) + " |")
    lines.append("")
    missed = {  # the selection goals (not task success), read off the rows
        name: [g["goal"].split(" (")[0] for g in auto.goals(s, None)[:3] if not g["met"]]
        for name, _, s in rows
    }
    if any(missed.values()):
        lines.append("Selection goals (the three above) not met:\n")
        lines += [f"- {name}: {', '.join(goals)}" for name, goals in missed.items() if goals]
        lines.append("")
    return lines


def _sweep_findings(success: dict[str, Any], sweep: dict[str, Any]) -> list[str]:
    """What the figures say where the paper's PCs cannot tell (read off the data): a
    task nothing succeeds on, and where automatic selection trails the plan."""
    demos = success["demos"]
    plan, chosen = auto.CONDITIONS[1], auto.CONDITIONS[0]
    lines: list[str] = []
    for task, row in success["successes"].items():
        if any(row.values()):
            continue
        text = f"On {task} nothing succeeds at these PCs"
        if sweep:
            works = [k for k in sweep if sweep[k][task][plan] >= 0.9 * demos]
            where = f"first reaches 90 % at K = {works[0]}" if works else "reaches 90 % at no K"
            text += f"; in the sweep below the scripted plan {where}"
        lines.append(f"{text}.\n")
    behind = [f"{task} at K = {k} ({100 * sweep[k][task][chosen] / demos:.0f} vs "
              f"{100 * sweep[k][task][plan] / demos:.0f} %)"
              for k in sweep for task in sweep[k]
              if sweep[k][task][plan] - sweep[k][task][chosen] > 0.1 * demos]  # fmt: skip
    if behind:
        lines.append(
            "Automatic selection trails the scripted plan by more than 10 points on "
            + "; ".join(behind)
            + ".\n"
        )
    return lines

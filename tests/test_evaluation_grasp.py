"""``fdms evaluate --analysis``: grasp quality during the manipulation (issue 18).

The statistics on trials made up here (known medians and percentiles), then the
command end to end on one demonstration of the switch task: its files, its JSON, and
the comparison it states.
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from fdms_cli import run_fdms

from app.evaluation.grasp_quality import CURVE_BINS, collect, manipulation_window
from app.evaluation.grasp_report import figure_svg, report_markdown, verdicts
from app.evaluation.sensitivity import KEY_LINES
from synergies.datasets.demos import load_demo


def trial(line: str, eps: float, slip: float, cause: str = "ok") -> dict:
    return {
        "task": "switch",
        "demo": "d",
        "line": line,
        "cause": cause,
        "samples": 10,
        "epsilon_median": eps,
        "force_closure_share": 1.0 if eps > 0 else 0.0,
        "slip_margin_median": slip / 2,
        "slip_margin_weighted_median": slip,
        "grip_force_median_n": 20.0,
        "epsilon_curve": [eps] * CURVE_BINS,
        "slip_margin_weighted_curve": [slip] * (CURVE_BINS - 1) + [math.nan],
    }


GRASP, FDMS = KEY_LINES["switch"][1].label, KEY_LINES["switch"][2].label


def test_cells_median_and_tenth_percentile() -> None:
    trials = [trial(GRASP, e, 0.5) for e in (0.1, 0.2, 0.3, 0.4, 0.5)]
    trials += [trial(FDMS, 0.3, s) for s in (0.6, 0.7, 0.8)]
    cells = collect(trials)
    assert [(c.task, c.line, len(c.trials)) for c in cells] == [
        ("switch", GRASP, 5),
        ("switch", FDMS, 3),
    ]
    median, p10 = cells[0].stat("epsilon_median")
    assert median == pytest.approx(0.3) and p10 == pytest.approx(
        np.percentile([1, 2, 3, 4, 5], 10) / 10
    )
    assert cells[1].stat("slip_margin_weighted_median")[0] == pytest.approx(0.7)
    assert cells[1].curve("slip_margin_weighted_curve")[0] == pytest.approx(0.7)
    assert math.isnan(cells[1].curve("slip_margin_weighted_curve")[-1])
    document = cells[0].to_dict()
    assert document["epsilon"] == {"median": pytest.approx(0.3), "p10": pytest.approx(0.14)}
    assert document["causes"] == {"ok": 5}
    # The FDMS line: same epsilon median within 5 % -> equal; a higher slip margin.
    v = verdicts(cells)["switch"]
    assert v["epsilon_median"] == "equal" and v["slip_margin_weighted_median"] == "higher"


def test_report_and_figure() -> None:
    cells = collect(
        [trial(GRASP, 0.25, 0.7, "not_actuated"), trial(FDMS, 0.05, 0.3), trial(FDMS, 0.07, 0.4)]
    )
    text = report_markdown(cells, demos=2)
    assert "| switch | grasp synergy (2 PCs) | 1 | 0.250 (0.250) |" in text
    assert "(**lower**)" in text and "did not actuate the task in 1 of 1" in text
    assert "![switch: grasp quality during the manipulation](grasp-quality-switch.svg)" in text
    svg = ET.fromstring(figure_svg("switch", cells))
    lines = [e for e in svg.iter() if e.tag.endswith("polyline")]
    assert len(lines) == 4  # epsilon and slip margin, per line
    assert all(len(e.get("points", "").split()) >= CURVE_BINS - 1 for e in lines)


def test_manipulation_window_is_the_press() -> None:
    demo = load_demo("switch-eval-0")
    start, stop = manipulation_window(demo)
    phases = dict(demo.phases)
    assert start == pytest.approx(demo.t[phases["press"]] - demo.t[0])
    assert stop == pytest.approx(demo.t[phases["hold"]] - demo.t[0])


def test_evaluate_analysis_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "results"
    done = run_fdms(
        "evaluate", "--analysis", "--task", "switch", "--demos", "1", "--workers", "2",
        "-o", str(out), "--format", "json",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    document = json.loads(done.stdout)
    assert document == json.loads((out / "grasp-quality.json").read_text())
    labels = [line.label for line in KEY_LINES["switch"]]
    assert [c["line"] for c in document["cells"]] == labels
    for cell in document["cells"]:
        assert cell["trials"] == 1 and len(cell["epsilon_curve"]) == CURVE_BINS
        assert min(cell["epsilon"]["median"], cell["slip_margin_weighted"]["p10"]) >= 0.0
    raw = document["cells"][0]
    assert raw["causes"] == {"ok": 1}
    assert raw["epsilon"]["median"] > 0 and raw["force_closure"]["median"] > 0.9  # it holds
    assert set(document["verdicts"]["switch"]) >= {"epsilon_median", "slip_margin_weighted_median"}
    report = (out / "grasp-quality.md").read_text()
    assert report.startswith("# Grasp quality during the manipulation")
    ET.fromstring((out / "grasp-quality-switch.svg").read_text())


def test_analysis_takes_no_other_mode() -> None:
    done = run_fdms("evaluate", "--analysis", "--sensitivity")
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and "--analysis" in done.stderr

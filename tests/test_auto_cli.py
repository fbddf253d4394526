"""Automatic FDMS selection end to end: the pipe, ``fdms evaluate --auto``, a simulated trial."""

from __future__ import annotations

import functools
import json

import pytest
from fdms_cli import run_fdms

WAIT = 120.0
fdms = functools.partial(run_fdms, timeout=WAIT)


def test_project_auto_prints_unit_and_posterior_on_every_line():
    result = fdms("project", "--source", "synthetic:switch?realtime=0", "--synergy", "auto",
                  "--seconds", "10")  # fmt: skip
    assert result.returncode == 0, result.stderr
    records = [json.loads(line) for line in result.stdout.splitlines()]
    targets = records[:-1]
    assert "summary" in records[-1] and len(targets) > 900
    assert all(list(r) == ["t", "target", "coords", "unit", "unit_p"] for r in targets)
    assert all(0.0 <= r["unit_p"] <= 1.0 for r in targets)
    units = [r["unit"] for r in targets]
    # The switch demo: grasp with every finger, then the thumb presses, looped.
    assert units[0] == "MMMMM" and set(units) == {"MMMMM", "MFFFF"}
    switches = sum(1 for a, b in zip(units, units[1:], strict=False) if a != b)
    assert 2 <= switches <= 8  # about 3.5 loops of 2.8 s, two switches each
    # While MFFFF is active only the thumb's joints change.
    pressing = [r["target"] for r in targets if r["unit"] == "MFFFF"]
    assert len({round(p["index_mcp"], 12) for p in pressing[:50]}) == 1


def test_project_auto_with_pcs_caps_per_unit_and_refuses_zero():
    result = fdms("project", "--source", "synthetic:switch?realtime=0", "--synergy", "auto",
                  "--pcs", "5", "--seconds", "6")  # fmt: skip
    assert result.returncode == 0, result.stderr
    records = [json.loads(line) for line in result.stdout.splitlines()[:-1]]
    widths = {(r["unit"], len(r["coords"])) for r in records}
    assert ("MMMMM", 5) in widths and ("MFFFF", 2) in widths  # MFFFF has only 2 PCs
    bad = fdms("project", "--synergy", "auto", "--pcs", "0", "--seconds", "1")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "--pcs" in bad.stderr


def test_evaluate_auto_without_sim_writes_the_report(tmp_path):
    result = fdms("evaluate", "--auto", "--no-sim", "--demos", "2", "-o", str(tmp_path))
    assert result.returncode == 0, result.stderr
    report = (tmp_path / "auto.md").read_text()
    document = json.loads((tmp_path / "auto.json").read_text())
    assert "| frame accuracy (evaluation demos) | >= 90 % |" in report
    assert document["selection"]["all"]["frames"] > 0
    assert {row["goal"].split(" (")[0] for row in document["goals"]} >= {
        "frame accuracy",
        "median switch latency",
        "false switches per minute",
    }
    assert document["recording"]["segments"][0]["unit"] == "MMMMM"
    assert not (tmp_path / "report.md").exists()
    # Beside the same-generator figure, every other operator style, per task, from the data.
    from synergies.datasets.styles import STYLES

    by_style = document["selection_by_style"]
    assert list(by_style) == list(STYLES)
    assert "| same generator (evaluation demos) | none |" in report
    for name, entry in by_style.items():
        assert set(entry["tasks"]) == {"switch", "scissors", "spray", "pen"}
        assert entry["all"]["frames"] > 0 and entry["description"] == STYLES[name].description
        accuracy = f"{100 * entry['all']['frame_accuracy']:.1f} %"
        assert f"| {name} | {entry['description']} | {accuracy} |" in report
    # Other demos, not the evaluation demos again: slower moves have more frames.
    assert by_style["slow"]["all"]["frames"] > document["selection"]["all"]["frames"]
    bad = fdms("evaluate", "--auto", "--pcs", "1,2", "--no-sim")
    assert bad.returncode == 2 and "--pcs" in bad.stderr


@pytest.mark.parametrize("broken", [False, True])
def test_simulated_trial_with_automatic_selection_and_its_negative_control(broken):
    """The switch task succeeds under automatic selection; with the thumb held still
    (the broken demo) the selector never leaves the grasp synergy and the task fails."""
    from app.evaluation.auto import simulate_success
    from synergies.auto import approximate_with_selector
    from synergies.database import SynergyDatabase
    from synergies.datasets.controls import broken_demo
    from synergies.datasets.demos import load_demo
    from synergies.switching import SynergySwitcher

    db = SynergyDatabase.build_default()
    demo = broken_demo("switch-eval-0") if broken else load_demo("switch-eval-0")
    switcher = SynergySwitcher(db, "grasp", 2, demo.postures[0])
    targets, units = approximate_with_selector(switcher, db.auto_selector(), demo.t, demo.postures)
    assert ("MFFFF" in units) is not broken
    assert simulate_success("switch", demo, targets) is not broken


def test_fit_saves_the_selector_and_project_uses_it(tmp_path):
    db_path = tmp_path / "db.yaml"
    fitted = fdms("fit", "-o", str(db_path))
    assert fitted.returncode == 0, fitted.stderr
    assert "selector:" in db_path.read_text()
    from synergies.database import SynergyDatabase
    from synergies.selection_fit import default_selector

    loaded = SynergyDatabase.load(db_path).selector
    assert loaded is not None and loaded.to_document("s") == default_selector().to_document("s")
    result = fdms("project", "--db", str(db_path), "--source", "synthetic:switch?realtime=0",
                  "--synergy", "auto", "--seconds", "1")  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert all("unit_p" in line for line in result.stdout.splitlines()[:-1])


def test_the_auto_report_reads_its_findings_off_the_figures() -> None:
    from app.commands.evaluate_auto import _sweep_findings
    from app.evaluation.auto import CONDITIONS

    chosen, plan, alone = CONDITIONS
    success = {
        "demos": 10,
        "successes": {
            "scissors": {chosen: 0, plan: 0, alone: 0},
            "switch": {chosen: 10, plan: 10, alone: 0},
        },
    }
    assert _sweep_findings(success, {}) == ["On scissors nothing succeeds at these PCs.\n"]
    sweep = {
        "4": {
            "scissors": {chosen: 0, plan: 1, alone: 0},
            "switch": {chosen: 10, plan: 10, alone: 0},
        },
        "6": {
            "scissors": {chosen: 3, plan: 10, alone: 0},
            "switch": {chosen: 10, plan: 10, alone: 0},
        },
    }
    first, behind = _sweep_findings(success, sweep)
    assert first.endswith("the scripted plan first reaches 90 % at K = 6.\n")
    assert behind == (
        "Automatic selection trails the scripted plan by more than 10 points on "
        "scissors at K = 6 (30 vs 100 %).\n"
    )

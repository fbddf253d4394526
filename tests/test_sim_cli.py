"""``fdms sim`` and ``fdms scenes`` end to end through the dispatcher."""

from __future__ import annotations

import json

import pytest

from app.cli import main


@pytest.mark.parametrize(
    ("scene", "demo", "broken", "expected"),
    [
        ("switch", "switch-eval-0", False, True),
        ("switch", "switch-eval-0", True, False),
        ("scissors", "scissors-eval-0", False, True),
        ("scissors", "scissors-eval-0", True, False),
        ("spray", "spray-eval-0", False, True),
        ("spray", "spray-eval-0", True, False),
        ("pen", "pen-eval-0", False, True),
        ("pen", "pen-eval-0", True, False),
    ],
)
def test_sim_json_reports_success(
    capsys: pytest.CaptureFixture[str], scene: str, demo: str, broken: bool, expected: bool
) -> None:
    argv = ["sim", "--scene", scene, "--demo", demo, "--format", "json"] + (
        ["--broken"] if broken else []
    )
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) >= {
        "scene",
        "demo",
        "sim_seconds",
        "wall_seconds",
        "realtime_factor",
        "success",
        "cause",
        "object_drift_mm",
        "object_drift_deg",
        "task",
    }
    assert report["scene"] == scene and report["success"] is expected
    assert report["cause"] == ("ok" if expected else "not_actuated")
    assert report["sim_seconds"] > 2.0 and report["realtime_factor"] > 0


@pytest.mark.parametrize("scene", ["switch", "scissors"])
def test_sim_perturb_loosen_is_the_failing_control(
    capsys: pytest.CaptureFixture[str], scene: str
) -> None:
    argv = ["sim", "--scene", scene, "--demo", f"{scene}-eval-0", "--perturb", "loosen"]
    assert main([*argv, "--format", "json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["success"] is False and report["cause"] in ("dropped", "slipped")
    assert report["demo"] == f"{scene}-eval-0:loosened"
    assert report["object_drift_mm"] > 15 or report["object_drift_deg"] > 15


def test_sim_holds_the_keyframe_without_a_demo(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "--scene", "bare", "--seconds", "0.2", "--format", "json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["demo"] is None and report["success"] is False
    assert report["sim_seconds"] == pytest.approx(0.2, abs=0.003)


@pytest.mark.parametrize(
    "argv",
    [
        ["sim", "--scene", "nope"],
        ["sim", "--scene", "switch", "--demo", "nope"],
        ["sim", "--scene", "switch", "--demo", "scissors-eval-0"],
        ["sim", "--scene", "switch", "--seconds", "-1"],
        ["sim", "--scene", "switch", "--perturb", "loosen"],
        ["sim", "--scene", "switch", "--demo", "switch-eval-0", "--perturb", "tighten"],
        ["sim", "--scene", "switch", "--demo", "switch-eval-0", "--perturb", "release@"],
        ["sim", "--scene", "switch", "--demo", "switch-eval-0", "--perturb", "release@:index"],
        ["sim", "--scene", "switch", "--demo", "switch-eval-0", "--perturb", "loosen", "--broken"],
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.strip().splitlines()) == 1


def test_scenes_lists_scenes_and_demos(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenes", "--format", "json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    assert set(listing["scenes"]) == {"bare", "switch", "scissors", "spray", "pen"}
    assert "switch-eval-0" in listing["demos"]


@pytest.mark.parametrize("kind", ["bogus-nonsense", "loosen", "release"])
def test_trial_seed_refuses_perturb(capsys: pytest.CaptureFixture[str], kind: str) -> None:
    """A trial replays with the perturbation its seed draws; --perturb beside it was
    ignored (bogus or not) and the trial ran."""
    argv = ["sim", "--scene", "switch", "--demo", "switch-eval-0", "--trial-seed", "1:1"]
    assert main([*argv, "--perturb", kind]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and f"--perturb {kind}" in lines[0], captured.err

"""``fdms sim --analysis``: the grasp's quality per phase, as a user runs it (issue 18).

The checks are on the grip, not on a scene's exact numbers (the task scenes change):
a raw switch replay holds its object in force closure (epsilon > 0) all through the
final hold; with every hand servo's force taken away after the lift (``--perturb
release``) the hand no longer holds it: the hold is out of force closure much of the
time (epsilon 0), the squeeze is gone and the contacts slide.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from fdms_cli import run_fdms

from app.sim.grasp_series import CSV_COLUMNS

PHASE_KEYS = {
    "samples",
    "start_s",
    "epsilon_min",
    "epsilon_median",
    "force_closure_share",
    "slip_margin_min",
    "slip_margin_median",
    "slip_margin_weighted_median",
    "contacts_median",
    "contacts_max",
    "grip_force_median_n",
}


def analysis(*extra: str) -> dict:
    done = run_fdms(
        "sim", "--scene", "switch", "--demo", "switch-eval-0", "--analysis", "--format", "json",
        *extra,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def held() -> dict:
    return analysis()


def test_the_hold_is_in_force_closure(held: dict) -> None:
    report = held["analysis"]
    assert report["friction_cone_edges"] == 8 and report["rate_hz"] == 100
    assert report["torque_scale_m"] > 0
    phases = report["phases"]
    assert list(phases) == ["reach", "grasp", "lift", "press", "hold"]
    assert all(set(p) == PHASE_KEYS for p in phases.values())
    # 100 Hz of simulated time: every phase's samples at 10 ms.
    total = sum(p["samples"] for p in phases.values())
    assert abs(total - 100 * held["sim_seconds"]) <= 2
    hold = phases["hold"]
    assert hold["epsilon_min"] > 0 and hold["force_closure_share"] == 1.0
    assert hold["contacts_median"] >= 3 and hold["grip_force_median_n"] > 0
    # Nothing touches the switch while the hand reaches for it.
    assert phases["reach"]["contacts_max"] == 0 and phases["reach"]["epsilon_median"] == 0
    end = report["end"]
    assert end["force_closure"] and end["epsilon"] > 0
    assert end["weight_share"] == pytest.approx(1.0, abs=0.1)  # the grip carries it


def test_released_servos_lose_the_grasp(held: dict) -> None:
    released = analysis("--perturb", "release")
    assert released["cause"] in ("slipped", "dropped")
    hold = released["analysis"]["phases"]["hold"]
    grip = held["analysis"]["phases"]["hold"]
    # The hand rests limp around the object: out of force closure much of the time,
    # nothing like the grip's squeeze, and the contacts that carry it slide.
    assert hold["epsilon_min"] == 0.0
    assert hold["force_closure_share"] < 0.9
    assert hold["grip_force_median_n"] < 0.25 * grip["grip_force_median_n"]
    assert hold["slip_margin_weighted_median"] < grip["slip_margin_weighted_median"]


def test_csv_series(tmp_path: Path) -> None:
    path = tmp_path / "grasp.csv"
    done = run_fdms(
        "sim", "--scene", "switch", "--seconds", "0.5", "--analysis-csv", str(path)
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "grasp analysis" in done.stdout
    rows = list(csv.DictReader(path.open()))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == 50  # 0.5 s at 100 Hz
    assert {r["phase"] for r in rows} == {"run"}
    times = [float(r["t"]) for r in rows]
    assert times == sorted(times) and times[1] - times[0] == pytest.approx(0.01)
    assert all(r["volume"] != "" for r in rows)  # the CSV has the hull volume


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--scene", "bare", "--seconds", "0.1", "--analysis"), "no held object"),
        (
            ("--scene", "switch", "--seconds", "0.1", "--analysis-csv", "/nonexistent-dir/x.csv"),
            "--analysis-csv",
        ),
        (
            ("--scene", "switch", "--demo", "switch-eval-0", "--trial-seed", "0:1", "--analysis"),
            "--analysis",
        ),
    ],
)
def test_bad_arguments_are_one_line_errors(args: tuple[str, ...], message: str) -> None:
    done = run_fdms("sim", *args)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], done.stderr

"""``fdms sim --analysis``: the grasp's quality per phase, as a user runs it (issue 18).

The checks are on the grip, not on a scene's exact numbers (the task scenes change),
on the switch and the spray bottle: a raw replay holds its object in force closure
(epsilon > 0) all through the final hold; with every hand servo's force taken away
after the lift (``--perturb release``) the hand no longer holds it. Epsilon is
geometric, and the limp hand that still cradles the dropped object can be in force
closure as a shape now and then; of the contacts the hand's actuation can press (the
palm's alone, then) there is none from the release to the end (``after_release``), the
squeeze is gone and the contacts slide.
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
    "epsilon_actuated_median",
    "epsilon_actuated_max",
    "force_closure_actuated_share",
    "slip_margin_min",
    "slip_margin_median",
    "slip_margin_weighted_median",
    "contacts_median",
    "contacts_max",
    "grip_force_median_n",
}
SCENES = {
    "switch": ["reach", "grasp", "lift", "press", "hold"],
    "spray": ["reach", "grasp", "lift", "pull", "hold"],
}


def analysis(scene: str, *extra: str) -> dict:
    done = run_fdms(
        "sim", "--scene", scene, "--demo", f"{scene}-eval-0", "--analysis", "--format", "json",
        *extra,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.fixture(scope="module", params=sorted(SCENES))
def scene(request: pytest.FixtureRequest) -> str:
    return request.param


@pytest.fixture(scope="module")
def held(scene: str) -> dict:
    return analysis(scene)


@pytest.fixture(scope="module")
def released(scene: str) -> dict:
    return analysis(scene, "--perturb", "release")


def test_the_hold_is_in_force_closure(scene: str, held: dict) -> None:
    assert held["success"], held["cause"]
    report = held["analysis"]
    assert report["friction_cone_edges"] == 8 and report["rate_hz"] == 100
    assert report["torque_scale_m"] > 0
    phases = report["phases"]
    assert list(phases) == SCENES[scene]
    assert all(set(p) == PHASE_KEYS for p in phases.values())
    assert "after_release" not in report
    # 100 Hz of simulated time: every phase's samples at 10 ms.
    total = sum(p["samples"] for p in phases.values())
    assert abs(total - 100 * held["sim_seconds"]) <= 2
    hold = phases["hold"]
    assert hold["epsilon_min"] > 0 and hold["force_closure_share"] == 1.0
    # Every servo has force: the actuated grasp is the grasp.
    assert hold["force_closure_actuated_share"] == 1.0
    assert hold["epsilon_actuated_median"] == hold["epsilon_median"]
    assert hold["contacts_median"] >= 3 and hold["grip_force_median_n"] > 0
    # Nothing touches the object while the hand reaches for it.
    assert phases["reach"]["contacts_max"] == 0 and phases["reach"]["epsilon_median"] == 0
    end = report["end"]
    assert end["force_closure"] and end["epsilon"] > 0
    assert end["force_closure_actuated"] and end["actuated_contacts"] == end["contacts"]
    assert end["weight_share"] == pytest.approx(1.0, abs=0.1)  # the grip carries it


def test_released_servos_lose_the_grasp(held: dict, released: dict) -> None:
    assert released["cause"] in ("slipped", "dropped")
    report = released["analysis"]
    after = report["after_release"]
    assert set(after) == PHASE_KEYS
    # Released when the object was lifted: after the grasp, before the final hold.
    phases = report["phases"]
    assert phases["lift"]["start_s"] <= after["start_s"] < phases["hold"]["start_s"]
    assert after["samples"] > 100
    # From the release to the end: no sample in which the hand can press a grasp,
    # epsilon (geometric) 0 at least some of the time, and every contact the hand
    # still has is limp or the palm's.
    assert after["force_closure_actuated_share"] == 0.0
    assert after["epsilon_actuated_max"] == 0.0
    assert after["epsilon_min"] == 0.0 and after["force_closure_share"] < 0.9
    end = report["end"]
    assert not end["force_closure_actuated"] and end["epsilon_actuated"] == 0.0
    # Nothing like the grip's squeeze, and the contacts that carry it slide.
    hold, grip = phases["hold"], held["analysis"]["phases"]["hold"]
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
    assert {r["force_closure_actuated"] for r in rows} <= {"0", "1"}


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


# ---- an existing --analysis-csv FILE is replaced only by a finished run's series ----


def test_a_refused_run_leaves_the_csv_as_it_was(tmp_path: Path) -> None:
    keep = tmp_path / "keep.csv"
    keep.write_text("KEEP\n")
    done = run_fdms(
        "sim", "--scene", "switch", "--demo", "switch-eval-0", "--perturb", "release",
        "--realtime", "--analysis-csv", str(keep),
    )  # fmt: skip
    assert done.returncode == 2 and "drop --realtime" in done.stderr
    assert keep.read_text() == "KEEP\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.csv"]


def test_an_interrupted_run_leaves_the_csv_as_it_was(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """SIGTERM in the middle of the physics (the CLI's handler turns it into
    KeyboardInterrupt, exit 143): the old file stays, no temporary file is left."""
    import os
    import signal

    from app.cli import main
    from app.sim.simulation import Simulation

    run_for = Simulation.run_for

    def interrupted(self: Simulation, seconds: float) -> None:
        run_for(self, 0.05)
        os.kill(os.getpid(), signal.SIGTERM)
        run_for(self, seconds)

    monkeypatch.setattr(Simulation, "run_for", interrupted)
    keep = tmp_path / "keep.csv"
    keep.write_text("KEEP\n")
    argv = ["sim", "--scene", "switch", "--seconds", "3600", "--analysis-csv", str(keep)]
    assert main(argv) == 143
    assert keep.read_text() == "KEEP\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.csv"]


def test_a_finished_run_replaces_the_csv(tmp_path: Path) -> None:
    path = tmp_path / "grasp.csv"
    path.write_text("OLD\n")
    path.chmod(0o640)
    done = run_fdms("sim", "--scene", "switch", "--seconds", "0.1", "--analysis-csv", str(path))
    assert done.returncode == 0, done.stderr
    assert len(list(csv.DictReader(path.open()))) == 10
    assert path.stat().st_mode & 0o777 == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grasp.csv"]

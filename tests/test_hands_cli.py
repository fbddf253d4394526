"""``--hand`` on the table, units, fit and sim commands: the paper's hand file gives
exactly today's output; the other hands give theirs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hand_assets.handfile import builtin_hand_path, load_hand
from synergies.database import SynergyDatabase

ROOT = Path(__file__).resolve().parents[1]
PAPER = str(builtin_hand_path("paper"))
FOUR = str(builtin_hand_path("four_finger"))
FIVE = str(builtin_hand_path("five_finger"))


def fdms(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *argv], cwd=ROOT, capture_output=True, text=True
    )


@pytest.mark.parametrize(
    "argv",
    [
        ["table"],
        ["table", "--format", "markdown"],
        ["table", "--format", "json", "--mode", "paper"],
        ["units"],
        ["units", "--from-kamakura", "--format", "json"],
    ],
)
def test_the_paper_hand_file_prints_exactly_what_no_hand_prints(argv: list[str]) -> None:
    without, with_file = fdms(*argv), fdms(*argv, "--hand", PAPER)
    assert without.returncode == with_file.returncode == 0
    assert with_file.stdout.encode() == without.stdout.encode()
    assert with_file.stderr == without.stderr == ""
    assert fdms(*argv, "--hand", "paper").stdout == without.stdout  # the built-in name


def test_the_four_finger_table_has_its_nine_units_over_four_fingers() -> None:
    done = fdms("table", "--hand", FOUR, "--format", "json")
    assert done.returncode == 0, done.stderr
    table = json.loads(done.stdout)
    assert table["hand"]["fingers"] == ["thumb", "index", "middle", "ring"]
    assert table["data"] == "embedded:feix-33 mapped to hand four_finger"
    rows = {row["unit"]: row for row in table["rows"]}
    assert list(rows) == ["MMMM", "MFFF", "FMMM", "MMFF", "FFMM", "FFFM", "FMFF", "MMMF", "FFMF"]
    assert rows["MMMM"]["n_joints"] == 16 and rows["MMMM"]["from"] == ["MMMMM", "MMMMF"]
    for row in rows.values():
        assert 1 <= row["pcs_80"] <= row["pcs_90"] <= row["n_joints"]
        assert len(row["cumulative"]) == row["n_joints"]
        assert row["cumulative"][-1] == pytest.approx(1.0)
    text = fdms("table", "--hand", FOUR).stdout
    assert (
        text.splitlines()[1] == "hand: four_finger (4 fingers: thumb index middle ring; 16 joints)"
    )
    assert "units the hand supports: MMMM, MFFF," in text


def test_the_five_finger_table_has_the_12_units_over_18_inputs() -> None:
    table = json.loads(fdms("table", "--hand", FIVE, "--format", "json").stdout)
    assert len(table["hand"]["joints"]) == 18
    assert [row["n_joints"] for row in table["rows"]][:3] == [18, 5, 13]
    assert [row["unit"] for row in table["rows"]] == [
        "MMMMM", "MFFFF", "FMMMM", "MMFFF", "FFMMM", "FFFMM",
        "FMFFF", "MMMFF", "FFMFF", "FFMMF", "MMMMF", "FMMMF",
    ]  # fmt: skip


def test_units_of_a_four_finger_hand() -> None:
    done = fdms("units", "--hand", "four_finger", "--format", "json")
    units = json.loads(done.stdout)["units"]
    assert units[0] == {"subspace": "J1", "unit": "MMMM", "n_joints": 16,
                        "from": ["MMMMM", "MMMMF"]}  # fmt: skip
    derived = json.loads(
        fdms("units", "--hand", FOUR, "--from-kamakura", "--format", "json").stdout
    )
    assert all(len(d["unit"]) == 4 for d in derived["derived"])


def test_fit_for_another_hand_writes_a_database_of_that_hand(tmp_path: Path) -> None:
    done = fdms("fit", "--hand", FIVE, "-o", str(tmp_path / "db.yaml"), "--format", "json")
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["hand"] == "five_finger" and summary["selector_units"] == []
    assert "task:switch" in summary["synergies"] and "fdms:FFMMF" in summary["synergies"]
    hand = load_hand(FIVE).description
    db = SynergyDatabase.load(tmp_path / "db.yaml", hand=hand)
    assert db.get("grasp").joint_names == hand.joints
    assert db.get("task:switch").pca.n_dims == 18


def test_fit_with_the_paper_hand_file_writes_the_same_database(tmp_path: Path) -> None:
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    assert fdms("fit", "-o", str(a)).returncode == 0
    assert fdms("fit", "--hand", PAPER, "-o", str(b)).returncode == 0
    assert a.read_text().replace("a.npz", "b.npz") == b.read_text()
    with np.load(a.with_suffix(".npz")) as x, np.load(b.with_suffix(".npz")) as y:
        assert x.files == y.files
        for key in x.files:
            np.testing.assert_array_equal(x[key], y[key])


@pytest.mark.parametrize("hand", ["four_finger", "five_finger"])
def test_sim_bare_steps_another_hand_with_no_warnings(hand: str) -> None:
    done = fdms("sim", "--scene", "bare", "--hand", hand, "--seconds", "1", "--format", "json")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["hand"] == hand and report["sim_seconds"] == pytest.approx(1.0)
    assert report["warnings"] == {}


def test_sim_with_another_hand_and_a_task_scene_is_one_line() -> None:
    done = fdms("sim", "--scene", "switch", "--hand", FOUR)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "built for the paper's hand" in done.stderr and "--scene bare" in done.stderr
    done = fdms("sim", "--scene", "bare", "--hand", FOUR, "--demo", "switch-eval-0")
    assert done.returncode == 2 and "bare scene only" in done.stderr


@pytest.mark.parametrize("hand", ["four_finger", "five_finger"])
def test_project_maps_the_synthetic_glove_onto_the_hand(hand: str) -> None:
    done = fdms("project", "--hand", hand, "--source", "synthetic:grasps?realtime=0",
                "--seconds", "2", "--synergy", "grasp", "--pcs", "3")  # fmt: skip
    assert done.returncode == 0, done.stderr
    *lines, summary = [json.loads(line) for line in done.stdout.splitlines()]
    description = load_hand(builtin_hand_path(hand)).description
    assert summary["summary"]["accepted"] == len(lines) > 150
    for line in lines:
        assert tuple(line["target"]) == description.joints and len(line["coords"]) == 3
    # The glove's grasps move the hand's joints within their limits.
    targets = np.array([list(line["target"].values()) for line in lines])
    assert np.ptp(targets, axis=0).max() > 0.3
    assert np.all(targets >= description.lower - 1e-12)
    assert np.all(targets <= description.upper + 1e-12)


def test_project_with_an_fdms_of_the_hand_locks_its_fixed_finger() -> None:
    done = fdms("project", "--hand", FOUR, "--source", "synthetic:grasps?realtime=0",
                "--seconds", "1", "--synergy", "fdms:MMMF")  # fmt: skip
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in done.stdout.splitlines()[:-1]]
    ring = {tuple(round(line["target"][j], 12) for j in ("ring_mcp", "ring_pip")) for line in lines}
    assert len(ring) == 1  # the F finger holds the flat posture it locked at
    assert fdms("project", "--hand", FOUR, "--synergy", "fdms:MMMFF").returncode == 2


def test_record_names_the_hand_joints(tmp_path: Path) -> None:
    from app.mcapfile.reader import load_recording

    out = tmp_path / "five.mcap"
    done = fdms("record", "--hand", FIVE, "--source", "synthetic:grasps", "--seconds", "1.5",
                "--scene", "bare", "-o", str(out))  # fmt: skip
    assert done.returncode == 0, done.stderr
    recording = load_recording(out)
    joints = list(load_hand(FIVE).description.joints)
    assert len(recording["/hand/target"]) > 50
    for topic in ("/hand/target", "/hand/posture"):
        assert all(m["name"] == joints for m in recording[topic].messages), topic
        assert all(len(m["position"]) == 18 for m in recording[topic].messages)
    state = recording["/sim/joint_state"].messages[-1]
    assert state["hand_name"] == joints and state["arm_name"] == [] and state["arm_position"] == []
    session = recording.metadata["fdms.session"]
    assert session["hand"] == "five_finger" and session["hand_joints"].split(",") == joints
    # The 3D scene drawing is the paper's scenes' only: none, rather than the wrong one.
    assert session["scene"] == "bare:five_finger"
    scene = recording.channels.get("/scene")
    assert scene is None or len(scene) == 0


def test_record_with_another_hand_and_a_task_scene_is_refused(tmp_path: Path) -> None:
    done = fdms("record", "--hand", FOUR, "--source", "synthetic:grasps", "--seconds", "1",
                "--scene", "switch", "-o", str(tmp_path / "x.mcap"))  # fmt: skip
    assert done.returncode == 2 and "built for the paper's hand" in done.stderr
    assert not (tmp_path / "x.mcap").exists()

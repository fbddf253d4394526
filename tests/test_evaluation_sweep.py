"""``fdms evaluate --trials``: the result store, a killed sweep resumed, the report with
intervals, ``--compare``, progress."""

from __future__ import annotations

import io
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.evaluation import sweep
from app.evaluation.backends import SerialBackend
from app.evaluation.store import ResultStore, SweepSettings
from app.evaluation.sweep import Progress, plan, run_sweep, scene_fingerprint
from app.evaluation.trials import Condition, TrialSeed, run_trial
from synergies.datasets import demos

ROOT = Path(__file__).resolve().parents[1]
SPRAY_2 = SweepSettings(seed=5, trials=2, tasks=("spray",), pcs=(2,))


def test_plan_runs_trial_index_first_over_every_condition() -> None:
    jobs = plan(SPRAY_2)
    assert len(jobs) == 4 * 2  # four spray lines at k=2, two trials
    assert [t.index for _, t in jobs] == [0, 0, 0, 0, 1, 1, 1, 1]
    assert {c.line for c, _ in jobs[:4]} == {line.label for line in _spray_lines()}


def _spray_lines():  # type: ignore[no-untyped-def]
    from app.evaluation.success import EXPERIMENTS

    return EXPERIMENTS["spray"].lines


def test_store_keeps_records_and_refuses_a_second_sweep(tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    with ResultStore(path) as store:
        run = run_sweep(store, SPRAY_2, SerialBackend())
        assert (run.planned, run.already, run.ran) == (8, 0, 8)
    with ResultStore(path) as store:
        records = list(store.records())
        assert len(records) == 8
        fresh = run_trial(records[0].condition, TrialSeed(records[0].seed, records[0].index))
        assert fresh.same_outcome(records[0])
        with pytest.raises(Exception, match="--resume"):
            run_sweep(store, SPRAY_2, SerialBackend())
        with pytest.raises(Exception, match="other settings"):
            run_sweep(store, SweepSettings(6, 2, ("spray",), (2,)), SerialBackend(), resume=True)
        again = run_sweep(store, SPRAY_2, SerialBackend(), resume=True)
        assert (again.already, again.ran) == (8, 0)


@pytest.mark.parametrize(
    ("change", "same"),
    [
        (lambda v: np.nextafter(v, np.inf), True),  # one unit in the last place up
        (lambda v: np.nextafter(v, -np.inf), True),  # and down
        (lambda v: v + 2e-5, False),
    ],
)
def test_the_fingerprint_holds_across_rounding_not_across_a_changed_demo(
    monkeypatch: pytest.MonkeyPatch, change, same: bool
) -> None:
    """Another CPU's kernels move a demonstration's values by a unit in the last place:
    the fingerprint stays; 2e-5 rad in one sample of one demonstration changes it."""
    today = scene_fingerprint(("spray",))
    load = demos.load_demo

    def changed(name: str) -> demos.Demo:
        demo = load(name)
        if name != "spray-eval-3":
            return demo
        postures = demo.postures.copy()
        postures[100, 2] = change(postures[100, 2])
        return replace(demo, postures=postures)

    monkeypatch.setattr(demos, "load_demo", changed)
    assert (scene_fingerprint(("spray",)) == today) is same


def test_a_sweep_is_not_resumed_on_changed_scenes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    today = scene_fingerprint(("spray",))
    assert today == scene_fingerprint(("spray",)) and today != scene_fingerprint(("pen",))
    # A scene edited after the sweep was stored (a copy of it, one value changed).
    files = sweep._scene_files("spray")
    edited = tmp_path / files[0].name
    edited.write_text(files[0].read_text().replace("<geom", "<geom  ", 1))
    monkeypatch.setattr(sweep, "_scene_files", lambda scene: [edited, *files[1:]])
    assert scene_fingerprint(("spray",)) != today
    before = SweepSettings(5, 0, ("spray",), (2,), today)
    path = tmp_path / "s.sqlite"
    with ResultStore(path) as store:
        store.start(before, resume=False)
        store.append(_a_record())
        with pytest.raises(Exception, match="other scenes or demonstrations"):
            store.start(SweepSettings(5, 0, ("spray",), (2,), scene_fingerprint(("spray",))),
                        resume=True)  # fmt: skip
        store.start(before, resume=True)  # the same scenes: resumed


def _a_record():  # type: ignore[no-untyped-def]
    from app.evaluation.trials import TrialRecord

    return TrialRecord(
        task="spray", line="grasp synergy", k=2, seed=5, index=0, demo="spray-eval-0",
        success=False, cause="not_actuated", drift_mm=1.0, drift_deg=1.0, text="",
        sim_seconds=1.0, wall_seconds=1.0, perturbation="{}",
    )  # fmt: skip


def _count(path: Path) -> int:
    if not path.exists():
        return 0
    try:
        with sqlite3.connect(path) as db:
            return int(db.execute("SELECT count(*) FROM trials").fetchone()[0])
    except sqlite3.OperationalError:  # the table is not there yet
        return 0


def test_a_sweep_killed_with_sigkill_resumes_where_it_stopped(tmp_path: Path) -> None:
    store = tmp_path / "killed.sqlite"
    argv = ["evaluate", "--task", "spray", "--pcs", "2", "--trials", "8", "--seed", "11",
            "--workers", "1", "--store", str(store), "--format", "json"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen(
        [sys.executable, "-m", "app.cli", *argv],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    # Wait for two stored trials (or the child's end, which would fail the test below).
    while _count(store) < 2 and child.poll() is None:
        time.sleep(0.02)
    child.send_signal(signal.SIGKILL)
    assert child.wait() == -signal.SIGKILL
    stored_before = _count(store)
    assert 2 <= stored_before < 32
    with ResultStore(store) as s:
        before = {(r.line, r.index): r for r in s.records()}

    # Without --resume the store is refused; with it, only the missing trials run.
    assert main(argv) == 2
    assert main([*argv, "--resume"]) == 0
    with ResultStore(store) as s:
        after = list(s.records())
    assert len(after) == 32
    assert len({(r.line, r.index) for r in after}) == 32
    for record in after:
        if (record.line, record.index) in before:
            # Kept as stored before the kill, not run again.
            assert record == before[(record.line, record.index)]
    # A trial run after the resume is the trial itself.
    late = next(r for r in after if (r.line, r.index) not in before)
    assert late.same_outcome(run_trial(late.condition, TrialSeed(11, late.index)))


def test_report_has_intervals_tests_and_figures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    argv = ["evaluate", "--task", "spray", "--pcs", "2", "--trials", "2", "--seed", "5",
            "--workers", "2", "-o", str(out)]  # fmt: skip
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "95 % Wilson interval" in captured.out and "McNemar" in captured.out
    assert "8/8 trials" in captured.err and "trials/s" in captured.err and "ETA" in captured.err
    assert (out / "trials.sqlite").is_file()
    document = json.loads((out / "trials.json").read_text())
    assert len(document["conditions"]) == 4
    for condition in document["conditions"]:
        assert 0 <= condition["low"] <= condition["rate"] <= condition["high"] <= 1
    tests = document["fdms_vs_grasp"]  # the two FDMS lines against the grasp synergy
    assert len(tests) == 2 and all(t["k"] == 2 for t in tests) and "McNemar" in document["test"]
    svg = (out / "spray-trials.svg").read_text()
    assert svg.count("<path") == 4  # one error bar per condition
    report = (out / "trials.md").read_text()
    assert "spray-trials.svg" in report and "FDMS beats grasp" in report

    # --compare the store with itself: identical rates, p = 1.
    store = str(out / "trials.sqlite")
    assert main(["evaluate", "--compare", store, store, "--format", "json"]) == 0
    compared = json.loads(capsys.readouterr().out)
    assert len(compared["conditions"]) == 4
    assert all(row["p_fisher"] == 1.0 for row in compared["conditions"])


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--trials", "0"],
        ["evaluate", "--trials", "2", "--seed", "-1"],
        ["evaluate", "--resume"],
        ["evaluate", "--compare", "missing-a.sqlite", "missing-b.sqlite"],
        ["evaluate", "--trials", "2", "--ray", " "],
        ["evaluate", "--trials", "2", "--workers", "0"],
    ],
)
def test_bad_sweep_arguments_exit_2(
    argv: list[str], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    if "--compare" not in argv:  # --compare takes no --store (it names its two)
        argv = [*argv, "--store", str(tmp_path / "s.sqlite")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err
    assert not (tmp_path / "s.sqlite").exists()  # refused before the store is made


def test_a_store_that_cannot_be_one_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    not_sqlite = tmp_path / "notes.txt"
    not_sqlite.write_text("not a database\n" * 100)
    for store in (not_sqlite, tmp_path / "missing-dir" / "s.sqlite"):
        argv = ["evaluate", "--task", "spray", "--trials", "1", "--store", str(store)]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and str(store) in err
    assert not_sqlite.read_text() == "not a database\n" * 100


def test_progress_shows_done_rate_and_eta() -> None:
    stream = io.StringIO()
    progress = Progress(stream)
    progress(10, 100)  # resumed: 10 were stored
    progress(11, 100)  # on a log (not a terminal), a line every 5 % ...
    assert "11/100" not in stream.getvalue()
    progress(15, 100)
    last = stream.getvalue().splitlines()[-1].strip()
    assert last.startswith("15/100 trials") and "trials/s" in last and "ETA" in last
    assert "?" not in last  # a rate from the trial run, not the stored ones


def test_condition_keys_are_shell_safe() -> None:
    key = Condition("switch", "grasp -> FDMS MFFFF (1 PC)", 3).key
    assert key == "switch/grasp-fdms-mffff-1-pc/3"


def _side_files(path: Path) -> list[Path]:
    return [p for p in (path.with_name(path.name + s) for s in ("-wal", "-shm")) if p.exists()]


def test_reading_the_committed_store_writes_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    """``--compare`` (and any read-only open) of docs/results/trials/trials.sqlite, a store
    in WAL mode, leaves it byte for byte as committed and creates no -wal/-shm beside it."""
    committed = ROOT / "docs" / "results" / "trials" / "trials.sqlite"
    assert committed.read_bytes()[18] == 2  # the case that matters: a WAL-mode store
    assert not _side_files(committed)
    before = committed.read_bytes()
    try:
        assert main(["evaluate", "--compare", str(committed), str(committed)]) == 0
        assert "| spray |" in capsys.readouterr().out
        with ResultStore.open_existing(committed) as store:
            assert store.count() > 0 and store.settings() is not None
            assert not _side_files(committed)  # not even while it is open
    finally:
        created = _side_files(committed)
        for path in created:  # a failing run must not leave them in the checkout
            path.unlink()
    assert not created
    assert committed.read_bytes() == before


def test_a_read_only_open_beside_a_running_writer_sees_its_trials(tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    with ResultStore(path) as writer:
        writer.start(SPRAY_2, resume=False)
        writer.append(_a_record())
        assert _side_files(path)  # the writer's WAL: the reader must not open immutable
        with ResultStore.open_existing(path) as reader:
            assert reader.count() == 1
            writer.append(replace(_a_record(), index=1))
            assert reader.count() == 2  # a live view, not a snapshot taken at open
            with pytest.raises(sqlite3.OperationalError, match="readonly"):
                reader.append(replace(_a_record(), index=2))
    assert not _side_files(path)
    notes = tmp_path / "notes.txt"
    notes.write_text("not a database\n" * 100)
    with pytest.raises(Exception, match="not a result store"):
        ResultStore(notes, read_only=True)

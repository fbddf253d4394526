"""The paper's evaluation: approximated demonstrations replayed in the simulation."""

from __future__ import annotations

import json
import multiprocessing
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import as_from_a_terminal

from app.cli import main
from app.commands.evaluate import EVALUATION_TASKS
from app.evaluation.plot import Series, line_chart_svg
from app.evaluation.success import EXPERIMENTS
from synergies.approximation import ScheduleEntry, approximate_sequence
from synergies.database import SynergyDatabase
from synergies.datasets.demos import load_demo
from synergies.errors import FdmsError
from synergies.hand import HAND


@pytest.fixture(scope="module")
def database() -> SynergyDatabase:
    return SynergyDatabase.build_default()


def test_cli_task_list_matches_the_experiments() -> None:
    assert tuple(EXPERIMENTS) == EVALUATION_TASKS


def test_all_pcs_reproduce_the_demo(database: SynergyDatabase) -> None:
    demo = load_demo("switch-eval-0")
    approximated = approximate_sequence(
        database, demo.t, demo.postures, (ScheduleEntry(0, "grasp", 10),)
    )
    np.testing.assert_allclose(approximated, HAND.clamp(demo.postures), atol=1e-12)


def test_switching_schedule_locks_the_fixed_fingers_without_a_jump(
    database: SynergyDatabase,
) -> None:
    demo = load_demo("switch-eval-3")
    press = dict(demo.phases)["press"]
    schedule = (ScheduleEntry(0, "grasp", 2), ScheduleEntry(press, "fdms:MFFFF", 2))
    approximated = approximate_sequence(database, demo.t, demo.postures, schedule)
    # At the switch no joint moves more than the largest step the grasp phase made.
    steps = np.abs(np.diff(approximated, axis=0))
    assert steps[press - 1].max() <= steps[: press - 1].max() + 1e-12
    # From the switch on, index..pinky hold exactly where the hand was at the switch.
    fixed = list(database.get("fdms:MFFFF").unit.fixed_joint_indices)
    held = approximated[press:, fixed]
    assert np.array_equal(held, np.broadcast_to(approximated[press - 1, fixed], held.shape))


def test_schedule_must_start_at_zero(database: SynergyDatabase) -> None:
    demo = load_demo("switch-eval-0")
    with pytest.raises(FdmsError, match="sample 0"):
        approximate_sequence(database, demo.t, demo.postures, (ScheduleEntry(5, "grasp", 2),))


def test_evaluate_switch_with_all_pcs_succeeds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        ["evaluate", "--task", "switch", "--demos", "1", "--pcs", "10", "--workers", "1",
         "--format", "json", "-o", str(tmp_path)]
    )  # fmt: skip
    assert code == 0
    document = json.loads(capsys.readouterr().out)
    (experiment,) = document["experiments"]
    rates = {line["label"]: line["success_rate"] for line in experiment["lines"]}
    assert rates["grasp synergy"] == [1.0]
    assert rates["task-specific synergy"] == [1.0]
    assert rates["grasp -> FDMS MFFFF (2 PCs)"] == [1.0]
    assert (tmp_path / "switch.svg").read_text().startswith("<svg")
    report = (tmp_path / "report.md").read_text()
    assert "MMMMM" in report and "switch task" in report


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "--pcs", "0"],
        ["evaluate", "--pcs", "two"],
        ["evaluate", "--demos", "11"],
        ["evaluate", "--workers", "0"],
    ],
)
def test_evaluate_bad_arguments_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err


def test_svg_chart_has_one_polyline_per_series() -> None:
    svg = line_chart_svg(
        "t", (Series("a", (1, 2), (0.0, 1.0)), Series("b <&>", (1,), (0.5,))), max_pcs=10
    )
    assert svg.count("<polyline") == 2
    assert "b &lt;&amp;&gt;" in svg


def test_evaluate_at_two_pcs_tells_the_synergies_apart(capsys: pytest.CaptureFixture[str]) -> None:
    # At 2 PCs the grasp synergy alone cannot press the switch (its thumb does not get
    # there) while the switch to the 2-PC FDMS presses it with the grasp kept: the
    # paper's comparison, end to end, with causes.
    code = main(["evaluate", "--task", "switch", "--demos", "2", "--pcs", "2", "--workers", "1",
                 "--format", "json"])  # fmt: skip
    assert code == 0
    (experiment,) = json.loads(capsys.readouterr().out)["experiments"]
    lines = {line["label"]: line for line in experiment["lines"]}
    grasp = lines["grasp synergy"]
    fdms = lines["grasp k -> FDMS MFFFF (same k)"]
    assert grasp["success_rate"] == [0.0] and fdms["success_rate"] == [1.0]
    assert grasp["causes"][0]["not_actuated"] == 2  # held, but the button not pressed
    assert fdms["causes"][0]["ok"] == 2
    for line in experiment["lines"]:
        assert sum(line["causes"][0].values()) == line["trials"]


def _children(pid: int) -> set[int]:
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                status = (entry / "status").read_text()
            except OSError:
                continue
            if f"\nPPid:\t{pid}\n" in status:
                found.add(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "\nState:\tZ" not in state


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_evaluate_stops_on_a_signal_and_leaves_no_worker_behind(
    sig: signal.Signals, code: int
) -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "evaluate", "--task", "switch", "--workers", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=as_from_a_terminal,
    )
    assert process.stderr is not None
    # Wait for the first progress line: the pool is up and replaying.
    line = process.stderr.readline()
    assert "replays" in line, line
    workers = _children(process.pid)
    assert workers, "the pool has worker processes"
    process.send_signal(sig)
    assert process.wait() == code
    assert not any(_alive(pid) for pid in workers)
    assert process.stdout is not None and process.stdout.read() == ""


def test_an_experiment_result_round_trips_through_its_dict() -> None:
    from app.evaluation.success import ExperimentResult, LineResult

    result = ExperimentResult("switch", "switch", ["switch-eval-0", "switch-eval-1"])
    result.lines = [LineResult("grasp synergy", [1, 2], [0, 1], 2, [{"ok": 0}, {"ok": 1}])]
    again = ExperimentResult.from_dict(result.to_dict())
    assert again.to_dict() == result.to_dict()


_STARTED: list[int] = []  # in a pool worker: the jobs it has started, in order


def _start_order(job: int) -> int:
    """A job that says how many jobs its worker started before it."""
    _STARTED.append(job)
    return len(_STARTED) - 1


def test_a_pool_starts_the_largest_jobs_first() -> None:
    from app.evaluation.success import _pool_map

    # One worker runs the jobs in the order they were submitted: largest first, ties
    # in job order; the outcomes come back in job order.
    started = _pool_map([0, 1, 2, 3, 4], 1, None, _start_order, sizes=[1, 5, 2, 5, 3])
    assert started == [4, 0, 3, 1, 2]


def _database_builds(jobs: list[int], threads: int) -> list[int]:
    """A replay group that says whether its worker had to build the database."""
    from app.evaluation.success import worker_database

    before = worker_database.cache_info().misses
    worker_database()
    return [worker_database.cache_info().misses - before] * len(jobs)


@pytest.mark.skipif(multiprocessing.get_start_method() != "fork", reason="workers are forked")
def test_forked_workers_inherit_the_database_the_driver_built() -> None:
    from app.evaluation.success import run_grouped, worker_database

    worker_database.cache_clear()  # as in a fresh driver: nothing built yet
    builds = run_grouped(list(range(6)), lambda job: job % 3, _database_builds, 2)
    assert builds == [0] * 6

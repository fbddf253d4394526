"""``fdms evaluate``'s options are checked before any replay: an option the chosen mode
does not use, two modes at once and an ``-o DIR`` that cannot be written are each one
line and exit 2, with nothing run and nothing left behind (no result store, no stray
directory).

The commands run through the real dispatcher (``main``) with every entry point that
replays (or fits the selector's scores) replaced by one that fails the test: a check
that came after the work would show up as "replayed", not as a slow test.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

from app.cli import main
from app.commands.common import output_dir
from synergies.errors import FdmsError


class Replayed(AssertionError):
    """A replay started: the check under test came too late."""


@pytest.fixture
def no_replays(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Path:
    """Every mode's work fails the test; the command runs in an empty ``tmp_path``."""
    import app.commands.evaluate_trials
    import app.evaluation.auto
    import app.evaluation.grasp_quality
    import app.evaluation.sensitivity
    import app.evaluation.success

    def replayed(*args: Any, **kwargs: Any) -> Any:
        raise Replayed("the command started its replays")

    for module, name in (
        (app.evaluation.success, "run_experiment"),
        (app.evaluation.sensitivity, "run_sensitivity"),
        (app.evaluation.grasp_quality, "run_grasp_quality"),
        (app.evaluation.auto, "selection_results"),
        (app.commands.evaluate_trials, "run_sweep"),
    ):
        monkeypatch.setattr(module, name, replayed)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _one_line_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(["evaluate", *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    return lines[0]


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--sensitivity", "--pcs", "abc"], ["--pcs abc"]),
        (["--analysis", "--pcs", "2"], ["--pcs 2"]),
        (
            ["--pcs", "1", "--seed", "5", "--store", "/nope/x.sqlite", "--ray", "bogus"],
            ["--seed 5", "--store /nope/x.sqlite", "--ray bogus"],
        ),
        (["--no-sim"], ["--no-sim", "--auto"]),
        (["--auto", "--no-sim", "--seed", "3"], ["--seed 3"]),
        (["--trials", "1", "--demos", "3"], ["--demos 3"]),
        (["--trials", "1", "--no-sim"], ["--no-sim"]),
        (["--compare", "a.sqlite", "b.sqlite", "-o", "out"], ["-o out"]),
        (["--compare", "a.sqlite", "b.sqlite", "--task", "pen"], ["--task pen"]),
        (["--auto", "--sensitivity", "--no-sim", "--trials", "1"], ["--auto", "--sensitivity", "--trials 1"]),
        (["--analysis", "--sensitivity"], ["--analysis", "--sensitivity"]),
    ],
)  # fmt: skip
def test_an_option_the_mode_does_not_use_is_refused(
    argv: list[str], named: list[str], no_replays: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = _one_line_exit_2(argv, capsys)
    assert all(name in line for name in named), line
    assert list(no_replays.iterdir()) == []


MODES = [
    ["--task", "switch", "--demos", "1", "--workers", "1", "--pcs", "1"],
    ["--sensitivity", "--task", "switch", "--demos", "1"],
    ["--analysis", "--task", "switch", "--demos", "1"],
    ["--auto", "--no-sim", "--demos", "1"],
    ["--trials", "1", "--task", "switch"],
]


@pytest.mark.parametrize("mode", MODES, ids=lambda argv: argv[0])
def test_an_output_under_a_file_is_refused_before_any_replay(
    mode: list[str], no_replays: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (no_replays / "somefile.csv").write_text("KEEP\n")
    line = _one_line_exit_2([*mode, "-o", "somefile.csv/sub"], capsys)
    assert "-o somefile.csv/sub" in line and "not a directory" in line
    assert [p.name for p in no_replays.iterdir()] == ["somefile.csv"]  # no store either
    assert (no_replays / "somefile.csv").read_text() == "KEEP\n"


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
@pytest.mark.parametrize("mode", MODES, ids=lambda argv: argv[0])
def test_an_output_that_cannot_be_made_is_refused_before_any_replay(
    mode: list[str], no_replays: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = _one_line_exit_2([*mode, "-o", "/proc/evalout/sub"], capsys)
    assert "-o /proc/evalout/sub" in line
    assert list(no_replays.iterdir()) == []
    assert not os.path.exists("/proc/evalout")


def test_output_dir_checks_without_making_anything(tmp_path: Path) -> None:
    assert output_dir(None) is None
    deep = tmp_path / "a" / "b"
    assert output_dir(str(deep)) == deep
    assert output_dir(str(tmp_path)) == tmp_path
    assert list(tmp_path.iterdir()) == []  # neither DIR nor a probe is left
    (tmp_path / "f").write_text("")
    with pytest.raises(FdmsError, match=r"^-o .*/f: exists and is not a directory$"):
        output_dir(str(tmp_path / "f"))
    assert [p.name for p in tmp_path.iterdir()] == ["f"]

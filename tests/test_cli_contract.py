"""The CLI as a whole: lazy start-up, help on every option, exit codes, SIGTERM like Ctrl-C."""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from fdms_cli import run_fdms

import app.cli
from app.cli import COMMANDS, Command, build_parser, main

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("mujoco", "trimesh", "viser")
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}

_PROBE = """
import json, sys
from app.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
sys.stdout.flush()
print(json.dumps(sorted(m for m in {heavy!r} if m in sys.modules)), file=sys.stderr)
"""


def heavy_modules_loaded(*argv: str) -> list[str]:
    done = subprocess.run(
        [sys.executable, "-c", _PROBE.format(heavy=HEAVY), *argv],
        capture_output=True,
        text=True,
        env=ENV,
        cwd=ROOT,
    )
    return json.loads(done.stderr.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", [["--help"], ["table", "--format", "json"], ["table", "--help"]])
def test_help_and_table_load_no_simulation_3d_or_web_stack(argv: list[str]) -> None:
    assert heavy_modules_loaded(*argv) == []


def test_the_import_probe_sees_mujoco_when_a_command_needs_it() -> None:
    """Negative control: the probe above would notice a heavy import."""
    assert "mujoco" in heavy_modules_loaded("sim", "--help")


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_option_of_every_command_has_help_text() -> None:
    commands = _subparsers(build_parser(load_all=True))
    assert list(commands) == [c.name for c in COMMANDS]
    missing = [
        f"{name} {'/'.join(action.option_strings) or action.dest}"
        for name, sub in commands.items()
        for action in sub._actions
        if not isinstance(action, argparse._HelpAction) and not (action.help or "").strip()
    ]
    assert missing == []


def test_the_command_list_says_what_each_module_says() -> None:
    commands = _subparsers(build_parser(load_all=True))
    listed = {c.name: c.help for c in COMMANDS}
    parser = build_parser(["--help"])
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for choice in action._choices_actions:
        assert choice.help == listed[choice.dest]
    full = next(
        a for a in build_parser(load_all=True)._actions if isinstance(a, argparse._SubParsersAction)
    )
    for choice in full._choices_actions:
        assert choice.help == listed[choice.dest], choice.dest
    assert set(commands) == set(listed)


def test_defaults_are_shown_in_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["table", "--help"])
    out = capsys.readouterr().out
    assert "output format (default: text)" in " ".join(out.split())
    with pytest.raises(SystemExit):
        main(["export", "--help"])
    assert "--to {csv,npz}, --format {csv,npz}" in capsys.readouterr().out


def test_a_missing_command_module_is_reported_not_skipped(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    ghost = Command("ghost", "app.commands.ghost_not_built", "a command not built yet")
    monkeypatch.setattr(app.cli, "COMMANDS", (*COMMANDS, ghost))
    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "ghost (not available: module app.commands.ghost_not_built is not installed)" in out
    assert main(["ghost"]) == 1
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert err.startswith("fdms ghost: error: the module of this command")


def test_scenes_is_its_own_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenes", "--format", "json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert "switch" in document["scenes"] and document["demos"]
    assert "scenes" in {c.name: c.module for c in COMMANDS}["scenes"]


@pytest.mark.parametrize(
    ("error", "code"),
    [
        (ConnectionResetError(104, "Connection reset by peer"), 1),
        (OSError(5, "Input/output error"), 1),
        (FileNotFoundError(2, "No such file or directory", "/nowhere/x"), 2),
    ],
)
def test_os_errors_are_one_line_runtime_1_or_bad_path_2(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    error: OSError,
    code: int,
) -> None:
    import app.commands.units as units

    def fail(args: argparse.Namespace) -> int:
        raise error

    monkeypatch.setattr(units, "run", fail)
    assert main(["units"]) == code
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("fdms units: error: ") and error.strerror in err


def test_runtime_errors_are_not_value_errors() -> None:
    from app.dashboard.server import PortInUseError
    from app.mcapfile.errors import RecordingError
    from app.streams.base import StreamUnavailableError
    from synergies.errors import FdmsError, FdmsRuntimeError

    for runtime in (PortInUseError, RecordingError, StreamUnavailableError):
        assert issubclass(runtime, FdmsRuntimeError) and not issubclass(runtime, ValueError)
    assert issubclass(FdmsError, ValueError)


def _read_lines(stream, lines: list[str], enough: threading.Event, n: int) -> None:
    for line in stream:
        lines.append(line)
        if len(lines) >= n:
            enough.set()
    enough.set()


def test_sigterm_stops_project_like_ctrl_c_and_the_summary_is_printed() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "project", "--source", "synthetic:switch"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        cwd=ROOT,
    )
    lines: list[str] = []
    enough = threading.Event()
    reader = threading.Thread(target=_read_lines, args=(proc.stdout, lines, enough, 20))
    reader.start()
    try:
        enough.wait()
        assert len(lines) >= 20, proc.stderr.read() if proc.stderr else ""
        proc.send_signal(signal.SIGTERM)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join()
    err = proc.stderr.read() if proc.stderr else ""
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "Traceback" not in err
    summary = json.loads(lines[-1])["summary"]
    assert summary["accepted"] >= 19
    assert all("target" in json.loads(line) for line in lines[:-1])


_FORKING_COMMAND = """
import multiprocessing, sys, time
import app.commands.units as units

def run(args):
    worker = multiprocessing.get_context("fork").Process(target=time.sleep, args=(60,))
    worker.start()
    worker.terminate()  # SIGTERM, as a pool's terminate() sends it
    worker.join()
    print(worker.exitcode)
    return 0

units.run = run
from app.cli import main
sys.exit(main(["units"]))
"""


def test_forked_workers_keep_the_default_sigterm() -> None:
    """The Ctrl-C-like SIGTERM handler is the command's, not its forked workers': a
    worker told to terminate ends at once, without a KeyboardInterrupt traceback."""
    done = subprocess.run(
        [sys.executable, "-c", _FORKING_COMMAND], capture_output=True, text=True, env=ENV, cwd=ROOT
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(-signal.SIGTERM)
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize(
    "argv",
    [
        ["frobnicate"],
        ["sim", "--scene"],
        ["sim", "--scene", "switch", "--pcs", "x"],
        ["project", "--no-such-option"],
        ["evaluate", "--workers"],
        ["table", "extra"],
    ],
    ids=lambda argv: " ".join(argv),
)
def test_bad_arguments_get_one_line_and_exit_2(argv: list[str]) -> None:
    done = run_fdms(*argv)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("fdms") and ": error: " in lines[0], lines


@pytest.mark.parametrize(
    ("argv", "left"),
    [(["table", "extra"], "extra"), (["units", "--format", "json", "x", "y"], "x y")],
)
def test_words_left_over_name_the_command(argv: list[str], left: str) -> None:
    """Before, a word no option takes was "fdms: error: ... (see fdms --help)"."""
    done = run_fdms(*argv)
    assert done.returncode == 2
    command = argv[0]
    assert done.stderr.splitlines() == [
        f"fdms {command}: error: unrecognized arguments: {left} (see fdms {command} --help)"
    ]

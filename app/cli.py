"""``fdms`` command line: a thin dispatcher over one module per subcommand.

Each module in ``app/commands/`` exposes ``register(subparsers)``, which adds its
sub-parser and sets ``func`` to a callable ``(args) -> int``. Only the module of the
command being run is imported (``fdms --help`` lists the commands from ``COMMANDS``
below), so ``fdms --help`` and ``fdms table`` never load MuJoCo, trimesh or viser.

Exit codes: 0 done; 2 a usage error or bad input (``FdmsError``: a malformed option,
an unreadable or invalid input file, an unknown name), nothing written in that case;
1 a runtime failure (``FdmsRuntimeError`` or any other ``OSError``: a busy port, a
missing device, a full disk). Every error is one line on stderr, never a traceback.
Ctrl-C and SIGTERM both interrupt a command the same way (``KeyboardInterrupt``, so it
finishes what it must: a summary line, a closed recording); it then exits 130 for
Ctrl-C and 143 for SIGTERM, unless it stops normally on them (``record``, ``serve``).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import signal
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from types import FrameType
from typing import NoReturn

from app.commands.formatting import HelpFormatter, formatter_for
from synergies.errors import FdmsError, FdmsRuntimeError

# No command renders through MuJoCo's OpenGL (the dashboard draws in the browser), so
# `import mujoco` need not load GLFW: ~0.2 s of every start-up. An explicit value wins.
os.environ.setdefault("MUJOCO_GL", "disable")
# Commands whose linear algebra is a few 10x10 matrices: OpenBLAS's worker threads
# would only cost their start-up (~30 ms of CPU, more under load). The results are the
# same (the database's PCA and the projections, checked bit for bit).
_ONE_BLAS_THREAD = frozenset({"sim", "scenes"})


@dataclass(frozen=True)
class Command:
    name: str
    module: str
    help: str  # the line of ``fdms --help``; the module's own parser repeats it


# Order here is the order of ``fdms --help``. A command whose module is missing is
# listed as such and, when run, is a one-line error (exit 1), not skipped.
COMMANDS: tuple[Command, ...] = (
    Command(
        "table",
        "app.commands.table",
        "PCs to reach 80%% / 90%% cumulative contribution for the 12 FDMS units",
    ),
    Command(
        "fit",
        "app.commands.fit",
        "fit a synergy database: grasp synergy, the 12 FDMS, task synergies and the automatic unit selector",
    ),
    Command(
        "units",
        "app.commands.units",
        "list the 12 standard FDMS units (or derive them from Kamakura's table)",
    ),
    Command(
        "sim", "app.commands.sim", "run a scene headless, optionally replaying a demonstration"
    ),
    Command("scenes", "app.commands.scenes", "list simulation scenes and embedded demonstrations"),
    Command(
        "project",
        "app.commands.project",
        "project a glove stream onto a synergy, headless (JSON lines)",
    ),
    Command(
        "calibrate",
        "app.commands.calibrate",
        "calibrate a CyberGlove from a flat hand and a fist (writes calibration YAML)",
    ),
    Command(
        "record",
        "app.commands.record",
        "record a glove session to a crash-safe MCAP file, headless",
    ),
    Command("info", "app.commands.info", "summarise a recording (channels, message counts, times)"),
    Command("export", "app.commands.export", "export a recording to CSV or NPZ"),
    Command(
        "serve",
        "app.commands.serve",
        "browser dashboard: 3D hand, M/F toggles, PC sliders, live glove projection",
    ),
    Command(
        "evaluate",
        "app.commands.evaluate",
        "the paper's figures: task success rate against the number of PCs",
    ),
)
# Kept for callers that list the modules.
COMMAND_MODULES: tuple[str, ...] = tuple(c.module for c in COMMANDS)
EXIT_RUNTIME = 1
EXIT_USAGE = 2


class CommandUnavailableError(FdmsRuntimeError):
    """A command's module is not installed (a partial checkout or install)."""


class _OneLineParser(argparse.ArgumentParser):
    """Bad arguments get one line naming what is wrong (argparse would print the usage
    first, a block of lines in which the error is the last), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class _Parser(_OneLineParser):
    """Every sub-parser shows its defaults, whatever formatter it asked for."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        kwargs["formatter_class"] = formatter_for(kwargs.get("formatter_class"))  # type: ignore[arg-type]
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("fdms-teleop")
    except PackageNotFoundError:
        return "unknown (not installed)"


class _VersionAction(argparse.Action):
    """``--version``, looked up only when asked: importlib.metadata costs every other
    start-up ~40 ms of CPU."""

    def __call__(self, parser: argparse.ArgumentParser, *args: object) -> None:
        print(f"{parser.prog} {_version()}")  # to stdout, as argparse's version action
        parser.exit()


def _module_available(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def _selected(argv: Sequence[str]) -> str | None:
    """The command named on the command line: the first word that is not an option
    (the top-level parser's options, -h and --version, take no value)."""
    for word in argv:
        if not word.startswith("-"):
            return word
    return None


def _register(command: Command, subparsers: argparse._SubParsersAction) -> None:
    try:
        module = importlib.import_module(command.module)
    except ModuleNotFoundError as err:
        if err.name != command.module:
            raise
        raise CommandUnavailableError(
            f"the module of this command ({command.module}) is not installed"
        ) from None
    module.register(subparsers)


def build_parser(
    argv: Sequence[str] | None = None, *, load_all: bool = False
) -> argparse.ArgumentParser:
    """The parser; the full sub-parser of the command in ``argv`` only (or of every
    command with ``load_all``), a one-line entry for each of the others."""
    parser = _OneLineParser(
        prog="fdms",
        description="Functionally Divided Manipulation Synergy teleoperation toolkit.",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action=_VersionAction, nargs=0,
                        help="show program's version number and exit")  # fmt: skip
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    chosen = _selected(sys.argv[1:] if argv is None else argv)
    for command in COMMANDS:
        if load_all or command.name == chosen:
            _register(command, subparsers)
            continue
        help_text = command.help
        if not _module_available(command.module):
            help_text = f"(not available: module {command.module} is not installed)"
        subparsers.add_parser(command.name, help=help_text)
    return parser


# A SIGTERM that reaches a forked child before CPython's after-fork bookkeeping is
# lost: the child inherits the Python-level handler, whose C part only marks the signal
# pending, and the after-fork reset clears that mark. pool.terminate() right after a
# fork would then leave the worker running. So while a command's handler is installed,
# SIGTERM is blocked across fork() and, in the child, unblocked only once its default
# action is back: a signal sent meanwhile stays pending and then ends the child.
_SIGTERM_HANDLER_ACTIVE = False
_SIGTERM_BLOCKED_FOR_FORK = False


def _before_fork() -> None:
    global _SIGTERM_BLOCKED_FOR_FORK
    if _SIGTERM_HANDLER_ACTIVE:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
        _SIGTERM_BLOCKED_FOR_FORK = True


def _after_fork_in_parent() -> None:
    global _SIGTERM_BLOCKED_FOR_FORK
    if _SIGTERM_BLOCKED_FOR_FORK:
        _SIGTERM_BLOCKED_FOR_FORK = False
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})


def _after_fork_in_child() -> None:
    global _SIGTERM_BLOCKED_FOR_FORK, _SIGTERM_HANDLER_ACTIVE
    if _SIGTERM_BLOCKED_FOR_FORK:
        _SIGTERM_BLOCKED_FOR_FORK = _SIGTERM_HANDLER_ACTIVE = False
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})


if hasattr(os, "register_at_fork"):
    os.register_at_fork(
        before=_before_fork,
        after_in_parent=_after_fork_in_parent,
        after_in_child=_after_fork_in_child,
    )


class _Signals:
    """SIGTERM raises ``KeyboardInterrupt`` like Ctrl-C, and remembers that it came."""

    def __init__(self) -> None:
        self.terminated = False
        self.installed = False
        self.pid = 0
        self.previous: object = None

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if os.getpid() != self.pid:
            # A forked worker (a multiprocessing pool) inherits the handler: there
            # SIGTERM keeps its default meaning, so pool.terminate() ends the worker.
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGTERM)
            return
        self.terminated = True
        raise KeyboardInterrupt

    def install(self) -> None:
        self.pid = os.getpid()
        try:
            self.previous = signal.signal(signal.SIGTERM, self._handle)
            self.installed = True
            global _SIGTERM_HANDLER_ACTIVE
            _SIGTERM_HANDLER_ACTIVE = True
        except ValueError:  # not the main thread (main() called from a thread)
            self.installed = False

    def restore(self) -> None:
        if self.installed:
            global _SIGTERM_HANDLER_ACTIVE
            _SIGTERM_HANDLER_ACTIVE = False
            # None: a handler not set from Python; the default is the best we can do.
            previous = signal.SIG_DFL if self.previous is None else self.previous
            signal.signal(signal.SIGTERM, previous)  # type: ignore[arg-type]


def _command_parser(
    parser: argparse.ArgumentParser, command: str | None
) -> argparse.ArgumentParser:
    """The sub-parser of ``command`` (``fdms COMMAND``), or ``parser`` without one."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and command in action.choices:
            chosen: argparse.ArgumentParser = action.choices[command]
            return chosen
    return parser


def _error(command: str | None, message: str) -> None:
    where = f"fdms {command}" if command else "fdms"
    print(f"{where}: error: {message}", file=sys.stderr)


def _os_error_text(err: OSError) -> str:
    reason = err.strerror or str(err) or type(err).__name__
    return f"{err.filename}: {reason}" if err.filename else reason


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    signals = _Signals()
    signals.install()
    command = _selected(argv)
    if command in _ONE_BLAS_THREAD and "numpy" not in sys.modules:  # read when numpy loads
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    try:
        try:
            parser = build_parser(argv)
            args, extra = parser.parse_known_args(argv)
            if extra:
                # What parse_args says, but from the command's own parser: argparse
                # would say "fdms: error" for words left over after any command.
                _command_parser(parser, command).error(f"unrecognized arguments: {' '.join(extra)}")
            if not getattr(args, "func", None):
                parser.print_help(sys.stderr)
                return EXIT_USAGE
            code = int(args.func(args) or 0)
        except KeyboardInterrupt:
            code = 130
        if signals.terminated and code == 130:
            code = 128 + signal.SIGTERM
        return code
    except FdmsError as err:
        _error(command, str(err))
        return EXIT_USAGE
    except FdmsRuntimeError as err:
        _error(command, str(err))
        return EXIT_RUNTIME
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError) as err:
        # A path the user named that cannot be read or written: bad input.
        _error(command, _os_error_text(err))
        return EXIT_USAGE
    except BrokenPipeError:
        # Output piped into `head` and closed early: not an error of ours.
        sys.stderr.close()
        return 0
    except OSError as err:
        _error(command, _os_error_text(err))
        return EXIT_RUNTIME
    finally:
        signals.restore()


if __name__ == "__main__":
    sys.exit(main())

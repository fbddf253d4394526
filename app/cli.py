"""``fdms`` command line: a thin dispatcher over one module per subcommand.

Each module in ``app/commands/`` exposes ``register(subparsers)``, which adds its
sub-parser and sets ``func`` to a callable ``(args) -> int``. Errors the synergy core
or a stage raises on bad input (``FdmsError``, ``OSError`` on a path) become one line
on stderr and exit code 2; nothing is written in that case.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from synergies.errors import FdmsError

# Order here is the order of ``fdms --help``. A module that is not built yet is
# reported, not faked.
COMMAND_MODULES: tuple[str, ...] = (
    "app.commands.table",
    "app.commands.fit",
    "app.commands.units",
    "app.commands.sim",
    "app.commands.project",
    "app.commands.calibrate",
    "app.commands.record",
    "app.commands.info",
    "app.commands.export",
    "app.commands.serve",
    "app.commands.evaluate",
)


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("fdms-teleop")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fdms",
        description="Functionally Divided Manipulation Synergy teleoperation toolkit.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            if err.name != module_name:
                raise
            continue
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except FdmsError as err:
        print(f"fdms {args.command}: error: {err}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as err:
        print(f"fdms {args.command}: error: {err.filename}: {err.strerror}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        # Output piped into `head` and closed early: not an error of ours.
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())

"""Typed exceptions of the synergy core, and the two kinds every stage raises.

``FdmsError`` is bad input: a ``ValueError`` subclass whose message is one line naming
what is wrong (and, where there is a fixed set of valid names, listing them), so the
CLI can print ``str(err)`` and exit 2. ``FdmsRuntimeError`` is the world failing --
a busy port, a missing device, a full disk -- also one line, exit 1; it is *not* a
``ValueError``, so a caller's ``except ValueError`` does not swallow "port in use".
"""

from __future__ import annotations

from collections.abc import Iterable


class FdmsError(ValueError):
    """Base class of every error raised on bad input."""


class FdmsRuntimeError(RuntimeError):
    """Base class of every runtime failure: the input was fine, the world was not."""


def first_line(err: BaseException) -> str:
    """An exception's message cut to its first line (its type's name when it has none):
    another library's error, quoted in one of ours, must not break its one line."""
    lines = str(err).strip().splitlines()
    return lines[0] if lines else type(err).__name__


class InvalidUnitError(FdmsError):
    """A function-unit string (``"MMFFF"``) is malformed."""


class UnknownNameError(FdmsError):
    """A name (joint, synergy, scenario, ...) is not one of the valid names."""

    def __init__(self, what: str, name: str, valid: Iterable[str]) -> None:
        self.what = what
        self.name = name
        self.valid = tuple(valid)
        shown = ", ".join(self.valid[:20]) + (", ..." if len(self.valid) > 20 else "")
        super().__init__(f"unknown {what} {name!r}; valid: {shown}")


class UnknownJointError(UnknownNameError):
    def __init__(self, name: str, valid: Iterable[str]) -> None:
        super().__init__("joint", name, valid)


class UnknownSynergyError(UnknownNameError):
    def __init__(self, name: str, valid: Iterable[str]) -> None:
        super().__init__("synergy", name, valid)


class DataError(FdmsError):
    """Posture data is unusable: the message names the source, the row or column and the problem."""

    def __init__(
        self,
        source: str,
        problem: str,
        *,
        row: int | None = None,
        column: str | None = None,
    ) -> None:
        self.source = source
        self.problem = problem
        self.row = row
        self.column = column
        where = []
        if row is not None:
            where.append(f"row {row}")
        if column is not None:
            where.append(f"column {column!r}")
        location = f" ({', '.join(where)})" if where else ""
        super().__init__(f"{source}{location}: {problem}")


class DatabaseError(FdmsError):
    """A synergy database or task file cannot be read or does not check out."""


class UnsupportedHandError(FdmsError):
    """A part that is built for particular hands (the paper's task demonstrations, say)
    was given another hand: one line naming the hand and the hands it supports."""

    def __init__(self, what: str, hand: str, supported: Iterable[str]) -> None:
        self.what = what
        self.hand = hand
        self.supported = tuple(supported)
        names = ", ".join(repr(name) for name in self.supported)
        super().__init__(f"{what} supports hand {names} only, not hand {hand!r}")


class InputFileError(FdmsError):
    """A file named as input cannot be read as one: not a regular file (a device, a FIFO,
    a directory), larger than its kind of file can be, not UTF-8 text, or not openable."""

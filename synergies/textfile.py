"""Reading a small input file the user named (YAML configs, task plans, hand files).

A path on the command line can be anything: ``/dev/zero`` (``read_text`` grows until
memory runs out), a FIFO (the open waits for a writer forever), a huge file. So the file
is opened non-blocking (a FIFO's open returns at once), its type and size are checked
on the open descriptor (``fstat``: a path swapped after a check cannot slip by), and at
most the limit plus one byte is read. Anything else is ``InputFileError``: one line,
exit 2. Standard library only, PyYAML on first use (``synergies`` imports nothing of
the app).

What is read is then parsed by :func:`load_yaml` (a document nested thousands deep,
which fits in a few kB, is a one-line error too, not a ``RecursionError``), and every
number in it goes through :func:`finite_number` (or :func:`checked_number`, which
raises; YAML reads ``1000...0`` with 400 digits as a Python int, which ``float()`` and
``math.isfinite`` refuse with ``OverflowError``); a value an error message shows goes
through :func:`shown` (an alias tree of 10**9 leaves in a few hundred bytes is never
expanded).
"""

from __future__ import annotations

import math
import os
import reprlib
import stat
from collections.abc import Callable
from pathlib import Path

from synergies.errors import InputFileError, first_line

MAX_INPUT_FILE_BYTES = 4 * 1024**2  # a calibration, retarget map, task plan: a few kB


def open_regular_file(
    path: str | os.PathLike[str],
    error: Callable[[str], Exception] = InputFileError,
    not_regular: str = "not a regular file",
) -> tuple[int, os.stat_result]:
    """A descriptor of ``path`` (blocking again) and its ``fstat``, if it is a regular
    file; else ``error`` with one line (``not_regular`` for a device, FIFO, directory).
    O_NONBLOCK so that opening a FIFO does not wait for a writer; the type is checked
    on the open descriptor, so a path swapped after a check cannot slip by. The caller
    closes the descriptor."""
    try:
        fd = os.open(os.fspath(path), os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except ValueError:  # a NUL in the name
        raise error(f"{path!r}: not a valid file name") from None
    except OSError as err:
        raise error(f"{os.fspath(path)}: cannot open ({err.strerror})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise error(f"{os.fspath(path)}: {not_regular}")
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd, info


def read_text_file(path: str | os.PathLike[str], max_bytes: int = MAX_INPUT_FILE_BYTES) -> str:
    """The UTF-8 text of ``path``, a regular file of at most ``max_bytes``."""
    name = Path(path)
    fd, info = open_regular_file(path)
    try:
        if info.st_size > max_bytes:
            raise InputFileError(f"{name}: {info.st_size} bytes, larger than {max_bytes}")
        with os.fdopen(fd, "rb", closefd=False) as stream:
            data = stream.read(max_bytes + 1)  # the file may have grown since fstat
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise InputFileError(f"{name}: larger than {max_bytes} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputFileError(f"{name}: not UTF-8 text (byte {err.start})") from None


def load_yaml(text: str, error: Callable[[str], Exception]) -> object:
    """The YAML document of ``text``; else ``error(problem)`` is raised, ``problem``
    one line such as ``not valid YAML (nested too deeply)`` (the caller adds the file).
    ``error`` is an FdmsError subclass or a function building one."""
    import yaml  # here: most commands read no YAML at all (start-up time)

    try:
        return yaml.safe_load(text)
    except RecursionError:  # PyYAML composes nested nodes recursively
        raise error("not valid YAML (nested too deeply)") from None
    except (ValueError, TypeError, AttributeError, OverflowError) as err:
        # PyYAML's constructors let these through: an int of 5000 digits (past Python's
        # int-string limit), an impossible date, "!!float x", "!!timestamp 99999-01-01"
        reason = first_line(err)
        raise error(f"not valid YAML ({reason[:100]})") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or first_line(err)
        raise error(f"not valid YAML{where} ({problem})") from None


def read_yaml_file(
    path: str | os.PathLike[str],
    error: Callable[[str], Exception],
    max_bytes: int = MAX_INPUT_FILE_BYTES,
) -> object:
    """The YAML document of ``path``, read by :func:`read_text_file` (``InputFileError``
    if it is not a small regular UTF-8 file), parsed by :func:`load_yaml`."""
    return load_yaml(read_text_file(path, max_bytes), error)


# Cut short at every level: a value from a YAML file can be a "billion laughs" alias
# tree (10**9 leaves in a few hundred bytes), whose full repr never ends.
_SHOWN = reprlib.Repr()  # (keyword arguments only from Python 3.12)
_SHOWN.maxlevel, _SHOWN.maxstring, _SHOWN.maxlong, _SHOWN.maxother = 2, 60, 60, 60
_SHOWN.maxdict = _SHOWN.maxlist = _SHOWN.maxtuple = _SHOWN.maxset = 4


def shown(value: object) -> str:
    """A value from a file for an error message: its repr, at most some 60 characters
    a level, never expanding a whole nested structure (``f"{value!r:.60}"`` does)."""
    return _SHOWN.repr(value)


def real_number(value: object) -> float | None:
    """``value`` as a float if it is a real number (not a bool), NaN and infinities
    included; else None, and for an int beyond a float's range (``float(10**400)``
    raises OverflowError).

    Not :func:`finite_number`: for a decoder that hands a non-finite value on so that
    the stage judging it counts it (the sample gate counts NaN and inf as drops of
    their own reason), where refusing it here would count it as garbage instead.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        return float(value)
    except OverflowError:
        return None


def finite_number(value: object) -> float | None:
    """``value`` as a float if it is a finite real number (not a bool), else None.

    An int beyond a float's range is None too: ``float(10**400)`` raises OverflowError.
    """
    number = real_number(value)
    return number if number is not None and math.isfinite(number) else None


def checked_number(value: object, where: str, error: Callable[[str], Exception]) -> float:
    """:func:`finite_number` of a value read from a file, else ``error`` naming
    ``where`` and the value (cut short: :func:`shown`)."""
    number = finite_number(value)
    if number is None:
        raise error(f"{where} must be a finite number, got {shown(value)}")
    return number

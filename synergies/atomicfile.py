"""Writing one file or several, all or none.

Every command that writes files the user named (``fdms fit``'s .yaml + .npz, ``fdms
export``'s CSVs, ``fdms calibrate``'s calibration and retargeting map, ``fdms sim
--analysis-csv``) goes through :func:`write_files`, so a failed or interrupted command
loses nothing: each file is written to a hidden temporary sibling and all are renamed
onto their paths only when all are written. Before the first byte, every target is
checked (:func:`check_targets`): not a directory, its directory there (or one that can
be made), files can be created in it -- so a directory in the way of the second file
cannot let the first replace what was there (an output directory a command makes
when it writes: :func:`check_directory_target`). A replaced file keeps its mode. An
error is one line naming the user's path, never a temporary one.

Which exception is raised is the caller's: ``refused`` for a path that cannot be a
file (bad input, exit 2 in the CLI), ``failed`` for the world failing part way (a full
disk, exit 1), so each layer keeps its exit codes. Standard library only.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import stat
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from synergies.errors import FdmsError, FdmsRuntimeError

# An OSError with one of these says the path cannot be a file (bad input), not that
# the disk failed: a directory where a file goes, a missing or read-only place.
PATH_ERRNOS = frozenset(
    {errno.EACCES, errno.EPERM, errno.ENOENT, errno.ENOTDIR, errno.EISDIR, errno.EROFS}
)

ErrorType = Callable[[str], Exception]
Write = Callable[[Path], object]  # fills the (temporary) file it is given; returns anything


def _name(path: Path, what: str | None) -> str:
    return f"{what} {path}" if what else str(path)


def _nearest_directory(start: Path, fail: ErrorType, make_dirs: bool) -> Path:
    """``start``, the directory files go in, or with ``make_dirs`` its nearest existing
    ancestor (``.`` and ``/`` are directories, so the walk ends); else ``fail(problem)``."""
    existing = start
    while not existing.is_dir():
        if existing.exists() or existing.is_symlink():
            raise fail(f"{existing} is not a directory")
        if not make_dirs:
            raise fail(f"directory {start} does not exist")
        existing = existing.parent
    return existing


def _probe(directory: Path, start: Path, prefix: str, fail: ErrorType) -> None:
    """Create and remove a probe file in ``directory`` if it is ``start`` (files go
    there), else a probe directory (the first directory will be made there); else
    ``fail(problem)``. Permission bits do not tell (root, read-only or virtual file
    systems such as /proc), so only creating something does."""
    try:
        if directory == start:
            fd, probe = tempfile.mkstemp(prefix=prefix, suffix=".probe", dir=directory)
            os.close(fd)
            with contextlib.suppress(OSError):
                os.unlink(probe)
        else:
            os.rmdir(tempfile.mkdtemp(prefix=".fdms-", suffix=".probe", dir=directory))
    except OSError as err:
        raise fail(f"cannot create files in {directory} ({err.strerror})") from None


def check_target(
    path: Path, *, refused: ErrorType = FdmsError, make_dirs: bool = False, what: str | None = None
) -> None:
    """Raise ``refused`` unless ``path`` can be (over)written by a rename: not a
    directory, nor a file its owner made read-only, its directory there (or, with
    ``make_dirs``, one that can be made) and files can be created in it (a probe is
    created and removed where the temporary file, or the first directory, will be)."""
    name = _name(path, what)
    if path.is_dir():
        raise refused(f"cannot write {name}: it is a directory")
    if path.exists() and not os.access(path, os.W_OK):
        raise refused(f"cannot write {name}: permission denied")

    def fail(problem: str) -> Exception:
        return refused(f"cannot write {name}: {problem}")

    directory = _nearest_directory(path.parent, fail, make_dirs)
    _probe(directory, path.parent, f".{path.name}.", fail)


def check_directory_target(
    path: Path, *, refused: ErrorType = FdmsError, what: str | None = None
) -> None:
    """Raise ``refused`` unless ``path`` is a directory files can be created in, or one
    that can be made (its nearest existing ancestor is a directory a directory can be
    created in), as :func:`check_target` checks a file's; nothing is left behind and
    nothing made. The error is ``<what> <path>: <problem>``: a command checks an
    output directory (``-o DIR``) before its work and makes it when it writes."""
    name = _name(path, what)
    if path.exists() and not path.is_dir():
        raise refused(f"{name}: exists and is not a directory")

    def fail(problem: str) -> Exception:
        return refused(f"{name}: {problem}")

    directory = _nearest_directory(path, fail, make_dirs=True)
    _probe(directory, path, ".fdms-", fail)


def check_targets(
    paths: Sequence[Path],
    *,
    refused: ErrorType = FdmsError,
    make_dirs: bool = False,
    what: str | None = None,
) -> None:
    """:func:`check_target` for each path, for a command that checks its outputs
    before work of minutes and writes them (:func:`write_files`) at the end."""
    for path in paths:
        check_target(path, refused=refused, make_dirs=make_dirs, what=what)


def _temporary(path: Path) -> Path:
    """A new, empty hidden sibling of ``path``: created as ``open`` creates a file
    (mode 0666 less the umask), or with the mode of the file it will replace."""
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))  # EXCL: never another's
    with contextlib.suppress(OSError):  # no file there to take the mode of
        os.chmod(tmp, stat.S_IMODE(path.stat().st_mode))
    return tmp


def write_files(
    writes: Sequence[tuple[Path, Write]],
    *,
    refused: ErrorType = FdmsError,
    failed: ErrorType = FdmsRuntimeError,
    make_dirs: bool = False,
    what: str | None = None,
) -> list[Path]:
    """Each ``write(temporary)`` into a hidden sibling of its path, then all renamed
    onto their paths; the paths, in order.

    Every path is checked first (:func:`check_targets`, raising ``refused``). A write
    that fails (``OSError``: ``refused`` if its errno says the path cannot be a file,
    else ``failed``) or is interrupted (any exception, ``KeyboardInterrupt`` too,
    raised as it is) leaves no temporary, no directory this made (``make_dirs``), and
    every file that was there as it was. Only a rename failing between two renames
    (the disk gone) is not undone. ``what`` (an option, ``--analysis-csv``) goes
    before the path in an error."""
    paths = [path for path, _ in writes]
    check_targets(paths, refused=refused, make_dirs=make_dirs, what=what)
    made: list[Path] = []
    temporaries: list[tuple[Path, Path]] = []
    current = paths[0] if paths else Path()
    try:
        for path, write in writes:
            current = path
            made += [d for d in path.parents if not d.exists()]  # deepest first
            path.parent.mkdir(parents=True, exist_ok=True)
            temporaries.append((_temporary(path), path))
            write(temporaries[-1][0])
        for tmp, path in temporaries:
            current = path
            os.replace(tmp, path)
        temporaries, made = [], []
    except OSError as err:
        error = refused if err.errno in PATH_ERRNOS else failed
        raise error(f"cannot write {_name(current, what)}: {err.strerror or err}") from None
    finally:
        for tmp, _ in temporaries:
            with contextlib.suppress(OSError):
                tmp.unlink()
        for directory in made:  # one holding anything else stays
            with contextlib.suppress(OSError):
                directory.rmdir()
    return paths

"""Errors of the recording stage.

Each is one line, which ``app/cli.py`` prints (exit 2 for the ``FdmsError`` ones, bad
input; exit 1 for ``RecordingError``, a runtime failure); the dashboard shows the same line.
"""

from __future__ import annotations

import re

# The errno values of open() that say the path the user gave is wrong, not the machine:
# the all-or-none writer's set, re-exported for the recorder's writer.
from synergies.atomicfile import PATH_ERRNOS as PATH_ERRNOS
from synergies.errors import FdmsError, FdmsRuntimeError


class RecordingError(FdmsRuntimeError):
    """A recording cannot be written: full disk, file size limit, device gone, closed writer."""


class RecordingRefusedError(FdmsError):
    """Refused before anything was written: the file exists, the path cannot be a file
    (missing permission, a directory, read-only place), an upload is too large."""


class CorruptRecordingError(FdmsError):
    """A file is not a readable fdms recording: not MCAP, corrupt, or foreign encoding."""


class DecompressionBombError(CorruptRecordingError):
    """A file whose chunks would inflate past their declared sizes or the per-file limits
    (``app.mcapfile.chunks``): refused whole, before the excess is inflated."""


CONTROL_CHARACTER = re.compile(r"[\x00-\x1f\x7f]")


def quoted_name(name: str) -> str:
    """A name from a file (a topic, a field) for a one-line error: as it is, or quoted
    with escapes when it holds a control character (a newline would break the line)."""
    return repr(name) if CONTROL_CHARACTER.search(name) else name

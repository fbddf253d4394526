"""Errors of the recording stage.

Both are ``FdmsError`` subclasses, so ``app/cli.py`` prints their one-line message and
exits 2; the dashboard shows the same line.
"""

from __future__ import annotations

from synergies.errors import FdmsError


class RecordingError(FdmsError):
    """A recording cannot be written: unwritable directory, full disk, closed writer."""


class CorruptRecordingError(FdmsError):
    """A file is not a readable fdms recording: not MCAP, corrupt, or foreign encoding."""

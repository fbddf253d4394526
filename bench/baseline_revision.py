"""Another revision of this repository as a directory, for benchmarks that run the
code before and after a change side by side, in one run."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def extract_revision(revision: str, into: Path) -> Path:
    """The tree of ``revision`` (``git archive``) unpacked in the new directory ``into``."""
    into.mkdir()
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", revision], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into

"""The fdms CLI in a child process, run the way a user runs it (``python -m app.cli``)."""

from __future__ import annotations

import subprocess
import sys
from typing import Any


def run_fdms(
    *args: str, timeout: float | None = None, **options: Any
) -> subprocess.CompletedProcess:
    """``fdms ARGS`` to its end, its output captured as text unless ``options`` (any of
    ``subprocess.run``'s) say otherwise. ``timeout`` only guards against a hang."""
    options.setdefault("stdout", subprocess.PIPE)
    options.setdefault("stderr", subprocess.PIPE)
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args], text=True, timeout=timeout, **options
    )

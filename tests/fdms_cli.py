"""The fdms CLI in a child process, run the way a user runs it (``python -m app.cli``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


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


@contextmanager
def fdms_serve(*args: str, cwd: Path, log: Path) -> Iterator[str]:
    """``fdms serve ARGS`` in a child process for the block; yields its dashboard line
    (``fdms dashboard: URL ...``, printed after viser's banner). Its stderr goes to
    ``log``. At the end it gets SIGTERM and must exit 0 (unless the block failed)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}
    with log.open("w") as stderr:
        server = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "serve", *args],
            cwd=cwd,
            env=env,
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
        )
    try:
        assert server.stdout is not None
        line = ""
        while not line.startswith("fdms dashboard: "):
            line = server.stdout.readline()
            assert line, log.read_text()
        yield line
    except BaseException:
        server.send_signal(signal.SIGTERM)
        server.wait()
        raise
    server.send_signal(signal.SIGTERM)
    assert server.wait() == 0, log.read_text()

"""``fdms evaluate --trials N --ray ADDRESS``: a malformed address is bad input (one line,
exit 2) checked before Ray is imported; Ray that cannot start (no cluster, no client
extra for ray://) is one line naming the address. Either way no result store is left
behind (the backend starts before the store is made). Runs without Ray installed: Ray's
own errors come from a stand-in ``ray`` module.
"""

from __future__ import annotations

import os
import sys
import types
from pathlib import Path
from typing import Any

import pytest
from fdms_cli import ROOT, run_fdms

from app.cli import main


@pytest.mark.parametrize("address", ["bogus", "ray://", "host:port", "http://host:1"])
def test_a_malformed_ray_address_is_one_line_and_leaves_no_store(
    address: str, tmp_path: Path
) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout, run from tmp_path
    argv = ["evaluate", "--task", "switch", "--trials", "1", "--ray", address]
    done = run_fdms(*argv, cwd=tmp_path, env=env)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"--ray {address}:" in lines[0], done.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("raised", "code", "said"),
    [
        # What Ray without its client extra says to a ray:// address.
        (ValueError("Ray Client requires pip package `ray[client]`. If you installed"
                    " the minimal Ray (e.g. `pip install ray`), please reinstall by"
                    " executing `pip install ray[client]`."), 1, "ray[client]"),
        (ConnectionError("Could not find any running Ray instance.\nPlease specify"), 1,
         "Could not find any running Ray instance."),
        (ValueError("Invalid address format\nmore"), 2, "Invalid address format"),
    ],
)  # fmt: skip
def test_ray_that_cannot_start_is_one_line_and_leaves_no_store(
    raised: Exception,
    code: int,
    said: str,
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Ray's own errors (stood in for by a fake ``ray``: the extra may be missing, and a
    real ray:// connection would need a cluster) become one line naming the address."""

    def init(*args: Any, **kwargs: Any) -> None:
        raise raised

    fake = types.SimpleNamespace(is_initialized=lambda: False, init=init)
    monkeypatch.setitem(sys.modules, "ray", fake)
    monkeypatch.chdir(tmp_path)
    argv = ["evaluate", "--task", "switch", "--trials", "1", "--ray", "ray://head:10001"]
    assert main(argv) == code
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fdms evaluate: error: --ray ray://head:10001")
    assert said in lines[0]
    assert list(tmp_path.iterdir()) == []  # no fdms-trials.sqlite

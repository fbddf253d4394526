"""What a command's start-up loads (issue 22: a second ``fdms sim`` of a demo within
1.5 s of its replay). Each check runs a fresh interpreter, as a user's command does."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _modules_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", code + "\nimport sys, json; print(json.dumps(sorted(sys.modules)))"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return set(json.loads(out.splitlines()[-1]))


def test_fdms_sim_loads_no_yaml_database_analysis_or_hand_file() -> None:
    loaded = _modules_after("from app.cli import build_parser; build_parser(['sim'])")
    assert "app.commands.sim" in loaded and "mujoco" in loaded  # the command did load
    needless = {
        "yaml",
        "synergies.database",
        "synergies.io",
        "synergies.handfile",
        "synergies.handspec",
        "hand_assets.handfile",
        "app.sim.grasp",
        "app.sim.grasp_series",
        "app.sim.perturb",
        "mink",
        "scipy",
    }
    assert not needless & loaded


def test_importing_the_errors_loads_no_numpy() -> None:
    loaded = _modules_after("import synergies.errors")
    assert "numpy" not in loaded and "synergies.database" not in loaded


def test_the_package_names_load_on_first_use() -> None:
    import synergies.database
    import synergies.switching

    assert synergies.SynergyDatabase is synergies.database.SynergyDatabase
    assert synergies.SynergySwitcher is synergies.switching.SynergySwitcher
    assert set(synergies.__all__) <= set(dir(synergies))
    for name in synergies.__all__:
        assert getattr(synergies, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        synergies.Nope  # noqa: B018

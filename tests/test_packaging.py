"""The wheel: built from a copy of the checkout with the real build backend, it carries
the licence, the ``py.typed`` markers and every data file the code loads, and the code
finds those files when run from the unpacked wheel (not from the checkout)."""

from __future__ import annotations

import email.parser
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from setuptools.config.pyprojecttoml import read_configuration

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("synergies", "app", "hand_assets")
PROJECT_FILES = ("pyproject.toml", "README.md", "LICENSE")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A wheel built from a copy (the build writes build/ and *.egg-info into its tree)."""
    tree = tmp_path_factory.mktemp("tree")
    for name in PROJECT_FILES:
        shutil.copy2(ROOT / name, tree / name)
    for name in PACKAGES:
        shutil.copytree(ROOT / name, tree / name, ignore=shutil.ignore_patterns("__pycache__"))
    out = tmp_path_factory.mktemp("wheel")
    # No build isolation: no download; the test extra pins the backend (setuptools>=77).
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
         "--disable-pip-version-check", "-q", str(tree), "-w", str(out)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    (found,) = out.glob("fdms_teleop-*.whl")
    return found


def _names(wheel: Path) -> set[str]:
    with zipfile.ZipFile(wheel) as zf:
        return set(zf.namelist())


def test_every_package_data_pattern_matches_a_file():
    config = read_configuration(ROOT / "pyproject.toml")  # setuptools' own reading of it
    patterns = config["tool"]["setuptools"]["package-data"]
    for package, globs in patterns.items():
        for glob in globs:
            assert list((ROOT / package).glob(glob)), f"{package}: {glob} matches no file"


def test_the_wheel_carries_the_licence_markers_and_data(wheel: Path):
    names = _names(wheel)
    dist_info = next(n.split("/")[0] for n in names if n.endswith(".dist-info/METADATA"))
    assert f"{dist_info}/licenses/LICENSE" in names
    assert {"synergies/py.typed", "app/py.typed"} <= names
    wanted = [
        *ROOT.glob("hand_assets/*.xml"),
        *ROOT.glob("hand_assets/hands/*"),  # the built-in hands: hand files and MJCF
        *ROOT.glob("app/streams/configs/*.yaml"),
        *ROOT.glob("synergies/datasets/*.py"),
    ]
    assert len(wanted) >= 12
    missing = [str(p.relative_to(ROOT)) for p in wanted if str(p.relative_to(ROOT)) not in names]
    assert not missing, missing
    assert not any(n.startswith(("tests/", "bench/", "recordings/")) for n in names)
    with zipfile.ZipFile(wheel) as zf:
        meta = email.parser.Parser().parsestr(zf.read(f"{dist_info}/METADATA").decode())
    assert meta["License-Expression"] == "MIT"
    assert meta["License-File"] == "LICENSE"
    assert "Typing :: Typed" in meta.get_all("Classifier")
    assert "MIT License" in (ROOT / "LICENSE").read_text()


def test_the_unpacked_wheel_finds_its_own_data(wheel: Path, tmp_path: Path):
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(site)  # a pure-Python wheel is importable as unpacked
    probe = (
        "import app.sim.model as m, app.streams.calibrate_session as c, synergies.datasets as d\n"
        "m.load_model('switch'); c.load_thumb_poses(c.THUMB_POSES_FILE); d.grasp_set()\n"
        "import hand_assets.handfile as h; h.load_hand(h.builtin_hand_path('five_finger'))\n"
        "print(m.ASSET_DIR); print(c.THUMB_POSES_FILE)\n"
    )
    # From an empty directory with only the unpacked wheel on the path (PYTHONPATH comes
    # before the editable install's finder).
    result = subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )
    assert result.returncode == 0, result.stderr[-2000:]
    asset_dir, thumb_file = result.stdout.split()
    assert Path(asset_dir).is_relative_to(site) and Path(thumb_file).is_relative_to(site)

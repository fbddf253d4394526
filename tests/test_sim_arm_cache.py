"""The arm path's IK cache on disk (issue 22): a second process solves no IK, and an
entry that does not check out (corrupt, truncated, another key's or shape, not
finite, unreadable) is solved again and rewritten, never used.

Every test has its own cache directory (FDMS_CACHE_DIR in a tmp dir). The palm path
is short, a few distinct offsets, so each IK is quick.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from app.sim import arm_path, disk_cache
from app.sim.model import mjcf_digest, scene_path

ROOT = Path(__file__).resolve().parents[1]
SCENE = "switch"
# Three distinct palm positions held for a few samples each (3 IK solves).
OFFSETS = np.repeat(np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.02], [0.02, -0.01, 0.04]]), 4, 0)


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    directory = tmp_path / "cache"
    monkeypatch.setenv("FDMS_CACHE_DIR", str(directory))
    monkeypatch.delenv("FDMS_REPLAY", raising=False)
    arm_path._solve.cache_clear()
    yield directory
    arm_path._solve.cache_clear()


def _entry(directory: Path) -> Path:
    (entry,) = directory.glob("*.fdc")
    return entry


def _solves(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts the IK runs from now on."""
    calls: list[int] = []
    real = arm_path._ik_path

    def counting(scene: str, raw: bytes, n: int) -> np.ndarray:
        calls.append(n)
        return real(scene, raw, n)

    monkeypatch.setattr(arm_path, "_ik_path", counting)
    return calls


def test_the_cache_directory_follows_the_environment(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("FDMS_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert disk_cache.cache_dir() == tmp_path / "xdg" / "fdms-teleop"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert disk_cache.cache_dir() == tmp_path / "home" / ".cache" / "fdms-teleop"
    monkeypatch.setenv("FDMS_CACHE_DIR", str(tmp_path / "mine"))
    assert disk_cache.cache_dir() == tmp_path / "mine"


def test_a_second_process_solves_no_ik(cache: Path) -> None:
    script = (
        "import sys, numpy as np\n"
        "from app.sim.arm_path import arm_joint_path\n"
        f"path = arm_joint_path({SCENE!r}, np.array({OFFSETS.tolist()!r}))\n"
        "print(path.tobytes().hex(), 'mink' in sys.modules)\n"
    )
    env = {**os.environ, "FDMS_CACHE_DIR": str(cache)}
    runs = [
        subprocess.run(
            [sys.executable, "-c", script],
            cwd=ROOT,
            env=env,
            check=True,
            capture_output=True,
            text=True,
        ).stdout.split()  # fmt: skip
        for _ in range(2)
    ]
    assert runs[0][1] == "True" and runs[1][1] == "False"  # mink imported the first time only
    assert runs[0][0] == runs[1][0]  # the same path, to the bit
    assert len(list(cache.glob("*.fdc"))) == 1 and not list(cache.glob(".tmp-*"))


def _damage_payload(entry: Path) -> None:
    raw = bytearray(entry.read_bytes())
    raw[-3] ^= 0xFF
    entry.write_bytes(bytes(raw))


def _truncate(entry: Path) -> None:
    entry.write_bytes(entry.read_bytes()[:-8])


def _rewrite_header(change: dict[str, object]) -> object:
    def damage(entry: Path) -> None:
        raw = entry.read_bytes()
        (size,) = struct.unpack("<I", raw[8:12])
        header = {**json.loads(raw[12 : 12 + size]), **change}
        encoded = json.dumps(header).encode()
        entry.write_bytes(raw[:8] + struct.pack("<I", len(encoded)) + encoded + raw[12 + size :])

    return damage


def _nested_header(entry: Path) -> None:
    # Thousands of brackets fit under MAX_HEADER; json.loads recurses on them.
    raw = entry.read_bytes()
    (size,) = struct.unpack("<I", raw[8:12])
    nested = b"[" * 4000
    entry.write_bytes(raw[:8] + struct.pack("<I", len(nested)) + nested + raw[12 + size :])


def _not_finite(entry: Path) -> None:
    # A well-formed entry (checksum and all) whose values are not finite.
    raw = entry.read_bytes()
    (size,) = struct.unpack("<I", raw[8:12])
    header = json.loads(raw[12 : 12 + size])
    key, shape = header["key"], tuple(header["shape"])
    assert disk_cache.store(key, np.full(shape, np.nan))


def _a_directory(entry: Path) -> None:
    entry.unlink()
    entry.mkdir()  # unreadable as a file, and not replaceable by one


def _a_fifo(entry: Path) -> None:
    entry.unlink()
    os.mkfifo(entry)  # opening it to read would wait for a writer


def _a_link(entry: Path) -> None:
    # A link to a valid copy of the entry: links are not followed.
    copy = entry.with_name("elsewhere.bin")
    entry.rename(copy)
    entry.symlink_to(copy)


@pytest.mark.parametrize(
    "damage",
    [
        _damage_payload,
        _truncate,
        _rewrite_header({"shape": [len(OFFSETS), 5]}),
        _rewrite_header({"key": "armpath" + "0" * 64}),
        _rewrite_header({"dtype": "<f4"}),
        _nested_header,
        _not_finite,
        _a_directory,
        _a_fifo,
        _a_link,
        lambda entry: entry.write_bytes(b"not a cache entry"),
    ],
    ids=[
        "payload",
        "truncated",
        "shape",
        "key",
        "dtype",
        "nested",
        "nan",
        "directory",
        "fifo",
        "link",
        "garbage",
    ],  # fmt: skip
)
def test_a_bad_entry_is_solved_again_never_used(
    cache: Path, monkeypatch: pytest.MonkeyPatch, damage
) -> None:
    calls = _solves(monkeypatch)
    good = arm_path.arm_joint_path(SCENE, OFFSETS)
    entry = _entry(cache)
    damage(entry)
    arm_path._solve.cache_clear()
    again = arm_path.arm_joint_path(SCENE, OFFSETS)
    assert len(calls) == 2  # solved again
    assert np.array_equal(again, good)
    if entry.is_file() and not entry.is_symlink():  # rewritten, and now used
        arm_path._solve.cache_clear()
        assert np.array_equal(arm_path.arm_joint_path(SCENE, OFFSETS), good)
        assert len(calls) == 2


def test_the_key_covers_the_scene_mjcf_and_its_includes(tmp_path: Path) -> None:
    (tmp_path / "part.xml").write_text("<mujoco><worldbody/></mujoco>")
    scene = tmp_path / "scene.xml"
    scene.write_text('<mujoco><include file="part.xml"/></mujoco>')
    before = mjcf_digest(scene)
    (tmp_path / "part.xml").write_text("<mujoco><worldbody><body/></worldbody></mujoco>")
    assert mjcf_digest(scene) != before
    raw = OFFSETS.tobytes()
    mjcf = mjcf_digest(scene_path(SCENE))
    key = arm_path.cache_key(SCENE, mjcf, raw, len(OFFSETS))
    assert arm_path.cache_key(SCENE, "0" * 64, raw, len(OFFSETS)) != key
    assert arm_path.cache_key(SCENE, mjcf, (OFFSETS + 1e-9).tobytes(), len(OFFSETS)) != key


def test_writes_are_atomic_and_the_cache_is_bounded(cache: Path) -> None:
    for i in range(5):
        assert disk_cache.store(f"entry{i}", np.full((100, 6), float(i)))
        os.utime(cache / f"entry{i}.fdc", (1000 + i, 1000 + i))
    assert not list(cache.glob(".tmp-*"))
    size = (cache / "entry0.fdc").stat().st_size
    disk_cache._evict(cache, limit=3 * size)
    assert sorted(p.stem for p in cache.glob("*.fdc")) == ["entry2", "entry3", "entry4"]
    assert disk_cache.load("entry1", (100, 6)) is None
    assert np.array_equal(disk_cache.load("entry4", (100, 6)), np.full((100, 6), 4.0))


def test_an_unwritable_cache_only_costs_the_solve(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("FDMS_CACHE_DIR", str(blocker / "cache"))  # under a file
    arm_path._solve.cache_clear()
    try:
        path = arm_path.arm_joint_path(SCENE, OFFSETS)
    finally:
        arm_path._solve.cache_clear()
    assert path.shape == (len(OFFSETS), 6) and np.all(np.isfinite(path))

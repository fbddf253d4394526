"""The arm's share of a demonstration: palm offsets -> arm joint targets by mink IK.

A demonstration carries the palm's path as offsets from its start-keyframe position
(world frame, orientation kept). Every condition of an evaluation replays the same
arm path, so the joint path is solved once per scene and path: cached in the process,
and on disk (``app.sim.disk_cache``) so that the next process (a second ``fdms sim``,
each evaluation worker) solves no IK at all. The disk entry's key covers all the IK
depends on: the scene's MJCF (with its includes), the palm path's bytes, the source of
the IK code, the installed mink and MuJoCo's version; an entry that does not check out is
solved again, never used.
"""

from __future__ import annotations

import hashlib
import importlib.util
from functools import cache, lru_cache
from pathlib import Path

import mujoco
import numpy as np

from app.sim import disk_cache
from app.sim.engine import legacy
from app.sim.model import START_KEY, hand_arm_path, load_model, mjcf_digest, scene_path
from hand_assets.ur3e import ARM_JOINTS
from synergies.errors import FdmsError

# Largest palm position error accepted from the IK along a path (m).
IK_TOLERANCE = 0.002
CACHE_VERSION = b"arm-path-1"


def arm_joint_path(scene: str, palm_offset: np.ndarray) -> np.ndarray:
    """(n, 6) arm joint targets that put the palm at start + ``palm_offset[i]``."""
    offsets = np.ascontiguousarray(palm_offset, dtype=float)
    if offsets.ndim != 2 or offsets.shape[1] != 3 or not np.all(np.isfinite(offsets)):
        raise FdmsError(f"palm offsets must be finite (n, 3), got shape {offsets.shape}")
    raw = offsets.tobytes()
    mjcf = mjcf_digest(scene_path(scene))
    return _solve(scene, mjcf, hashlib.sha1(raw).hexdigest(), raw, len(offsets)).copy()


@cache
def _code_digest() -> str:
    """What else the path depends on: this module's and the IK's source, the installed
    mink (each source file's name, size and mtime: found, not imported, which takes
    ~0.3 s) and MuJoCo's version."""
    digest = hashlib.sha256(CACHE_VERSION)
    here = Path(__file__).resolve().parent
    for name in ("arm_path.py", "ik.py"):
        digest.update((here / name).read_bytes())
    spec = importlib.util.find_spec("mink")
    if spec is not None and spec.origin is not None:
        for file in sorted(Path(spec.origin).parent.rglob("*.py")):
            st = file.stat()
            digest.update(f"{file.name} {st.st_size} {st.st_mtime_ns}\0".encode())
    digest.update(f"mujoco {mujoco.__version__}".encode())
    return digest.hexdigest()


def cache_key(scene: str, mjcf: str, raw: bytes, n: int) -> str:
    """The disk cache key of the path of ``n`` palm offsets ``raw`` in ``scene``."""
    digest = hashlib.sha256(_code_digest().encode())
    digest.update(f"{scene}\0{mjcf}\0{mjcf_digest(hand_arm_path())}\0{n}\0".encode())
    digest.update(raw)
    return f"armpath{digest.hexdigest()}"


@lru_cache(maxsize=64)
def _solve(scene: str, mjcf: str, key: str, raw: bytes, n: int) -> np.ndarray:
    if legacy():
        return _ik_path(scene, raw, n)
    disk_key = cache_key(scene, mjcf, raw, n)
    cached = disk_cache.load(disk_key, (n, len(ARM_JOINTS)))
    if cached is not None:
        return cached
    path = _ik_path(scene, raw, n)
    disk_cache.store(disk_key, path)
    return path


def _ik_path(scene: str, raw: bytes, n: int) -> np.ndarray:
    from app.sim.ik import ArmIK  # mink's import is slow; only paths that move need it

    offsets = np.frombuffer(raw, dtype=float).reshape(n, 3)
    model = load_model(scene)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(START_KEY).id)
    mujoco.mj_kinematics(model, data)
    palm = data.body("palm")
    start_pos, start_quat = palm.xpos.copy(), palm.xquat.copy()
    start_q = np.array([data.joint(name).qpos[0] for name in ARM_JOINTS])
    ik = ArmIK()
    path = np.empty((n, len(ARM_JOINTS)))
    q, last = start_q, np.zeros(3)
    for i, offset in enumerate(offsets):
        # Only solve where the palm moves; hold the last solution elsewhere.
        if i == 0 or np.any(offset != last):
            if not np.any(offset):
                q = start_q
            else:
                result = ik.solve(q, start_pos + offset, start_quat)
                if result.position_error > IK_TOLERANCE:
                    raise FdmsError(
                        f"arm path of scene {scene}: no IK solution at offset {offset.round(3)}"
                        f" (error {result.position_error * 1000:.1f} mm)"
                    )
                q = result.arm_q
            last = offset
        path[i] = q
    return path

"""Scene names, their MJCF paths, and model loading.

A scene is compiled once per process and handed out as copies (``load_model``): the
compile costs ~5-10 ms (twice: the touch sensors of a task scene are placed from its
compiled body tree, ``app.sim.touch_sensors``; most of it is the builtin textures, which
MuJoCo builds at every compile, hence the scenes' small skybox), a copy ~0.5-1 ms,
and an evaluation builds a simulation per replay.
The cache is keyed by the MJCF's content (:func:`mjcf_digest`), so an edited scene is
compiled again. A replay that is never drawn asks for the scene without its visual
geoms (``visuals=False``, ``app.sim.physics_model``): the same physics, stepped faster.
"""

from __future__ import annotations

import copy
import hashlib
import re
import threading
from pathlib import Path

import mujoco

import hand_assets
from app.sim.engine import legacy
from app.sim.physics_model import drop_visual_geoms
from hand_assets.scenes import SCENE_SPECS
from synergies.errors import UnknownNameError

ASSET_DIR = Path(hand_assets.__file__).resolve().parent
# Scene name -> what it is for, in the order ``fdms scenes`` lists them.
SCENES: dict[str, str] = {spec.name: spec.description for spec in SCENE_SPECS}
START_KEY = "start"
_INCLUDE = re.compile(rb"<include\s+file\s*=\s*\"([^\"]+)\"")
_compiled: dict[tuple[str, bool], tuple[str, mujoco.MjModel]] = {}
_compile_lock = threading.Lock()


def _no_log_file() -> None:
    # MuJoCo appends every warning to MUJOCO_LOG.TXT in the working directory (a
    # checkout, when tests or benches run there). Replays count warnings in
    # data.warning (``Simulation.warnings``); the console line stays.
    config = mujoco.MjLogConfig.get()
    config.logto_file = False
    config.set()


_no_log_file()


def scene_path(name: str) -> Path:
    if name not in SCENES:
        raise UnknownNameError("scene", name, SCENES)
    return ASSET_DIR / f"scene_{name}.xml"


def hand_arm_path() -> Path:
    return ASSET_DIR / "hand_arm.xml"


def mjcf_digest(path: Path) -> str:
    """SHA-256 of an MJCF file and every file it ``<include>``s (recursively, each
    under its name), so any edit to what the compiler reads changes it."""
    digest = hashlib.sha256()
    seen: set[Path] = set()
    pending = [path]
    while pending:
        file = pending.pop(0)
        if file in seen:
            continue
        seen.add(file)
        raw = file.read_bytes()
        digest.update(f"{file.name}\0{len(raw)}\0".encode())
        digest.update(raw)
        pending.extend(file.parent / m.decode() for m in _INCLUDE.findall(raw))
    return digest.hexdigest()


def load_model(name: str, *, visuals: bool = True) -> mujoco.MjModel:
    """A fresh model of scene ``name`` (the caller may change it). ``visuals=False``:
    the geoms only a renderer reads left out, the physics the same to the bit
    (``app.sim.physics_model``), for a replay that is never drawn."""
    path = scene_path(name)
    if legacy():
        return mujoco.MjModel.from_xml_path(str(path))
    key = mjcf_digest(path)
    with _compile_lock:
        hit = _compiled.get((name, visuals))
        if hit is None or hit[0] != key:
            hit = (key, _compile(name, path, visuals))
            _compiled[(name, visuals)] = hit
        return copy.copy(hit[1])


def _compile(name: str, path: Path, visuals: bool) -> mujoco.MjModel:
    """The scene with the touch and pose sensors of its task's held object
    (``touch_sensors``, ``pose_sensors``): the hold monitor reads the object's contacts
    and pose from them, in the step loop and on a rollout's recorded sensor values."""
    # Here, not at the top: the detectors import the task objects' modules.
    from app.sim.pose_sensors import add_pose_sensors
    from app.sim.tasks import DETECTORS
    from app.sim.touch_sensors import add_touch_sensors

    detector = DETECTORS.get(name)
    held = detector.held_object if detector is not None else None
    spec = mujoco.MjSpec.from_file(str(path))
    model = spec.compile()
    if held is None and visuals:
        return model
    if held is not None:
        add_touch_sensors(spec, model, held)
        add_pose_sensors(spec, held)
    if not visuals:
        drop_visual_geoms(spec, model)
    return spec.compile()

"""Hand files: a robot hand as data (YAML), checked and resolved into a HandDescription.

A hand file names the hand's MJCF, its palm body, its fingers in order with their
joints (the synergy inputs) and coupled joints (which follow others through an
equality or a tendon, and are not synergy inputs), the human finger each finger stands
for, the map from the human hand posture (``synergies.hand.HUMAN_JOINTS``) to the
hand's joints, and the flat posture. Joint limits are *not* in the file: they are read
from the compiled MJCF. That reading needs MuJoCo, which the synergy core never
imports, so it is split in two:

* :func:`parse_hand_file` (this module) reads and checks the YAML alone (structure,
  names, numbers) into a :class:`~synergies.handspec.HandSpec`;
* :func:`resolve_hand` (:mod:`synergies.handspec`, importable from here as documented)
  takes the facts of the compiled model (:class:`~synergies.handspec.ModelFacts`: its
  joints with their limits, its bodies) and returns the :class:`HandDescription`.

``hand_assets/handfile.py`` does both with the MJCF compiled. Every problem is one line
naming the file and the key (:class:`HandFileError`). See docs/hands.md::

    name: four_finger
    mjcf: four_finger.xml          # relative to this file; may be anywhere
    scene: four_finger_scene.xml   # optional: the bare scene (default: the MJCF itself)
    palm: palm
    fingers:
      - {name: thumb, joints: [thumb_rot, thumb_abd, thumb_mcp, thumb_ip]}
      - {name: index, joints: [index_abd, index_mcp, index_pip, index_dip]}
      - {name: ring, human: ring, joints: [...], coupled: [ring_tip]}
    mapping:                       # hand joint <- human posture
      index_mcp: index_mcp                        # one human joint
      index_abd: 0.0                              # a constant
      index_dip: {index_pip: 0.9, offset: 0.05}   # weights and an offset
    flat: {thumb_rot: 0.3}         # optional; other joints 0, clipped to the limits
    actuators: {index_mcp: a_idx1} # optional; default: the actuator on the joint
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from synergies.hand import HUMAN_FINGERS, HUMAN_JOINTS
from synergies.handspec import FingerSpec, HandFileError, HandSpec, JointMap
from synergies.handspec import resolve_hand as resolve_hand  # documented as handfile's
from synergies.textfile import finite_number, read_yaml_file, shown

KEYS = ("name", "description", "mjcf", "scene", "palm", "fingers", "mapping", "flat", "actuators")
FINGER_KEYS = ("name", "human", "joints", "coupled")
IDENTITY = "identity"
# A hand file is a few kB; anything much larger is not one (and is not read whole).
MAX_FILE_BYTES = 1 << 20
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}$")


def _number(value: object, path: Path, key: str) -> float:
    number = finite_number(value)
    if number is None:
        raise HandFileError(path, key, f"expected a finite number, got {shown(value)}")
    return number


def _text(value: object, path: Path, key: str, *, pattern: bool = False) -> str:
    if not isinstance(value, str) or not value.strip():
        raise HandFileError(path, key, f"expected a non-empty string, got {shown(value)}")
    if pattern and not _NAME.match(value):
        raise HandFileError(
            path, key, f"{shown(value)} is not a name (letters, digits, _ . -; up to 64)"
        )
    return value


def _names(value: object, path: Path, key: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, list):
        raise HandFileError(path, key, f"expected a list of joint names, got {shown(value)}")
    return tuple(_text(v, path, f"{key}[{i}]") for i, v in enumerate(value))


def _file(value: object, path: Path, key: str) -> Path:
    text = _text(value, path, key)
    resolved = (path.parent / Path(text).expanduser()).resolve()
    if not resolved.is_file():
        raise HandFileError(path, key, f"no such file {resolved}")
    return resolved


def _fingers(value: object, path: Path) -> tuple[FingerSpec, ...]:
    if not isinstance(value, list) or not value:
        raise HandFileError(path, "fingers", "expected a non-empty list of fingers, in order")
    fingers: list[FingerSpec] = []
    owner: dict[str, str] = {}
    humans: dict[str, str] = {}
    for i, item in enumerate(value):
        key = f"fingers[{i}]"
        if not isinstance(item, dict):
            raise HandFileError(path, key, "expected a mapping with name and joints")
        unknown = [k for k in item if k not in FINGER_KEYS]
        if unknown:
            raise HandFileError(
                path, f"{key}.{unknown[0]}", f"unknown key; valid: {', '.join(FINGER_KEYS)}"
            )
        name = _text(item.get("name"), path, f"{key}.name", pattern=True)
        key = f"fingers[{i}] ({name})"
        if any(f.name == name for f in fingers):
            raise HandFileError(path, f"{key}.name", f"finger {name!r} is listed twice")
        human = item.get("human", name)
        if human not in HUMAN_FINGERS:
            raise HandFileError(
                path,
                f"{key}.human",
                f"{shown(human)} is not a human finger; valid: {', '.join(HUMAN_FINGERS)}"
                + ("" if "human" in item else " (give human: for a finger named otherwise)"),
            )
        if human in humans:
            raise HandFileError(
                path, f"{key}.human", f"human finger {human!r} already stands for {humans[human]!r}"
            )
        humans[human] = name
        joints = _names(item.get("joints"), path, f"{key}.joints")
        if not joints:
            raise HandFileError(path, f"{key}.joints", f"finger {name!r} has no joints")
        coupled = _names(item.get("coupled"), path, f"{key}.coupled")
        for part, names in (("joints", joints), ("coupled", coupled)):
            for joint in names:
                if joint in owner:
                    other = owner[joint]
                    where = "twice in this finger" if other == name else f"also in finger {other!r}"
                    raise HandFileError(path, f"{key}.{part}", f"joint {joint!r} is {where}")
                owner[joint] = name
        fingers.append(FingerSpec(name, str(human), joints, coupled))
    return tuple(fingers)


def _joint_map(value: object, path: Path, key: str) -> JointMap:
    if isinstance(value, str):
        value = {value: 1.0}
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        return JointMap((), _number(value, path, key))
    if not isinstance(value, dict) or not value:
        raise HandFileError(
            path,
            key,
            "expected a human joint, a constant or {human_joint: weight, ..., offset: c}",
        )
    weights: list[tuple[str, float]] = []
    offset = 0.0
    for human, weight in value.items():
        if human == "offset":
            offset = _number(weight, path, f"{key}.offset")
            continue
        if human not in HUMAN_JOINTS:
            raise HandFileError(
                path,
                key,
                f"{shown(human)} is not a human joint; valid: {', '.join(HUMAN_JOINTS)}",
            )
        weights.append((str(human), _number(weight, path, f"{key}.{human}")))
    return JointMap(tuple(weights), offset)


def _mapping(value: object, path: Path, fingers: tuple[FingerSpec, ...]) -> dict[str, JointMap]:
    joints = [j for f in fingers for j in f.joints]
    coupled = {j: f.name for f in fingers for j in f.coupled}
    if value == IDENTITY:
        missing = [j for j in joints if j not in HUMAN_JOINTS]
        if missing:
            raise HandFileError(
                path,
                "mapping",
                f"identity needs every joint to be a human joint; {missing[0]!r} is not "
                f"(valid: {', '.join(HUMAN_JOINTS)})",
            )
        return {j: JointMap(((j, 1.0),)) for j in joints}
    if not isinstance(value, dict):
        raise HandFileError(
            path, "mapping", "expected 'identity' or a mapping: hand joint -> human posture"
        )
    for joint in value:
        if joint in coupled:
            raise HandFileError(
                path,
                f"mapping.{joint}",
                f"joint {joint!r} is coupled in finger {coupled[joint]!r} (it follows another "
                "joint), not a synergy input",
            )
        if joint not in joints:
            raise HandFileError(
                path, f"mapping.{joint}", f"{shown(joint)} is not a joint of any finger"
            )
    missing = [j for j in joints if j not in value]
    if missing:
        raise HandFileError(
            path,
            "mapping",
            f"no entry for joint {missing[0]!r} (give a human joint, a constant or "
            "{human_joint: weight, offset: c})",
        )
    return {j: _joint_map(value[j], path, f"mapping.{j}") for j in joints}


def _joint_values(
    value: object, path: Path, key: str, joints: tuple[str, ...], *, text: bool = False
) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise HandFileError(path, key, "expected a mapping: hand joint -> value")
    out: dict[str, Any] = {}
    for joint, item in value.items():
        if joint not in joints:
            raise HandFileError(
                path, f"{key}.{joint}", f"{shown(joint)} is not a joint of any finger"
            )
        out[str(joint)] = (
            _text(item, path, f"{key}.{joint}") if text else _number(item, path, f"{key}.{joint}")
        )
    return out


def parse_hand_file(path: str | Path) -> HandSpec:
    """Read and check a hand file's YAML (no MJCF is read beyond checking it exists)."""
    file = Path(path)
    if not file.is_file():
        raise HandFileError(file, None, "no such hand file")
    if file.stat().st_size > MAX_FILE_BYTES:
        raise HandFileError(file, None, f"larger than {MAX_FILE_BYTES >> 10} kB; not a hand file")
    document = read_yaml_file(
        file, lambda problem: HandFileError(file, None, problem), MAX_FILE_BYTES
    )
    if not isinstance(document, dict):
        raise HandFileError(file, None, "expected a mapping with mjcf, palm, fingers, mapping")
    unknown = [k for k in document if k not in KEYS]
    if unknown:
        raise HandFileError(file, str(unknown[0]), f"unknown key; valid: {', '.join(KEYS)}")
    for required in ("mjcf", "palm", "fingers", "mapping"):
        if required not in document:
            raise HandFileError(file, required, "missing")
    name = _text(document.get("name", file.stem), file, "name", pattern=True)
    description = document.get("description", "")
    if not isinstance(description, str):
        raise HandFileError(file, "description", "expected a string")
    fingers = _fingers(document["fingers"], file)
    joints = tuple(j for f in fingers for j in f.joints)
    return HandSpec(
        path=file,
        name=name,
        description=" ".join(description.split()),
        mjcf=_file(document["mjcf"], file, "mjcf"),
        scene=_file(document["scene"], file, "scene") if document.get("scene") else None,
        palm=_text(document["palm"], file, "palm"),
        fingers=fingers,
        mapping=_mapping(document["mapping"], file, fingers),
        flat=_joint_values(document.get("flat"), file, "flat", joints),
        actuators=_joint_values(document.get("actuators"), file, "actuators", joints, text=True),
    )

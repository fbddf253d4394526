"""JointState-shaped JSON (like ROS ``sensor_msgs/JointState``): decode and encode.

``{"name": [...], "position": [...], "stamp": 12.34}``; ``stamp`` may also be ROS 2's
``{"sec": s, "nanosec": ns}`` or ROS 1's ``{"secs": s, "nsecs": ns}``, directly or in
``header``. Names are either a CyberGlove layout (radians, or normalised readings when
``"unit": "normalized"``) or the 10 hand joints, in any order; the sample comes out in
canonical order. Anything else is a drop reason, never an exception.

A message without ``stamp`` is timed by its receive time (``Sample.stamped`` False).
A sender should stamp all of its messages or none: in a stream whose samples carry
stamps, one without is dropped as ``missing_stamp`` (see :class:`SampleGate`), since
the receive time is on another clock than the sender's stamps.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

import numpy as np

from app.streams.base import Sample
from app.streams.drops import DropReason
from app.streams.gate import LAYOUTS
from synergies.glove import GLOVE_18, GLOVE_22
from synergies.hand import JOINTS
from synergies.textfile import real_number

TRUNCATION_SLACK = 24  # longest number literal a cut can fall inside
_GLOVE_NAMES = frozenset(GLOVE_22)
_HAND_NAMES = frozenset(JOINTS)


def _stamp(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return real_number(value)
    if isinstance(value, dict):
        for sec_key, ns_key in (("sec", "nanosec"), ("secs", "nsecs")):
            if sec_key in value:
                sec, ns = value.get(sec_key), value.get(ns_key, 0)
                if isinstance(sec, (int, float)) and isinstance(ns, (int, float)):
                    if isinstance(sec, bool) or isinstance(ns, bool):
                        return None
                    sec_f, ns_f = real_number(sec), real_number(ns)
                    if sec_f is None or ns_f is None:
                        return None
                    return sec_f + ns_f * 1e-9
    return None


def _json_error_reason(text: str, err: json.JSONDecodeError) -> DropReason:
    # A message cut short fails at (or, inside a cut number, just before) its end.
    stripped = text.rstrip()
    near_end = err.pos >= len(stripped) - TRUNCATION_SLACK
    return DropReason.TRUNCATED if stripped.startswith("{") and near_end else DropReason.GARBAGE


def decode_jointstate(data: bytes, received_at: float | None = None) -> Sample | DropReason:
    now = time.perf_counter() if received_at is None else received_at
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return DropReason.GARBAGE
    try:
        msg = json.loads(text)
    except json.JSONDecodeError as err:
        return _json_error_reason(text, err)
    except (ValueError, RecursionError):
        return DropReason.GARBAGE
    if not isinstance(msg, dict):
        return DropReason.GARBAGE
    names, positions = msg.get("name"), msg.get("position")
    if not isinstance(names, list) or not isinstance(positions, list):
        return DropReason.GARBAGE
    if not all(isinstance(n, str) for n in names):
        return DropReason.GARBAGE
    if len(names) != len(positions) or not names:
        return DropReason.WRONG_LENGTH
    if len(set(names)) != len(names):
        return DropReason.UNKNOWN_JOINT_NAMES
    values = []
    for v in positions:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            if v is None:
                values.append(math.nan)  # JSON has no NaN literal; senders write null
                continue
            return DropReason.GARBAGE
        value = real_number(v)  # NaN, inf pass: the gate counts them, with their reason
        if value is None:  # an integer past a float's range (legal JSON)
            return DropReason.OUT_OF_RANGE
        values.append(value)
    raw_stamp = msg.get(
        "stamp",
        (msg.get("header") or {}).get("stamp") if isinstance(msg.get("header"), dict) else None,
    )
    t = now if raw_stamp is None else _stamp(raw_stamp)
    if t is None:
        return DropReason.GARBAGE
    name_set = set(names)
    if name_set <= _HAND_NAMES:
        layout, kind = JOINTS, "hand"
    elif name_set <= _GLOVE_NAMES:
        layout = GLOVE_22 if len(names) == len(GLOVE_22) else GLOVE_18
        kind = (
            "raw"
            if str(msg.get("unit", "")).lower() in ("normalized", "normalised", "raw")
            else "glove"
        )
    else:
        return DropReason.UNKNOWN_JOINT_NAMES
    if name_set != set(layout):
        return DropReason.WRONG_LENGTH
    index = {n: i for i, n in enumerate(names)}
    ordered = np.array([values[index[n]] for n in layout], dtype=np.float64)
    assert layout in LAYOUTS[kind]
    return Sample(t, ordered, layout, kind, now, stamped=raw_stamp is not None)


def encode_jointstate(
    names: tuple[str, ...], positions: np.ndarray, stamp: float, **extra: Any
) -> bytes:
    msg: dict[str, Any] = {
        "name": list(names),
        "position": [float(x) for x in positions],
        "stamp": stamp,
    }
    msg.update(extra)
    return json.dumps(msg, separators=(",", ":")).encode()

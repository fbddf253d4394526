"""Two closed-form ways from 21 hand keypoints to the 10 joints, kept as references.

``app.streams.keypoints`` fits the hand's kinematic model to the keypoints; these read
angles straight off the landmarks, as the simplest methods do, and ``bench/camera.py``
reports them on the same detections as the fit: :func:`bone_angles` (angles between
bone vectors in a palm frame) and :func:`naive_angles` (unsigned angles between
consecutive bones, the baseline of issue 19). Neither is used by the pipeline.
"""

from __future__ import annotations

import math

import numpy as np

from app.streams.keypoints import KeypointError
from synergies.hand import HAND


def _unit(v: np.ndarray) -> np.ndarray:
    norm = float(np.linalg.norm(v))
    if norm < 1e-9:
        raise KeypointError("two keypoints coincide; no hand has that shape")
    return v / norm


def palm_frame(points: np.ndarray) -> np.ndarray:
    """Rows x (radial), y (dorsal), z (distal) of the palm, from the wrist and the index,
    middle and pinky MCPs of a right hand (21, 3)."""
    z = _unit(points[9] - points[0])
    radial = points[5] - points[17]
    x = _unit(radial - (radial @ z) * z)
    return np.stack([x, np.cross(z, x), z])


def bone_angles(points: np.ndarray) -> np.ndarray:
    """Angles between bone vectors in the palm frame (right hand, (21, 3)): MCP and PIP
    flexion in the palm's sagittal plane, thumb rotation as the metacarpal's angle out of
    the palm plane, thumb MCP about the axis that rotation carries. Unclipped, rad."""
    local = (points - points[0]) @ palm_frame(points).T
    q = np.zeros(HAND.n_joints)
    meta = local[2] - local[1]
    rot = math.atan2(-meta[1], meta[0])
    q[0] = rot
    axis = np.array([-math.sin(rot), -math.cos(rot), 0.0])
    m, p = _unit(meta), _unit(local[3] - local[2])
    q[1] = math.atan2(float(np.cross(m, p) @ axis), float(m @ p))
    for i in range(4):
        k = 5 + 4 * i
        prox, mid = local[k + 1] - local[k], local[k + 2] - local[k + 1]
        a1 = math.atan2(-prox[1], prox[2])
        q[2 + 2 * i] = a1
        q[3 + 2 * i] = math.atan2(-mid[1], mid[2]) - a1
    return q


def naive_angles(points: np.ndarray) -> np.ndarray:
    """The baseline: unsigned angles between consecutive bones (wrist->MCP, MCP->PIP,
    PIP->DIP; thumb CMC->MCP against wrist->index MCP), no palm frame, no fit."""

    def angle(a: np.ndarray, b: np.ndarray) -> float:
        return math.acos(float(np.clip(_unit(a) @ _unit(b), -1.0, 1.0)))

    q = np.zeros(HAND.n_joints)
    q[0] = angle(points[2] - points[1], points[5] - points[0])
    q[1] = angle(points[2] - points[1], points[3] - points[2])
    for i in range(4):
        k = 5 + 4 * i
        q[2 + 2 * i] = angle(points[k] - points[0], points[k + 1] - points[k])
        q[3 + 2 * i] = angle(points[k + 1] - points[k], points[k + 2] - points[k + 1])
    return q

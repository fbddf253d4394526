"""Where a detector puts its 21 landmarks on the hand: joint centres plus offsets.

:func:`~app.streams.keypoints.hand_keypoints` gives the hand's joint centres. A
detector does not put its landmarks exactly there: measured on the rendered hand
(``bench/camera.py``, ground truth), MediaPipe places each finger's MCP landmark
about 1 cm out along the proximal phalanx and towards the palm -- it slides with the
finger as it curls -- and the DIP landmarks on the back of the finger. A fit with the
bare joint centres has to explain that by bending the joints: the MCPs came out too
straight and the PIPs too bent.

:class:`HandModel` adds, to each landmark, an offset fixed in the bone distal to it
(the MCP landmark's rides on the proximal phalanx, the tip's on the distal one, the
thumb CMC's on the metacarpal), so the offset turns with the finger; and optionally a
length scale per bone. Both come from :func:`calibrate_model` on calibration poses whose
joint angles are known (the flat hand and the fist that ``fdms calibrate`` asks for),
never from the frames being tracked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.streams.keypoints import (
    _FINGER_COLUMNS,
    _THUMB_AXIS,
    N_LANDMARKS,
    KeypointError,
    _cross,
    _thumb_frame,
    _x_cross,
    hand_keypoints,
)
from hand_assets import hand as hand_geometry
from synergies.hand import HAND

MAX_OFFSET_M = 0.03  # a calibrated landmark further than this from its joint is refused


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * (kx @ kx)


def segment_rotations(posture: np.ndarray) -> np.ndarray:
    """(21, 3, 3): for each landmark, the rotation of the bone distal to it from the flat
    hand to ``posture`` (the wrist's: identity)."""
    q = np.asarray(posture, dtype=float)
    out = np.broadcast_to(np.eye(3), (N_LANDMARKS, 3, 3)).copy()
    r, t = float(q[0]), float(q[1])
    meta = _axis_rotation(_THUMB_AXIS, r)
    along, across = _thumb_frame(np.array([r]))
    axis = _cross(across[0], along[0])
    t2 = t * (1 + 1 / hand_geometry.THUMB_IP_RATIO)
    out[1] = meta
    out[2] = _axis_rotation(axis, t) @ meta
    out[3] = out[4] = _axis_rotation(axis, t2) @ meta
    for i in range(4):
        mcp, pip = float(q[2 + 2 * i]), float(q[3 + 2 * i])
        angles = (mcp, mcp + pip, mcp + pip * (1 + 1 / hand_geometry.PIP_DIP_RATIO))
        for k, a in zip((0, 1, 2, 3), (angles[0], angles[1], angles[2], angles[2]), strict=True):
            c, s = math.cos(a), math.sin(a)
            out[5 + 4 * i + k] = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return out


@dataclass(frozen=True, eq=False)
class HandModel:
    """The hand's landmarks: joint centres (bone lengths times ``scales``, (15,) or
    None) plus ``offsets`` (21, 3) metres in the flat hand's frame, carried by each
    landmark's distal bone (None: the joint centres themselves)."""

    scales: np.ndarray | None = None
    offsets: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.offsets is not None:
            off = np.asarray(self.offsets, dtype=float)
            if off.shape != (N_LANDMARKS, 3) or not np.all(np.isfinite(off)):
                raise KeypointError(f"landmark offsets must be {N_LANDMARKS} x 3 numbers")
            if float(np.abs(off).max()) > MAX_OFFSET_M:
                raise KeypointError("a landmark offset beyond 3 cm is no calibration")
        if self.scales is not None:
            sc = np.asarray(self.scales, dtype=float)
            if sc.shape != (15,) or not np.all((sc >= 0.5) & (sc <= 2.0)):
                raise KeypointError("bone scales must be 15 numbers within 0.5..2")

    def points(self, posture: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(landmarks, joint centres), each (21, 3), hand frame, at ``posture`` (10,)."""
        centres = hand_keypoints(posture, self.scales)
        if self.offsets is None:
            return centres, centres
        rots = segment_rotations(posture)
        return centres + np.einsum("nij,nj->ni", rots, self.offsets), centres

    def jacobian(self, posture: np.ndarray, landmarks: np.ndarray, centres: np.ndarray):  # type: ignore[no-untyped-def]
        """d(landmarks)/d(joints) (21, 3, 10): each hinge (axis a through its centre c)
        moves a landmark p carried by a bone beyond it by a x (p - c)."""
        return landmark_jacobian(posture, landmarks, centres)


def landmark_jacobian(posture: np.ndarray, lm: np.ndarray, c: np.ndarray) -> np.ndarray:
    """:func:`~app.streams.keypoints.keypoint_jacobian` for landmarks ``lm`` that sit off
    the joint centres ``c``: every landmark moves with the joints proximal to its own
    distal bone, the joint at it included."""
    jac = np.zeros((N_LANDMARKS, 3, HAND.n_joints))
    jac[1:5, :, 0] = _cross(_THUMB_AXIS, lm[1:5] - c[1])
    along, across = _thumb_frame(np.array([posture[0]]))
    axis = _cross(across[0], along[0])
    jac[2:5, :, 1] = _cross(axis, lm[2:5] - c[2])
    jac[3:5, :, 1] += _cross(axis, lm[3:5] - c[3]) / hand_geometry.THUMB_IP_RATIO
    f, fc = lm[5:].reshape(4, 4, 3), c[5:].reshape(4, 4, 3)
    d_mcp = _x_cross(f - fc[:, :1])
    d_pip = np.zeros((4, 4, 3))
    d_pip[:, 1:] = _x_cross(f[:, 1:] - fc[:, 1:2])
    d_pip[:, 2:] += _x_cross(f[:, 2:] - fc[:, 2:3]) / hand_geometry.PIP_DIP_RATIO
    jac[5:] = (
        d_mcp[..., None] * _FINGER_COLUMNS[:, None, None, 0]
        + d_pip[..., None] * _FINGER_COLUMNS[:, None, None, 1]
    ).reshape(16, 3, HAND.n_joints)
    return jac

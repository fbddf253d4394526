"""Glove angles -> the 10 hand joints: ``q = clip(A @ theta + b, joint limits)``.

The map is sparse and linear, saved as YAML (joint -> {sensor: weight}), with an
optional low-pass cutoff applied to ``q`` by the pipeline::

    layout: 22
    joints:
      thumb_rot: {ThumbRotate: 1.0, ThumbAb: 1.0}
      index_pip: {IndexPIJ: 1.0, IndexDIJ: 0.5}
      ...
    offset: {thumb_rot: 0.0}      # b, optional, radians
    lowpass_hz: null              # or a cutoff in Hz

The default is :data:`synergies.glove.DEFAULT_MAP`. :func:`fit_thumb_rows` refits the
two thumb rows by least squares over 5-8 calibration poses, since the thumb's
rotation and abduction sensors are coupled in ways one gain cannot capture.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from app.streams.yamlfile import check_keys, read_yaml, write_yaml
from synergies.errors import FdmsError
from synergies.glove import GLOVE_LAYOUTS, default_retarget_matrix, glove_layout
from synergies.hand import HAND
from synergies.textfile import checked_number, finite_number, shown

THUMB_JOINTS = ("thumb_rot", "thumb_mcp")
THUMB_SENSORS = ("ThumbRotate", "ThumbMPJ", "ThumbIJ", "ThumbAb")
MIN_THUMB_POSES = 5
# A thumb sensor whose calibrated angle spans less than this over the poses (about 3
# degrees) only carries sensor noise; fitting a weight to it would amplify the noise.
MIN_THUMB_SPAN_RAD = 0.05


class RetargetError(FdmsError):
    """A retargeting map or its fitting data is unusable."""


@dataclass(frozen=True, eq=False)
class RetargetMap:
    sensors: tuple[str, ...]
    matrix: np.ndarray  # (10, len(sensors))
    offset: np.ndarray  # (10,)
    lowpass_hz: float | None = None

    def __post_init__(self) -> None:
        if self.sensors not in GLOVE_LAYOUTS.values():
            raise RetargetError(
                f"retarget sensors are not a CyberGlove layout (got {len(self.sensors)})"
            )
        if np.shape(self.matrix) != (HAND.n_joints, len(self.sensors)):
            raise RetargetError(f"retarget matrix has shape {np.shape(self.matrix)}")
        if np.shape(self.offset) != (HAND.n_joints,):
            raise RetargetError(f"retarget offset has shape {np.shape(self.offset)}")
        if not (np.all(np.isfinite(self.matrix)) and np.all(np.isfinite(self.offset))):
            raise RetargetError("retarget map has a non-finite weight or offset")
        if self.lowpass_hz is not None and not (0 < self.lowpass_hz < 1e6):
            raise RetargetError(f"lowpass_hz must be positive, got {self.lowpass_hz}")

    @classmethod
    def default(cls, n_sensors: int = 22, lowpass_hz: float | None = None) -> RetargetMap:
        layout = glove_layout(n_sensors)
        matrix, offset = default_retarget_matrix(layout)
        return cls(layout, matrix, offset, lowpass_hz)

    def unclipped(self, angles: np.ndarray) -> np.ndarray:
        return self.matrix @ angles + self.offset

    def apply(self, angles: np.ndarray) -> np.ndarray:
        """Hand posture (10,) from calibrated glove angles (s,), clipped to the limits."""
        return np.clip(self.matrix @ angles + self.offset, HAND.lower, HAND.upper)

    # ---- YAML ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        joints = {
            joint: {s: float(w) for s, w in zip(self.sensors, row, strict=True) if w != 0.0}
            for joint, row in zip(HAND.joints, self.matrix, strict=True)
        }
        offset = {j: float(b) for j, b in zip(HAND.joints, self.offset, strict=True) if b != 0.0}
        return {
            "layout": len(self.sensors),
            "joints": joints,
            "offset": offset,
            "lowpass_hz": self.lowpass_hz,
        }

    @classmethod
    def from_dict(cls, data: Any, where: str = "retarget map") -> RetargetMap:
        if not isinstance(data, dict):
            raise RetargetError(f"{where}: expected a mapping with 'layout' and 'joints'")
        check_keys(data, ("layout", "joints", "offset", "lowpass_hz"), where, RetargetError)
        n = data.get("layout", 22)
        if not isinstance(n, (int, float)) or n not in GLOVE_LAYOUTS:  # a list: unhashable
            raise RetargetError(f"{where}: layout must be 18 or 22, got {shown(n)}")
        n = int(n)  # 22.0 is 22
        layout = GLOVE_LAYOUTS[n]
        joints = data.get("joints")
        if not isinstance(joints, dict):
            raise RetargetError(f"{where}: 'joints' must map joint -> {{sensor: weight}}")
        matrix = np.zeros((HAND.n_joints, len(layout)))
        for joint, row in joints.items():
            if joint not in HAND.joints:
                raise RetargetError(
                    f"{where}: unknown joint {joint!r}; valid: {', '.join(HAND.joints)}"
                )
            if not isinstance(row, dict):
                raise RetargetError(f"{where}: joint {joint!r} must map sensor -> weight")
            for sensor, weight in row.items():
                if sensor not in layout:
                    raise RetargetError(
                        f"{where}: unknown sensor {sensor!r} for the {n}-sensor layout"
                    )
                number = checked_number(weight, f"{where}: weight {joint}.{sensor}", RetargetError)
                matrix[HAND.joint_index(joint), layout.index(sensor)] = number
        offset = np.zeros(HAND.n_joints)
        raw_offset = data.get("offset") or {}
        if not isinstance(raw_offset, dict):
            raise RetargetError(f"{where}: 'offset' must map joint -> radians")
        for joint, b in raw_offset.items():
            if joint not in HAND.joints:
                raise RetargetError(f"{where}: unknown joint {joint!r} in offset")
            offset[HAND.joint_index(joint)] = checked_number(
                b, f"{where}: offset of {joint}", RetargetError
            )
        raw_lowpass = data.get("lowpass_hz")
        lowpass = None if raw_lowpass is None else finite_number(raw_lowpass)
        if raw_lowpass is not None and lowpass is None:
            raise RetargetError(
                f"{where}: lowpass_hz must be a finite number or null, got {shown(raw_lowpass)}"
            )
        return cls(layout, matrix, offset, lowpass or None)  # 0: no low-pass

    def save(self, path: str | Path) -> Path:
        header = "glove -> hand retargeting: q = clip(A @ theta + b, limits), theta in radians"
        return write_yaml(Path(path), header, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> RetargetMap:
        path = Path(path)
        return cls.from_dict(read_yaml(path, RetargetError), str(path))


def fit_thumb_rows(retarget: RetargetMap, angles: np.ndarray, postures: np.ndarray) -> RetargetMap:
    """Least-squares thumb rows from glove angles (n, s) and the hand postures (n, 10)
    the user was shown (n >= 5; 5-8 poses are enough). Other rows stay as they are."""
    angles = np.asarray(angles, dtype=float)
    postures = np.asarray(postures, dtype=float)
    if angles.ndim != 2 or angles.shape[1] != len(retarget.sensors):
        raise RetargetError(f"thumb fit: angles must be (n, {len(retarget.sensors)})")
    if postures.shape != (angles.shape[0], HAND.n_joints):
        raise RetargetError(f"thumb fit: postures must be ({angles.shape[0]}, {HAND.n_joints})")
    if angles.shape[0] < MIN_THUMB_POSES:
        raise RetargetError(
            f"thumb fit needs at least {MIN_THUMB_POSES} poses, got {angles.shape[0]}"
        )
    if not (np.all(np.isfinite(angles)) and np.all(np.isfinite(postures))):
        raise RetargetError("thumb fit: data contain NaN or inf")
    # A thumb sensor that did not move over the poses carries no information, only
    # noise: leave it out of the fit (weight 0) instead of making the problem singular
    # or giving the noise a large weight.
    cols = [
        retarget.sensors.index(s)
        for s in THUMB_SENSORS
        if np.ptp(angles[:, retarget.sensors.index(s)]) > MIN_THUMB_SPAN_RAD
    ]
    design = np.hstack([angles[:, cols], np.ones((angles.shape[0], 1))])
    if not cols or np.linalg.matrix_rank(design) < design.shape[1]:
        raise RetargetError(
            "thumb fit: the poses do not vary the thumb sensors enough; use more distinct poses"
        )
    matrix, offset = retarget.matrix.copy(), retarget.offset.copy()
    for joint in THUMB_JOINTS:
        row = HAND.joint_index(joint)
        coef, *_ = np.linalg.lstsq(design, postures[:, row], rcond=None)
        matrix[row, :] = 0.0
        matrix[row, cols] = coef[:-1]
        offset[row] = coef[-1]
    return replace(retarget, matrix=matrix, offset=offset)

"""CyberGlove calibration: per-sensor gain and offset, reading -> radians.

``angle = gain * reading + offset`` with ``reading`` the normalised sensor value
(0..1, see :mod:`app.streams.cyberglove.protocol`). Saved as YAML::

    layout: 22
    sensors:
      ThumbRotate: {gain: 2.5, offset: -0.5}
      ...

:func:`two_pose_calibration` computes it from a flat hand and a fist; the thumb's
coupled sensors can then be refined with :func:`app.streams.retarget.fit_thumb_rows`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from app.streams.yamlfile import check_keys, read_yaml, write_yaml
from synergies.errors import FdmsError
from synergies.glove import GLOVE_LAYOUTS, glove_angles_from_hand, glove_layout
from synergies.hand import HAND
from synergies.textfile import checked_number, shown

# Typical CyberGlove spans: a flexion sensor's 0..1 covers about -0.5..2.0 rad; an
# abduction, arch or wrist sensor about +-0.6 rad around the middle of its range.
FLEX_GAIN, FLEX_OFFSET = 2.5, -0.5
SIDE_GAIN, SIDE_OFFSET = 1.2, -0.6
_SIDE_SENSORS = (
    "ThumbAb",
    "MiddleIndexAb",
    "RingMiddleAb",
    "PinkieRingAb",
    "PalmArch",
    "WristPitch",
    "WristYaw",
)

# The fist the two-pose calibration asks for, as a hand posture (radians).
FIST_POSTURE = np.array([1.2, 0.8, 1.5, 1.6, 1.5, 1.6, 1.5, 1.6, 1.5, 1.6])
MIN_READING_CHANGE = 0.02  # a flexion sensor that moved less than this between poses is broken


class CalibrationError(FdmsError):
    """A calibration file or calibration poses are unusable."""


@dataclass(frozen=True, eq=False)
class Calibration:
    sensors: tuple[str, ...]
    gain: np.ndarray
    offset: np.ndarray

    def __post_init__(self) -> None:
        if self.sensors not in GLOVE_LAYOUTS.values():
            raise CalibrationError(
                f"calibration sensors are not a CyberGlove layout (got {len(self.sensors)})"
            )
        n = len(self.sensors)
        for name, arr in (("gain", self.gain), ("offset", self.offset)):
            if np.shape(arr) != (n,):
                raise CalibrationError(
                    f"calibration {name} has shape {np.shape(arr)}, expected ({n},)"
                )
            if not np.all(np.isfinite(arr)):
                raise CalibrationError(f"calibration {name} has a non-finite value")
        if np.any(self.gain == 0):
            bad = self.sensors[int(np.flatnonzero(self.gain == 0)[0])]
            raise CalibrationError(f"calibration gain of {bad} is 0")

    @classmethod
    def default(cls, n_sensors: int = 22) -> Calibration:
        layout = glove_layout(n_sensors)
        side = np.array([s in _SIDE_SENSORS for s in layout])
        gain = np.where(side, SIDE_GAIN, FLEX_GAIN).astype(float)
        offset = np.where(side, SIDE_OFFSET, FLEX_OFFSET).astype(float)
        return cls(layout, gain, offset)

    def apply(self, readings: np.ndarray) -> np.ndarray:
        """Radians from normalised readings, (s,) or (n, s)."""
        return self.gain * readings + self.offset

    def inverse(self, angles: np.ndarray) -> np.ndarray:
        """Normalised readings a glove with this calibration gives for ``angles``."""
        return (angles - self.offset) / self.gain

    # ---- YAML ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "layout": len(self.sensors),
            "sensors": {
                s: {"gain": float(g), "offset": float(o)}
                for s, g, o in zip(self.sensors, self.gain, self.offset, strict=True)
            },
        }

    @classmethod
    def from_dict(cls, data: Any, where: str = "calibration") -> Calibration:
        if not isinstance(data, dict):
            raise CalibrationError(f"{where}: expected a mapping with 'layout' and 'sensors'")
        check_keys(data, ("layout", "sensors"), where, CalibrationError)
        layout_n = data.get("layout", 22)
        if (
            not isinstance(layout_n, (int, float)) or layout_n not in GLOVE_LAYOUTS
        ):  # a list: unhashable
            raise CalibrationError(f"{where}: layout must be 18 or 22, got {shown(layout_n)}")
        layout_n = int(layout_n)  # 22.0 is 22
        layout = GLOVE_LAYOUTS[layout_n]
        sensors = data.get("sensors")
        if not isinstance(sensors, dict):
            raise CalibrationError(f"{where}: 'sensors' must map sensor name -> {{gain, offset}}")
        extra = [s for s in sensors if s not in layout]
        if extra:
            raise CalibrationError(
                f"{where}: unknown sensor {extra[0]!r} for the {layout_n}-sensor layout"
            )
        values: dict[str, list[float]] = {"gain": [], "offset": []}
        for s in layout:
            entry = sensors.get(s)
            if not isinstance(entry, dict) or set(entry) != {"gain", "offset"}:
                raise CalibrationError(f"{where}: sensor {s!r} needs exactly 'gain' and 'offset'")
            for key, column in values.items():
                column.append(checked_number(entry[key], f"{where}: {s}.{key}", CalibrationError))
        return cls(layout, np.array(values["gain"]), np.array(values["offset"]))

    def save(self, path: str | Path) -> Path:
        header = "CyberGlove calibration: angle_rad = gain * reading + offset (reading 0..1)"
        return write_yaml(Path(path), header, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> Calibration:
        path = Path(path)
        return cls.from_dict(read_yaml(path, CalibrationError), str(path))


def reference_angles(layout: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Glove angles (rad) of the flat hand and of the fist, for the two-pose calibration."""
    flat = glove_angles_from_hand(HAND.flat_posture()[None, :], layout)[0]
    fist = glove_angles_from_hand(FIST_POSTURE[None, :], layout)[0]
    return flat, fist


def two_pose_calibration(
    reading_flat: np.ndarray, reading_fist: np.ndarray, base: Calibration | None = None
) -> Calibration:
    """Gain and offset from mean readings of a flat hand and a fist, (s,) each.

    Sensors the two poses move (finger and thumb flexion) get gain and offset from the
    two points; the others (abduction, arch, wrist) keep ``base``'s gain and are
    zeroed at the flat hand.
    """
    reading_flat = np.asarray(reading_flat, dtype=float)
    reading_fist = np.asarray(reading_fist, dtype=float)
    if reading_flat.shape != reading_fist.shape or reading_flat.ndim != 1:
        raise CalibrationError("flat and fist readings must be two vectors of the same length")
    n = reading_flat.shape[0]
    if n not in GLOVE_LAYOUTS or (base is not None and len(base.sensors) != n):
        raise CalibrationError(
            f"readings have {n} sensors; expected a CyberGlove layout (18 or 22)"
        )
    base = base if base is not None else Calibration.default(n)
    if not (np.all(np.isfinite(reading_flat)) and np.all(np.isfinite(reading_fist))):
        raise CalibrationError("calibration readings contain NaN or inf")
    flat, fist = reference_angles(base.sensors)
    moved = np.abs(fist - flat) > 1e-9
    delta = reading_fist - reading_flat
    stuck = moved & (np.abs(delta) < MIN_READING_CHANGE)
    if np.any(stuck):
        name = base.sensors[int(np.flatnonzero(stuck)[0])]
        raise CalibrationError(
            f"sensor {name} barely changed between flat hand and fist; check the glove"
        )
    safe_delta = np.where(moved, delta, 1.0)
    gain = np.where(moved, (fist - flat) / safe_delta, base.gain)
    offset = flat - gain * reading_flat
    return Calibration(base.sensors, gain, offset)

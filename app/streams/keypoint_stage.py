"""What the pipeline does with a ``keypoints`` sample: retarget, calibrate, filter.

``KeypointStage.posture(sample)`` is the keypoint counterpart of the glove's
calibrate-then-retarget: :class:`~app.streams.keypoint_image.ImageRetargeter` fits the
hand to the 21 landmarks (world and, when the sample has them, image ones), a
:class:`KeypointCalibration` (per joint ``q = gain * q_fit + offset``, identity unless
one was made from a flat hand and a fist) corrects what the fit gets wrong for this
person and camera, and a One-Euro filter takes the frame to frame jitter out. Saved as YAML::

    kind: keypoints
    hand: right
    fit: {depth_weight: 0.5, ..., fov_deg: 50.0}   # FIT_KEYS; a missing one: its default
    joints:
      thumb_rot: {gain: 1.0, offset: 0.0}
      ...

A recording attaches the stage's settings (``keypoints.yaml``) so a replay retargets
the recorded keypoints the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.streams.calibration import FIST_POSTURE
from app.streams.drops import DropReason
from app.streams.filters import OneEuro
from app.streams.keypoint_image import ImageRetargeter
from app.streams.keypoints import HANDS, FitConfig, KeypointError
from app.streams.yamlfile import read_yaml, write_yaml
from synergies.hand import HAND
from synergies.textfile import checked_number, shown

MIN_GAIN, MAX_GAIN = 0.5, 2.0  # a joint the two poses barely moved is not amplified past this
RESET_AFTER_S = 0.5  # a gap this long (the hand left the view): start the fit and filter afresh
# The fit's settings a calibration file and a recording's keypoints.yaml keep.
FIT_KEYS: tuple[str, ...] = (
    "depth_weight",
    "wrist_weight",
    "image_weight",
    "image_depth_weight",
    "image_depth_blend",
    "fov_deg",
)


def _hand(value: object, where: str) -> str:
    if not isinstance(value, str):  # str() of an alias tree would never end
        raise KeypointError(f"{where}: hand must be one of {', '.join(HANDS)}, got {shown(value)}")
    return value


@dataclass(frozen=True, eq=False)
class KeypointCalibration:
    gain: np.ndarray = field(default_factory=lambda: np.ones(HAND.n_joints))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(HAND.n_joints))

    def __post_init__(self) -> None:
        for name in ("gain", "offset"):
            arr = getattr(self, name)
            if np.shape(arr) != (HAND.n_joints,) or not np.all(np.isfinite(arr)):
                raise KeypointError(f"keypoint calibration {name} must be {HAND.n_joints} numbers")

    @property
    def is_identity(self) -> bool:
        return bool(np.all(self.gain == 1.0) and np.all(self.offset == 0.0))

    def apply(self, q: np.ndarray) -> np.ndarray:
        return np.clip(self.gain * q + self.offset, HAND.lower, HAND.upper)

    def to_dict(self) -> dict[str, Any]:
        return {
            j: {"gain": float(g), "offset": float(o)}
            for j, g, o in zip(HAND.joints, self.gain, self.offset, strict=True)
        }

    @classmethod
    def from_dict(cls, data: Any, where: str) -> KeypointCalibration:
        if not isinstance(data, dict) or set(data) - set(HAND.joints):
            unknown = sorted(set(data) - set(HAND.joints)) if isinstance(data, dict) else []
            raise KeypointError(
                f"{where}: 'joints' must map joint names to {{gain, offset}}"
                + (f"; unknown joint {unknown[0]!r}" if unknown else "")
            )
        gain, offset = np.ones(HAND.n_joints), np.zeros(HAND.n_joints)
        for i, joint in enumerate(HAND.joints):
            entry = data.get(joint, {"gain": 1.0, "offset": 0.0})
            if not isinstance(entry, dict) or set(entry) != {"gain", "offset"}:
                raise KeypointError(f"{where}: joint {joint!r} needs exactly 'gain' and 'offset'")
            gain[i], offset[i] = (
                checked_number(entry[key], f"{where}: {joint}.{key}", KeypointError)
                for key in ("gain", "offset")
            )
        return cls(gain, offset)


def two_pose_keypoint_calibration(
    fit_flat: np.ndarray, fit_fist: np.ndarray
) -> KeypointCalibration:
    """Gain and offset per joint from the fitted postures of a flat hand and a fist
    (means over the frames of each pose): the flat hand maps to the flat posture and
    the fist to ``FIST_POSTURE``, the glove's two poses. Gains are kept in
    [MIN_GAIN, MAX_GAIN]: a joint the camera barely saw move is not blown up."""
    flat_m, fist_m = np.asarray(fit_flat, dtype=float), np.asarray(fit_fist, dtype=float)
    if flat_m.shape != (HAND.n_joints,) or fist_m.shape != (HAND.n_joints,):
        raise KeypointError(f"calibration poses must be {HAND.n_joints} joint angles each")
    if not (np.all(np.isfinite(flat_m)) and np.all(np.isfinite(fist_m))):
        raise KeypointError("calibration poses contain NaN or inf")
    flat, fist = HAND.flat_posture(), FIST_POSTURE
    delta = fist_m - flat_m
    safe = np.where(np.abs(delta) < 1e-6, 1e-6, delta)
    gain = np.clip((fist - flat) / safe, MIN_GAIN, MAX_GAIN)
    return KeypointCalibration(gain, flat - gain * flat_m)


@dataclass(frozen=True)
class KeypointSettings:
    """Everything that decides how keypoints become a posture (what a recording keeps)."""

    hand: str = "right"
    calibration: KeypointCalibration = field(default_factory=KeypointCalibration)
    min_cutoff_hz: float | None = 1.5  # One-Euro; None: no filter
    beta: float = 0.5
    fit: FitConfig = field(default_factory=FitConfig)

    def __post_init__(self) -> None:
        if self.hand not in HANDS:
            raise KeypointError(f"unknown hand {self.hand!r}; valid: {', '.join(HANDS)}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "keypoints",
            "hand": self.hand,
            "filter": None
            if self.min_cutoff_hz is None
            else {"min_cutoff_hz": self.min_cutoff_hz, "beta": self.beta},
            "fit": {name: getattr(self.fit, name) for name in FIT_KEYS},
            "joints": self.calibration.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: Any, where: str = "keypoint settings") -> KeypointSettings:
        if not isinstance(data, dict) or data.get("kind") != "keypoints":
            raise KeypointError(f"{where}: not a keypoint calibration (expected kind: keypoints)")
        unknown = set(data) - {"kind", "hand", "filter", "fit", "joints"}
        if unknown:
            raise KeypointError(f"{where}: unknown key {sorted(unknown)[0]!r}")
        filt = data.get("filter", {})
        if filt is not None and not isinstance(filt, dict):
            raise KeypointError(f"{where}: 'filter' must be null or {{min_cutoff_hz, beta}}")
        fit = data.get("fit", {})
        if not isinstance(fit, dict) or set(fit) - set(FIT_KEYS):
            raise KeypointError(f"{where}: 'fit' takes {', '.join(FIT_KEYS)}")
        # A file written before the image fit names two of these: the others keep their
        # defaults.
        fit_values: dict[str, Any] = {
            key: checked_number(value, f"{where}: fit.{key}", KeypointError)
            for key, value in fit.items()
        }
        try:
            return cls(
                hand=_hand(data.get("hand", "right"), where),
                calibration=KeypointCalibration.from_dict(data.get("joints", {}), where),
                min_cutoff_hz=None
                if filt is None
                else checked_number(
                    filt.get("min_cutoff_hz", 1.5), f"{where}: filter.min_cutoff_hz", KeypointError
                ),
                beta=0.5
                if filt is None
                else checked_number(filt.get("beta", 0.5), f"{where}: filter.beta", KeypointError),
                fit=FitConfig(**fit_values),
            )
        except (TypeError, ValueError) as err:
            if isinstance(err, KeypointError):
                raise
            raise KeypointError(f"{where}: {err}") from None

    def save(self, path: str | Path) -> Path:
        header = "fdms keypoint calibration: q = gain * q_fit + offset per joint (camera)"
        return write_yaml(Path(path), header, self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> KeypointSettings:
        path = Path(path)
        return cls.from_dict(read_yaml(path, KeypointError), str(path))


def is_keypoint_file(path: str | Path) -> bool:
    """Whether a calibration YAML is a camera one (``kind: keypoints``), not a glove's."""
    try:
        document = read_yaml(Path(path), KeypointError)
    except (OSError, KeypointError):
        return False
    return isinstance(document, dict) and document.get("kind") == "keypoints"


class KeypointStage:
    """Keypoints sample -> posture (10,) or why it is unusable; see the module doc."""

    def __init__(self, settings: KeypointSettings | None = None) -> None:
        self.settings = settings or KeypointSettings()
        self.retargeter = ImageRetargeter(self.settings.hand, self.settings.fit)
        cutoff = self.settings.min_cutoff_hz
        self.filter = None if cutoff is None else OneEuro(cutoff, self.settings.beta)
        self._last_t: float | None = None
        self.last_residual_m: float | None = None

    def reset(self) -> None:
        self.retargeter.reset()
        if self.filter is not None:
            self.filter.reset()
        self._last_t = None

    def fit(self, values: np.ndarray) -> np.ndarray:
        """The uncalibrated, unfiltered fit (for calibration and benchmarks)."""
        return self.retargeter(values)

    def posture(self, values: np.ndarray, t: float) -> np.ndarray | DropReason:
        if self._last_t is not None and not 0 <= t - self._last_t <= RESET_AFTER_S:
            self.reset()
        try:
            result = self.retargeter.fit(values)
        except KeypointError:
            return DropReason.NAN  # coinciding or non-finite points: a broken detection
        self._last_t = t
        self.last_residual_m = result.residual_m
        q = self.settings.calibration.apply(result.posture)
        if self.filter is not None:
            q = self.filter(q, t)
        return q

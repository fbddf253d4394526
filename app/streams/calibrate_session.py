"""Capture calibration poses from a glove stream and compute the calibration from them.

GUI-free, so ``fdms calibrate`` and the dashboard can share it. For each pose the user
is asked to hold (flat hand, fist, and optionally 5-8 thumb poses), :func:`capture_pose`
throws away what was queued before, lets the hand settle for ``settle`` s of stream
time, then averages the valid raw readings of the next ``seconds`` s. What it could not
use is counted by reason: the source's own drop counters over the capture (invalid
bytes, NaN, ...) plus ``wrong_length`` for another glove layout and ``not_raw`` for
samples that are not raw sensor readings (calibrated angles or hand joints cannot be
calibrated). The math is :func:`app.streams.calibration.two_pose_calibration` and
:func:`app.streams.retarget.fit_thumb_rows`.

A source that can play the wearer itself (the synthetic glove) implements
:class:`PoseHolder`; it is told each pose before it is captured.

Thumb poses are a YAML file of hand-joint targets (joints left out take the flat
hand's value)::

    units: deg            # deg | rad (default rad)
    poses:
      thumb_side: {thumb_rot: 0, thumb_mcp: 0}
      opposed:    {thumb_rot: 80, thumb_mcp: 15}
      ...                 # 5 to 8 poses
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from app.streams.base import QueueSource, StreamUnavailableError
from app.streams.calibration import (
    FIST_POSTURE,
    Calibration,
    CalibrationError,
    reference_angles,
    two_pose_calibration,
)
from app.streams.drops import DropReason, merge_drops
from app.streams.retarget import MIN_THUMB_POSES, THUMB_JOINTS, RetargetMap, fit_thumb_rows
from app.streams.yamlfile import check_keys, read_yaml
from synergies.glove import GLOVE_LAYOUTS
from synergies.hand import HAND
from synergies.textfile import checked_number, shown

DEFAULT_SECONDS = 3.0  # averaged per pose
DEFAULT_SETTLE_S = 0.5  # stream time skipped after a pose starts (the hand moving into it)
DEFAULT_TIMEOUT_S = 5.0  # wall time to wait for a pose's first sample
CAPTURE_SLACK_S = 1.0  # wall time past settle + seconds before a stalled capture ends
MAX_THUMB_POSES = 8
NOT_RAW = "not_raw"  # a session drop reason: calibrated angles / hand joints, not readings
TWO_POSES: tuple[str, ...] = ("flat", "fist")
THUMB_POSES_FILE = Path(__file__).parent / "configs" / "thumb-poses.yaml"
UNSTEADY_READING_STD = 0.03  # a sensor that wavered more than this during a pose (0..1)


class CaptureError(CalibrationError):
    """A pose could not be captured (no valid samples) or a pose file is unusable."""


@runtime_checkable
class PoseHolder(Protocol):
    """A source that plays the wearer: holds ``posture`` (10,) from its next sample."""

    def hold(self, posture: np.ndarray | None) -> None: ...


@dataclass(frozen=True, eq=False)
class Pose:
    name: str
    label: str  # what the user is asked to hold, e.g. "FLAT hand"
    posture: np.ndarray  # (10,) hand joints, radians

    def describe(self) -> str:
        """The label, plus the thumb angles for a thumb pose."""
        if self.name in TWO_POSES:
            return self.label
        angles = ", ".join(
            f"{j} {math.degrees(self.posture[HAND.joint_index(j)]):.0f} deg" for j in THUMB_JOINTS
        )
        return f"{self.label} ({angles})"


FLAT = Pose("flat", "FLAT hand", HAND.flat_posture())
FIST = Pose("fist", "FIST", FIST_POSTURE.copy())


@dataclass(frozen=True, eq=False)
class PoseCapture:
    pose: Pose
    sensors: tuple[str, ...]
    mean: np.ndarray  # (s,) mean raw reading, 0..1
    std: np.ndarray  # (s,)
    used: int  # samples averaged
    settling: int  # samples skipped while the hand settled
    dropped: dict[str, int]  # by reason, during the capture

    @property
    def unsteady(self) -> tuple[str, ...]:
        """Sensors that wavered during the pose (the hand moved)."""
        return tuple(
            s for s, v in zip(self.sensors, self.std, strict=True) if v > UNSTEADY_READING_STD
        )

    def to_dict(self) -> dict[str, Any]:
        return {"pose": self.pose.name, "used": self.used, "dropped": dict(self.dropped)}


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    calibration: Calibration
    captures: tuple[PoseCapture, ...]  # flat, fist, then the thumb poses
    moved: np.ndarray  # (s,) bool: sensors the two poses calibrate (others keep base gain)
    retarget: RetargetMap | None = None  # with the fitted thumb rows, if thumb poses were given
    thumb_rms: dict[str, float] | None = None  # fit residual per thumb joint, rad


def pose_list(names: Sequence[str]) -> tuple[Pose, ...]:
    """The two calibration poses in the order given: ``flat`` and ``fist``, each once."""
    cleaned = [n.strip().lower() for n in names]
    if sorted(cleaned) != sorted(TWO_POSES):
        raise CaptureError(
            f"poses must be flat and fist, each once, in any order; got {','.join(names)!r}"
        )
    return tuple(FLAT if n == "flat" else FIST for n in cleaned)


def load_thumb_poses(path: str | Path) -> tuple[Pose, ...]:
    """5-8 thumb poses from YAML (see the module doc); joints left out are flat."""
    path = Path(path)
    data = read_yaml(path, CaptureError)
    if not isinstance(data, dict) or not isinstance(data.get("poses"), dict):
        raise CaptureError(f"{path}: expected a mapping with 'poses: {{name: {{joint: angle}}}}'")
    check_keys(data, ("units", "poses"), path, CaptureError)
    units = data.get("units", "rad")
    if units not in ("rad", "deg"):
        raise CaptureError(f"{path}: units must be rad or deg, got {shown(units)}")
    scale = math.pi / 180.0 if units == "deg" else 1.0
    poses = []
    for name, joints in data["poses"].items():
        where = f"{path}: pose {name!r}"
        if not isinstance(joints, dict) or not joints:
            raise CaptureError(f"{where} must map hand joint -> angle")
        posture = HAND.flat_posture()
        for joint, value in joints.items():
            if joint not in HAND.joints:
                raise CaptureError(
                    f"{where}: unknown joint {joint!r}; valid: {', '.join(HAND.joints)}"
                )
            i = HAND.joint_index(joint)
            angle = checked_number(value, f"{where}: {joint}", CaptureError) * scale
            if not HAND.lower[i] - 1e-9 <= angle <= HAND.upper[i] + 1e-9:
                lo, hi = (HAND.lower[i] / scale, HAND.upper[i] / scale)
                raise CaptureError(
                    f"{where}: {joint}={value} is outside the joint's range "
                    f"[{lo:.3g}, {hi:.3g}] {units}"
                )
            posture[i] = angle
        poses.append(Pose(str(name), f"thumb pose {name!r}", HAND.clamp(posture)))
    if not MIN_THUMB_POSES <= len(poses) <= MAX_THUMB_POSES:
        raise CaptureError(
            f"{path}: the thumb fit takes {MIN_THUMB_POSES} to {MAX_THUMB_POSES} poses, "
            f"got {len(poses)}"
        )
    return tuple(poses)


def _delta(before: dict[str, int], after: dict[str, int]) -> dict[str, int]:
    return {r: n - before.get(r, 0) for r, n in after.items() if n - before.get(r, 0) > 0}


def _describe_drops(dropped: dict[str, int]) -> str:
    return ", ".join(f"{r} {n}" for r, n in dropped.items()) or "none"


def capture_pose(
    source: QueueSource,
    pose: Pose,
    *,
    seconds: float = DEFAULT_SECONDS,
    settle: float = DEFAULT_SETTLE_S,
    timeout: float = DEFAULT_TIMEOUT_S,
    sensors: tuple[str, ...] | None = None,
    kind: str = "raw",
) -> PoseCapture:
    """Average ``seconds`` s (stream time) of valid raw readings of ``pose``, after
    ``settle`` s; ``sensors`` is the layout expected (None: the first sample's).
    ``kind="keypoints"``: a camera's keypoints are averaged instead."""
    if not seconds > 0 or settle < 0 or not timeout > 0:
        raise CaptureError("capture needs seconds > 0, settle >= 0 and timeout > 0")
    if isinstance(source, PoseHolder):
        source.hold(pose.posture)
    source.drain()  # readings from before the user took the pose
    before = source.stats().dropped
    own: dict[str, int] = {}
    rows: list[np.ndarray] = []
    settling = 0
    layout = sensors
    seen_layouts: set[int] = set()
    t0: float | None = None
    wall_end = time.perf_counter() + timeout
    while True:
        error = getattr(source, "error", None)
        if error is not None:
            raise StreamUnavailableError(f"{source.name}: reader stopped: {error}")
        remaining = wall_end - time.perf_counter()
        if remaining <= 0 or source.closed or source.finished:  # finished: a replay ended
            break
        sample = source.read(timeout=min(0.05, remaining))
        if sample is None:
            continue
        if t0 is None:
            t0 = sample.t
            wall_end = time.perf_counter() + settle + seconds + CAPTURE_SLACK_S
        elapsed = sample.t - t0 + 1e-9  # sample clocks step in float: k * period
        if elapsed >= settle + seconds:
            break
        if elapsed < settle:
            settling += 1
            continue
        if sample.kind != kind:
            own[NOT_RAW] = own.get(NOT_RAW, 0) + 1
            continue
        if layout is None:
            layout = sample.names
        if sample.names != layout:
            seen_layouts.add(len(sample.names))
            own[DropReason.WRONG_LENGTH.value] = own.get(DropReason.WRONG_LENGTH.value, 0) + 1
            continue
        rows.append(sample.values)
    dropped = merge_drops(_delta(before, source.stats().dropped), own)
    if not rows:
        hint = ""
        if own.get(NOT_RAW):
            hint = "; the source sends calibrated angles, calibration needs raw sensor readings"
        elif seen_layouts and layout is not None:
            hint = (
                f"; the glove sends {', '.join(map(str, sorted(seen_layouts)))} sensors, "
                f"expected {len(layout)}"
            )
        elif t0 is None and not dropped:
            hint = f"; no sample from {source.name} within {timeout:g} s"
        raise CaptureError(
            f"pose {pose.label}: no valid samples (dropped: {_describe_drops(dropped)}){hint}"
        )
    assert layout is not None
    data = np.array(rows)
    return PoseCapture(
        pose, layout, data.mean(axis=0), data.std(axis=0), len(rows), settling, dropped
    )


PoseAnnouncer = Callable[[Pose, int, int], None]  # (pose, index, count), before each capture


def calibrate(
    source: QueueSource,
    *,
    poses: Sequence[Pose] = (FLAT, FIST),
    thumb_poses: Sequence[Pose] = (),
    seconds: float = DEFAULT_SECONDS,
    settle: float = DEFAULT_SETTLE_S,
    timeout: float = DEFAULT_TIMEOUT_S,
    n_sensors: int | None = None,
    base: Calibration | None = None,
    retarget: RetargetMap | None = None,
    announce: PoseAnnouncer | None = None,
    on_capture: Callable[[PoseCapture], None] | None = None,
) -> CalibrationResult:
    """Capture flat + fist (and thumb poses), then compute the calibration (and the
    thumb rows of ``retarget``). ``announce`` is called before each pose: print a
    prompt and wait for the user there; it may raise to abort."""
    two = pose_list([p.name for p in poses])
    if n_sensors is not None and n_sensors not in GLOVE_LAYOUTS:
        raise CaptureError(f"sensors must be 18 or 22, got {n_sensors}")
    layout = GLOVE_LAYOUTS[n_sensors] if n_sensors is not None else None
    for what, obj in (("base calibration", base), ("retarget map", retarget)):
        if obj is not None and layout is not None and obj.sensors != layout:
            raise CaptureError(f"the {what} is for {len(obj.sensors)} sensors, not {n_sensors}")
    if thumb_poses and not MIN_THUMB_POSES <= len(thumb_poses) <= MAX_THUMB_POSES:
        raise CaptureError(
            f"the thumb fit takes {MIN_THUMB_POSES} to {MAX_THUMB_POSES} poses, "
            f"got {len(thumb_poses)}"
        )
    sequence = (*two, *thumb_poses)
    captures: list[PoseCapture] = []
    try:
        for i, pose in enumerate(sequence):
            if announce is not None:
                announce(pose, i, len(sequence))
            cap = capture_pose(
                source, pose, seconds=seconds, settle=settle, timeout=timeout, sensors=layout
            )
            layout = cap.sensors
            captures.append(cap)
            if on_capture is not None:
                on_capture(cap)
    finally:
        if isinstance(source, PoseHolder):
            source.hold(None)
    assert layout is not None
    for what, obj in (("base calibration", base), ("retarget map", retarget)):
        if obj is not None and obj.sensors != layout:
            raise CaptureError(
                f"the {what} is for {len(obj.sensors)} sensors; the glove sends {len(layout)}"
            )
    by_name = {c.pose.name: c for c in captures[:2]}
    calibration = two_pose_calibration(by_name["flat"].mean, by_name["fist"].mean, base)
    flat_angles, fist_angles = reference_angles(layout)
    moved = np.abs(fist_angles - flat_angles) > 1e-9
    result = CalibrationResult(calibration, tuple(captures), moved)
    if not thumb_poses:
        return result
    thumb = captures[2:]
    angles = calibration.apply(np.array([c.mean for c in thumb]))
    postures = np.array([c.pose.posture for c in thumb])
    fitted = fit_thumb_rows(retarget or RetargetMap.default(len(layout)), angles, postures)
    rows = [HAND.joint_index(j) for j in THUMB_JOINTS]
    residual = np.array([fitted.unclipped(a)[rows] for a in angles]) - postures[:, rows]
    rms = {j: float(np.sqrt(np.mean(residual[:, k] ** 2))) for k, j in enumerate(THUMB_JOINTS)}
    return CalibrationResult(calibration, tuple(captures), moved, fitted, rms)

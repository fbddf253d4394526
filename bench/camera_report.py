"""The tally, scoring and summary of ``bench/camera.py`` (imported by it, not run by hand).

:class:`Tally` collects one run's readings (detections per view and posture class, the
errors of every method, latency, the ``--dump`` rows); :func:`score` adds one reading
against the rendered angles, :func:`summarize` turns the stills' and clips' tallies into
the bench's JSON line, :func:`save_dump` writes the ``--dump`` file that
``bench/camera_fit.py`` replays.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass, field

import numpy as np

from app.streams.keypoint_angles import bone_angles, naive_angles
from app.streams.keypoint_stage import two_pose_keypoint_calibration
from app.streams.pipeline import PipelineOutput
from app.streams.sources.camera import Detection
from synergies.hand import HAND

RMS_GOAL_RAD = 0.15
LATENCY_GOAL_MS = 30.0
CLASSES = ("open", "half", "fist")


def posture_class(q: np.ndarray) -> str:
    """One of CLASSES by the mean finger flexion (rad): below 0.45, 0.45-1.0, above."""
    flex = float(np.mean(q[2:]))
    return "open" if flex < 0.45 else ("half" if flex < 1.0 else "fist")


@dataclass
class Tally:
    """One run's readings: detections, every method's errors, latency, the dump rows."""

    frames: int = 0
    detected: int = 0
    errors: dict[str, list[np.ndarray]] = field(default_factory=dict)
    per_view: dict[str, list[int]] = field(default_factory=dict)  # [frames, detected]
    per_class: dict[str, list[int]] = field(default_factory=dict)
    view_errors: dict[str, list[np.ndarray]] = field(default_factory=dict)
    dump: list[dict] = field(default_factory=list)  # every frame's detection, for --dump
    latency_ms: list[float] = field(default_factory=list)
    cpu_ms: list[float] = field(default_factory=list)
    detect_cpu_ms: list[float] = field(default_factory=list)
    runs: int = 0  # frames through the pipeline (a held still is several)
    runs_detected: int = 0

    def count(self, view: str, cls: str, detected: bool) -> None:
        self.frames += 1
        self.detected += detected
        for table, key in ((self.per_view, view), (self.per_class, cls)):
            row = table.setdefault(key, [0, 0])
            row[0] += 1
            row[1] += detected

    def add(self, method: str, error: np.ndarray) -> None:
        self.errors.setdefault(method, []).append(error)


@dataclass
class Reading:
    """One frame's result: the pipeline's output, the world-only fit's, the detection."""

    out: PipelineOutput | None = None
    q_world: np.ndarray | None = None
    detection: Detection | None = None


def score(reading: Reading, truth: np.ndarray, view: str, tally: Tally, split: str) -> None:
    """The errors of every method on one reading (a clip's frame, a held still's end);
    ``split``: "tune" or "held_out" (``bench/camera.py``'s ``TUNE_CLIPS``)."""
    tally.count(view, posture_class(truth), reading.out is not None)
    if reading.out is None:
        return
    assert reading.detection is not None
    q, points = reading.out.q, reading.detection.world
    tally.add("pipeline", q - truth)
    tally.add(f"pipeline_{split}", q - truth)
    if reading.q_world is not None:
        tally.add("world_only", reading.q_world - truth)
    tally.view_errors.setdefault(view, []).append(q - truth)
    tally.add("naive", naive_angles(points) - truth)
    tally.add("bone_angles", np.clip(bone_angles(points), HAND.lower, HAND.upper) - truth)


def calibrated(fitted: list[tuple[np.ndarray, np.ndarray | None]], tally: Tally) -> None:
    """The per-view two-pose calibration from the flat hand and the fist (the first two
    stills), applied to the rest of that view's fits."""
    (_, flat), (_, fist) = fitted[0], fitted[1]
    if flat is None or fist is None:
        return
    calibration = two_pose_keypoint_calibration(flat, fist)
    for truth, q in fitted[2:]:
        if q is not None:
            tally.add("calibrated", calibration.apply(q) - truth)


def _rms(errors: list[np.ndarray]) -> dict[str, object] | None:
    if not errors:
        return None
    e = np.array(errors)
    return {
        "all": round(float(np.sqrt((e**2).mean())), 4),
        "per_joint": {
            j: round(float(v), 3) for j, v in zip(HAND.joints, np.sqrt((e**2).mean(0)), strict=True)
        },
        "frames": len(e),
    }


def _median(values: list[float]) -> float | None:
    return round(float(np.median(values)), 2) if values else None


def _rates(table: dict[str, list[int]]) -> dict[str, dict[str, float]]:
    return {k: {"frames": n, "detected": d, "rate": round(d / n, 3)} for k, (n, d) in table.items()}


def summarize(
    stills: Tally, clips: Tally, seconds: float, args: argparse.Namespace, hold_fps: float
) -> dict:
    """The JSON line: accuracy, detection and latency of the stills and the clips."""
    both = {
        m: stills.errors.get(m, []) + clips.errors.get(m, [])
        for m in (
            "pipeline",
            "naive",
            "bone_angles",
            "world_only",
            "pipeline_tune",
            "pipeline_held_out",
        )
    }
    rms = _rms(both["pipeline"])
    naive = _rms(both["naive"])
    latency = clips.latency_ms or stills.latency_ms
    cpu = clips.cpu_ms or stills.cpu_ms
    frames = stills.frames + clips.frames
    detected = stills.detected + clips.detected
    per_view: dict[str, list[int]] = {}
    per_class: dict[str, list[int]] = {}
    for tally in (stills, clips):
        for dst, src in ((per_view, tally.per_view), (per_class, tally.per_class)):
            for k, (n, d) in src.items():
                row = dst.setdefault(k, [0, 0])
                row[0] += n
                row[1] += d
    median = float(np.median(latency)) if latency else None
    view_errors: dict[str, list[np.ndarray]] = {}
    for tally in (stills, clips):
        for k, v in tally.view_errors.items():
            view_errors.setdefault(k, []).extend(v)
    return {
        "bench": "camera",
        "look": args.look,
        "frames": frames,
        "detected": detected,
        "detection_rate": round(detected / frames, 3) if frames else None,
        "detection_per_view": _rates(per_view),
        "detection_per_class": _rates(per_class),
        "rms_rad": rms,
        "rms_goal_rad": RMS_GOAL_RAD,
        "rms_goal_met": bool(rms and rms["all"] <= RMS_GOAL_RAD),
        "baseline_naive_rms_rad": naive,
        "ratio_vs_naive": round(rms["all"] / naive["all"], 3) if rms and naive else None,
        "rms_per_view_rad": {
            k: round(float(np.sqrt(np.mean(np.square(v)))), 3) for k, v in view_errors.items()
        },
        "bone_angles_rms_rad": _rms(both["bone_angles"]),
        # The same frames' world landmarks through the fit without the image (before).
        "world_only_rms_rad": _rms(both["world_only"]),
        "world_only_stills_rms_rad": _rms(stills.errors.get("world_only", [])),
        "world_only_clips_rms_rad": _rms(clips.errors.get("world_only", [])),
        "tune_rms_rad": _rms(both["pipeline_tune"]),
        "held_out_rms_rad": _rms(both["pipeline_held_out"]),
        "stills_rms_rad": _rms(stills.errors.get("pipeline", [])),
        "stills_hold": {
            "frames": args.hold_frames,
            "fps": hold_fps if args.hold_frames > 1 else None,
            "mode": "video (tracking)" if args.hold_frames > 1 else "static",
            "frames_run": stills.runs,
            "frames_detected": stills.runs_detected,
        },
        # Each hold's first frame: the single photo (the palm detector's crop, a cold fit).
        "stills_first_frame_rms_rad": _rms(stills.errors.get("first_frame", [])),
        "stills_calibrated_rms_rad": _rms(stills.errors.get("calibrated", [])),
        "clips_rms_rad": _rms(clips.errors.get("pipeline", [])),
        "clips_naive_rms_rad": _rms(clips.errors.get("naive", [])),
        "latency_ms": {
            "what": "capture to joint angles, video (tracking) mode"
            if clips.latency_ms
            else "stills",
            "median": round(median, 2) if median is not None else None,
            "p90": round(float(np.percentile(latency, 90)), 2) if latency else None,
            "cpu_median": round(float(np.median(cpu)), 2) if cpu else None,
            "cpu_detect_median": _median(clips.detect_cpu_ms or stills.detect_cpu_ms),
            "stills_median": round(float(np.median(stills.latency_ms)), 2)
            if stills.latency_ms
            else None,
        },
        "latency_goal_ms": LATENCY_GOAL_MS,
        # Judged on the CPU time of the one core: on a shared machine the wall time also
        # counts the time the core spent on other processes (see load_avg).
        "latency_goal_met": bool(cpu and float(np.median(cpu)) <= LATENCY_GOAL_MS),
        "latency_goal_on": "cpu_median: one core's CPU time per frame (the wall time also "
        "counts other processes' turns on that core, see load_avg)",
        "cpus": sorted(os.sched_getaffinity(0)),
        "load_avg": [round(x, 2) for x in os.getloadavg()],
        "seconds": round(seconds, 1),
    }


def brief(summary: dict, look: str) -> dict:
    """The accuracy and detection figures of a run with another look (its latency is
    that of the same detector and fit, so it is left out)."""
    keep = (
        "frames",
        "detected",
        "detection_rate",
        "detection_per_view",
        "detection_per_class",
        "rms_rad",
        "rms_per_view_rad",
        "baseline_naive_rms_rad",
        "world_only_rms_rad",
        "tune_rms_rad",
        "held_out_rms_rad",
        "stills_rms_rad",
        "stills_first_frame_rms_rad",
        "clips_rms_rad",
    )
    return {"look": look, **{k: summary[k] for k in keep}}


def save_dump(path: str, stills: Tally, clips: Tally) -> None:
    """Detections and truths of every frame (NaN where nothing was detected)."""
    arrays: dict[str, np.ndarray] = {}
    for part, tally in (("stills", stills), ("clips", clips)):
        rows = tally.dump
        nan_points, nan_q = np.full((21, 3), np.nan), np.full(HAND.n_joints, np.nan)
        arrays[f"{part}_view"] = np.array([r["view"] for r in rows])
        arrays[f"{part}_t"] = np.array([r["t"] for r in rows])
        # A still's frames share their posture's index (held stills: several rows each).
        arrays[f"{part}_posture"] = np.array([r["posture"] for r in rows], dtype=int)
        arrays[f"{part}_truth"] = np.array([r["truth"] for r in rows])
        arrays[f"{part}_world"] = np.array(
            [nan_points if r["world"] is None else r["world"] for r in rows]
        )
        arrays[f"{part}_image"] = np.array(
            [nan_points if r["image"] is None else r["image"] for r in rows]
        )
        arrays[f"{part}_q"] = np.array([nan_q if r["q"] is None else r["q"] for r in rows])
    np.savez_compressed(path, **arrays)

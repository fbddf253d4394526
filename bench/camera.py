"""Camera benchmark against ground truth: prints ONE JSON line.

The simulated hand is rendered offscreen (``app.sim.hand_camera``: MuJoCo, EGL, 640x480,
a render-only look, by default ``hand``: skin, knuckles, nails) at postures whose joint
angles are known, from views in which a person's palm faces a webcam (``--before-look``
runs every frame with a second look too, in the same run), and the real path runs on the
images: MediaPipe Hands -> ``CameraSource.handle_frame`` -> ``Pipeline`` (keypoint fit,
calibration, One-Euro filter, projection). Reported against the rendered angles:

* **stills**: the 33 Feix grasps plus a flat hand and a fist from every view, each a
  posture *held* before the camera as the live source sees it: the same image
  ``--hold-frames`` times (default 10) at 30 frames/s through MediaPipe's tracking mode
  (the first frame found by the palm detector, the later ones tracked from the last
  landmarks), the fit warm-started and the One-Euro filter running over the hold, read
  at its end (the pipeline's last output); the first frame of the hold is also scored
  (``stills_first_frame_rms_rad``: the single photo). Between postures the stage starts
  afresh (a 1 s gap) and the detector too. ``--hold-frames 1``: one photo each in
  MediaPipe's static mode, the bench before issue 19's fourth round;
* **clips**: one demonstration per task (switch, scissors, spray, pen) at 10 frames/s,
  each from one view, as a video (tracking mode, warm-started fit, One-Euro filter);
* detection rate per view and per posture class (open / half / fist: mean finger
  flexion below 0.45 rad, 0.45-1.0, above), joint-angle RMS per joint on detected
  frames: the pipeline's posture (``rms_rad``) and, measured on the same detections,
  the naive bone angles (``baseline_naive_rms_rad``, the baseline), the palm-frame
  bone angles, and the fit after a per-view two-pose (flat, fist) calibration;
* latency per frame, capture to joint angles (detection, fit, filter, projection; the
  render is the camera and is not counted), wall and CPU time, the process pinned to
  one core. Goals: RMS <= 0.15 rad, latency median <= 30 ms.

    MUJOCO_GL=egl python bench/camera.py [--quick] [--look hand|skin|stock] [--cpu N]
        [--before-look skin] [--dump RUN.npz] [--hold-frames N]
    python bench/camera.py --write-clip CLIP.avi [--demo switch-eval-0] [--view front]

Needs the ``[camera]`` extra (mediapipe, OpenCV).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's code, not an installed copy
os.environ.setdefault("MUJOCO_GL", "egl")

from app.sim.hand_camera import LOOKS, VIEWS, HandCamera, View, view_named, write_clip  # noqa: E402
from app.streams.calibration import FIST_POSTURE  # noqa: E402
from app.streams.keypoint_angles import bone_angles, naive_angles  # noqa: E402
from app.streams.keypoint_stage import (  # noqa: E402
    KeypointSettings,
    KeypointStage,
    two_pose_keypoint_calibration,
)
from app.streams.keypoints import KEYPOINT_CHANNELS, FitConfig  # noqa: E402
from app.streams.pipeline import Pipeline, PipelineOutput  # noqa: E402
from app.streams.sources.camera import CameraSource, Detection, MediaPipeHands  # noqa: E402
from app.streams.spec import parse_source_spec  # noqa: E402
from synergies.database import SynergyDatabase  # noqa: E402
from synergies.datasets.demos import load_demo  # noqa: E402
from synergies.datasets.feix import grasp_targets  # noqa: E402
from synergies.hand import HAND  # noqa: E402
from synergies.switching import SynergySwitcher  # noqa: E402

RMS_GOAL_RAD = 0.15
LATENCY_GOAL_MS = 30.0
CLIP_FPS = 10.0
CLASSES = ("open", "half", "fist")
# One demonstration per task, each seen from its own view.
CLIPS: tuple[tuple[str, str], ...] = (
    ("switch-eval-0", "front"),
    ("scissors-eval-0", "thumb-away"),
    ("spray-eval-0", "leaning"),
    ("pen-eval-0", "oblique"),
)


# The split that keeps tuning off the reported frames: fit settings were chosen on the
# "tune" half (the stills of even posture index, i.e. the flat hand and every other grasp,
# and these two clips) and are reported on both halves ("held_out": the odd stills and
# the other two clips). bench/camera_fit.py replays a --dump with other settings.
TUNE_CLIPS = ("switch-eval-0", "scissors-eval-0")
# A still is a posture held this long at a webcam's rate (chosen on the tune half: the
# stills' RMS falls over the first ~7 frames and is flat after, docs/camera.md).
HOLD_FRAMES = 10
HOLD_FPS = 30.0


def _world_only() -> KeypointStage:
    """The fit as it was before the image landmarks, with the pipeline's filter."""
    return KeypointStage(KeypointSettings(fit=replace(FitConfig(), image_weight=0.0)))


def posture_class(q: np.ndarray) -> str:
    flex = float(np.mean(q[2:]))
    return "open" if flex < 0.45 else ("half" if flex < 1.0 else "fist")


class FrameList:
    """Pre-rendered frames as a ``FrameReader`` (the render is the camera, not timed)."""

    def __init__(self, frames: list[np.ndarray], fps: float | None) -> None:
        self.fps = fps
        self._frames = frames

    def read(self) -> np.ndarray | None:
        return self._frames.pop(0) if self._frames else None

    def close(self) -> None:
        self._frames = []


class RecordingDetector:
    """The real MediaPipe detector, keeping each frame's detections for the baselines."""

    def __init__(self, inner: MediaPipeHands) -> None:
        self.inner = inner
        self.last: list[Detection] = []
        self.cpu_s = 0.0

    def restart(self, inner: MediaPipeHands) -> None:
        """A new detector (a hand coming into view: the palm detector first)."""
        self.inner.close()
        self.inner = inner

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        start = time.process_time()
        self.last = self.inner.detect(rgb)
        self.cpu_s = time.process_time() - start
        return self.last

    def close(self) -> None:
        self.inner.close()


@dataclass
class Tally:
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


def _pipeline(source: CameraSource) -> Pipeline:
    switcher = SynergySwitcher(SynergyDatabase.build_default(), "grasp", pcs=2)
    return Pipeline.for_source(source, switcher)


@dataclass
class Reading:
    """One frame's result: the pipeline's output, the world-only fit's, the detection."""

    out: PipelineOutput | None = None
    q_world: np.ndarray | None = None
    detection: Detection | None = None


def _frame(
    source: CameraSource,
    pipeline: Pipeline,
    detector: RecordingDetector,
    rgb: np.ndarray,
    t: float,
    world_only: KeypointStage,
    tally: Tally,
    row: dict,
) -> Reading:
    """One frame through the real path (its latency counted); ``world_only``: the fit as
    it was before the image landmarks (same filter), fed the same samples' world
    landmarks; ``row``: the --dump row's view, truth and posture."""
    # CPU time of the whole process (MediaPipe's graph runs on its own threads), pinned
    # to one core: what the frame costs that core, however busy the machine is.
    cpu0 = time.process_time()
    received = time.perf_counter()
    source.handle_frame(rgb, t, received)
    out = None
    samples = source.drain()
    for sample in samples:
        out = pipeline.process(sample)
    cpu = time.process_time() - cpu0
    q_world = None
    for sample in samples:
        q_world = world_only.posture(sample.values[: len(KEYPOINT_CHANNELS)], sample.t)
    index = source.choose(detector.last)
    det = None if index is None else detector.last[index]
    tally.runs += 1
    tally.runs_detected += out is not None
    tally.dump.append(
        {
            **row,
            "t": t,
            "world": None if det is None else det.world,
            "image": None if det is None else det.image,
            "q": None if out is None else out.q,
        }
    )
    if out is None:
        return Reading()
    tally.latency_ms.append(out.latency * 1e3)
    tally.cpu_ms.append(cpu * 1e3)
    tally.detect_cpu_ms.append(detector.cpu_s * 1e3)
    assert det is not None
    return Reading(out, q_world if isinstance(q_world, np.ndarray) else None, det)


def _score(reading: Reading, truth: np.ndarray, view: str, tally: Tally, split: str) -> None:
    """The errors of every method on one reading (a clip's frame, a held still's end);
    ``split``: "tune" or "held_out" (TUNE's doc)."""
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


def run_stills(
    views: list[View], postures: np.ndarray, tally: Tally, look: str, hold: int = HOLD_FRAMES
) -> None:
    """Each posture held ``hold`` frames (the module doc); 1: one static photo."""
    spec = parse_source_spec("video:stills")
    video = hold > 1
    # 1 s between postures (past RESET_AFTER_S): the stage starts afresh for each.
    spacing = 1.0 + (hold - 1) / HOLD_FPS
    with HandCamera(look=look) as cam:
        for view in views:
            detector = RecordingDetector(MediaPipeHands(spec, video=video))
            source = CameraSource(f"stills:{view.name}", FrameList([], None), detector)
            pipeline = _pipeline(source)
            world_only = _world_only()
            fitted: list[tuple[np.ndarray, np.ndarray | None]] = []
            for i, q in enumerate(postures):
                rgb = cam.render(q, view)
                split = "tune" if i % 2 == 0 else "held_out"
                if video and i:
                    detector.restart(MediaPipeHands(spec, video=True))
                row = {"view": view.name, "truth": q, "posture": i}
                last = Reading()
                for k in range(hold):
                    got = _frame(
                        source,
                        pipeline,
                        detector,
                        rgb,
                        i * spacing + k / HOLD_FPS,
                        world_only,
                        tally,
                        row,
                    )
                    if k == 0 and got.out is not None:
                        tally.add("first_frame", got.out.q - q)
                    # A frame without the hand: the live hand holds the last posture.
                    last = got if got.out is not None else last
                _score(last, q, view.name, tally, split)
                fitted.append((q, None if last.out is None else last.out.q))
            _calibrated(fitted, tally)
            source.close()


def _calibrated(fitted: list[tuple[np.ndarray, np.ndarray | None]], tally: Tally) -> None:
    """The per-view two-pose calibration from the flat hand and the fist (the first two
    stills), applied to the rest of that view's fits."""
    (_, flat), (_, fist) = fitted[0], fitted[1]
    if flat is None or fist is None:
        return
    calibration = two_pose_keypoint_calibration(flat, fist)
    for truth, q in fitted[2:]:
        if q is not None:
            tally.add("calibrated", calibration.apply(q) - truth)


def run_clips(clips: list[tuple[str, View]], frames_per_clip: int | None, tally: Tally, look: str):
    spec = parse_source_spec("video:clip")
    with HandCamera(look=look) as cam:
        for demo_name, view in clips:
            demo = load_demo(demo_name)
            step = max(1, round((len(demo.t) - 1) / demo.duration / CLIP_FPS))
            postures = demo.postures[::step][:frames_per_clip]
            frames = [cam.render(q, view) for q in postures]
            detector = RecordingDetector(MediaPipeHands(spec, video=True))
            source = CameraSource(f"clip:{demo_name}", FrameList([], CLIP_FPS), detector)
            pipeline = _pipeline(source)
            world_only = _world_only()
            split = "tune" if demo_name in TUNE_CLIPS else "held_out"
            for i, (rgb, q) in enumerate(zip(frames, postures, strict=True)):
                row = {"view": view.name, "truth": q, "posture": -1}
                got = _frame(source, pipeline, detector, rgb, i / CLIP_FPS, world_only, tally, row)
                _score(got, q, view.name, tally, split)
            source.close()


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


def summarize(stills: Tally, clips: Tally, seconds: float, args: argparse.Namespace) -> dict:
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
            "fps": HOLD_FPS if args.hold_frames > 1 else None,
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a few frames (the test's run)")
    parser.add_argument("--look", default="hand", choices=LOOKS)
    parser.add_argument(
        "--before-look",
        choices=LOOKS,
        help="also run every frame with this look, reported under 'before' (same run)",
    )
    parser.add_argument("--cpu", type=int, default=0, help="the one core to run on")
    parser.add_argument("--views", help="comma-separated view names (default: all)")
    parser.add_argument("--no-clips", action="store_true")
    parser.add_argument(
        "--hold-frames",
        type=int,
        default=HOLD_FRAMES,
        choices=range(1, 31),
        metavar="N",
        help=f"frames each still is held, tracking mode (1: one static photo; {HOLD_FRAMES})",
    )
    parser.add_argument("--dump", metavar="NPZ", help="save every frame's detection and truth")
    parser.add_argument("--write-clip", metavar="PATH", help="write a rendered clip and exit")
    parser.add_argument("--demo", default="switch-eval-0", help="the clip's demonstration")
    parser.add_argument("--view", default="front", help="the clip's view")
    parser.add_argument("--fps", type=float, default=30.0, help="the clip's frame rate")
    parser.add_argument("--frames", type=int, help="at most this many frames in the clip")
    args = parser.parse_args(argv)
    if args.write_clip:
        demo = load_demo(args.demo)
        step = max(1, round(len(demo.t) / demo.duration / args.fps))
        n = write_clip(
            args.write_clip,
            demo.postures[::step][: args.frames],
            view_named(args.view),
            args.fps,
            look=args.look,
        )
        print(
            json.dumps(
                {
                    "clip": args.write_clip,
                    "frames": n,
                    "fps": args.fps,
                    "demo": args.demo,
                    "view": args.view,
                }
            )
        )
        return 0
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.cpu})
    views = [view_named(v) for v in args.views.split(",")] if args.views else list(VIEWS)
    postures = np.vstack([HAND.flat_posture(), FIST_POSTURE, grasp_targets()])
    clips = [(demo, view_named(view)) for demo, view in CLIPS]
    frames_per_clip = None
    if args.quick:
        views, postures, clips, frames_per_clip = views[:1], postures[:4], clips[:1], 8

    def run(look: str) -> tuple[Tally, Tally, float]:
        start = time.perf_counter()
        stills, clip_tally = Tally(), Tally()
        run_stills(views, postures, stills, look, args.hold_frames)
        if not args.no_clips:
            run_clips(clips, frames_per_clip, clip_tally, look)
        return stills, clip_tally, time.perf_counter() - start

    before = None
    if args.before_look:
        b_stills, b_clips, b_seconds = run(args.before_look)
        before = _brief(summarize(b_stills, b_clips, b_seconds, args), args.before_look)
        if args.dump:
            _save_dump(args.dump.replace(".npz", f"-{args.before_look}.npz"), b_stills, b_clips)
    stills, clip_tally, seconds = run(args.look)
    summary = summarize(stills, clip_tally, seconds, args)
    if before is not None:
        summary["before"] = before
    print(json.dumps(summary))
    if args.dump:
        _save_dump(args.dump, stills, clip_tally)
    return 0


def _brief(summary: dict, look: str) -> dict:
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


def _save_dump(path: str, stills: Tally, clips: Tally) -> None:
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


if __name__ == "__main__":
    sys.exit(main())

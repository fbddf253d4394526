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

Needs the ``[camera]`` extra (mediapipe, OpenCV). The tally, scoring and the JSON summary
are in ``bench/camera_report.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # this checkout's code, not an installed copy
os.environ.setdefault("MUJOCO_GL", "egl")

from camera_report import (  # noqa: E402
    Reading,
    Tally,
    brief,
    calibrated,
    save_dump,
    score,
    summarize,
)

from app.sim.hand_camera import LOOKS, VIEWS, HandCamera, View, view_named, write_clip  # noqa: E402
from app.streams.calibration import FIST_POSTURE  # noqa: E402
from app.streams.keypoint_stage import KeypointSettings, KeypointStage  # noqa: E402
from app.streams.keypoints import KEYPOINT_CHANNELS, FitConfig  # noqa: E402
from app.streams.pipeline import Pipeline  # noqa: E402
from app.streams.sources.camera import CameraSource, Detection, MediaPipeHands  # noqa: E402
from app.streams.spec import parse_source_spec  # noqa: E402
from synergies.database import SynergyDatabase  # noqa: E402
from synergies.datasets.demos import load_demo  # noqa: E402
from synergies.datasets.feix import grasp_targets  # noqa: E402
from synergies.hand import HAND  # noqa: E402
from synergies.switching import SynergySwitcher  # noqa: E402

CLIP_FPS = 10.0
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


def _pipeline(source: CameraSource) -> Pipeline:
    switcher = SynergySwitcher(SynergyDatabase.build_default(), "grasp", pcs=2)
    return Pipeline.for_source(source, switcher)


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
                score(last, q, view.name, tally, split)
                fitted.append((q, None if last.out is None else last.out.q))
            calibrated(fitted, tally)
            source.close()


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
                score(got, q, view.name, tally, split)
            source.close()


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
        before = brief(summarize(b_stills, b_clips, b_seconds, args, HOLD_FPS), args.before_look)
        if args.dump:
            save_dump(args.dump.replace(".npz", f"-{args.before_look}.npz"), b_stills, b_clips)
    stills, clip_tally, seconds = run(args.look)
    summary = summarize(stills, clip_tally, seconds, args, HOLD_FPS)
    if before is not None:
        summary["before"] = before
    print(json.dumps(summary))
    if args.dump:
        save_dump(args.dump, stills, clip_tally)
    return 0


if __name__ == "__main__":
    sys.exit(main())

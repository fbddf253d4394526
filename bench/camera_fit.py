"""Fit variants on a saved benchmark run: prints ONE JSON line per variant.

``bench/camera.py --dump RUN.npz`` keeps every frame's MediaPipe landmarks (world and
image) and the rendered angles; this replays them through ``KeypointStage`` (the real
fit, calibration and One-Euro filter, as the pipeline runs it: stills 1 s apart and so
each a fresh start, a held still's frames at 30 frames/s, warm-started and filtered,
scored at the hold's last output; clips at 10 frames/s) with other fit settings, so a
setting can be chosen without running MediaPipe again. The frames are split so nothing is tuned on
what is reported: **tune** = the stills of even posture index (the flat hand, every
other grasp) and the clips of ``switch`` (front) and ``scissors`` (thumb-away);
**held out** = the odd stills and the ``spray`` (leaning) and ``pen`` (oblique) clips.

    python bench/camera_fit.py RUN.npz [--fov 45] [--image-weight 1] [--world-only] ...
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.sim.hand_camera import HEIGHT, WIDTH  # noqa: E402
from app.streams.keypoint_image import image_landmarks  # noqa: E402
from app.streams.keypoint_stage import KeypointSettings, KeypointStage  # noqa: E402
from app.streams.keypoints import FitConfig  # noqa: E402
from synergies.hand import HAND  # noqa: E402

TUNE_CLIP_VIEWS = ("front", "thumb-away")  # switch, scissors (bench/camera.py's CLIPS)


def _values(world: np.ndarray, image: np.ndarray, with_image: bool) -> np.ndarray:
    if not with_image:
        return world.reshape(-1)
    return np.concatenate([world.reshape(-1), image_landmarks(image, WIDTH, HEIGHT).reshape(-1)])


def replay(
    run: dict[str, np.ndarray],
    settings: KeypointSettings,
    with_image: bool,
) -> dict:
    errors: dict[str, list[np.ndarray]] = {"tune": [], "held_out": []}
    parts: dict[str, list[np.ndarray]] = {"stills": [], "clips": []}
    per_view: dict[str, list[np.ndarray]] = {}

    def score(part: str, view: str, split: str, err: np.ndarray | None) -> None:
        if err is not None:
            errors[split].append(err)
            parts[part].append(err)
            per_view.setdefault(view, []).append(err)

    for part in ("stills", "clips"):
        views, ts = run[f"{part}_view"], run[f"{part}_t"]
        truths, worlds, images = run[f"{part}_truth"], run[f"{part}_world"], run[f"{part}_image"]
        # A dump from before the held stills: one row per still, t its posture's index.
        default = np.rint(ts).astype(int) if part == "stills" else np.full(len(ts), -1)
        postures = run.get(f"{part}_posture", default)
        stage: KeypointStage | None = None
        last_view = None
        held: tuple[str, int] | None = None  # the still being held, its last error
        held_err: np.ndarray | None = None
        rows = zip(views, ts, truths, worlds, images, postures, strict=True)
        for view, t, truth, world, image, posture in rows:
            if view != last_view:
                stage, last_view = KeypointStage(settings), view
            if held is not None and held != (str(view), int(posture)):
                score(part, held[0], "tune" if held[1] % 2 == 0 else "held_out", held_err)
                held, held_err = None, None
            if part == "stills":
                held = (str(view), int(posture))
            if not np.all(np.isfinite(world)):
                continue
            assert stage is not None
            q = stage.posture(_values(world, image, with_image), float(t))
            if not isinstance(q, np.ndarray):
                continue
            if part == "stills":
                held_err = q - truth  # read at the hold's end (its last output)
            else:
                split = "tune" if view in TUNE_CLIP_VIEWS else "held_out"
                score(part, str(view), split, q - truth)
        if held is not None:
            score(part, held[0], "tune" if held[1] % 2 == 0 else "held_out", held_err)

    def rms(e: list[np.ndarray]) -> float:
        return round(float(np.sqrt(np.mean(np.square(e)))), 4)

    everything = parts["stills"] + parts["clips"]
    return {
        "all": rms(everything),
        "stills": rms(parts["stills"]),
        "clips": rms(parts["clips"]),
        "tune": rms(errors["tune"]),
        "held_out": rms(errors["held_out"]),
        "frames": len(everything),
        "per_joint": {
            j: round(float(v), 3)
            for j, v in zip(HAND.joints, np.sqrt(np.mean(np.square(everything), 0)), strict=True)
        },
        "per_view": {k: rms(v) for k, v in per_view.items()},
        "mean_error": {
            j: round(float(v), 3) for j, v in zip(HAND.joints, np.mean(everything, 0), strict=True)
        },
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a bench/camera.py --dump file")
    parser.add_argument("--world-only", action="store_true", help="ignore the image landmarks")
    parser.add_argument("--fov", type=float, default=FitConfig.fov_deg)
    parser.add_argument("--image-weight", type=float, default=FitConfig.image_weight)
    parser.add_argument("--depth-weight", type=float, default=FitConfig.depth_weight)
    parser.add_argument("--wrist-weight", type=float, default=FitConfig.wrist_weight)
    parser.add_argument("--image-depth-weight", type=float, default=FitConfig.image_depth_weight)
    parser.add_argument("--blend", type=float, default=FitConfig.image_depth_blend)
    parser.add_argument("--no-filter", action="store_true")
    args = parser.parse_args(argv)
    with np.load(args.run) as data:
        run = {k: data[k] for k in data.files}
    fit = FitConfig(
        depth_weight=args.depth_weight,
        wrist_weight=args.wrist_weight,
        image_weight=args.image_weight,
        fov_deg=args.fov,
        image_depth_weight=args.image_depth_weight,
        image_depth_blend=args.blend,
    )
    settings = KeypointSettings(fit=fit, min_cutoff_hz=None if args.no_filter else 1.5)
    result = replay(run, settings, not args.world_only)
    print(json.dumps({"settings": {k: v for k, v in vars(args).items() if k != "run"}, **result}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

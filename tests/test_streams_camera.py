"""The camera source without MediaPipe: spec parsing, dropouts and a second hand with a
scripted detector on the source's real reader thread, the preview, the one-line errors
(``fdms`` processes), and keypoints recorded on their own channel and replayed."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.streams.base import Sample
from app.streams.keypoint_image import IMAGE_CHANNELS, camera_image, focal
from app.streams.keypoints import KEYPOINT_CHANNELS, hand_keypoints
from app.streams.pipeline import Pipeline
from app.streams.registry import available_kinds
from app.streams.sources.camera import (
    PREVIEW_HEIGHT,
    CameraSource,
    Detection,
    camera_settings,
    draw_preview,
)
from app.streams.spec import SourceSpecError, parse_source_spec
from synergies.database import SynergyDatabase
from synergies.datasets.feix import grasp_targets
from synergies.hand import HAND
from synergies.switching import SynergySwitcher

ROOT = Path(__file__).resolve().parents[1]
GRASPS = grasp_targets()


def _have_camera_extra() -> bool:
    try:
        import cv2  # noqa: F401
        import mediapipe  # noqa: F401
    except ImportError:
        return False
    return True


class Frames:
    """A finite list of frames as the source's reader (a video's fps)."""

    def __init__(self, n: int, fps: float | None = 30.0) -> None:
        self.fps = fps
        self.left = n
        self.closed = False

    def read(self) -> np.ndarray | None:
        if self.left <= 0:
            return None
        self.left -= 1
        return np.full((48, 64, 3), 90, dtype=np.uint8)

    def close(self) -> None:
        self.closed = True


# The hand's frame (x radial, y dorsal, z distal) seen palm first, fingers up.
PALM_TO_CAMERA = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def detection(q: np.ndarray, wrist_x: float, score: float = 0.9) -> Detection:
    """What a detector reports for the hand at ``q`` 40 cm before a 50 deg camera, its
    wrist at ``wrist_x`` (a fraction of the 64 x 48 frame's width): world landmarks
    centred, image landmarks the pinhole's (as MediaPipe gives them)."""
    f = focal(50.0)
    camera = hand_keypoints(q) @ PALM_TO_CAMERA.T
    camera += np.array([(wrist_x - 0.5) * 4 / 3 * 0.4 / f, 0.07, 0.4])
    image = camera_image(camera, f)
    image = np.column_stack([image[:, 0] * 3 / 4 + 0.5, image[:, 1] + 0.5, image[:, 2] * 3 / 4])
    return Detection(camera - camera.mean(axis=0), image, score, "Left")


class Script:
    """Detections per frame from a list: [] no hand, [d] one, [d1, d2] two."""

    def __init__(self, frames: list[list[Detection]]) -> None:
        self.frames = frames
        self.i = 0
        self.closed = False

    def detect(self, rgb: np.ndarray) -> list[Detection]:
        out = self.frames[self.i % len(self.frames)]
        self.i += 1
        return out

    def close(self) -> None:
        self.closed = True


def _pipeline(source: CameraSource) -> Pipeline:
    switcher = SynergySwitcher(SynergyDatabase.build_default(), "grasp", pcs=2)
    return Pipeline.for_source(source, switcher)


def test_camera_and_video_specs() -> None:
    assert parse_source_spec("camera").target == "0"
    spec = parse_source_spec("camera:2?hand=left&model=0&hands=2")
    assert (spec.kind, spec.target) == ("camera", "2")
    settings, options = camera_settings(spec)
    assert settings.hand == "left" and options.model == 0 and options.max_hands == 2
    assert parse_source_spec("video:clips/a b.avi?realtime=0").target == "clips/a b.avi"
    assert {"camera", "video"} <= set(available_kinds())
    for bad, message in (
        ("camera:x", "bad camera index"),
        ("camera:99", "bad camera index"),
        ("camera:0?zoom=2", "unknown option 'zoom'"),
        ("video:", "missing argument"),
    ):
        with pytest.raises(SourceSpecError, match=message):
            parse_source_spec(bad)
    with pytest.raises(SourceSpecError, match="valid: right, left"):
        camera_settings(parse_source_spec("camera:0?hand=both"))
    with pytest.raises(SourceSpecError, match="valid: 1, 2"):
        camera_settings(parse_source_spec("camera:0?hands=3"))
    # The field of view the image fit assumes (default 50 deg).
    assert camera_settings(parse_source_spec("camera:0"))[0].fit.fov_deg == 50.0
    assert camera_settings(parse_source_spec("video:a.avi?fov=62"))[0].fit.fov_deg == 62.0
    with pytest.raises(SourceSpecError, match="out of range"):
        camera_settings(parse_source_spec("camera:0?fov=5"))


def test_dropouts_hold_the_posture_and_are_counted() -> None:
    q = GRASPS[4]
    script = Script([[detection(q, 0.5)]] * 5 + [[]] * 4 + [[detection(GRASPS[9], 0.5)]] * 3)
    reader = Frames(12)
    source = CameraSource("video:test", reader, script, realtime=False, finite=True)
    pipeline = _pipeline(source)
    source.start()
    outputs = []
    while not source.finished:
        sample = source.read(timeout=0.1)
        if sample is not None:
            out = pipeline.process(sample)
            assert out is not None
            outputs.append(out)
    stats = source.stats()
    assert stats.dropped == {"no_hand": 4}
    assert stats.received == 12 and len(outputs) == 8
    assert source.no_hand_frames == 4
    # Frame times are the clip's clock: the four frames without a hand left a gap.
    times = [o.t for o in outputs]
    np.testing.assert_allclose(np.diff(times)[4], 5 / 30)
    np.testing.assert_allclose(outputs[4].q, q, atol=1e-3)  # held until the hand came back
    source.close()
    assert script.closed and reader.closed


def test_a_second_hand_is_ignored_and_named_in_the_status() -> None:
    mine, other = GRASPS[2], GRASPS[20]
    frames = [[detection(mine, 0.3)]]
    # The other hand comes in on the right and is more confident: still not followed.
    frames += [[detection(other, 0.75, score=0.99), detection(mine, 0.32, score=0.7)]] * 3
    source = CameraSource("camera:0", Frames(4, None), Script(frames), realtime=True)
    pipeline = _pipeline(source)
    rgb = np.zeros((48, 64, 3), dtype=np.uint8)
    for i in range(4):
        source.handle_frame(rgb, float(i), 0.0)
    assert source.ignored_hand_frames == 3
    status = source.stats().status
    assert "2 hands in view" in status and "ignoring the other" in status
    assert "on the left" in status
    postures = [pipeline.process(s).q for s in source.drain()]  # type: ignore[union-attr]
    for q in postures:
        np.testing.assert_allclose(q, mine, atol=2e-3)
    source.close()


def test_preview_draws_the_followed_hand_small() -> None:
    rgb = np.zeros((480, 640, 3), dtype=np.uint8)
    det = detection(HAND.flat_posture(), 0.5)
    image = draw_preview(rgb, [det], 0)
    assert image.shape == (PREVIEW_HEIGHT, 240, 3)
    green = (image[:, :, 1] > 200) & (image[:, :, 0] < 100)
    assert green.sum() > 200  # the bones
    source = CameraSource("camera:0", Frames(1, None), Script([[det]]))
    assert source.preview is None
    source.handle_frame(rgb, 0.0, 0.0)
    preview = source.preview
    assert preview is not None and preview.confidence == pytest.approx(0.9) and preview.hands == 1


def _fdms(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_no_camera_is_one_line_exit_1() -> None:
    for command in (
        ["project", "--source", "camera:63"],
        ["serve", "--source", "camera:63", "--port", "0"],
    ):
        done = _fdms(*command)
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 1, done.stderr
        assert len(lines) == 1, done.stderr
        assert lines[0].startswith(f"fdms {command[0]}: error: camera:63: ")
        hint = "no camera" if _have_camera_extra() else "[camera]"
        assert hint in lines[0]


def test_a_missing_extra_is_named(tmp_path: Path) -> None:
    """With mediapipe unimportable the camera names the extra to install (CI's case)."""
    blocker = tmp_path / "mediapipe"
    blocker.mkdir()
    (blocker / "__init__.py").write_text("raise ImportError('blocked for the test')\n")
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", "project", "--source", "camera:0"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**__import__("os").environ, "PYTHONPATH": f"{tmp_path}:{ROOT}"},
        timeout=120,
    )
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 1 and len(lines) == 1, done.stderr
    assert "is not installed; pip install -e '.[camera]'" in lines[0]


def test_a_video_that_is_not_there_or_not_a_video(tmp_path: Path) -> None:
    done = _fdms("project", "--source", f"video:{tmp_path / 'none.avi'}")
    assert done.returncode == 2 and "no such video file" in done.stderr
    text = tmp_path / "notes.avi"
    text.write_text("not a video")
    done = _fdms("project", "--source", f"video:{text}")
    assert done.returncode in (1, 2) and len(done.stderr.strip().splitlines()) == 1
    hint = "not a video" if _have_camera_extra() else "[camera]"
    assert hint in done.stderr


class WorldOnlySource(CameraSource):
    """The camera source as it was before the image fit: world landmarks only."""

    def _emit(self, sample: Sample) -> bool:
        n = len(KEYPOINT_CHANNELS)
        return super()._emit(replace(sample, values=sample.values[:n], names=KEYPOINT_CHANNELS))


@pytest.mark.parametrize("with_image", [True, False], ids=["world+image", "older-world-only"])
def test_keypoints_are_recorded_on_their_channel_and_replay_re_retargets(
    tmp_path: Path, with_image: bool
) -> None:
    """Both landmark sets are recorded and a replay fits them again the same way; a
    recording made before the image fit (world landmarks only) replays with the
    world-only fit."""
    from app.mcapfile.reader import load_recording
    from app.mcapfile.schemas import CAMERA_KEYPOINTS, GLOVE_RAW
    from app.recording.recorder import Recorder
    from app.streams.sources.recording import ReplaySource

    postures = [GRASPS[i] for i in (0, 5, 10, 15, 20)]
    source = (CameraSource if with_image else WorldOnlySource)(
        "video:test",
        Frames(len(postures)),
        Script([[detection(q, 0.5, score=0.8)] for q in postures]),
        realtime=False,
        finite=True,
    )
    pipeline = _pipeline(source)
    recorder = Recorder()
    path = recorder.start(tmp_path / "cam.mcap")
    for i in range(len(postures)):
        source.handle_frame(np.zeros((48, 64, 3), dtype=np.uint8), i / 30, 0.0)
    live = recorder.process(pipeline, source)
    recorder.stop()
    source.close()
    recording = load_recording(path)
    assert GLOVE_RAW not in recording.channels or not len(recording.channels[GLOVE_RAW])
    messages = recording[CAMERA_KEYPOINTS].messages
    assert len(messages) == len(postures)
    names = KEYPOINT_CHANNELS + IMAGE_CHANNELS if with_image else KEYPOINT_CHANNELS
    assert messages[0]["name"] == list(names) and messages[0]["confidence"] == 0.8
    assert messages[0]["kind"] == "keypoints" and len(messages[0]["position"]) == len(names)
    np.testing.assert_allclose(live[0].q, postures[0], atol=0.02)  # exact landmarks
    assert "keypoints.yaml" in recording.attachments
    replay = ReplaySource(path, speed=4.0)
    replayed = Pipeline.for_source(
        replay, SynergySwitcher(SynergyDatabase.build_default(), "grasp", pcs=2)
    )
    replay.start()
    assert replay.wait_until(lambda: replay.finished or replay.stats().queued == len(postures), 30)
    again = [replayed.process(s) for s in replay.drain()]
    replay.close()
    assert len(again) == len(live)
    for a, b in zip(again, live, strict=True):
        assert a is not None
        np.testing.assert_allclose(a.q, b.q, atol=1e-9)


def test_a_tab_plays_videos_only_from_the_recordings_directory(tmp_path: Path) -> None:
    from app.dashboard.opener import OutsideRecordingsError, tab_source

    inside = tmp_path / "recordings"
    inside.mkdir()
    (inside / "clip.avi").write_bytes(b"x")
    assert tab_source(f"video:{inside / 'clip.avi'}", [inside]).kind == "video"
    for path in ("/etc/passwd", f"{inside}/../x.avi"):
        with pytest.raises(OutsideRecordingsError, match="outside the recordings directory"):
            tab_source(f"video:{path}", [inside])
    assert tab_source("camera:0", [inside]).kind == "camera"
    # A calibration file is read too (its YAML errors would echo its lines): same rule.
    with pytest.raises(OutsideRecordingsError, match="'/etc/shadow' is outside"):
        tab_source("camera:0?calibration=/etc/shadow", [inside])
    (inside / "cal.yaml").write_text("kind: keypoints\n")
    spec = tab_source(f"video:{inside / 'clip.avi'}?calibration={inside / 'cal.yaml'}", [inside])
    assert spec.options["calibration"].endswith("cal.yaml")

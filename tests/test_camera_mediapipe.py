"""The camera source end to end with the real MediaPipe, on clips the project renders.

Needs the ``[camera]`` extra (mediapipe 0.10.14, OpenCV) and skips with that reason
where it is not installed. The clip is the simulated hand rendered offscreen
(``bench/camera.py --write-clip``, MuJoCo with EGL): nothing is downloaded.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _missing_extra() -> str | None:
    for module in ("mediapipe", "cv2"):
        try:
            __import__(module)
        except ImportError:
            return module
    return None


_MISSING = _missing_extra()
pytestmark = [
    pytest.mark.camera,
    pytest.mark.skipif(
        _MISSING is not None,
        reason=f"needs the [camera] extra ({_MISSING} is not installed): "
        "pip install -e '.[camera]'",
    ),
]
ENV = {**os.environ, "MUJOCO_GL": "egl"}
CLIP_FRAMES = 40


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, env=ENV, timeout=900
    )


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The switch demonstration's grasp, rendered from the front at 10 frames/s."""
    path = tmp_path_factory.mktemp("clips") / "switch.avi"
    done = _run(
        "bench/camera.py",
        "--write-clip",
        str(path),
        "--demo",
        "switch-eval-0",
        "--view",
        "oblique",
        "--fps",
        "10",
        "--frames",
        str(CLIP_FRAMES),
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["frames"] == CLIP_FRAMES
    return path


def _json_lines(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def test_project_prints_joint_lines_for_a_rendered_clip(clip: Path) -> None:
    done = _run("-m", "app.cli", "project", "--source", f"video:{clip}?realtime=0")
    assert done.returncode == 0, done.stderr
    lines = _json_lines(done.stdout)
    summary = lines[-1]["summary"]
    targets = [line for line in lines if "target" in line]
    assert summary["received"] == CLIP_FRAMES
    # The hand is in view in every frame of this clip: (almost) every frame is a target.
    assert summary["accepted"] == len(targets) >= CLIP_FRAMES - 2
    assert set(targets[0]["target"]) >= {"thumb_rot", "index_mcp", "pinky_pip"}
    # The clip closes the hand on the switch's handle: the index ends more flexed.
    assert targets[-1]["target"]["index_mcp"] > targets[0]["target"]["index_mcp"] + 0.3


def test_record_keeps_the_keypoints_and_a_replay_retargets_them(clip: Path, tmp_path: Path) -> None:
    out = tmp_path / "cam.mcap"
    done = _run("-m", "app.cli", "record", "--source", f"video:{clip}?realtime=0", "-o", str(out))
    assert done.returncode == 0, done.stderr
    sys.path.insert(0, str(ROOT))
    from app.mcapfile.reader import load_recording
    from app.mcapfile.schemas import CAMERA_KEYPOINTS, HAND_POSTURE

    recording = load_recording(out)
    keypoints = recording[CAMERA_KEYPOINTS].messages
    assert len(keypoints) >= CLIP_FRAMES - 2
    assert all(0.0 < m["confidence"] <= 1.0 for m in keypoints)
    assert "keypoints.yaml" in recording.attachments
    recorded = recording[HAND_POSTURE]["position"]
    replay = _run(
        "-m", "app.cli", "project", "--source", f"recording:{out}?speed=4", "--synergy", "grasp"
    )
    assert replay.returncode == 0, replay.stderr
    summary = _json_lines(replay.stdout)[-1]["summary"]
    assert summary["accepted"] == len(recorded) == len(keypoints)


def test_bench_runs_the_real_pipeline_on_rendered_postures(tmp_path: Path) -> None:
    dump = tmp_path / "run.npz"
    done = _run("bench/camera.py", "--quick", "--dump", str(dump))
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["frames"] == 12 and result["detected"] >= 10
    assert result["rms_rad"]["all"] < 0.5
    assert set(result["rms_rad"]["per_joint"]) >= {"thumb_rot", "pinky_pip"}
    assert result["baseline_naive_rms_rad"]["frames"] == result["rms_rad"]["frames"]
    assert result["latency_ms"]["cpu_median"] > 0
    # Each of the 4 stills held 10 frames, each frame timed; the first frames scored too.
    assert result["stills_hold"]["frames_run"] == 40
    assert result["stills_first_frame_rms_rad"]["frames"] >= 3
    # The dump replays through the same stage to the bench's own figures (held stills
    # scored at their last output).
    replay = _run("bench/camera_fit.py", str(dump))
    assert replay.returncode == 0, replay.stderr
    replayed = json.loads(replay.stdout)
    assert replayed["frames"] == result["rms_rad"]["frames"]
    assert replayed["all"] == result["rms_rad"]["all"]
    assert replayed["stills"] == result["stills_rms_rad"]["all"]


@pytest.fixture()
def camera_dashboard(clip: Path) -> Iterator[object]:
    sys.path.insert(0, str(ROOT))
    os.environ.setdefault("MUJOCO_GL", "egl")
    from app.dashboard.app import Dashboard
    from app.dashboard.config import DashboardConfig

    app = Dashboard(DashboardConfig(port=0, scene="bare", source=f"video:{clip}?loop=1"))
    app.start()
    try:
        yield app
    finally:
        app.stop()


@pytest.mark.browser
def test_dashboard_shows_the_camera_image_and_the_score(camera_dashboard: object) -> None:
    from playwright.sync_api import sync_playwright

    from app.dashboard.headless import launch_chromium_context

    port = camera_dashboard.server.get_port()  # type: ignore[attr-defined]
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
        context = launch_chromium_context(pw, profile, 800, 900)
        context.set_default_timeout(120_000)
        page = context.new_page()
        page.goto(f"http://127.0.0.1:{port}")
        page.get_by_role("tab", name="Source", exact=True).click()  # the Source panel's tab
        page.get_by_text("Camera: hand found, score").first.wait_for()
        # The frame itself: an <img> of the preview's size, with the drawn landmarks.
        page.wait_for_function(
            "() => [...document.images].some(i => i.naturalHeight === 180 && i.naturalWidth === 240)"
        )
        context.close()


def test_calibrate_a_camera_from_a_flat_hand_and_a_fist(tmp_path: Path) -> None:
    clip = tmp_path / "flat-fist.avi"
    script = (
        "import numpy as np, sys\n"
        "from app.sim.hand_camera import write_clip, view_named\n"
        "from app.streams.calibration import FIST_POSTURE\n"
        "q = np.vstack([np.zeros((15, 10)), np.tile(FIST_POSTURE, (15, 1))])\n"
        "write_clip(sys.argv[1], q, view_named('thumb-away'), 10.0)\n"
    )
    done = _run("-c", script, str(clip))
    assert done.returncode == 0, done.stderr
    out = tmp_path / "camera-cal.yaml"
    done = _run(
        "-m", "app.cli", "calibrate", "--source", f"video:{clip}", "--no-prompt",
        "--seconds", "1", "--settle", "0.2", "-o", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "camera calibration of video:" in done.stdout
    sys.path.insert(0, str(ROOT))
    from app.streams.keypoint_stage import MAX_GAIN, MIN_GAIN, KeypointSettings

    settings = KeypointSettings.load(out)
    assert not settings.calibration.is_identity
    assert ((settings.calibration.gain >= MIN_GAIN) & (settings.calibration.gain <= MAX_GAIN)).all()
    # The file is what the camera source reads back.
    done = _run(
        "-m", "app.cli", "project", "--source", f"video:{clip}?realtime=0&calibration={out}"
    )
    assert done.returncode == 0, done.stderr
    assert _json_lines(done.stdout)[-1]["summary"]["accepted"] > 20

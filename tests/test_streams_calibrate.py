"""``fdms calibrate`` end to end with the synthetic glove (whose true calibration is
known), the written file in ``fdms project --calibration``, the thumb fit, and the
one-line exit-2 errors that write nothing."""

from __future__ import annotations

import io
import json
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from app import cli
from app.streams.calibrate_session import (
    FIST,
    FLAT,
    THUMB_POSES_FILE,
    capture_pose,
    load_thumb_poses,
)
from app.streams.calibration import Calibration, reference_angles
from app.streams.jointstate import encode_jointstate
from app.streams.registry import open_source
from app.streams.retarget import THUMB_JOINTS, RetargetMap
from app.streams.sources.synthetic import SyntheticConfig, SyntheticGlove
from synergies.errors import FdmsError
from synergies.glove import GLOVE_22, glove_layout
from synergies.hand import HAND

CALIBRATE = "app.commands.calibrate"
WAIT = 60.0
SEED = 5
# The glove's 8-bit counts step by 1/254 and carry noise of std 0.002; averaged over a
# pose the readings are good to about 1e-3, so the angles to a few milliradians.
ANGLE_TOL = 0.02


@pytest.fixture
def fdms(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> Callable:
    """Run ``fdms ARGS`` in process through the real dispatcher -> (rc, stdout, stderr)."""
    if CALIBRATE not in cli.COMMAND_MODULES:  # until the lead registers the command
        monkeypatch.setattr(cli, "COMMAND_MODULES", (*cli.COMMAND_MODULES, CALIBRATE))

    def run(*args: str, stdin: str | None = None) -> tuple[int, str, str]:
        if stdin is not None:
            monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
        rc = cli.main(["calibrate", *args])
        out, err = capsys.readouterr()
        return rc, out, err

    return run


def synthetic(**options: object) -> str:
    opts = {"realtime": 0, "seed": SEED, **options}
    return "synthetic?" + "&".join(f"{k}={v}" for k, v in opts.items())


def true_calibration(sensors: int) -> Calibration:
    glove = SyntheticGlove(SyntheticConfig(sensors=sensors, seed=SEED))  # never started
    return glove.calibration


@pytest.mark.parametrize("sensors", [22, 18])
def test_calibrate_recovers_the_synthetic_gloves_calibration(fdms, tmp_path, sensors):
    out = tmp_path / "cal.yaml"
    rc, stdout, stderr = fdms(
        "--source", synthetic(), "--sensors", str(sensors), "--seconds", "2", "--no-prompt",
        "-o", str(out),
    )  # fmt: skip
    assert rc == 0, stderr
    cal, truth = Calibration.load(out), true_calibration(sensors)
    assert cal.sensors == truth.sensors == glove_layout(sensors)
    flat, fist = reference_angles(cal.sensors)
    moved = np.abs(fist - flat) > 0
    # flexion sensors: the two poses give gain and offset
    assert np.allclose(cal.gain[moved], truth.gain[moved], rtol=0.02)
    readings = np.linspace(truth.inverse(flat), truth.inverse(fist), 11)
    assert np.abs(cal.apply(readings) - truth.apply(readings))[:, moved].max() < ANGLE_TOL
    # the others keep the standard gain and read their flat-hand angle at the flat hand
    assert np.array_equal(cal.gain[~moved], Calibration.default(sensors).gain[~moved])
    flat_reading = truth.inverse(flat)
    assert np.abs(cal.apply(flat_reading) - flat)[~moved].max() < ANGLE_TOL
    # the summary: samples used per pose, gain and offset per sensor
    assert "FLAT hand" in stdout and "FIST" in stdout and f"wrote {out}" in stdout
    for s in cal.sensors:
        assert any(line.split()[:1] == [s] for line in stdout.splitlines())
    assert "[1/2] hold FLAT hand" in stderr and "[2/2] hold FIST" in stderr
    assert "samples used" in stderr


def test_a_replaced_calibration_keeps_its_mode(fdms, tmp_path):
    """Written all or none through a temporary sibling, as before; now the file it
    replaces keeps its mode (it became 0644, the temporary's)."""
    out = tmp_path / "cal.yaml"
    out.write_text("OLD\n")
    out.chmod(0o600)
    rc, _, stderr = fdms("--source", synthetic(), "--seconds", "0.5", "--no-prompt", "-o", str(out))
    assert rc == 0, stderr
    assert Calibration.load(out).sensors == glove_layout(22)
    assert out.stat().st_mode & 0o777 == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.yaml"]


def test_written_calibration_drives_fdms_project(fdms, tmp_path):
    out = tmp_path / "cal.yaml"
    rc, _, stderr = fdms("--source", synthetic(), "--seconds", "2", "--no-prompt", "-o", str(out))
    assert rc == 0, stderr

    def project(*extra: str) -> list[dict]:
        result = subprocess.run(
            [sys.executable, "-m", "app.cli", "project", "--source",
             f"synthetic:grasps?realtime=0&seed={SEED}", "--seconds", "2", *extra],
            capture_output=True, text=True, timeout=WAIT,
        )  # fmt: skip
        assert result.returncode == 0, result.stderr
        return [json.loads(line) for line in result.stdout.splitlines()]

    ours, own = project("--calibration", str(out)), project()  # own: the glove's true one
    assert "summary" in ours[-1] and len(ours) == len(own) > 100
    diff = max(
        abs(a["target"][j] - b["target"][j])
        for a, b in zip(ours[:-1], own[:-1], strict=True)
        for j in a["target"]
    )
    assert diff < ANGLE_TOL


def test_prompts_wait_for_enter_in_the_order_given(fdms, tmp_path):
    out = tmp_path / "cal.yaml"
    rc, _, stderr = fdms(
        "--source", synthetic(), "--poses", "fist,flat", "--seconds", "0.5", "-o", str(out),
        stdin="\n\n",
    )  # fmt: skip
    assert rc == 0, stderr
    assert stderr.index("[1/2] hold FIST, press Enter") < stderr.index(
        "[2/2] hold FLAT hand, press Enter"
    )
    assert Calibration.load(out).sensors == GLOVE_22


def test_thumb_poses_fit_the_thumb_rows(fdms, tmp_path):
    out = tmp_path / "cal.yaml"
    rc, stdout, stderr = fdms(
        "--source", synthetic(), "--seconds", "1", "--no-prompt", "--thumb-poses", "default",
        "-o", str(out),
    )  # fmt: skip
    assert rc == 0, stderr
    rt_path = tmp_path / "cal.retarget.yaml"
    assert f"wrote {rt_path}" in stdout and "thumb fit over 6 poses" in stdout
    cal, rt = Calibration.load(out), RetargetMap.load(rt_path)
    assert np.array_equal(rt.matrix[2:], RetargetMap.default(22).matrix[2:])
    # a thumb posture not among the poses comes out right through calibration + map
    glove = SyntheticGlove(SyntheticConfig(seed=SEED))
    posture = HAND.flat_posture()
    rows = [HAND.joint_index(j) for j in THUMB_JOINTS]
    posture[rows] = [0.6, 0.35]
    q = rt.apply(cal.apply(glove.clean_readings(posture)[0]))
    assert np.abs(q[rows] - posture[rows]).max() < ANGLE_TOL


def test_synthetic_glove_holds_a_pose(tmp_path):
    with open_source("synthetic?realtime=0&pose=fist&invalid=0") as glove:
        assert isinstance(glove, SyntheticGlove)
        assert glove.wait_until(lambda: glove.stats().queued >= 200, WAIT)
        readings = np.array([s.values for s in glove.drain()])
        expected = glove.clean_readings(FIST.posture)[0]
        assert np.abs(readings.mean(axis=0) - expected).max() < 2e-3
        cap = capture_pose(glove, FLAT, seconds=0.5, settle=0.1)  # hold() -> flat hand
        assert np.abs(cap.mean - glove.clean_readings(FLAT.posture)[0]).max() < 2e-3
        assert cap.used == 50 and cap.dropped == {}


# ---- bad input: one line, exit 2, nothing written ------------------------------------


def assert_refused(result: tuple[int, str, str], out: Path, match: str) -> None:
    rc, stdout, stderr = result
    assert rc == 2, stderr
    lines = stderr.strip().splitlines()
    assert lines[-1].startswith("fdms calibrate: error: ") and match in lines[-1], stderr
    assert not out.exists()
    assert not [p for p in out.parent.iterdir() if p.name.endswith(".tmp")]
    assert "wrote" not in stdout


@pytest.mark.parametrize(
    ("source", "match"),
    [
        ("tcp:9000", "unknown source kind 'tcp'"),
        ("sliders", "'sliders' is not a glove"),
        ("synthetic:dance", "unknown synthetic scenario 'dance'"),
    ],
)
def test_unknown_source_is_refused(fdms, tmp_path, source, match):
    out = tmp_path / "cal.yaml"
    assert_refused(fdms("--source", source, "--no-prompt", "-o", str(out)), out, match)


def test_pose_without_valid_samples_is_refused_with_drop_counts(fdms, tmp_path):
    out = tmp_path / "cal.yaml"
    result = fdms(
        "--source", synthetic(invalid=1), "--no-prompt", "--timeout", "0.3", "-o", str(out)
    )
    assert_refused(result, out, "pose FLAT hand: no valid samples (dropped: invalid_byte")


def test_other_glove_layout_is_refused(fdms, tmp_path):
    out = tmp_path / "cal.yaml"
    result = fdms(
        "--source", synthetic(sensors=22), "--sensors", "18", "--no-prompt", "-o", str(out)
    )
    assert_refused(result, out, "the glove sends 22 sensors, expected 18")


@pytest.fixture
def stuck_glove() -> Iterator[int]:
    """A UDP glove whose readings never change: flat and fist give zero range."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    stop = threading.Event()
    readings = np.full(len(GLOVE_22), 0.4)

    def send() -> None:
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        while not stop.is_set():
            msg = encode_jointstate(GLOVE_22, readings, time.perf_counter(), unit="normalized")
            tx.sendto(msg, ("127.0.0.1", port))
            stop.wait(0.002)
        tx.close()

    thread = threading.Thread(target=send, daemon=True)
    thread.start()
    yield port
    stop.set()
    thread.join()


def test_sensor_with_zero_range_is_refused(fdms, tmp_path, stuck_glove):
    out = tmp_path / "cal.yaml"
    result = fdms(
        "--source", f"udp:{stuck_glove}", "--seconds", "0.2", "--settle", "0", "--no-prompt",
        "-o", str(out),
    )  # fmt: skip
    assert_refused(result, out, "sensor ThumbRotate barely changed between flat hand and fist")
    assert "FLAT hand:" in result[2] and "FIST:" in result[2]  # both poses were captured


@pytest.mark.parametrize("where", ["missing-dir", "directory"])
def test_unwritable_output_is_refused_before_capturing(fdms, tmp_path, where):
    out = tmp_path / "nowhere" / "cal.yaml" if where == "missing-dir" else tmp_path
    rc, stdout, stderr = fdms("--source", synthetic(), "--no-prompt", "-o", str(out))
    assert rc == 2 and stderr.startswith("fdms calibrate: error: cannot write")
    assert len(stderr.strip().splitlines()) == 1  # refused before any pose
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--sensors", "20"], "--sensors must be 22 or 18, got 20"),
        (["--seconds", "0"], "--seconds must be positive"),
        (["--poses", "flat,flat"], "poses must be flat and fist"),
        (["--retarget-out", "x.yaml"], "apply with --thumb-poses only"),
    ],
)
def test_bad_options_are_refused(fdms, tmp_path, args, match):
    out = tmp_path / "cal.yaml"
    assert_refused(fdms("--source", synthetic(), "--no-prompt", *args, "-o", str(out)), out, match)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("units: deg\nposes: {a: {thumb_rot: 10}}\n", "takes 5 to 8 poses, got 1"),
        ("poses: {a: {thumb_spin: 0.1}}\n", "unknown joint 'thumb_spin'"),
        ("units: deg\nposes: {a: {thumb_mcp: 120}}\n", "outside the joint's range"),
        ("poses: [1, 2\n", "not valid YAML"),
    ],
)
def test_bad_thumb_pose_file_is_refused(fdms, tmp_path, text, match):
    poses = tmp_path / "poses.yaml"
    poses.write_text(text)
    out = tmp_path / "cal.yaml"
    result = fdms(
        "--source", synthetic(), "--no-prompt", "--thumb-poses", str(poses), "-o", str(out)
    )
    assert_refused(result, out, match)


def test_closed_stdin_while_prompting_is_refused(fdms, tmp_path):
    out = tmp_path / "cal.yaml"
    result = fdms("--source", synthetic(), "--seconds", "0.2", "-o", str(out), stdin="\n")
    assert_refused(result, out, "stdin closed before the FIST pose; use --no-prompt")


def test_bundled_thumb_poses_load():
    poses = load_thumb_poses(THUMB_POSES_FILE)
    assert 5 <= len(poses) <= 8
    assert all(np.array_equal(p.posture[2:], HAND.flat_posture()[2:]) for p in poses)


@pytest.mark.parametrize(
    ("text", "load", "named"),
    [
        ("layout: 22\nsensors: {}\ngain: 1\n", Calibration.load, "unknown key 'gain'; valid: layout, sensors"),
        ("joints: {}\n7: x\nlayout: 22\n", RetargetMap.load, "unknown key 7; valid: layout, joints, offset, lowpass_hz"),
        ("poses: {}\nunit: deg\n", load_thumb_poses, "unknown key 'unit'; valid: units, poses"),
    ],
)  # fmt: skip
def test_a_config_file_with_an_unknown_key_names_it_and_the_valid_ones(
    tmp_path: Path, text: str, load: Callable[[Path], object], named: str
) -> None:
    path = tmp_path / "config.yaml"
    path.write_text(text)
    with pytest.raises(FdmsError) as err:
        load(path)
    assert str(err.value) == f"{path}: {named}"

"""Keypoints -> hand posture: the fit, the closed-form methods, calibration, One-Euro,
the gate and the pipeline. Pure numpy (no MediaPipe): synthetic landmark sets made by
the hand's own kinematics at known angles, and the rendered model's joint centres."""

from __future__ import annotations

import numpy as np
import pytest

from app.streams.base import Sample
from app.streams.calibration import FIST_POSTURE
from app.streams.drops import DropReason
from app.streams.filters import FilterError, OneEuro
from app.streams.gate import SampleGate
from app.streams.keypoint_angles import bone_angles, naive_angles
from app.streams.keypoint_stage import (
    KeypointCalibration,
    KeypointSettings,
    KeypointStage,
    is_keypoint_file,
    two_pose_keypoint_calibration,
)
from app.streams.keypoints import (
    KEYPOINT_CHANNELS,
    KeypointError,
    KeypointRetargeter,
    hand_keypoints,
    keypoint_jacobian,
)
from app.streams.pipeline import Pipeline
from synergies.database import SynergyDatabase
from synergies.datasets.feix import grasp_targets
from synergies.hand import HAND
from synergies.switching import SynergySwitcher

GRASPS = grasp_targets()


def _random_pose(rng: np.random.Generator) -> tuple[np.ndarray, float, np.ndarray]:
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rot *= np.sign(np.linalg.det(rot))
    return rot, float(rng.uniform(0.8, 1.25)), rng.normal(0, 0.2, 3)


def observed(q: np.ndarray, rng: np.random.Generator, noise_m: float = 0.0) -> np.ndarray:
    """Keypoints of posture ``q`` as a camera would give them: turned, shifted, scaled."""
    rot, scale, shift = _random_pose(rng)
    points = scale * hand_keypoints(q) @ rot.T + shift
    return points + rng.normal(0.0, noise_m, points.shape)


def test_keypoints_are_the_rendered_hands_joint_centres() -> None:
    """The fit's skeleton is the MuJoCo hand's: same joint centres at every posture."""
    from app.sim.hand_camera import VIEWS, HandCamera

    cam = HandCamera()
    for i, q in enumerate(GRASPS):
        cam.pose(q, VIEWS[i % len(VIEWS)])
        np.testing.assert_allclose(cam.landmarks("hand"), hand_keypoints(q), atol=1e-6)


def test_jacobian_matches_finite_differences() -> None:
    q = GRASPS[7]
    points = hand_keypoints(q)
    numeric = np.stack(
        [(hand_keypoints(q + 1e-6 * e) - points) / 1e-6 for e in np.eye(HAND.n_joints)], axis=2
    )
    np.testing.assert_allclose(keypoint_jacobian(q, points), numeric, atol=1e-5)


def test_fit_recovers_known_angles_from_any_pose_and_scale() -> None:
    rng = np.random.default_rng(1)
    fit = KeypointRetargeter()
    for q in GRASPS:
        fit.reset()
        result = fit.fit(observed(q, rng))
        np.testing.assert_allclose(result.posture, q, atol=1e-5)
        assert result.residual_m < 1e-6


def test_fit_with_noise_stays_close_and_in_limits() -> None:
    rng = np.random.default_rng(2)
    fit = KeypointRetargeter()
    errors = []
    for q in GRASPS:
        fit.reset()
        est = fit(observed(q, rng, noise_m=0.002))  # 2 mm per coordinate
        assert np.all(est >= HAND.lower) and np.all(est <= HAND.upper)
        errors.append(est - q)
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert rms < 0.12, rms


def test_warm_start_follows_a_motion() -> None:
    rng = np.random.default_rng(3)
    rot, scale, shift = _random_pose(rng)
    fit = KeypointRetargeter()
    for s in np.linspace(0, 1, 15):
        q = (1 - s) * HAND.flat_posture() + s * FIST_POSTURE
        est = fit(scale * hand_keypoints(q) @ rot.T + shift)
        np.testing.assert_allclose(est, q, atol=1e-5)


def test_left_hand_is_mirrored_into_a_right_one() -> None:
    rng = np.random.default_rng(4)
    q = GRASPS[12]
    mirrored = observed(q, rng) * np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(KeypointRetargeter("left")(mirrored), q, atol=1e-5)
    # Taken for a right hand, a left one fits badly: no rotation turns one into the other.
    assert KeypointRetargeter("right").fit(mirrored).residual_m > 0.005
    with pytest.raises(KeypointError, match="unknown hand"):
        KeypointRetargeter("third")


def test_bad_keypoints_are_refused() -> None:
    fit = KeypointRetargeter()
    with pytest.raises(KeypointError, match="21 x 3"):
        fit(np.zeros(62))
    bad = hand_keypoints(GRASPS[0])
    bad[3, 1] = np.nan
    with pytest.raises(KeypointError, match="NaN"):
        fit(bad)
    with pytest.raises(KeypointError, match="coincide"):
        bone_angles(np.zeros((21, 3)))


def test_closed_form_methods_on_exact_keypoints() -> None:
    """Palm-frame bone angles are exact for the fingers' PIP and the thumb's MCP; MCP and
    thumb rotation are off by the tilt of a palm frame made from three landmarks."""
    for q in GRASPS:
        est = bone_angles(hand_keypoints(q))
        np.testing.assert_allclose(est[[1, 3, 5, 7, 9]], q[[1, 3, 5, 7, 9]], atol=5e-3)
        assert np.abs(est - q).max() < 0.1
    # The naive baseline reads a flat finger's MCP as the angle between the metacarpal
    # and the phalanx: not 0 on this hand, whose knuckles fan out from the wrist.
    flat = naive_angles(hand_keypoints(HAND.flat_posture()))
    assert np.all(flat >= 0) and flat[2:].max() > 0.05


def test_two_pose_calibration_maps_the_poses_and_round_trips(tmp_path) -> None:
    flat_fit = np.full(HAND.n_joints, 0.2)
    fist_fit = FIST_POSTURE * 0.6 + 0.2
    cal = two_pose_keypoint_calibration(flat_fit, fist_fit)
    np.testing.assert_allclose(cal.apply(flat_fit), HAND.flat_posture(), atol=1e-12)
    np.testing.assert_allclose(cal.apply(fist_fit), FIST_POSTURE, atol=1e-12)
    # A joint the camera saw barely move is not amplified beyond MAX_GAIN.
    stuck = fist_fit.copy()
    stuck[4] = flat_fit[4] + 1e-4
    assert two_pose_keypoint_calibration(flat_fit, stuck).gain[4] == 2.0
    settings = KeypointSettings(hand="left", calibration=cal, min_cutoff_hz=2.0, beta=0.1)
    path = settings.save(tmp_path / "kp.yaml")
    assert is_keypoint_file(path)
    back = KeypointSettings.load(path)
    assert back.hand == "left" and back.min_cutoff_hz == 2.0 and back.beta == 0.1
    np.testing.assert_allclose(back.calibration.gain, cal.gain)
    np.testing.assert_allclose(back.calibration.offset, cal.offset)


@pytest.mark.parametrize(
    "text, message",
    [
        ("kind: glove\n", "not a keypoint calibration"),
        ("kind: keypoints\nhand: middle\n", "unknown hand"),
        ("kind: keypoints\njoints: {thumb: {gain: 1, offset: 0}}\n", "unknown joint 'thumb'"),
        ("kind: keypoints\njoints: {thumb_rot: {gain: x, offset: 0}}\n", "must be a finite number"),
        ("kind: keypoints\nfit: {depth_weight: -1}\n", "depth_weight"),
        ("kind: keypoints\ncolour: red\n", "unknown key 'colour'"),
        ("{[", "not valid YAML"),
    ],
)
def test_bad_keypoint_calibration_files(tmp_path, text: str, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(KeypointError, match=message) as info:
        KeypointSettings.load(path)
    assert "\n" not in str(info.value)


def test_one_euro_smooths_a_held_hand_and_follows_a_moving_one() -> None:
    rng = np.random.default_rng(5)
    held = OneEuro(1.5, 0.5)
    noisy = 0.5 + rng.normal(0, 0.05, (300, 1))
    out = np.array([held(x, i / 30) for i, x in enumerate(noisy)])
    assert out[30:].std() < noisy.std() / 2
    moving = OneEuro(1.5, 0.5)
    ramp = np.linspace(0, 1.5, 60)[:, None]  # a fist closed in 2 s at 30 Hz
    out = np.array([moving(x, i / 30) for i, x in enumerate(ramp)])
    assert abs(out[-1, 0] - 1.5) < 0.15  # lags little once it moves
    assert np.all(np.diff(out[:, 0]) >= -1e-12)
    assert moving(np.array([9.0]), 59 / 30)[0] == out[-1, 0]  # a repeated time: no update
    moving.reset()
    assert moving(np.array([0.3]), 10.0)[0] == 0.3
    with pytest.raises(FilterError):
        OneEuro(0.0)
    with pytest.raises(FilterError):
        OneEuro(1.0, beta=-1)


def _sample(points: np.ndarray, t: float, confidence: float = 0.9) -> Sample:
    return Sample(t, points.reshape(-1), KEYPOINT_CHANNELS, "keypoints", 0.0, confidence=confidence)


def test_gate_takes_keypoint_samples_and_refuses_broken_ones() -> None:
    gate = SampleGate()
    points = hand_keypoints(GRASPS[0])
    assert gate.check(1.0, points.reshape(-1), KEYPOINT_CHANNELS, "keypoints") is None
    assert (
        gate.check(2.0, points.reshape(-1)[:60], KEYPOINT_CHANNELS[:60], "keypoints")
        == DropReason.WRONG_LENGTH
    )
    far = points.copy()
    far[0, 0] = 9.0
    assert (
        gate.check(3.0, far.reshape(-1), KEYPOINT_CHANNELS, "keypoints") == DropReason.OUT_OF_RANGE
    )


def test_pipeline_turns_keypoints_into_postures_and_holds_on_bad_ones() -> None:
    switcher = SynergySwitcher(SynergyDatabase.build_default(), "grasp", pcs=2)
    pipeline = Pipeline(switcher, keypoints=KeypointSettings(min_cutoff_hz=None))
    rng = np.random.default_rng(6)
    q = GRASPS[3]
    out = pipeline.process(_sample(observed(q, rng), 0.0))
    assert out is not None and out.glove is None
    np.testing.assert_allclose(out.q, q, atol=1e-5)
    bad = observed(q, rng)
    bad[:] = bad[0]  # every landmark on one point: no hand
    assert pipeline.process(_sample(bad, 0.1)) is None
    assert pipeline.drops.snapshot() == {"nan": 1}
    assert pipeline.last is out  # the hand holds the last good posture


def test_stage_filters_and_starts_afresh_after_a_gap() -> None:
    rng = np.random.default_rng(7)
    stage = KeypointStage(KeypointSettings(calibration=KeypointCalibration()))
    first = stage.posture(observed(HAND.flat_posture(), rng), 0.0)
    assert isinstance(first, np.ndarray)
    moved = stage.posture(observed(FIST_POSTURE, rng), 1 / 30)
    assert isinstance(moved, np.ndarray)
    assert np.all(moved < FIST_POSTURE - 0.1)  # filtered: one frame does not jump to a fist
    after_gap = stage.posture(observed(FIST_POSTURE, rng), 2.0)  # the hand was away 2 s
    assert isinstance(after_gap, np.ndarray)
    np.testing.assert_allclose(after_gap, FIST_POSTURE, atol=1e-4)

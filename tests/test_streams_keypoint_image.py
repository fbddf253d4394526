"""The fit with the image landmarks (app/streams/keypoint_image.py): the pinhole's
Jacobians against finite differences, known answers from noiseless projections, the
image fixing what bad world depth gets wrong, left hands, and the settings files."""

from __future__ import annotations

import numpy as np
import pytest

from app.streams.keypoint_image import (
    IMAGE_CHANNELS,
    ImageRetargeter,
    ImageTerms,
    _jacobian,
    camera_image,
    check_image,
    focal,
    fuse_depth,
    initial_translation,
    project,
    projection_jacobian,
    solve_image,
)
from app.streams.keypoint_stage import KeypointSettings
from app.streams.keypoints import (
    KEYPOINT_CHANNELS,
    FitConfig,
    KeypointError,
    KeypointRetargeter,
    _rotation,
    hand_keypoints,
)
from synergies.datasets.feix import grasp_targets
from synergies.hand import HAND

GRASPS = grasp_targets()
FOV = 45.0
F = focal(FOV)
AT_45 = FitConfig(fov_deg=FOV)  # the fit told the camera's true field of view
# The hand's frame (x radial, y dorsal, z distal) seen palm first, fingers up.
PALM_TO_CAMERA = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _placement(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A hand turned up to ~30 deg from palm-first, 35-50 cm before the lens."""
    rot = _rotation(rng.normal(0.0, 0.3, 3)) @ PALM_TO_CAMERA
    return rot, np.array([rng.uniform(-0.05, 0.05), rng.uniform(0.0, 0.1), rng.uniform(0.35, 0.5)])


def _sample(q: np.ndarray, rot: np.ndarray, shift: np.ndarray, world_scale: float = 1.1):
    """(126,) values as the camera source sends them, the camera-frame points (21, 3)."""
    camera = hand_keypoints(q) @ rot.T + shift
    world = world_scale * (camera - camera.mean(axis=0))  # a detector's own scale and origin
    values = np.concatenate([world.ravel(), camera_image(camera, F).ravel()])
    return values, camera


def test_projection_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(1)
    points = rng.normal(0.0, 0.05, (21, 3)) + np.array([0.0, 0.0, 0.4])
    jac = projection_jacobian(points, F)
    eps = 1e-7
    for k in range(3):
        step = np.zeros(3)
        step[k] = eps
        numeric = (project(points + step, F) - project(points - step, F)) / (2 * eps)
        np.testing.assert_allclose(jac[:, :, k], numeric, rtol=1e-6, atol=1e-8)


def test_fit_jacobian_matches_finite_differences() -> None:
    """Every column of the image and 3-D residuals' Jacobian: joints, rotation (on the
    left), camera translation, the 3-D term's shift and log scale."""
    rng = np.random.default_rng(2)
    q = np.clip(GRASPS[7] + 0.05, HAND.lower + 0.05, HAND.upper - 0.05)
    rot, shift = _placement(rng)
    w_shift, w_scale = rng.normal(0, 0.1, 3), 1.2

    def residuals(x: np.ndarray) -> np.ndarray:
        r = _rotation(x[10:13]) @ rot
        rotated = hand_keypoints(q + x[:10]) @ r.T
        img = project(rotated + shift + x[13:16], F)
        world = w_scale * np.exp(x[19]) * rotated + w_shift + x[16:19]
        return np.concatenate([img.ravel(), world.ravel()])

    base = hand_keypoints(q)
    rotated = base @ rot.T
    jac_img, jac_world = _jacobian(q, base, rot, rotated, rotated + shift, w_scale, F)
    jac = np.concatenate([jac_img.reshape(-1, 20), jac_world.reshape(-1, 20)])
    eps = 1e-6
    for k in range(20):
        step = np.zeros(20)
        step[k] = eps
        numeric = (residuals(step) - residuals(-step)) / (2 * eps)
        np.testing.assert_allclose(jac[:, k], numeric, atol=1e-6, err_msg=f"column {k}")


def test_initial_translation_is_exact_for_a_known_placement() -> None:
    rng = np.random.default_rng(3)
    rot, shift = _placement(rng)
    placed = hand_keypoints(GRASPS[3]) @ rot.T
    uv = project(placed + shift, F)
    np.testing.assert_allclose(initial_translation(placed, uv, F), shift, atol=1e-9)


def test_fuse_depth_of_a_consistent_image_is_the_world_shape() -> None:
    rng = np.random.default_rng(4)
    rot, shift = _placement(rng)
    values, _ = _sample(GRASPS[12], rot, shift)
    world, image = values[:63].reshape(21, 3), values[63:].reshape(21, 3)
    np.testing.assert_allclose(fuse_depth(world, image, 0.5, F), world, atol=1e-9)
    assert fuse_depth(world, image, 0.0, F) is world


def test_known_postures_are_recovered_from_noiseless_projections() -> None:
    """Cold fits (two start postures, as for a still) on exact landmarks."""
    rng = np.random.default_rng(5)
    for q in GRASPS[::3]:
        rot, shift = _placement(rng)
        values, _ = _sample(q, rot, shift)
        fit = ImageRetargeter(config=AT_45).fit(values)
        np.testing.assert_allclose(fit.posture, q, atol=2e-3)
        assert fit.residual_m < 1e-5


def test_the_image_fixes_what_bad_world_depth_gets_wrong() -> None:
    """World landmarks whose depth is off (a detector's weakest coordinate), exact image
    landmarks: the image fit stays close to the truth, the world-only fit does not."""
    rng = np.random.default_rng(6)
    with_image, world_only = [], []
    for q in GRASPS[1::3]:
        rot, shift = _placement(rng)
        values, _ = _sample(q, rot, shift)
        values = values.copy()
        values[2:63:3] += rng.normal(0.0, 0.012, 21)  # 12 mm of depth error per landmark
        values[2:63:3] *= 0.6  # and depth squashed, as MediaPipe's is on a flat palm
        with_image.append(ImageRetargeter(config=AT_45)(values) - q)
        world_only.append(KeypointRetargeter()(values[:63]) - q)
    rms_image = float(np.sqrt(np.mean(np.square(with_image))))
    rms_world = float(np.sqrt(np.mean(np.square(world_only))))
    # Measured: 0.088 against 0.137 rad (the 3-D term still carries half the bad depth).
    assert rms_image < 0.75 * rms_world, (rms_image, rms_world)
    assert rms_image < 0.1


def test_a_left_hand_is_mirrored_in_the_image_too() -> None:
    rng = np.random.default_rng(7)
    q = GRASPS[20]
    rot, shift = _placement(rng)
    values, _ = _sample(q, rot, shift)
    mirrored = values.reshape(42, 3) * np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(ImageRetargeter("left", AT_45)(mirrored.ravel()), q, atol=2e-3)


def test_a_wrong_field_of_view_still_fits() -> None:
    """Landmarks from a 45 deg camera fitted assuming 40 and 60 deg: the hand is small
    against its distance, so the angles move little."""
    rng = np.random.default_rng(8)
    for fov in (40.0, 60.0):
        for q in GRASPS[2::6]:
            rot, shift = _placement(rng)
            values, _ = _sample(q, rot, shift)
            posture = ImageRetargeter(config=FitConfig(fov_deg=fov))(values)
            assert float(np.abs(posture - q).max()) < 0.12, (fov, posture - q)


def test_image_channels_and_bad_image_landmarks() -> None:
    assert len(IMAGE_CHANNELS) == len(KEYPOINT_CHANNELS) == 63
    assert IMAGE_CHANNELS[:3] == ("wrist.u", "wrist.v", "wrist.d")
    rng = np.random.default_rng(9)
    rot, shift = _placement(rng)
    values, _ = _sample(GRASPS[0], rot, shift)
    for bad, message in (
        (np.full(63, np.nan), "finite"),
        (np.full(63, 9.0), "far outside"),
        (np.zeros(63), "coincide"),
    ):
        with pytest.raises(KeypointError, match=message):
            check_image(bad)
        with pytest.raises(KeypointError, match=message):
            ImageRetargeter().fit(np.concatenate([values[:63], bad]))
    with pytest.raises(KeypointError, match="fov_deg"):
        FitConfig(fov_deg=5.0)
    with pytest.raises(KeypointError, match="image_depth_blend"):
        FitConfig(image_depth_blend=1.5)
    # image_weight 0: the image values are ignored (the world-only fit).
    off = ImageRetargeter(config=FitConfig(image_weight=0.0))
    np.testing.assert_allclose(off(values), KeypointRetargeter()(values[:63]), atol=1e-9)
    # The plain retargeter is the world-only fit whatever the sample carries.
    np.testing.assert_allclose(KeypointRetargeter()(values), off(values), atol=1e-9)


def test_settings_keep_the_image_fit_and_read_older_files(tmp_path) -> None:
    settings = KeypointSettings(fit=FitConfig(fov_deg=60.0, image_weight=0.5))
    path = settings.save(tmp_path / "cam.yaml")
    loaded = KeypointSettings.load(path)
    assert loaded.fit == settings.fit
    older = tmp_path / "older.yaml"
    older.write_text("kind: keypoints\nhand: right\nfit: {depth_weight: 0.5, wrist_weight: 0.0}\n")
    assert KeypointSettings.load(older).fit == FitConfig()
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: keypoints\nfit: {fov_deg: wide}\n")
    with pytest.raises(KeypointError, match="fit.fov_deg must be a finite number"):
        KeypointSettings.load(bad)
    bad.write_text("kind: keypoints\nfit: {zoom: 2}\n")
    with pytest.raises(KeypointError, match="'fit' takes"):
        KeypointSettings.load(bad)


def test_solver_reports_its_placement() -> None:
    rng = np.random.default_rng(10)
    rot, shift = _placement(rng)
    q = GRASPS[25]
    values, _ = _sample(q, rot, shift)
    world, image = values[:63].reshape(21, 3), values[63:].reshape(21, 3)
    terms = ImageTerms(np.ones(21), np.ones((21, 3)), F)
    fit = solve_image(world, image[:, :2], np.full(10, 0.5), terms)
    np.testing.assert_allclose(fit.posture, q, atol=2e-3)
    np.testing.assert_allclose(fit.translation, shift, atol=1e-4)
    np.testing.assert_allclose(fit.rotation, rot, atol=1e-3)

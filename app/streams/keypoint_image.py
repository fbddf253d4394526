"""The fit with the image: the hand's keypoints projected through a pinhole camera.

MediaPipe gives each hand twice: 21 *world* landmarks (metres, its guess of the 3-D
shape, poorest in depth) and 21 *image* landmarks (where each joint is in the frame,
x and y, plus a relative depth ``z`` from another output of the network). When a
sample carries the image landmarks too (:data:`IMAGE_CHANNELS`), the fit places the
hand's model in front of a pinhole camera -- joint angles, a rotation, a translation
in metres, the model's own size -- so that its projected keypoints land on the image
landmarks, while the 3-D term (free scale and shift, the same rotation) says which way
a joint bends where the image alone cannot: a finger flexing towards the lens is only
foreshortened in the image. The 3-D points of that term are the world landmarks
averaged with the image landmarks' own 3-D shape (x, y, relative depth; similarity-
aligned onto the world ones first, :func:`fuse_depth`): measured on rendered hands
(``bench/camera.py``, docs/camera.md) the two depth guesses err partly independently,
and their mean is better than either.

The camera's field of view is an assumption (``FitConfig.fov_deg``, vertical, default
50 deg, a webcam's is 40-60); the hand is small against its distance, so a wrong guess
mostly moves it nearer or farther: 40 / 45 / 60 deg measured within 0.002 rad.

Image landmarks travel as ``NAME.u``, ``NAME.v``, ``NAME.d`` after the 63 world values:
centred on the image, in units of the image's height (u right, v down, d the relative
depth on the same scale), so the aspect ratio is applied and the fit needs only the
field of view. A sample without them (a recording made before) takes the world-only fit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.streams.keypoints import (
    _PALM,
    LANDMARKS,
    N_LANDMARKS,
    FitConfig,
    KeypointError,
    KeypointFit,
    KeypointRetargeter,
    _kabsch,
    _rotation,
    _rotation_columns,
    hand_keypoints,
    keypoint_jacobian,
)
from app.streams.levenberg_marquardt import levenberg_marquardt
from synergies.hand import HAND

IMAGE_CHANNELS: tuple[str, ...] = tuple(f"{n}.{a}" for n in LANDMARKS for a in "uvd")
N_PARAMS = 20  # 10 joints, rotation 3, camera translation 3, 3-D term's shift 3 and log scale
MAX_IMAGE = 5.0  # image heights: a landmark this far off the frame is a broken detection
_SHAPE = np.arange(1, N_LANDMARKS)  # all but the wrist, which detectors place loosely


def image_landmarks(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """MediaPipe's image landmarks (21, 3: x, y as fractions of the width and height, z
    relative depth on x's scale) -> (21, 3) u, v, d centred, in image heights."""
    xyz = np.asarray(image, dtype=float)
    aspect = width / height
    return np.column_stack([(xyz[:, 0] - 0.5) * aspect, xyz[:, 1] - 0.5, xyz[:, 2] * aspect])


def camera_image(camera_points: np.ndarray, f: float) -> np.ndarray:
    """What a detector would report in the image (u, v, d; image heights) for landmarks at
    ``camera_points`` (21, 3), metres, camera frame: the pinhole projection, and the depth
    relative to the wrist on the same scale (MediaPipe's convention). For tests and for
    rendered ground truth."""
    p = np.asarray(camera_points, dtype=float)
    depth = f * (p[:, 2] - p[0, 2]) / p[0, 2]
    return np.column_stack([project(p, f), depth])


def check_image(values: np.ndarray) -> np.ndarray:
    """(63,) or (21, 3) image landmarks -> (21, 3); KeypointError if they are no hand's."""
    out = np.asarray(values, dtype=float)
    if out.shape == (3 * N_LANDMARKS,):
        out = out.reshape(N_LANDMARKS, 3)
    if out.shape != (N_LANDMARKS, 3) or not np.all(np.isfinite(out)):
        raise KeypointError(f"image keypoints must be {N_LANDMARKS} x 3 finite numbers")
    if float(np.abs(out).max()) > MAX_IMAGE:
        raise KeypointError("image keypoints lie far outside the image")
    if float(np.ptp(out[:, :2], axis=0).max()) < 1e-3:
        raise KeypointError("image keypoints coincide; that is no hand")
    return out


def focal(fov_deg: float) -> float:
    """The pinhole's focal length in image heights for a vertical field of view."""
    return 0.5 / math.tan(math.radians(fov_deg) / 2)


def project(points: np.ndarray, f: float) -> np.ndarray:
    """(n, 3) camera-frame points (z away from the lens) -> (n, 2) image coordinates."""
    return f * points[:, :2] / points[:, 2:3]


def projection_jacobian(points: np.ndarray, f: float) -> np.ndarray:
    """d(project)/d(point) for each point: (n, 2, 3)."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    out = np.zeros((len(points), 2, 3))
    out[:, 0, 0] = out[:, 1, 1] = f / z
    out[:, 0, 2] = -f * x / z**2
    out[:, 1, 2] = -f * y / z**2
    return out


def initial_translation(placed: np.ndarray, uv: np.ndarray, f: float) -> np.ndarray:
    """Camera translation T putting the rotated model ``placed`` (n, 3) on ``uv`` (n, 2):
    u (z + Tz) = f (x + Tx) is linear in T, solved by least squares. A solution behind
    or at the lens (landmarks that say nothing sensible) falls back to 40 cm ahead."""
    n = len(placed)
    a = np.zeros((2 * n, 3))
    b = np.zeros(2 * n)
    a[:n, 0], a[:n, 2], b[:n] = f, -uv[:, 0], uv[:, 0] * placed[:, 2] - f * placed[:, 0]
    a[n:, 1], a[n:, 2], b[n:] = f, -uv[:, 1], uv[:, 1] * placed[:, 2] - f * placed[:, 1]
    t = np.linalg.lstsq(a, b, rcond=None)[0]
    if not np.all(np.isfinite(t)) or t[2] + placed[:, 2].min() < 0.05:
        centre = uv.mean(axis=0) * 0.4 / f
        t = np.array([centre[0], centre[1], 0.4])
    return t


def fuse_depth(world: np.ndarray, image: np.ndarray, blend: float, f: float) -> np.ndarray:
    """The world landmarks (21, 3) averaged with the 3-D shape of the image landmarks
    (21, 3: u, v, d), ``blend`` the image shape's share. That shape is first taken back
    through the pinhole (its scale against the world landmarks gives the hand's depth),
    then moved, turned and scaled onto the world one (all but the wrist)."""
    if blend <= 0:
        return world
    _, metres, _ = _kabsch(image[_SHAPE], world[_SHAPE])  # metres per image height
    depth = metres * f + metres * image[:, 2]  # the wrist's depth, plus the relative one
    shape = np.column_stack([image[:, :2] * (depth / f)[:, None], depth])
    rot, scale, shift = _kabsch(shape[_SHAPE], world[_SHAPE])
    return (1 - blend) * world + blend * (scale * shape @ rot.T + shift)


@dataclass(frozen=True)
class ImageTerms:
    """Weights of :func:`solve_image`'s residuals: ``image`` (21,) per landmark for the
    image term (in metres at the hand's depth), ``world`` (21, 3) for the 3-D term;
    ``f`` the focal length (:func:`focal`)."""

    image: np.ndarray
    world: np.ndarray
    f: float
    max_iterations: int = 30


@dataclass(frozen=True)
class ImageFit:
    posture: np.ndarray  # (10,) rad, within the joint limits
    rotation: np.ndarray  # (3, 3) hand frame -> camera frame
    translation: np.ndarray  # (3,) m, the wrist's place in the camera frame
    residual_m: float  # weighted RMS of all residuals (image ones in metres at the hand)
    iterations: int


def _jacobian(
    q: np.ndarray,
    base: np.ndarray,
    rot: np.ndarray,
    rotated: np.ndarray,
    camera: np.ndarray,
    w_scale: float,
    f: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Unweighted Jacobians of the image (21, 2, 20) and 3-D (21, 3, 20) residuals;
    columns: joints, rotation (left), camera translation, 3-D shift, log 3-D scale."""
    d_joint = rot @ keypoint_jacobian(q, base)
    d_rot = _rotation_columns(rotated)
    pj = projection_jacobian(camera, f)
    jac_img = np.zeros((N_LANDMARKS, 2, N_PARAMS))
    jac_img[:, :, :10] = pj @ d_joint
    jac_img[:, :, 10:13] = pj @ d_rot
    jac_img[:, :, 13:16] = pj
    jac_world = np.zeros((N_LANDMARKS, 3, N_PARAMS))
    jac_world[:, :, :10] = w_scale * d_joint
    jac_world[:, :, 10:13] = w_scale * d_rot
    jac_world[:, :, 16:19] = np.eye(3)
    jac_world[:, :, 19] = w_scale * rotated
    return jac_img, jac_world


def solve_image(points: np.ndarray, uv: np.ndarray, q0: np.ndarray, terms: ImageTerms) -> ImageFit:
    """Levenberg-Marquardt (Marquardt's scaling, Nielsen's damping) over 20 parameters:
    the joints (kept in their limits by projection), a rotation shared by both terms,
    the camera translation, the 3-D term's shift and log scale. ``points`` (21, 3): the
    3-D landmarks of a right hand; ``uv`` (21, 2): its image landmarks."""
    lower, upper = HAND.lower, HAND.upper
    f = terms.f
    q = np.clip(q0, lower, upper)
    base = hand_keypoints(q)
    rot, w_scale, w_shift = _kabsch(base[_PALM], points[_PALM])
    shift = initial_translation(base @ rot.T, uv, f)
    # Image residuals in metres at the hand's depth, so both terms weigh alike.
    img_w = (float(shift[2]) / f * terms.image)[:, None]

    def residual(base_, rot_, shift_, w_scale_, w_shift_):  # type: ignore[no-untyped-def]
        rotated_ = base_ @ rot_.T
        r_img = (project(rotated_ + shift_, f) - uv) * img_w
        r_world = (w_scale_ * rotated_ + w_shift_ - points) * terms.world
        return rotated_, np.concatenate([r_img.ravel(), r_world.ravel()])

    # joints, model keypoints, rotation, camera shift, rotated keypoints, world shift, scale
    State = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]

    def jacobian(state: State) -> np.ndarray:
        q, base, rot, shift, rotated, _, w_scale = state
        jac_img, jac_world = _jacobian(q, base, rot, rotated, rotated + shift, w_scale, f)
        return np.concatenate(
            [
                (jac_img * img_w[:, :, None]).reshape(-1, N_PARAMS),
                (jac_world * terms.world[:, :, None]).reshape(-1, N_PARAMS),
            ]
        )

    def trial(state: State, step: np.ndarray) -> tuple[State, np.ndarray] | None:
        q, _, rot, shift, rotated, w_shift, w_scale = state
        new_shift = shift + step[13:16]
        if new_shift[2] + rotated[:, 2].min() < 0.02:  # the hand stays before the lens
            return None
        new_q = np.clip(q + step[:10], lower, upper)
        new_rot = _rotation(step[10:13]) @ rot
        new_w_shift = w_shift + step[16:19]
        new_w_scale = w_scale * math.exp(float(np.clip(step[19], -0.5, 0.5)))
        new_base = hand_keypoints(new_q)
        new_rotated, new_r = residual(new_base, new_rot, new_shift, new_w_scale, new_w_shift)
        return (new_q, new_base, new_rot, new_shift, new_rotated, new_w_shift, new_w_scale), new_r

    rotated, r = residual(base, rot, shift, w_scale, w_shift)
    (q, _, rot, shift, _, _, _), cost, iterations = levenberg_marquardt(
        (q, base, rot, shift, rotated, w_shift, w_scale),
        r,
        jacobian,
        trial,
        max_iterations=terms.max_iterations,
        small_step=(13, 1e-4),  # an angle step too small to matter
    )
    total = float(2 * (terms.image**2).sum() + (terms.world**2).sum())
    return ImageFit(q, rot, shift, math.sqrt(cost / max(total, 1e-12)), iterations)


# The image term leaves out the wrist and the thumb's CMC: detectors place both loosely
# (measured here: 27 and 17 px RMS against 8-12 px elsewhere; weighting them costs 0.01 rad).
_IMAGE_UNUSED = (0, 1)


def image_solver(
    points: np.ndarray, values: np.ndarray, mirrored: bool, cfg: FitConfig
) -> Callable[[np.ndarray, np.ndarray], KeypointFit]:
    """The solver the retargeter runs from each start posture, for world ``points``
    (21, 3, already a right hand's) and the sample's image values (63,): the 3-D points
    fused with the image's depth, the image term weighted per ``cfg``."""
    image = check_image(values)
    if mirrored:  # a left hand: x -> -x in the camera is u -> -u in the image
        image = image * np.array([-1.0, 1.0, 1.0])
    f = focal(cfg.fov_deg)
    fused = fuse_depth(points, image, cfg.image_depth_blend, f)
    world = np.ones((N_LANDMARKS, 3))
    world[0] *= cfg.wrist_weight
    world[:, 2] *= cfg.image_depth_weight
    weights = np.full(N_LANDMARKS, cfg.image_weight)
    weights[list(_IMAGE_UNUSED)] = 0.0
    terms = ImageTerms(weights, world, f, cfg.max_iterations)
    uv = image[:, :2]

    def solve(_: np.ndarray, q0: np.ndarray) -> KeypointFit:
        result = solve_image(fused, uv, q0, terms)
        return KeypointFit(result.posture, result.residual_m, result.iterations)

    return solve


class ImageRetargeter(KeypointRetargeter):
    """:class:`~app.streams.keypoints.KeypointRetargeter` that fits a sample's image
    landmarks too when it has them (``FitConfig.image_weight`` > 0), else world-only."""

    def _image_solver(self, points: np.ndarray, image: np.ndarray) -> Callable:
        if self.config.image_weight <= 0:
            return self._solve
        return image_solver(points, image, self.hand == "left", self.config)

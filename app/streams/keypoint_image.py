"""The fit with the image: the hand's keypoints projected through a pinhole camera.

MediaPipe gives each hand twice: 21 *world* landmarks (metres, its guess of the 3-D
shape, poorest in depth) and 21 *image* landmarks (where each joint is in the frame).
Measured on rendered hands (``bench/camera.py``), the image landmarks are far more
exact in the image plane than the world ones, and a finger that flexes towards the
camera still shows in the image: it is foreshortened, by an amount the known length of
its bones turns into an angle. So the fit here places the hand's model in front of a
pinhole camera (rotation, translation in metres, the joint angles; the model's own
size) so that its projected keypoints land on the image landmarks, with the world
landmarks as a weaker second term (their own scale and shift, the same rotation) that
says which way a joint bends where the image alone cannot.

The camera's field of view is an assumption (``FitConfig.fov_deg``, vertical, a
webcam's 40-60 deg); a wrong guess mostly moves the hand nearer or farther, and the
benchmark measures what it costs (docs/camera.md).

Image landmarks travel in a sample as ``NAME.u``, ``NAME.v`` after the 63 world values
(:data:`IMAGE_CHANNELS`): centred on the image, in units of the image's height (u
right, v down), so the aspect ratio is already applied and the fit only needs the field
of view. A sample without them (an older recording) takes the world-only fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.streams.keypoints import (
    _PALM,
    LANDMARKS,
    N_LANDMARKS,
    KeypointError,
    _kabsch,
    _rotation,
    _rotation_columns,
    hand_keypoints,
)
from app.streams.keypoint_model import HandModel
from synergies.hand import HAND

IMAGE_CHANNELS: tuple[str, ...] = tuple(f"{n}.{a}" for n in LANDMARKS for a in "uv")
N_PARAMS = 20  # 10 joints, rotation 3, camera translation 3, world shift 3, log world scale


def image_uv(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """MediaPipe's image landmarks (21, 3: x, y as fractions of the width and height)
    -> (21, 2) centred coordinates in units of the image height."""
    xy = np.asarray(image, dtype=float)[:, :2]
    return np.column_stack([(xy[:, 0] - 0.5) * (width / height), xy[:, 1] - 0.5])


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
    out[:, 0, 0] = f / z
    out[:, 0, 2] = -f * x / z**2
    out[:, 1, 1] = f / z
    out[:, 1, 2] = -f * y / z**2
    return out


def initial_translation(placed: np.ndarray, uv: np.ndarray, f: float) -> np.ndarray:
    """Camera translation T putting the rotated model ``placed`` (n, 3) on ``uv`` (n, 2):
    u (z + Tz) = f (x + Tx) is linear in T, solved by least squares. A solution behind
    the camera (the landmarks say nothing sensible) falls back to 40 cm ahead."""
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


def check_uv(uv: np.ndarray) -> np.ndarray:
    out = np.asarray(uv, dtype=float)
    if out.shape == (2 * N_LANDMARKS,):
        out = out.reshape(N_LANDMARKS, 2)
    if out.shape != (N_LANDMARKS, 2) or not np.all(np.isfinite(out)):
        raise KeypointError(f"image keypoints must be {N_LANDMARKS} x 2 finite numbers")
    if float(np.abs(out).max()) > 5.0:
        raise KeypointError("image keypoints lie far outside the image")
    return out


@dataclass(frozen=True)
class ImageFit:
    posture: np.ndarray  # (10,) rad, within the joint limits
    rotation: np.ndarray  # (3, 3) hand frame -> camera frame
    translation: np.ndarray  # (3,) m, the wrist's place in the camera frame
    residual: float  # weighted RMS of all residuals, metres (image ones at the hand's depth)
    image_rms: float  # RMS distance of the projected keypoints from the image ones, heights
    iterations: int


@dataclass(frozen=True)
class ImageTerms:
    """Weights of :func:`solve_image`'s residuals: ``image`` per landmark (21,) for the
    image term (metres at the hand's depth), ``world`` (21, 3) for the world term."""

    image: np.ndarray
    world: np.ndarray
    f: float
    max_iterations: int = 30


def _residuals(
    camera: np.ndarray,
    world_model: np.ndarray,
    uv: np.ndarray,
    points: np.ndarray,
    terms: ImageTerms,
    metres: float,
) -> np.ndarray:
    r_img = (project(camera, terms.f) - uv) * (metres * terms.image[:, None])
    r_world = (world_model - points) * terms.world
    return np.concatenate([r_img.ravel(), r_world.ravel()])


def solve_image(
    points: np.ndarray,
    uv: np.ndarray,
    q0: np.ndarray,
    terms: ImageTerms,
    model: HandModel | None = None,
) -> ImageFit:
    """Levenberg-Marquardt over 20 parameters: the joints (kept in their limits by
    projection), a rotation (updated on the left, shared by both terms), the camera
    translation, and the world term's own shift and log scale. ``points`` (21, 3) world
    landmarks of a right hand, ``uv`` (21, 2) image landmarks (:func:`image_uv`)."""
    lower, upper = HAND.lower, HAND.upper
    q = np.clip(q0, lower, upper)
    model = model or HandModel()
    base, centres = model.points(q)
    rot, w_scale, w_shift = _kabsch(base[_PALM], points[_PALM])
    shift = initial_translation(base @ rot.T, uv, terms.f)
    metres = float(shift[2]) / terms.f  # an image height's worth of metres at the hand

    def evaluate(q_, base_, rot_, shift_, w_scale_, w_shift_):  # type: ignore[no-untyped-def]
        rotated = base_ @ rot_.T
        res = _residuals(rotated + shift_, w_scale_ * rotated + w_shift_, uv, points, terms, metres)
        return rotated, res

    rotated, r = evaluate(q, base, rot, shift, w_scale, w_shift)
    cost = float(r @ r)
    mu, nu = 1e-3, 2.0
    iterations = 0
    img_w = (metres * terms.image)[:, None, None]
    world_w = terms.world[:, :, None]
    while iterations < terms.max_iterations:
        iterations += 1
        camera = rotated + shift
        d_joint = rot @ model.jacobian(q, base, centres)  # (21, 3, 10)
        d_rot = _rotation_columns(rotated)
        pj = projection_jacobian(camera, terms.f)
        jac_img = np.zeros((N_LANDMARKS, 2, N_PARAMS))
        jac_img[:, :, :10] = pj @ d_joint
        jac_img[:, :, 10:13] = pj @ d_rot
        jac_img[:, :, 13:16] = pj
        jac_world = np.zeros((N_LANDMARKS, 3, N_PARAMS))
        jac_world[:, :, :10] = w_scale * d_joint
        jac_world[:, :, 10:13] = w_scale * d_rot
        jac_world[:, :, 16:19] = np.eye(3)
        jac_world[:, :, 19] = w_scale * rotated
        jac = np.concatenate(
            [(jac_img * img_w).reshape(-1, N_PARAMS), (jac_world * world_w).reshape(-1, N_PARAMS)]
        )
        jtj, g = jac.T @ jac, jac.T @ r
        scaling = np.diag(jtj) + 1e-12
        accepted = False
        while not accepted and mu < 1e10:
            step = -np.linalg.solve(jtj + mu * np.diag(scaling), g)
            q_new = np.clip(q + step[:10], lower, upper)
            rot_new = _rotation(step[10:13]) @ rot
            shift_new = shift + step[13:16]
            if shift_new[2] < 0.02:  # the hand stays in front of the lens
                mu *= nu
                nu *= 2
                continue
            w_shift_new = w_shift + step[16:19]
            w_scale_new = w_scale * math.exp(float(np.clip(step[19], -0.5, 0.5)))
            base_new, centres_new = model.points(q_new)
            rotated_new, r_new = evaluate(
                q_new, base_new, rot_new, shift_new, w_scale_new, w_shift_new
            )
            cost_new = float(r_new @ r_new)
            predicted = float(step @ (mu * scaling * step - g))
            rho = (cost - cost_new) / predicted if predicted > 0 else -1.0
            if rho > 0:
                accepted = True
                decrease = cost - cost_new
                q, base, rot, shift, centres = q_new, base_new, rot_new, shift_new, centres_new
                w_shift, w_scale, rotated, r, cost = w_shift_new, w_scale_new, rotated_new, r_new, cost_new
                mu *= max(1 / 3, 1 - (2 * rho - 1) ** 3)
                nu = 2.0
            else:
                mu *= nu
                nu *= 2
        if not accepted or decrease <= 1e-4 * cost or float(np.abs(step[:13]).max()) < 1e-4:
            break
    total = float(2 * (terms.image**2).sum() + (terms.world**2).sum())
    image_rms = float(np.sqrt(np.mean((project(rotated + shift, terms.f) - uv) ** 2)))
    return ImageFit(q, rot, shift, math.sqrt(cost / max(total, 1e-12)), image_rms, iterations)


OFFSET_PRIOR = 0.3  # residual metres per metre of landmark offset: 1 cm costs 3 mm


def calibrate_model(
    frames: list[tuple[np.ndarray, np.ndarray | None]],
    postures: list[np.ndarray],
    world_weights: np.ndarray,
    image_weights: np.ndarray,
    f: float,
) -> HandModel:
    """Landmark offsets (:class:`~app.streams.keypoint_model.HandModel`) from frames of
    calibration poses whose joint angles are known (``postures``: the flat hand, the
    fist): each frame's placement (rotation, camera translation, the world term's shift
    and scale) is solved together with the offsets, the joints held at their known
    angles. ``frames``: (world points (21, 3), image uv (21, 2) or None) of a right hand.
    Needs scipy."""
    from scipy.optimize import least_squares

    if not frames or len(frames) != len(postures):
        raise KeypointError("calibration needs one known posture per frame")
    starts = []
    for (points, uv), q in zip(frames, postures, strict=True):
        base = hand_keypoints(q)
        rot0, w_scale0, w_shift0 = _kabsch(base[_PALM], points[_PALM])
        shift0 = initial_translation(base @ rot0.T, uv, f) if uv is not None else np.zeros(3)
        starts.append((rot0, w_scale0, w_shift0, shift0, float(shift0[2]) / f))
    n = len(frames)
    movable = np.arange(1, N_LANDMARKS)  # the wrist's offset would only follow its noise

    def residual(x: np.ndarray) -> np.ndarray:
        offsets = np.zeros((N_LANDMARKS, 3))
        offsets[movable] = x[10 * n :].reshape(-1, 3)
        model = HandModel(offsets=np.clip(offsets, -0.029, 0.029))
        parts = []
        for k, ((points, uv), q) in enumerate(zip(frames, postures, strict=True)):
            rot0, w_scale0, w_shift0, shift0, metres = starts[k]
            p = x[10 * k : 10 * k + 10]
            rotated = model.points(q)[0] @ (_rotation(p[:3]) @ rot0).T
            world_model = w_scale0 * math.exp(p[9]) * rotated + w_shift0 + p[6:9]
            parts.append(((world_model - points) * world_weights).ravel())
            if uv is not None:
                cam = rotated + shift0 + p[3:6]
                parts.append(((project(cam, f) - uv) * (metres * image_weights[:, None])).ravel())
        parts.append(OFFSET_PRIOR * x[10 * n :])
        return np.concatenate(parts)

    x0 = np.zeros(10 * n + 3 * len(movable))
    result = least_squares(residual, x0, method="trf", max_nfev=200)
    offsets = np.zeros((N_LANDMARKS, 3))
    offsets[movable] = result.x[10 * n :].reshape(-1, 3)
    return HandModel(offsets=np.clip(offsets, -0.029, 0.029))

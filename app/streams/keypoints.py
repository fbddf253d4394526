"""Hand keypoints (21 landmarks, MediaPipe's order, metres) -> the 10 joints of the hand.

A ``keypoints`` sample carries the 21 landmarks as 63 numbers (``wrist.x``,
``wrist.y``, ``wrist.z``, ``thumb_cmc.x`` ...): MediaPipe's world landmarks, metres,
axes of the camera (x right, y down, z away from the lens), origin near the hand.

:class:`KeypointRetargeter` turns them into the *human hand posture* -- the joint
angles of :data:`synergies.hand.HAND` -- by fitting the hand's own kinematic model to
them: joint angles, a rotation, a translation and a scale such that the model's 21
keypoints (:func:`hand_keypoints`, the geometry of ``hand_assets.hand``) land on the
observed ones, in the least-squares sense, within the joint limits (a few
Levenberg-Marquardt steps, warm-started from the previous frame).

Why a fit and not angles between bone vectors: measured on rendered hands with known
angles (``bench/camera.py``), MediaPipe's landmarks are good across the image but
poor in depth, and depth is where a palm facing the camera flexes its fingers. Angles
read off pairs of landmarks inherit every landmark's error in full and can describe
hands no hand can make (a PIP bent backwards, a finger that bends sideways); the fit
weighs every landmark against all the others, trusts depth less (``depth_weight``),
keeps the DIP coupled to the PIP as the hand has it and stays in the joint limits.
On the same frames the fit's error is about 25 % lower than the palm-frame angles'
(docs/camera.md). Both simpler methods are in ``app.streams.keypoint_angles``
(``bone_angles``: angles between bone vectors in a palm frame, a reference;
``naive_angles``: plain angles between consecutive bones, the baseline).

A left hand is mirrored (x -> -x) into a right one first (``hand="left"``).

A camera sample also carries the image landmarks; this retargeter ignores them (the
world-only fit, also what replays recordings made before them), and
``app.streams.keypoint_image.ImageRetargeter`` -- what the pipeline uses -- fits them too.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from app.streams.levenberg_marquardt import levenberg_marquardt
from hand_assets import hand as hand_geometry
from synergies.errors import FdmsError
from synergies.hand import HAND

FINGERS_4: tuple[str, ...] = ("index", "middle", "ring", "pinky")
LANDMARKS: tuple[str, ...] = (
    "wrist",
    "thumb_cmc",
    "thumb_mcp",
    "thumb_ip",
    "thumb_tip",
    *(f"{f}_{p}" for f in FINGERS_4 for p in ("mcp", "pip", "dip", "tip")),
)
N_LANDMARKS = len(LANDMARKS)  # 21
KEYPOINT_CHANNELS: tuple[str, ...] = tuple(f"{n}.{a}" for n in LANDMARKS for a in "xyz")
HANDS: tuple[str, ...] = ("right", "left")
MIN_SPAN_M = 0.01  # a hand is 10-20 cm long; keypoints closer together than this are no hand
# Landmarks that do not move with the fingers: the palm (for the first rotation guess).
_PALM = np.array([0, 1, 5, 9, 13, 17])
_FINGER_BASE = np.array([5, 9, 13, 17])
_SPLAY = hand_geometry.THUMB_SPLAY


class KeypointError(FdmsError):
    """Keypoints that are not 21 finite 3-D points, or a bad retargeting setting."""


def as_points(values: np.ndarray) -> np.ndarray:
    """(63,) sample values or (21, 3) points -> (21, 3) float array; KeypointError else."""
    points = np.asarray(values, dtype=float)
    if points.shape == (3 * N_LANDMARKS,):
        points = points.reshape(N_LANDMARKS, 3)
    if points.shape != (N_LANDMARKS, 3):
        raise KeypointError(f"keypoints must be {N_LANDMARKS} x 3 numbers, got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise KeypointError("keypoints contain NaN or inf")
    if float(np.abs(points - points.mean(axis=0)).max()) < MIN_SPAN_M:
        raise KeypointError("keypoints span less than 1 cm; that is no hand")
    return points


# ---- the hand's keypoints at a posture ---------------------------------------------------
_MCP = np.array([spec.mcp_pos for spec in hand_geometry.FINGERS])  # (4, 3)
_LENGTHS = np.array([spec.lengths for spec in hand_geometry.FINGERS])  # (4, 3)
_X = np.array([1.0, 0.0, 0.0])  # every finger joint's axis (flexion is about the palm's x)
_THUMB_AXIS = np.array([0.0, 0.0, -1.0])  # thumb_rot


def _thumb_frame(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The thumb metacarpal's direction and the in-plane direction its phalanges flex
    towards, after the rotation ``r`` (n,) about the palm's long axis."""
    c, s = np.cos(r), np.sin(r)
    sin_s, cos_s = math.sin(_SPLAY), math.cos(_SPLAY)
    along = np.stack([c * sin_s, -s * sin_s, np.full_like(r, cos_s)], axis=-1)
    across = np.stack([c * cos_s, -s * cos_s, np.full_like(r, -sin_s)], axis=-1)
    return along, across


def hand_keypoints(postures: np.ndarray) -> np.ndarray:
    """Landmarks of the paper's hand at ``postures`` (..., 10), in its hand frame
    (x radial, y dorsal, z distal, origin at the wrist crease), metres: (..., 21, 3).

    Joint centres of ``hand_assets.hand``: the wrist site, the thumb's CMC, MCP and IP
    and tip, then MCP, PIP, DIP and tip of each finger; DIP = PIP / 1.1 and thumb IP =
    thumb MCP / 1.1, the hand's couplings."""
    q = np.asarray(postures, dtype=float)
    batch = q.shape[:-1]
    q = q.reshape(-1, HAND.n_joints)
    n = q.shape[0]
    # Fingers: planar chains about x; the cumulative angle of each phalanx from the palm.
    mcp, pip = q[:, 2::2], q[:, 3::2]  # (n, 4)
    angles = np.stack([mcp, mcp + pip, mcp + pip * (1 + 1 / hand_geometry.PIP_DIP_RATIO)], -1)
    bones = _LENGTHS[None, :, :, None] * np.stack(
        [np.zeros_like(angles), -np.sin(angles), np.cos(angles)], axis=-1
    )  # (n, 4, 3, 3)
    fingers = _MCP[None, :, None, :] + np.concatenate(
        [np.zeros((n, 4, 1, 3)), np.cumsum(bones, axis=2)], axis=2
    )  # (n, 4, 4, 3): MCP, PIP, DIP, tip
    # Thumb: rotation r about the palm's long axis (-z) carries the metacarpal out of the
    # palm plane; the MCP flexion t then swings the phalanges about the thumb's own axis.
    along, across = _thumb_frame(q[:, 0])
    t = q[:, 1:2]
    t2 = t * (1 + 1 / hand_geometry.THUMB_IP_RATIO)
    meta, prox, dist = hand_geometry.THUMB_LENGTHS
    cmc = np.broadcast_to(np.asarray(hand_geometry.THUMB_CMC), (n, 3))
    p2 = cmc + meta * along
    p3 = p2 + prox * (np.cos(t) * along - np.sin(t) * across)
    p4 = p3 + dist * (np.cos(t2) * along - np.sin(t2) * across)
    thumb = np.stack([np.zeros((n, 3)), cmc, p2, p3, p4], axis=1)
    out = np.concatenate([thumb, fingers.reshape(n, 16, 3)], axis=1)
    return out.reshape(*batch, N_LANDMARKS, 3)


def _x_cross(v: np.ndarray) -> np.ndarray:
    """x x v for the palm's x axis (every finger joint's): (0, -v_z, v_y)."""
    out = np.zeros_like(v)
    out[..., 1] = -v[..., 2]
    out[..., 2] = v[..., 1]
    return out


def _cross(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """a x v for one axis ``a`` (3,) and points ``v`` (..., 3) (np.cross costs several
    times more on arrays this small)."""
    out = np.empty_like(v)
    out[..., 0] = a[1] * v[..., 2] - a[2] * v[..., 1]
    out[..., 1] = a[2] * v[..., 0] - a[0] * v[..., 2]
    out[..., 2] = a[0] * v[..., 1] - a[1] * v[..., 0]
    return out


_FINGER_COLUMNS = np.eye(HAND.n_joints)[2:].reshape(4, 2, HAND.n_joints)  # mcp, pip per finger


def keypoint_jacobian(posture: np.ndarray, points: np.ndarray) -> np.ndarray:
    """d(keypoints)/d(joints) at ``posture`` (10,) whose keypoints are ``points`` (21, 3):
    (21, 3, 10). A hinge with axis a through c moves a point p by a x (p - c); a coupled
    joint (DIP, thumb IP) adds its share about its own centre."""
    jac = np.zeros((N_LANDMARKS, 3, HAND.n_joints))
    jac[2:5, :, 0] = _cross(_THUMB_AXIS, points[2:5] - points[1])
    along, across = _thumb_frame(np.array([posture[0]]))
    axis = _cross(across[0], along[0])
    jac[3:5, :, 1] = _cross(axis, points[3:5] - points[2])
    jac[4, :, 1] += _cross(axis, points[4] - points[3]) / hand_geometry.THUMB_IP_RATIO
    f = points[5:].reshape(4, 4, 3)  # MCP, PIP, DIP, tip of each finger
    d_mcp = np.zeros((4, 4, 3))
    d_mcp[:, 1:] = _x_cross(f[:, 1:] - f[:, :1])
    d_pip = np.zeros((4, 4, 3))
    d_pip[:, 2:] = _x_cross(f[:, 2:] - f[:, 1:2])
    d_pip[:, 3] += _x_cross(f[:, 3] - f[:, 2]) / hand_geometry.PIP_DIP_RATIO
    jac[5:] = (
        d_mcp[..., None] * _FINGER_COLUMNS[:, None, None, 0]
        + d_pip[..., None] * _FINGER_COLUMNS[:, None, None, 1]
    ).reshape(16, 3, HAND.n_joints)
    return jac


# ---- the fit ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class FitConfig:
    """Weights of the fit. ``depth_weight`` scales the residual along the camera's z
    (MediaPipe's least reliable coordinate); ``wrist_weight`` the wrist's, which
    detectors place anywhere from the crease to the forearm."""

    depth_weight: float = 0.5
    wrist_weight: float = 0.0
    max_iterations: int = 30
    restart_residual_m: float = 0.012  # a warm start worse than this also tries cold starts
    # With image landmarks (app.streams.keypoint_image): the image term's weight (0: the
    # world-only fit), the 3-D term's depth weight, the image depth's share in the 3-D
    # points, the camera's assumed vertical field of view. Chosen on the benchmark's
    # tuning half (docs/camera.md).
    image_weight: float = 1.0
    image_depth_weight: float = 1.0
    image_depth_blend: float = 0.5
    fov_deg: float = 50.0

    def __post_init__(self) -> None:
        for name in (
            "depth_weight",
            "wrist_weight",
            "restart_residual_m",
            "image_weight",
            "image_depth_weight",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise KeypointError(f"{name} must be a number >= 0, got {value!r}")
        if self.max_iterations < 1:
            raise KeypointError("max_iterations must be at least 1")
        if not (math.isfinite(self.image_depth_blend) and 0 <= self.image_depth_blend <= 1):
            raise KeypointError(
                f"image_depth_blend must be within 0..1, got {self.image_depth_blend!r}"
            )
        if not (math.isfinite(self.fov_deg) and 10.0 <= self.fov_deg <= 150.0):
            raise KeypointError(f"fov_deg must be within 10..150 degrees, got {self.fov_deg!r}")


@dataclass(frozen=True)
class KeypointFit:
    posture: np.ndarray  # (10,) rad, within the joint limits
    residual_m: float  # weighted RMS distance of the fitted keypoints from the observed
    iterations: int


def _rotation_columns(p: np.ndarray) -> np.ndarray:
    """d(exp([w]x) p)/dw at w = 0 for each point: column k is e_k x p, (n, 3, 3)."""
    out = np.zeros((len(p), 3, 3))
    out[:, 1, 0], out[:, 2, 0] = -p[:, 2], p[:, 1]
    out[:, 0, 1], out[:, 2, 1] = p[:, 2], -p[:, 0]
    out[:, 0, 2], out[:, 1, 2] = -p[:, 1], p[:, 0]
    return out


def _rotation(w: np.ndarray) -> np.ndarray:
    """exp([w]x) (Rodrigues)."""
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = w / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * (kx @ kx)


def _kabsch(model: np.ndarray, observed: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Rotation, scale and translation that best map ``model`` points onto ``observed``."""
    mc, oc = model.mean(axis=0), observed.mean(axis=0)
    a, b = model - mc, observed - oc
    u, _, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    rot = (u @ np.diag([1.0, 1.0, d]) @ vt).T
    scale = float(np.sqrt((b**2).sum() / max((a**2).sum(), 1e-12)))
    return rot, scale, oc - scale * (rot @ mc)


class KeypointRetargeter:
    """Keypoints -> hand posture by fitting the hand's kinematics (see the module doc).

    Stateful: each fit starts from the previous one (a video changes little between
    frames); :meth:`reset` forgets it (the hand left the view)."""

    _COLD_STARTS = (0.3, 0.9)  # an open and a closed hand: a curled finger is a local minimum

    def __init__(self, hand: str = "right", config: FitConfig | None = None) -> None:
        if hand not in HANDS:
            raise KeypointError(f"unknown hand {hand!r}; valid: {', '.join(HANDS)}")
        self.hand = hand
        self.config = config or FitConfig()
        self._weights = np.ones((N_LANDMARKS, 3))
        self._weights[0] *= self.config.wrist_weight
        self._weights[:, 2] *= self.config.depth_weight
        self._last: np.ndarray | None = None

    def reset(self) -> None:
        self._last = None

    def observed(self, values: np.ndarray) -> np.ndarray:
        """(21, 3) points of a right hand: a left hand's are mirrored."""
        points = as_points(values)
        return points * np.array([-1.0, 1.0, 1.0]) if self.hand == "left" else points

    def fit(self, values: np.ndarray) -> KeypointFit:
        """``values``: the 63 world coordinates, or those and the 63 image ones
        (``keypoint_image.IMAGE_CHANNELS``), which :meth:`_image_solver` may use."""
        flat = np.asarray(values, dtype=float)
        image = None
        if flat.shape == (6 * N_LANDMARKS,):
            flat, image = flat[: 3 * N_LANDMARKS], flat[3 * N_LANDMARKS :]
        points = self.observed(flat)
        solve = self._solve if image is None else self._image_solver(points, image)
        starts = [] if self._last is None else [self._last]
        best: KeypointFit | None = None
        for start in [*starts, *(np.full(HAND.n_joints, v) for v in self._COLD_STARTS)]:
            result = solve(points, start)
            if best is None or result.residual_m < best.residual_m:
                best = result
            if starts and best.residual_m <= self.config.restart_residual_m:
                break  # the warm start is good: no cold starts needed
        assert best is not None
        self._last = best.posture
        return best

    def __call__(self, values: np.ndarray) -> np.ndarray:
        return self.fit(values).posture

    def _image_solver(self, points: np.ndarray, image: np.ndarray) -> Callable:
        """How to fit a sample that has image landmarks too: this class ignores them (the
        world-only fit); ``keypoint_image.ImageRetargeter`` fits them."""
        return self._solve

    def _residual(self, keypoints: np.ndarray, pose: tuple, points: np.ndarray) -> np.ndarray:
        rot, scale, shift = pose
        model = scale * (keypoints @ rot.T) + shift
        return ((model - points) * self._weights).ravel()

    def _solve(self, points: np.ndarray, q0: np.ndarray) -> KeypointFit:
        """Levenberg-Marquardt (Marquardt's scaling, Nielsen's damping update) over the
        joints, a rotation (updated on the left), the shift and the log of the scale;
        the joints are kept in their limits by projection."""
        lower, upper = HAND.lower, HAND.upper
        q = np.clip(q0, lower, upper)
        base = hand_keypoints(q)
        pose = _kabsch(base[_PALM], points[_PALM])
        eye3 = np.broadcast_to(np.eye(3), (N_LANDMARKS, 3, 3))
        State = tuple[np.ndarray, tuple, np.ndarray]  # joints, pose, model keypoints

        def jacobian(state: State) -> np.ndarray:
            q, (rot, scale, _), base = state
            placed = scale * (base @ rot.T)  # model points before the shift
            d_joints = scale * (rot @ keypoint_jacobian(q, base))
            jac = np.concatenate(
                [d_joints, _rotation_columns(placed), eye3, placed[:, :, None]], axis=2
            )
            return (jac * self._weights[:, :, None]).reshape(3 * N_LANDMARKS, -1)

        def trial(state: State, step: np.ndarray) -> tuple[State, np.ndarray]:
            q, (rot, scale, shift), _ = state
            q_new = np.clip(q + step[:10], lower, upper)
            pose_new = (
                _rotation(step[10:13]) @ rot,
                scale * math.exp(float(np.clip(step[16], -0.5, 0.5))),
                shift + step[13:16],
            )
            base_new = hand_keypoints(q_new)
            return (q_new, pose_new, base_new), self._residual(base_new, pose_new, points)

        (q, _, _), cost, iterations = levenberg_marquardt(
            (q, pose, base),
            self._residual(base, pose, points),
            jacobian,
            trial,
            max_iterations=self.config.max_iterations,
            small_step=(13, 1e-4),  # an angle step too small to matter
        )
        weight_total = float((self._weights**2).sum())
        return KeypointFit(q, math.sqrt(cost / weight_total), iterations)

"""A simulated webcam looking at the simulated hand: images with known joint angles.

The camera source (``app.streams.sources.camera``) is measured against these: the hand
is posed at a known posture, turned so that its palm faces the camera the way a
person's hand faces a webcam, rendered offscreen (``MUJOCO_GL=egl`` where there is no
display), and the detected landmarks are compared with the posture that made them.

The model is built in memory from ``hand_assets.hand`` (the same kinematics as every
scene: joint axes, phalanx lengths, DIP/IP couplings) on a fixed mount, with the arm
left out. Only how it *looks* changes, and only here (the committed MJCF and every
physics geom are untouched; ``app.sim.hand_look`` builds the looks):
``look="stock"`` shows the scenes' own visual geoms; ``look="skin"`` replaces the box
palm and its two dark pads by one smooth skin-coloured hull with thenar and
hypothenar bulges, thickens the thumb's metacarpal into a thenar web and adds a
forearm -- a hand MediaPipe's detector, trained on human hands, can
recognise; ``look="hand"`` adds what fingers have and capsules lack (knuckle bulges,
fingernails), which MediaPipe uses to place the joints (the default).

Truth: :meth:`HandCamera.landmarks` gives the 21 MediaPipe landmarks of the posture
(wrist, thumb CMC/MCP/IP/tip, then MCP/PIP/DIP/tip of each finger) as the model's
joint centres, in the camera's frame (x right, y down, z away from the camera, metres).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from app.sim.hand_look import hand_look, skin_look
from hand_assets import hand
from hand_assets.mjcf import quat_from_matrix, sub, to_text
from hand_assets.scene import full_hand_qpos
from synergies.errors import FdmsError
from synergies.hand import HAND

WIDTH, HEIGHT = 640, 480
FOVY_DEG = 45.0  # a webcam's vertical field of view is 40-50 deg
LOOKS: tuple[str, ...] = ("skin", "stock", "hand")
BACKGROUND = "0.33 0.36 0.40"
_LONG_FINGERS = tuple(spec.name for spec in hand.FINGERS)


@dataclass(frozen=True)
class View:
    """How the hand is turned in front of the camera, from palm-facing, fingers up.

    ``yaw`` turns the hand about its long axis (positive: the thumb side away from the
    camera), ``pitch`` tips the fingertips away from (+) or towards (-) the camera,
    ``roll`` leans the fingers sideways in the image plane; degrees. ``distance`` is
    from the camera to the middle of the palm, metres.
    """

    name: str
    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0
    distance: float = 0.40


# Views in which a person's hand faces a webcam: palm towards the lens, fingers up,
# turned up to ~35 deg either way. Edge-on and back-of-hand views are not among them
# (a person who wants to be tracked shows the palm).
VIEWS: tuple[View, ...] = (
    View("front"),
    View("thumb-away", yaw=30.0),
    View("thumb-near", yaw=-30.0),
    View("tipped-back", pitch=25.0),
    View("tipped-fwd", pitch=-20.0),
    View("leaning", roll=-25.0, yaw=15.0),
    View("oblique", yaw=25.0, pitch=20.0, roll=10.0, distance=0.45),
)


def view_named(name: str) -> View:
    for view in VIEWS:
        if view.name == name:
            return view
    raise FdmsError(f"unknown view {name!r}; valid: {', '.join(v.name for v in VIEWS)}")


def _rot(axis: str, degrees: float) -> np.ndarray:
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def hand_orientation(view: View) -> np.ndarray:
    """World rotation of the hand frame for ``view``. The camera sits on world -y
    looking along +y with z up; the hand's dorsal axis (+y) then points away from it."""
    # yaw about the hand's long axis (z), pitch about the camera's horizontal (x),
    # roll about the viewing axis (y); the thumb (+x) is on the image's right.
    return _rot("y", -view.roll) @ _rot("x", view.pitch) @ _rot("z", view.yaw)


def build_camera_mjcf(look: str = "hand") -> str:
    """The hand alone on a mocap mount in front of a plain background, as MJCF text."""
    if look not in LOOKS:
        raise FdmsError(f"unknown look {look!r}; valid: {', '.join(LOOKS)}")
    root = ET.Element("mujoco", model=f"hand_camera_{look}")
    sub(root, "compiler", angle="radian", autolimits="true")
    visual = sub(root, "visual")
    # The headlight alone: a key light as from a desk lamp, or shadows, cost a fifth of
    # the stills' detections and make the rest worse (docs/camera.md, fifth round).
    sub(visual, "headlight", diffuse="0.35 0.35 0.35", ambient="0.35 0.35 0.35", specular="0 0 0")
    sub(visual, "global", offwidth=WIDTH, offheight=HEIGHT, fovy=FOVY_DEG)
    default = sub(root, "default")
    main = sub(default, "default", class_="fdms")
    hand.add_defaults(main)
    asset = sub(root, "asset")
    sub(
        asset,
        "texture",
        type="skybox",
        builtin="flat",
        rgb1=BACKGROUND,
        rgb2=BACKGROUND,
        width=8,
        height=8,
    )
    world = sub(root, "worldbody")
    mount = sub(world, "body", name="mount", mocap="true", childclass="fdms")
    forearm_rgba = hand.SKIN
    sub(
        mount,
        "geom",
        name="forearm",
        type="capsule",
        fromto=(0, 0.002, -0.01, 0, 0.004, -0.24),
        size=0.027,
        rgba=forearm_rgba,
        contype=0,
        conaffinity=0,
        group=2,
    )
    hand.add_hand(mount)
    hand.add_couplings(sub(root, "equality"))
    if look != "stock":
        (hand_look if look == "hand" else skin_look)(root)
        forearm = next(g for g in root.iter("geom") if g.get("name") == "forearm")
        forearm.attrib.pop("rgba")
        forearm.set("material", "skin")
    return to_text(root, "hand_camera: render-only model of the fdms hand (not a scene)")


def _headless_gl() -> None:
    """Render with EGL when there is no display. MuJoCo picks its GL backend when it is
    first imported (``MUJOCO_GL``); a process that imported it without saying so would
    try GLFW, which needs an X display, so switch that one choice to EGL."""
    if os.environ.get("DISPLAY") or os.environ.get("MUJOCO_GL", "glfw") != "glfw":
        return
    from mujoco.egl import GLContext
    from mujoco.rendering.classic import gl_context

    gl_context.GLContext = GLContext


_TRUTH_BODIES: tuple[tuple[str, str], ...] = (
    ("site", "wrist"),
    ("body", "thumb_base"),
    ("body", "thumb_proximal"),
    ("body", "thumb_distal"),
    ("site", "thumb_tip"),
) + tuple(
    (kind, f"{finger}_{part}")
    for finger in _LONG_FINGERS
    for kind, part in (
        ("body", "proximal"),
        ("body", "middle"),
        ("body", "distal"),
        ("site", "tip"),
    )
)


class HandCamera:
    """Offscreen renderer of the hand at a posture and a :class:`View` (RGB uint8)."""

    def __init__(self, width: int = WIDTH, height: int = HEIGHT, look: str = "hand") -> None:
        import mujoco

        self._mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(build_camera_mjcf(look))
        self.data = mujoco.MjData(self.model)
        self.width, self.height = width, height
        self._renderer: mujoco.Renderer | None = None  # made on the first render (GL)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        self._option.geomgroup[2] = 1  # visual geoms only: no collision capsules, no sites
        self._qpos_index = {
            name: int(self.model.joint(name).qposadr[0])
            for name in full_hand_qpos(tuple(HAND.flat_posture()))
        }
        self._truth = [
            (kind, self.model.site(name).id if kind == "site" else self.model.body(name).id)
            for kind, name in _TRUTH_BODIES
        ]
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.azimuth, self._camera.elevation = 90.0, 0.0  # from -y, looking +y
        self._palm_centre = np.array([0.0, 0.0, 0.055])

    def pose(self, posture: np.ndarray, view: View) -> None:
        """Put the hand at ``posture`` (10 joints, rad; couplings applied) and ``view``."""
        q = np.asarray(posture, dtype=float)
        if q.shape != (HAND.n_joints,) or not np.all(np.isfinite(q)):
            raise FdmsError(f"posture must be {HAND.n_joints} finite angles")
        for name, value in full_hand_qpos(tuple(HAND.clamp(q))).items():
            self.data.qpos[self._qpos_index[name]] = value
        rot = hand_orientation(view)
        # The palm's middle stays at the world origin, where the camera looks.
        self.data.mocap_pos[0] = -rot @ self._palm_centre
        self.data.mocap_quat[0] = quat_from_matrix(rot)
        self._mj.mj_kinematics(self.model, self.data)
        self._camera.lookat[:] = 0.0
        self._camera.distance = view.distance

    def render(self, posture: np.ndarray, view: View) -> np.ndarray:
        """(height, width, 3) uint8 image of the hand at ``posture`` seen in ``view``."""
        self.pose(posture, view)
        if self._renderer is None:
            _headless_gl()
            self._renderer = self._mj.Renderer(self.model, self.height, self.width)
        self._renderer.update_scene(self.data, self._camera, self._option)
        return self._renderer.render().copy()

    def landmarks(self, frame: str = "camera") -> np.ndarray:
        """The 21 landmarks (metres) of the current pose in the camera's frame (x right,
        y down, z away from the camera, which is at world (0, -distance, 0)) or, with
        ``frame="hand"``, in the hand's own frame (as ``app.streams.keypoints``)."""
        world = np.array(
            [
                self.data.site_xpos[i] if kind == "site" else self.data.xpos[i]
                for kind, i in self._truth
            ]
        )
        if frame == "hand":
            rot = self.data.xmat[self.model.body("mount").id].reshape(3, 3)
            return (world - self.data.mocap_pos[0]) @ rot
        # world x -> image right, world -z -> image down, world +y -> depth.
        return np.column_stack([world[:, 0], -world[:, 2], world[:, 1] + self._camera.distance])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> HandCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_clip(
    path: str | os.PathLike[str],
    postures: np.ndarray,
    view: View,
    fps: float = 30.0,
    *,
    look: str = "hand",
    camera: HandCamera | None = None,
) -> int:
    """Render ``postures`` (n, 10) as a Motion-JPEG AVI that ``video:PATH`` plays (needs
    OpenCV, the ``[camera]`` extra); returns the number of frames written. The project
    makes its test clips this way: none is downloaded."""
    import cv2

    own = camera is None
    cam = camera or HandCamera(look=look)
    writer = cv2.VideoWriter(
        os.fspath(path), cv2.VideoWriter_fourcc(*"MJPG"), float(fps), (cam.width, cam.height)
    )
    if not writer.isOpened():
        raise FdmsError(f"{path}: cannot write a video there")
    try:
        for q in np.asarray(postures, dtype=float):
            writer.write(cv2.cvtColor(cam.render(q, view), cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
        if own:
            cam.close()
    return len(postures)

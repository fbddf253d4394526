"""Where the 3D view looks from: the start view (the hand's palm side, the hand left of
centre so the control panel does not cover it), a view from above, and following the
hand. Pure geometry on the simulation's state; ``panels/view.py`` applies it per tab."""

from __future__ import annotations

import numpy as np

from app.dashboard.meshes import quat_to_matrix

UP = np.array([0.0, 0.0, 1.0])


def front_view(xpos: np.ndarray, xquat: np.ndarray, palm: int) -> tuple[np.ndarray, np.ndarray]:
    """(eye, look-at) facing the palm of body ``palm`` from its palmar side."""
    rotation = quat_to_matrix(xquat[palm])
    distal, palmar = rotation[:, 2], -rotation[:, 1]  # the hand frame's z and -y
    hand_centre = xpos[palm] + 0.06 * distal
    eye = hand_centre + 0.34 * palmar + 0.2 * UP
    screen_right = np.cross(hand_centre - eye, UP)
    screen_right /= np.linalg.norm(screen_right)
    look_at = hand_centre + 0.09 * screen_right
    return eye + 0.09 * screen_right, look_at


def top_view(xpos: np.ndarray, palm: int) -> tuple[np.ndarray, np.ndarray]:
    """(eye, look-at) from above the hand (a little behind it: straight down has no up)."""
    look_at = xpos[palm].copy()
    look_at[2] = max(look_at[2] - 0.15, 0.0)
    return look_at + np.array([0.0, -0.05, 0.75]), look_at

"""CyberGlove sensor layouts and the default glove -> hand joint map.

The 22-sensor CyberGlove (III) order is the manufacturer's; the 18-sensor glove is the
same without the four distal (DIJ) sensors. The default retargeting map is sparse and
linear, ``q = clip(A @ theta + b, limits)``, with ``theta`` the calibrated sensor angles
in radians. ``app/streams`` loads and saves such maps in YAML; this module only holds
the facts so the data loaders and the streams share them.
"""

from __future__ import annotations

import numpy as np

from synergies.errors import UnknownNameError
from synergies.hand import HAND

GLOVE_22: tuple[str, ...] = (
    "ThumbRotate", "ThumbMPJ", "ThumbIJ", "ThumbAb",
    "IndexMPJ", "IndexPIJ", "IndexDIJ",
    "MiddleMPJ", "MiddlePIJ", "MiddleDIJ", "MiddleIndexAb",
    "RingMPJ", "RingPIJ", "RingDIJ", "RingMiddleAb",
    "PinkieMPJ", "PinkiePIJ", "PinkieDIJ", "PinkieRingAb",
    "PalmArch", "WristPitch", "WristYaw",
)  # fmt: skip
GLOVE_18: tuple[str, ...] = tuple(name for name in GLOVE_22 if not name.endswith("DIJ"))

GLOVE_LAYOUTS: dict[int, tuple[str, ...]] = {22: GLOVE_22, 18: GLOVE_18}

# hand joint -> [(sensor, weight), ...]; a sensor missing from the layout is skipped.
DEFAULT_MAP: dict[str, tuple[tuple[str, float], ...]] = {
    "thumb_rot": (("ThumbRotate", 1.0), ("ThumbAb", 1.0)),
    "thumb_mcp": (("ThumbMPJ", 1.0),),
    "index_mcp": (("IndexMPJ", 1.0),),
    "index_pip": (("IndexPIJ", 1.0), ("IndexDIJ", 0.5)),
    "middle_mcp": (("MiddleMPJ", 1.0),),
    "middle_pip": (("MiddlePIJ", 1.0), ("MiddleDIJ", 0.5)),
    "ring_mcp": (("RingMPJ", 1.0),),
    "ring_pip": (("RingPIJ", 1.0), ("RingDIJ", 0.5)),
    "pinky_mcp": (("PinkieMPJ", 1.0),),
    "pinky_pip": (("PinkiePIJ", 1.0), ("PinkieDIJ", 0.5)),
}


def glove_layout(n_sensors: int) -> tuple[str, ...]:
    try:
        return GLOVE_LAYOUTS[n_sensors]
    except KeyError:
        raise UnknownNameError("CyberGlove sensor count", str(n_sensors), ("18", "22")) from None


def default_retarget_matrix(layout: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b)`` with ``A`` of shape (10, len(layout)) for the default map."""
    matrix = np.zeros((HAND.n_joints, len(layout)))
    for row, joint in enumerate(HAND.joints):
        for sensor, weight in DEFAULT_MAP[joint]:
            if sensor in layout:
                matrix[row, layout.index(sensor)] = weight
    return matrix, np.zeros(HAND.n_joints)


def glove_angles_from_hand(postures: np.ndarray, layout: tuple[str, ...]) -> np.ndarray:
    """A plausible glove reading (radians) for hand postures (n, 10) -> (n, len(layout)).

    Inverse of the default map for synthetic data: MCP/PIP/thumb sensors carry the
    joint, DIJ sensors follow PIP the way human DIP follows PIP (about 2/3), PIJ
    takes what is left so that the default map reproduces the hand posture exactly
    before clipping; abduction, palm arch and wrist sensors stay near zero.
    """
    postures = np.atleast_2d(postures)
    angles = np.zeros((postures.shape[0], len(layout)))
    col = {name: i for i, name in enumerate(layout)}
    angles[:, col["ThumbRotate"]] = postures[:, HAND.joint_index("thumb_rot")]
    angles[:, col["ThumbMPJ"]] = postures[:, HAND.joint_index("thumb_mcp")]
    for finger, prefix in (
        ("index", "Index"),
        ("middle", "Middle"),
        ("ring", "Ring"),
        ("pinky", "Pinkie"),
    ):
        mcp = postures[:, HAND.joint_index(f"{finger}_mcp")]
        pip = postures[:, HAND.joint_index(f"{finger}_pip")]
        angles[:, col[f"{prefix}MPJ"]] = mcp
        if f"{prefix}DIJ" in col:
            # pip = PIJ + 0.5 * DIJ with DIJ = 2/3 * PIJ  =>  PIJ = 0.75 * pip
            pij = 0.75 * pip
            angles[:, col[f"{prefix}PIJ"]] = pij
            angles[:, col[f"{prefix}DIJ"]] = (2.0 / 3.0) * pij
        else:
            angles[:, col[f"{prefix}PIJ"]] = pip
    return angles

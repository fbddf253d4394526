"""The 33 grasps of the Feix GRASP taxonomy as target postures of the 10-DoF hand.

These are *authored*, not measured: for each grasp the thumb opposition, thumb MCP
and the MCP/PIP flexion of every finger were set by hand (radians) from the
taxonomy's description and pictures -- opposition type (palm / pad / side), thumb
abducted or adducted, which fingers are in contact and how wrapped they are. A
finger that is not part of the grasp is relaxed or tucked the way a human hand
holds it. See docs/data.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synergies.hand import HAND


@dataclass(frozen=True)
class Grasp:
    number: int  # Feix taxonomy number
    name: str
    posture: np.ndarray  # (10,) radians, canonical joint order


# number, name, (thumb_rot, thumb_mcp), index, middle, ring, pinky as (mcp, pip)
_TABLE: tuple[tuple[int, str, tuple[float, ...]], ...] = (
    (1, "Large Diameter", (1.20, 0.30, 0.80, 0.70, 0.80, 0.70, 0.80, 0.75, 0.85, 0.80)),
    (2, "Small Diameter", (1.30, 0.70, 1.20, 1.40, 1.25, 1.45, 1.30, 1.50, 1.30, 1.50)),
    (3, "Medium Wrap", (1.25, 0.50, 1.00, 1.10, 1.05, 1.15, 1.10, 1.20, 1.15, 1.25)),
    (4, "Adducted Thumb", (0.30, 0.20, 1.10, 1.20, 1.15, 1.25, 1.20, 1.30, 1.25, 1.35)),
    (5, "Light Tool", (1.00, 0.50, 0.90, 1.00, 1.10, 1.30, 1.20, 1.40, 1.30, 1.45)),
    (6, "Prismatic 4 Finger", (1.40, 0.40, 0.60, 0.30, 0.60, 0.30, 0.62, 0.32, 0.65, 0.35)),
    (7, "Prismatic 3 Finger", (1.40, 0.45, 0.60, 0.35, 0.60, 0.35, 0.65, 0.40, 1.20, 1.40)),
    (8, "Prismatic 2 Finger", (1.40, 0.50, 0.62, 0.38, 0.65, 0.40, 1.15, 1.35, 1.25, 1.45)),
    (9, "Palmar Pinch", (1.30, 0.30, 0.70, 0.20, 0.30, 0.30, 0.30, 0.30, 0.30, 0.30)),
    (10, "Power Disk", (1.00, 0.30, 0.70, 0.50, 0.72, 0.52, 0.75, 0.55, 0.78, 0.58)),
    (11, "Power Sphere", (1.20, 0.40, 0.80, 0.80, 0.85, 0.85, 0.95, 0.95, 1.05, 1.00)),
    (12, "Precision Disk", (1.20, 0.30, 0.50, 0.40, 0.52, 0.42, 0.55, 0.45, 0.58, 0.48)),
    (13, "Precision Sphere", (1.30, 0.35, 0.60, 0.60, 0.62, 0.62, 0.66, 0.66, 0.70, 0.70)),
    (14, "Tripod", (1.35, 0.40, 0.70, 0.60, 0.75, 0.65, 0.90, 0.90, 1.00, 1.00)),
    (15, "Fixed Hook", (0.20, 0.10, 0.30, 1.50, 0.30, 1.55, 0.32, 1.55, 0.35, 1.50)),
    (16, "Lateral", (0.35, 0.50, 1.10, 1.20, 1.20, 1.30, 1.25, 1.35, 1.30, 1.40)),
    (17, "Index Finger Extension", (1.10, 0.50, 0.30, 0.10, 1.20, 1.30, 1.25, 1.35, 1.30, 1.40)),
    (18, "Extension Type", (1.40, 0.20, 0.30, 0.10, 0.30, 0.10, 0.32, 0.12, 0.35, 0.15)),
    (19, "Distal Type", (1.00, 0.60, 0.90, 0.90, 0.90, 0.90, 0.80, 0.80, 0.70, 0.70)),
    (20, "Writing Tripod", (1.20, 0.50, 0.60, 0.40, 0.80, 0.90, 1.10, 1.20, 1.20, 1.30)),
    (21, "Tripod Variation", (1.10, 0.50, 0.80, 0.90, 0.60, 0.40, 1.10, 1.20, 1.20, 1.20)),
    (22, "Parallel Extension", (1.50, 0.15, 0.70, 0.05, 0.70, 0.05, 0.72, 0.06, 0.75, 0.08)),
    (23, "Adduction Grip", (0.50, 0.30, 0.30, 0.20, 0.30, 0.20, 0.90, 1.00, 1.00, 1.10)),
    (24, "Tip Pinch", (1.35, 0.60, 0.85, 1.00, 0.40, 0.50, 0.40, 0.50, 0.45, 0.55)),
    (25, "Lateral Tripod", (0.60, 0.60, 0.90, 1.10, 1.10, 1.30, 1.20, 1.40, 1.30, 1.40)),
    (26, "Sphere 4 Finger", (1.30, 0.45, 0.80, 0.70, 0.85, 0.75, 0.90, 0.80, 1.20, 1.30)),
    (27, "Quadpod", (1.35, 0.45, 0.75, 0.70, 0.80, 0.75, 0.85, 0.80, 1.00, 1.10)),
    (28, "Sphere 3 Finger", (1.30, 0.45, 0.80, 0.70, 0.85, 0.75, 1.20, 1.30, 1.30, 1.40)),
    (29, "Stick", (0.40, 0.20, 0.90, 0.60, 1.10, 1.20, 1.20, 1.30, 1.30, 1.40)),
    (30, "Palmar", (0.20, 0.10, 0.50, 0.10, 0.50, 0.10, 0.52, 0.12, 0.55, 0.15)),
    (31, "Ring", (1.10, 0.60, 0.80, 1.10, 0.90, 1.20, 1.00, 1.30, 1.00, 1.30)),
    (32, "Ventral", (0.30, 0.20, 0.30, 0.70, 0.90, 1.20, 1.10, 1.30, 1.20, 1.40)),
    (33, "Inferior Pincer", (1.20, 0.70, 1.10, 1.30, 0.90, 1.10, 0.90, 1.10, 0.90, 1.10)),
)

FEIX_GRASPS: tuple[Grasp, ...] = tuple(
    Grasp(number, name, HAND.clamp(np.array(values, dtype=float)))
    for number, name, values in _TABLE
)


def grasp_targets() -> np.ndarray:
    """The 33 target postures, (33, 10), in taxonomy order."""
    return np.stack([g.posture for g in FEIX_GRASPS])

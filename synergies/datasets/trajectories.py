"""Synthetic human-like joint trajectories at 100 Hz.

The paper measured each grasp while the hand moved from a parallel, flattened
posture to the grasp. We generate the same kind of sequence: a short rest, a
minimum-jerk reach whose duration, amplitude and per-finger onset vary like a
human's (seeded, so the data are the same on every machine), sensor-like noise,
and a short hold at the grasp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synergies.hand import HAND

RATE_HZ = 100.0


@dataclass(frozen=True)
class Variability:
    duration_s: tuple[float, float] = (0.8, 1.4)  # reach duration range
    amplitude: tuple[float, float] = (0.92, 1.05)  # scale of the reach
    finger_delay_s: float = 0.08  # max onset delay of a finger after the thumb
    joint_delay_s: float = 0.12  # extra onset delay of each joint (PIP and MCP differ)
    joint_speed: tuple[float, float] = (0.75, 1.25)  # per-joint scale of the duration
    noise_rad: float = 0.008  # std of additive noise
    rest_s: float = 0.15
    hold_s: float = 0.2


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk profile 10s^3 - 15s^4 + 6s^5 on s in [0, 1] (clipped)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def reach_trajectory(
    start: np.ndarray,
    target: np.ndarray,
    rng: np.random.Generator,
    variability: Variability = Variability(),
) -> np.ndarray:
    """(n, 10) postures from ``start`` to a perturbed ``target`` at 100 Hz."""
    v = variability
    duration = rng.uniform(*v.duration_s)
    amplitude = rng.uniform(*v.amplitude)
    delays = np.zeros(HAND.n_joints)
    for finger in HAND.fingers[1:]:
        delays[list(HAND.finger_joint_indices(finger))] = rng.uniform(0.0, v.finger_delay_s)
    # Humans do not move all joints in lockstep: each joint starts a little later
    # and takes a little longer or shorter, which curves the path in joint space.
    delays += rng.uniform(0.0, v.joint_delay_s, HAND.n_joints)
    durations = duration * rng.uniform(*v.joint_speed, HAND.n_joints)
    total = v.rest_s + float(np.max(delays + durations)) + v.hold_s
    t = np.arange(0.0, total, 1.0 / RATE_HZ)
    s = (t[:, None] - v.rest_s - delays[None, :]) / durations[None, :]
    goal = start + amplitude * (target - start)
    postures = start + minimum_jerk(s) * (goal - start)
    postures += rng.normal(0.0, v.noise_rad, postures.shape)
    return HAND.clamp(postures)

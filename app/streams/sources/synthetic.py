"""``synthetic[:SCENARIO]`` -- a simulated CyberGlove emitting raw sensor counts.

The scenario's hand motion is turned into glove angles (inverse of the default map),
leaked into neighbouring abduction/arch sensors (cross-talk), passed through the
inverse of this glove's own calibration, given sensor noise and quantised to 8-bit
counts exactly like the real glove's frames; now and then one count is 0, the
glove's "invalid" byte. ``source.calibration`` is the calibration that undoes it.

Options: ``sensors=22|18``, ``rate=100`` (Hz), ``realtime=1`` (0: as fast as the
consumer takes samples), ``seed``, ``noise`` (std of a reading, 0..1 scale),
``invalid`` (probability per sample), ``crosstalk`` (leak fraction).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from app.streams.base import QueueSource, Sample
from app.streams.calibration import Calibration
from app.streams.cyberglove.protocol import counts_from_normalised
from app.streams.drops import DropReason
from app.streams.sources.motions import RETURN_FRAMES, scenario_motion, scenario_phases
from app.streams.spec import SourceSpec, option_bool, option_float, option_int
from synergies.datasets.trajectories import RATE_HZ
from synergies.glove import glove_angles_from_hand, glove_layout

BATCH = 256

# Where flexion leaks: each abduction / arch sensor picks up the MCP flexion of the
# fingers on either side of it, as CyberGlove bend sensors do.
CROSSTALK_PAIRS: tuple[tuple[str, str], ...] = (
    ("MiddleIndexAb", "IndexMPJ"),
    ("MiddleIndexAb", "MiddleMPJ"),
    ("RingMiddleAb", "MiddleMPJ"),
    ("RingMiddleAb", "RingMPJ"),
    ("PinkieRingAb", "RingMPJ"),
    ("PinkieRingAb", "PinkieMPJ"),
    ("PalmArch", "PinkieMPJ"),
)


@dataclass(frozen=True)
class SyntheticConfig:
    scenario: str = "grasps"
    sensors: int = 22
    rate_hz: float = 100.0
    realtime: bool = True
    seed: int = 0
    noise: float = 0.002
    invalid_rate: float = 0.002
    crosstalk: float = 0.05


def glove_calibration(n_sensors: int, seed: int) -> Calibration:
    """This simulated glove's own calibration: the default, varied per sensor."""
    base = Calibration.default(n_sensors)
    rng = np.random.default_rng(seed + 7919)
    gain = base.gain * rng.uniform(0.9, 1.1, base.gain.shape)
    offset = base.offset + rng.uniform(-0.05, 0.05, base.offset.shape)
    return Calibration(base.sensors, gain, offset)


def crosstalk_matrix(layout: tuple[str, ...], leak: float) -> np.ndarray:
    c = np.eye(len(layout))
    for to, frm in CROSSTALK_PAIRS:
        if to in layout and frm in layout:
            c[layout.index(to), layout.index(frm)] = leak
    return c


class SyntheticGlove(QueueSource):
    def __init__(self, config: SyntheticConfig) -> None:
        super().__init__(f"synthetic:{config.scenario}", block_when_full=not config.realtime)
        self.config = config
        self.layout = glove_layout(config.sensors)
        self.calibration = glove_calibration(config.sensors, config.seed)
        self.motion = scenario_motion(config.scenario)
        angles = glove_angles_from_hand(self.motion, self.layout)
        self.angles = angles @ crosstalk_matrix(self.layout, config.crosstalk).T
        self._clean = self.calibration.inverse(self.angles)
        self._rng = np.random.default_rng(config.seed)
        self._set_status(f"synthetic CyberGlove, {config.sensors} sensors, {config.scenario}")

    def posture_at(self, index: int) -> np.ndarray:
        """The hand posture the glove was showing at sample ``index``."""
        return self.motion[index % len(self.motion)]

    def phase_at(self, t: float) -> str | None:
        """The task phase the demonstration was in at stream time ``t`` (None for grasps
        and during the return to the start), so a dashboard can follow the plan."""
        index = int(round(t * self.config.rate_hz)) % len(self.motion)
        current = None
        for name, start in scenario_phases(self.config.scenario):
            if index >= start:
                current = name
        demo_len = len(self.motion) - RETURN_FRAMES
        return current if index < demo_len else None

    def _batch(self, start: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Counts (n, s) for samples start..start+n and which of them are invalid."""
        idx = np.arange(start, start + n) % len(self.motion)
        readings = self._clean[idx] + self._rng.normal(
            0.0, self.config.noise, (n, len(self.layout))
        )
        counts = counts_from_normalised(readings)
        bad = self._rng.random(n) < self.config.invalid_rate
        if bad.any():
            rows = np.flatnonzero(bad)
            counts[rows, self._rng.integers(0, len(self.layout), rows.size)] = 0
        return counts, bad

    def _run(self) -> None:
        cfg = self.config
        period = 1.0 / cfg.rate_hz
        start_wall = time.perf_counter()
        i = 0
        while not self._stop.is_set():
            n = 1 if cfg.realtime else BATCH
            counts, bad = self._batch(i, n)
            for j in range(n):
                if cfg.realtime:
                    delay = start_wall + (i + j) * period - time.perf_counter()
                    if delay > 0 and self._stop.wait(delay):
                        return
                if bad[j]:
                    self._drop(DropReason.INVALID_BYTE)
                    continue
                values = (counts[j] - 1.0) / 254.0
                self._emit(
                    Sample((i + j) * period, values, self.layout, "raw", time.perf_counter())
                )
                if self._stop.is_set():
                    return
            i += n


def open_synthetic(spec: SourceSpec) -> SyntheticGlove:
    config = SyntheticConfig(
        scenario=spec.target,
        sensors=option_int(spec, "sensors", 22, (18, 22)),
        rate_hz=option_float(spec, "rate", RATE_HZ, 1.0, 100000.0),
        realtime=option_bool(spec, "realtime", True),
        seed=option_int(spec, "seed", 0),
        noise=option_float(spec, "noise", 0.002, 0.0, 0.2),
        invalid_rate=option_float(spec, "invalid", 0.002, 0.0, 1.0),
        crosstalk=option_float(spec, "crosstalk", 0.05, 0.0, 0.5),
    )
    return SyntheticGlove(config)

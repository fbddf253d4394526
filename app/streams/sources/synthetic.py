"""``synthetic[:SCENARIO]`` -- a simulated CyberGlove emitting raw sensor counts.

The scenario's hand motion is turned into glove angles (inverse of the default map),
leaked into neighbouring abduction/arch sensors (cross-talk), passed through the
inverse of this glove's own calibration, given sensor noise and quantised to 8-bit
counts exactly like the real glove's frames; now and then one count is 0, the
glove's "invalid" byte. ``source.calibration`` is the calibration that undoes it.

Options: ``sensors=22|18``, ``rate=100`` (Hz), ``realtime=1`` (0: as fast as the
consumer takes samples), ``seed``, ``noise`` (std of a reading, 0..1 scale),
``invalid`` (probability per sample), ``crosstalk`` (leak fraction), ``pose``
(``flat`` or ``fist``: hold that pose instead of playing the scenario).

Every scenario repeats (the motion returns to its start and plays again), so the
stream never finishes; with ``realtime=0`` its timestamps (``i / rate``) are the
measure of how much stream was produced.

A real-time glove has a timeline like a replay's: :meth:`pause`, :meth:`play`,
:meth:`step` (forward), ``speed`` (0.25-4x) and :meth:`restart`, which jumps to the
start of the motion's next loop. Timestamps stay ``i / rate`` of the sample shown, so
they only ever grow (a restart skips the rest of the loop) and ``motion_index`` keeps
naming the motion's sample; a dashboard pauses the glove with its simulation.

:meth:`SyntheticGlove.hold` makes the simulated wearer hold any hand posture from the
next sample on (``None``: back to the scenario), the way a user follows the prompts
of ``fdms calibrate``; the readings keep their noise, cross-talk and invalid bytes.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from app.streams.base import QueueSource, Sample
from app.streams.calibration import FIST_POSTURE, Calibration
from app.streams.cyberglove.protocol import counts_from_normalised
from app.streams.drops import DropReason
from app.streams.playback_clock import PlaybackClock, PlaybackControls
from app.streams.sources.motions import (
    RETURN_FRAMES,
    scenario_arm_path,
    scenario_motion,
    scenario_phases,
)
from app.streams.spec import (
    SourceSpec,
    SourceSpecError,
    option_bool,
    option_choice,
    option_float,
    option_int,
)
from synergies.datasets.trajectories import RATE_HZ
from synergies.glove import glove_angles_from_hand, glove_layout
from synergies.hand import HAND

BATCH = 256
MAX_SEED = 2**32 - 1  # numpy takes any non-negative seed; a negative one raises
POSES: tuple[str, ...] = ("flat", "fist")  # what the ``pose`` option can hold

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
    pose: str | None = None  # "flat" | "fist": hold it instead of playing the scenario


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


def pose_posture(pose: str) -> np.ndarray:
    """The hand posture of a named pose (the ones the two-pose calibration asks for)."""
    if pose == "flat":
        return HAND.flat_posture()
    if pose == "fist":
        return FIST_POSTURE.copy()
    raise SourceSpecError(f"unknown synthetic pose {pose!r}; valid: {', '.join(POSES)}")


class SyntheticGlove(PlaybackControls, QueueSource):
    speed_name, speed_error = "synthetic glove speed", SourceSpecError

    def __init__(self, config: SyntheticConfig) -> None:
        super().__init__(f"synthetic:{config.scenario}", block_when_full=not config.realtime)
        self.config = config
        self.realtime = config.realtime
        self.nominal_rate_hz = config.rate_hz
        self.layout = glove_layout(config.sensors)
        self.calibration = glove_calibration(config.sensors, config.seed)
        self.motion = scenario_motion(config.scenario)
        self._crosstalk = crosstalk_matrix(self.layout, config.crosstalk)
        self.angles = glove_angles_from_hand(self.motion, self.layout) @ self._crosstalk.T
        self._clean = self.calibration.inverse(self.angles)
        self._rng = np.random.default_rng(config.seed)
        # (version, clean readings of the held posture or None); swapped whole, read by
        # the generator before every sample so a new pose takes effect at the next one.
        self._hold_lock = threading.Lock()
        self._held: tuple[int, np.ndarray | None, np.ndarray | None] = (0, None, None)
        if config.pose is not None:
            self.hold(pose_posture(config.pose))
        what = f"holding {config.pose}" if config.pose else config.scenario
        self._set_status(f"synthetic CyberGlove, {config.sensors} sensors, {what}")
        # The real-time timeline, in samples; _next is the next sample made.
        self._control = threading.Condition()
        self._clock = PlaybackClock(per_second=config.rate_hz)
        self._next = 0

    # -- timeline (real time only) -------------------------------------------------------
    def play(self) -> None:
        with self._control:
            if not self._clock.playing:
                # Go on from the next sample, not from where the wall clock got to.
                self._clock.play(at=float(self._next))
                self._control.notify_all()

    def step(self, n: int = 1) -> None:
        """Pause and emit the next ``n`` samples (forward only: the glove has no past)."""
        with self._control:
            self._clock.pause(at=float(self._next + max(int(n), 0)) - 1.0 + 1e-9)
            self._control.notify_all()

    def restart(self) -> None:
        """Jump to the start of the motion's next loop (the current loop's rest skipped)."""
        with self._control:
            n = len(self.motion)
            self._next = -(-self._next // n) * n
            self._clock.move_to(float(self._next))
            self._control.notify_all()

    def _due_index(self) -> int | None:
        """Wait until the next sample is due; its index, or None once closed."""
        with self._control:
            while not self._stop.is_set():
                position = self._clock.position()
                if position >= self._next:
                    return self._next
                wait = self._clock.wall_seconds(self._next - position) if self.playing else 0.1
                self._control.wait(min(wait, 0.1))
            return None

    def _on_close(self) -> None:
        with self._control:
            self._control.notify_all()

    def clean_readings(self, postures: np.ndarray) -> np.ndarray:
        """Noise-free readings (n, s) this glove gives for hand postures (n, 10)."""
        angles = glove_angles_from_hand(np.atleast_2d(postures), self.layout)
        return self.calibration.inverse(angles @ self._crosstalk.T)

    def hold(self, posture: np.ndarray | None) -> None:
        """Hold hand ``posture`` (10,) from the next generated sample on; None resumes
        the scenario's motion."""
        if posture is None:
            clean, held = None, None
        else:
            held = np.array(posture, dtype=float)
            if held.shape != (HAND.n_joints,) or not np.all(np.isfinite(held)):
                raise ValueError(f"hold: posture must be {HAND.n_joints} finite angles")
            clean = self.clean_readings(held)[0]
        with self._hold_lock:
            self._held = (self._held[0] + 1, clean, held)

    @property
    def held_posture(self) -> np.ndarray | None:
        """The posture being held, or None while the scenario plays."""
        return self._held[2]

    def posture_at(self, index: int) -> np.ndarray:
        """The hand posture the glove was showing at sample ``index`` (the scenario's;
        while :meth:`hold` is in effect the glove shows :attr:`held_posture`)."""
        return self.motion[index % len(self.motion)]

    def motion_index(self, t: float) -> int:
        """Sample of the looping motion shown at stream time ``t``."""
        return int(round(t * self.config.rate_hz)) % len(self.motion)

    @property
    def arm_path(self) -> np.ndarray | None:
        """Palm offsets (n, 3) the demonstration moves the arm along, per motion sample
        (None: the scenario has no arm path); a dashboard follows it."""
        return scenario_arm_path(self.config.scenario)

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

    def _batch(
        self, start: int, n: int, held: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Counts (n, s) for samples start..start+n and which of them are invalid."""
        if held is None:
            clean = self._clean[np.arange(start, start + n) % len(self.motion)]
        else:
            clean = np.broadcast_to(held, (n, len(self.layout)))
        readings = clean + self._rng.normal(0.0, self.config.noise, (n, len(self.layout)))
        counts = counts_from_normalised(readings)
        bad = self._rng.random(n) < self.config.invalid_rate
        if bad.any():
            rows = np.flatnonzero(bad)
            counts[rows, self._rng.integers(0, len(self.layout), rows.size)] = 0
        return counts, bad

    def _run(self) -> None:
        cfg = self.config
        period = 1.0 / cfg.rate_hz
        with self._control:
            self._clock.start_now()
        while not self._stop.is_set():
            if cfg.realtime:
                # Due and emitted under the timeline's lock: once pause() returns, every
                # sample due before it is queued and none is on its way (the queue never
                # blocks in real time).
                with self._control:
                    due = self._due_index()
                    if due is None or not self._make(due, 1, period):
                        return
            elif not self._make(self._next, BATCH, period):
                return

    def _make(self, i: int, n: int, period: float) -> bool:
        """Emit samples i..i+n (fewer if a new pose comes); False once closed."""
        version, held, _ = self._held
        counts, bad = self._batch(i, n, held)
        for j in range(n):
            if self._held[0] != version:  # a new pose: regenerate from this sample
                n = j
                break
            if bad[j]:
                self._drop(DropReason.INVALID_BYTE)
                continue
            values = (counts[j] - 1.0) / 254.0
            self._emit(Sample((i + j) * period, values, self.layout, "raw", time.perf_counter()))
            if self._stop.is_set():
                return False
        with self._control:
            if self._next == i:  # a restart meanwhile wins
                self._next = i + n
        return True


def open_synthetic(spec: SourceSpec) -> SyntheticGlove:
    config = SyntheticConfig(
        scenario=spec.target,
        sensors=option_int(spec, "sensors", 22, (18, 22)),
        rate_hz=option_float(spec, "rate", RATE_HZ, 1.0, 100000.0),
        realtime=option_bool(spec, "realtime", True),
        seed=option_int(spec, "seed", 0, lo=0, hi=MAX_SEED),
        noise=option_float(spec, "noise", 0.002, 0.0, 0.2),
        invalid_rate=option_float(spec, "invalid", 0.002, 0.0, 1.0),
        crosstalk=option_float(spec, "crosstalk", 0.05, 0.0, 0.5),
        pose=option_choice(spec, "pose", "", ("",) + POSES) or None,
    )
    return SyntheticGlove(config)

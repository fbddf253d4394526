"""sample -> calibrate -> retarget -> (low-pass) -> hand mapping -> project onto the synergy.

A ``keypoints`` sample (a camera's 21 landmarks) takes its own path to the posture:
:class:`~app.streams.keypoint_stage.KeypointStage` (fit the hand, its two-pose
calibration, a One-Euro filter); everything after the posture is shared.

:class:`Pipeline` turns each accepted :class:`~app.streams.base.Sample` into a
:class:`PipelineOutput` with the hand target and the synergy coordinates, measuring
the latency from the moment the sample's bytes arrived. A sample it cannot use
(layout that does not match the calibration, a non-finite angle after calibration)
is dropped and counted, and :attr:`Pipeline.last` keeps the last valid output, so
the hand holds its posture. Consumers that change the switcher from another thread
(the dashboard's GUI) hold :attr:`Pipeline.lock` while doing so.

Retargeting ends in the human hand posture (the paper's ten joints); the switcher's hand
(``switcher.hand``) maps it onto its own joints (the hand file's mapping, identity for
the paper's hand) before the projection. A ``hand`` sample already named by that hand's
joints skips the map.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.streams.base import QueueSource, Sample, SampleBatch
from app.streams.calibration import Calibration
from app.streams.drops import DropCounter, DropReason, merge_drops
from app.streams.filters import LowPass
from app.streams.keypoint_stage import KeypointSettings, KeypointStage
from app.streams.latency import LatencyStats
from app.streams.retarget import RetargetMap
from synergies.auto import AutoSwitcher
from synergies.hand import HAND, JOINTS
from synergies.switching import SynergySwitcher


@dataclass(frozen=True)
class PipelineOutput:
    t: float  # the sample's timestamp (s)
    glove: np.ndarray | None  # calibrated glove angles (rad); None for hand-joint input
    q: np.ndarray  # retargeted (filtered, mapped) posture (n,), within the joint limits
    target: np.ndarray  # projected hand target (n,): 10 on the paper's hand
    coords: np.ndarray  # synergy coordinates z = S^T (q_sub - c), (k,)
    latency: float  # s from the sample's arrival to its target
    status: int | None = None  # glove status byte when the glove sends one
    sample: Sample | None = None  # the input, for recorders that keep raw readings
    unit: str | None = None  # with automatic selection: the active unit after this sample
    unit_p: float | None = None  # ... and its posterior
    joints: tuple[str, ...] = JOINTS  # the names of q and target: the hand's joints


class Pipeline:
    def __init__(
        self,
        switcher: SynergySwitcher,
        calibration: Calibration | None = None,
        retarget: RetargetMap | None = None,
        *,
        lowpass_hz: float | None = None,
        rate_hz: float | None = None,
        keypoints: KeypointSettings | None = None,
    ) -> None:
        """``lowpass_hz`` (else the map's ``lowpass_hz``) must be positive and, when the
        stream's ``rate_hz`` is known, below its Nyquist frequency (FilterError).
        ``keypoints``: how a camera's keypoints become a posture (default settings)."""
        self.switcher = switcher
        self.keypoints = KeypointStage(keypoints)
        # Automatic FDMS selection: when set, every posture goes through it first.
        self.auto: AutoSwitcher | None = None
        self._calibrations: dict[tuple[str, ...], Calibration] = {}
        self._retargets: dict[tuple[str, ...], RetargetMap] = {}
        if calibration is not None:
            self._calibrations[calibration.sensors] = calibration
        if retarget is not None:
            self._retargets[retarget.sensors] = retarget
        self._explicit_calibration = calibration is not None
        self._explicit_retarget = retarget is not None
        cutoff = (
            lowpass_hz if lowpass_hz is not None else (retarget.lowpass_hz if retarget else None)
        )
        self.filter = LowPass(cutoff, rate_hz) if cutoff is not None else None
        self.lock = threading.RLock()
        self.drops = DropCounter()
        self.latency = LatencyStats()
        self.outputs = 0
        self.last: PipelineOutput | None = None
        self.listeners: list[Callable[[PipelineOutput], None]] = []
        self.listener_error: str | None = None

    @classmethod
    def for_source(
        cls,
        source: QueueSource,
        switcher: SynergySwitcher,
        calibration: Calibration | None = None,
        retarget: RetargetMap | None = None,
        *,
        lowpass_hz: float | None = None,
    ) -> Pipeline:
        """Use the source's own glove calibration (synthetic glove) unless one is given,
        and its keypoint settings (a camera's hand and calibration, a replay's recorded
        ones); a low-pass cutoff is checked against the source's nominal rate."""
        return cls(
            switcher,
            calibration or source.calibration,
            retarget,
            lowpass_hz=lowpass_hz,
            rate_hz=getattr(source, "nominal_rate_hz", None),
            keypoints=getattr(source, "keypoint_settings", None),
        )

    # ---- per-layout stages ---------------------------------------------------------
    def calibration_for(self, sensors: tuple[str, ...]) -> Calibration | None:
        cal = self._calibrations.get(sensors)
        if cal is None and not self._explicit_calibration:
            cal = self._calibrations[sensors] = Calibration.default(len(sensors))
        return cal

    def retarget_for(self, sensors: tuple[str, ...]) -> RetargetMap | None:
        rt = self._retargets.get(sensors)
        if rt is None and not self._explicit_retarget:
            rt = self._retargets[sensors] = RetargetMap.default(len(sensors))
        return rt

    @property
    def hold_posture(self) -> np.ndarray:
        """What the hand should show now: the last valid target (flat before any)."""
        return self.last.target if self.last is not None else self.switcher.hand.flat_posture()

    # ---- processing ----------------------------------------------------------------
    def to_posture(self, sample: Sample) -> tuple[np.ndarray | None, np.ndarray] | DropReason:
        """(glove angles or None, retargeted posture) or why the sample is unusable."""
        if sample.kind == "hand":
            hand = self.switcher.hand
            if hand is not HAND and sample.names == hand.joints:
                return None, hand.clamp(sample.values)  # this hand's own joints
            return None, np.clip(sample.values, HAND.lower, HAND.upper)
        if sample.kind == "keypoints":
            q_kp = self.keypoints.posture(sample.values, sample.t)
            return q_kp if isinstance(q_kp, DropReason) else (None, q_kp)
        angles = sample.values
        if sample.kind == "raw":
            cal = self.calibration_for(sample.names)
            if cal is None:
                return DropReason.WRONG_LENGTH  # a 18-sensor stream with a 22-sensor calibration
            angles = cal.apply(angles)
        rt = self.retarget_for(sample.names)
        if rt is None:
            return DropReason.WRONG_LENGTH
        q = rt.apply(angles)
        if not np.all(np.isfinite(q)):
            return DropReason.NAN
        return angles, q

    def process(self, sample: Sample) -> PipelineOutput | None:
        staged = self.to_posture(sample)
        if isinstance(staged, DropReason):
            self.drops.add(staged)
            return None
        angles, q = staged
        if self.filter is not None:
            q = self.filter(q, sample.t)
        hand = self.switcher.hand
        if hand is not HAND and not (sample.kind == "hand" and sample.names == hand.joints):
            q = hand.from_human(q)  # the human posture onto this hand's joints
        unit = unit_p = None
        with self.lock:
            if self.auto is not None:
                projection, selection = self.auto.project(q, sample.t)
                unit, unit_p = selection.unit, selection.p
            else:
                projection = self.switcher.project(q, sample.t)
        latency = time.perf_counter() - sample.received_at
        self.latency.add(latency)
        out = PipelineOutput(
            sample.t,
            angles,
            q,
            projection.target,
            projection.coords,
            latency,
            sample.status,
            sample,
            unit,
            unit_p,
            hand.joints,
        )
        self.outputs += 1
        self.last = out
        for listener in self.listeners:
            try:
                listener(out)
            except Exception as err:  # a failing recorder must not stop the hand
                self.listener_error = f"{type(err).__name__}: {err}"
        return out

    def run(self, source: SampleBatch, max_items: int | None = None) -> list[PipelineOutput]:
        """Process everything the source has queued; the dashboard calls this per frame."""
        outputs = []
        for sample in source.drain(max_items):
            out = self.process(sample)
            if out is not None:
                outputs.append(out)
        return outputs

    def settings(self, sensors: tuple[str, ...]) -> dict[str, Any]:
        """Calibration and retargeting map in use for a glove layout, as plain data:
        what a recording stores so a replay maps the raw readings the same way (a camera's
        keypoints: :attr:`keypoints` ``.settings.to_dict()``)."""
        cal, rt = self.calibration_for(sensors), self.retarget_for(sensors)
        return {
            "calibration": cal.to_dict() if cal is not None else None,
            "retarget": rt.to_dict() if rt is not None else None,
            "lowpass_hz": self.filter.cutoff_hz if self.filter is not None else None,
        }

    def summary(self, source: QueueSource) -> dict[str, object]:
        """The counters ``fdms project`` prints last: received, accepted, dropped, latency."""
        stats = source.stats()
        return {
            "received": stats.received,
            "accepted": self.outputs,
            "dropped": merge_drops(stats.dropped, self.drops.snapshot()),
            "latency_ms": self.latency.percentiles_ms(),
        }

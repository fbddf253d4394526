"""Task success detectors: each watches the simulation and reports a TaskStatus.

Detectors are stepped after every physics step and latch the task signal: the paper
counts a trial once the switch was fully pressed, or once the scissors were opened and
closed three times; the spray and pen tasks once the trigger is pulled or the pen
clicked. Success also needs the object held (``app.sim.hold``): lifted off its
support, in a grip, neither dropped nor slipped, and still held
``HELD_AFTER_S`` (1 s) after the manipulation ended, with one cause per trial
(``TaskStatus.cause``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from app.sim.hold import HELD_AFTER_S, HoldMonitor
from hand_assets import pen as pen_asset
from hand_assets import scissors as scissors_asset
from hand_assets import spray as spray_asset
from hand_assets import switch as switch_asset
from synergies.hand import HAND, HandDescription


@dataclass(frozen=True)
class TaskStatus:
    name: str
    success: bool
    text: str
    detail: dict[str, Any] = field(default_factory=dict)

    @property
    def cause(self) -> str:
        """``ok``, ``not_grasped``, ``dropped``, ``slipped``, ``not_actuated`` or
        ``not_held`` (signal reached, but the run ended before the final 1 s hold)."""
        return str(self.detail.get("cause", "ok" if self.success else "not_actuated"))


class TaskDetector:
    """No task (bare scene): never succeeds."""

    name = "none"
    # Root body of the free task object whose hold is part of success (None: none).
    held_object: str | None = None
    # Body axis the held object is round about (see HoldMonitor), if any.
    held_symmetry_axis: int | None = None

    def __init__(self, model: mujoco.MjModel, hand: HandDescription = HAND) -> None:
        self.model = model
        self.hold = (
            HoldMonitor(model, self.held_object, self.held_symmetry_axis, hand)
            if self.held_object
            else None
        )

    @property
    def reads_body_poses(self) -> bool:
        """Does ``update`` read the data's body poses? (Joint angles, time and sensor
        values it always may.) A rollout replay rebuilds only what a look reads."""
        return self.hold is not None and self.hold.reads_body_poses

    @property
    def reads_contacts(self) -> bool:
        """Does ``update`` read the data's contacts?"""
        return self.hold is not None and self.hold.reads_contacts

    def reset(self) -> None:
        # Sim time the task signal first latched.
        self.signal_at: float | None = None
        if self.hold is not None:
            self.hold.reset()

    def update(self, data: mujoco.MjData) -> None:
        if self.hold is not None:
            self.hold.update(data)

    def mark_grasped(self, data: mujoco.MjData) -> None:
        """The grasp phase ends now (a replay knows, and so does the dashboard while it
        replays a demonstration; an operator's grasp is not marked)."""
        if self.hold is not None:
            self.hold.mark_grasped(data)

    def mark_manipulated(self, data: mujoco.MjData) -> None:
        """The manipulation ends now (a replay's start of its final hold)."""
        if self.hold is not None:
            self.hold.mark_manipulated(data)

    def _latch(self, done: bool, data: mujoco.MjData) -> None:
        if done and self.signal_at is None:
            self.signal_at = float(data.time)

    def status(self) -> TaskStatus:
        return TaskStatus(self.name, False, "no task", {})

    def _with_hold(self, actuated: bool, text: str, detail: dict[str, Any]) -> TaskStatus:
        """Success = the task signal and the object still held; one cause per trial."""
        if self.hold is None:
            cause = "ok" if actuated else "not_actuated"
            return TaskStatus(self.name, actuated, text, {**detail, "cause": cause})
        hold = self.hold.state()
        cause = hold.cause(actuated, self.signal_at)
        since = hold.manipulated_at if hold.manipulated_at is not None else self.signal_at
        detail = {
            **detail,
            "cause": cause,
            "hold": hold.phase,
            "lifted": hold.lifted,
            "lift_mm": hold.lift_mm,
            "object_drift_mm": hold.drift_mm,
            "object_drift_deg": hold.drift_deg,
            "held_seconds": hold.held_seconds,
            "held_after_s": round(hold.held_after(since), 3),
        }
        hold_text = hold.text
        if cause == "not_held":
            hold_text = f"held {detail['held_after_s']:.1f}/{HELD_AFTER_S:.0f} s after"
        return TaskStatus(self.name, cause == "ok", f"{text} · {hold_text}", detail)


class TravelDetector(TaskDetector):
    """Done once a sprung part's joint travel reaches a fraction of its range.

    Used for the switch button (90%), the spray trigger (80%) and the pen's click
    button (90%): each is a joint with a rest stop at its lower limit.
    """

    joint = ""
    threshold = 0.9
    done_text = ""
    progress_text = ""

    def __init__(self, model: mujoco.MjModel, hand: HandDescription = HAND) -> None:
        super().__init__(model, hand)
        joint = model.joint(self.joint)
        self._adr = int(joint.qposadr[0])
        self._lower = float(joint.range[0])
        self._travel = float(joint.range[1] - joint.range[0])
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.fraction = 0.0
        self.max_fraction = 0.0
        self.done = False

    def update(self, data: mujoco.MjData) -> None:
        super().update(data)
        self.fraction = max(0.0, (float(data.qpos[self._adr]) - self._lower) / self._travel)
        self.max_fraction = max(self.max_fraction, self.fraction)
        if self.fraction >= self.threshold:
            self.done = True
        self._latch(self.done, data)

    def status(self) -> TaskStatus:
        text = self.done_text if self.done else f"{self.progress_text} {self.max_fraction:.0%}"
        detail = {
            "travel_fraction": round(self.fraction, 4),
            "max_travel_fraction": round(self.max_fraction, 4),
            "threshold_fraction": self.threshold,
            # Share of the success threshold reached (1.0 = the signal).
            "actuation": round(self.max_fraction / self.threshold, 4),
        }
        return self._with_hold(self.done, text, detail)


class SwitchDetector(TravelDetector):
    """Pressed once the button travel reaches 90% of its range."""

    name = "switch"
    held_object = "switch"
    joint = "switch_button"
    threshold = switch_asset.PRESSED_FRACTION
    done_text = "switch pressed ✓"
    progress_text = "switch travel"


class SprayDetector(TravelDetector):
    """Pulled once the trigger travel reaches 80% of its range, with the bottle held."""

    name = "spray"
    held_object = "spray"
    joint = "spray_trigger"
    threshold = spray_asset.PULLED_FRACTION
    done_text = "spray trigger pulled ✓"
    progress_text = "spray trigger"


class PenDetector(TravelDetector):
    """Clicked once the top button travel reaches 90% of its range."""

    name = "pen"
    held_object = "pen"
    held_symmetry_axis = 2  # the barrel's axis: a spin in the fist is no slip
    joint = "pen_button"
    threshold = pen_asset.CLICKED_FRACTION
    done_text = "pen clicked ✓"
    progress_text = "pen button"


class ScissorsDetector(TaskDetector):
    """Counts open (angle >= OPEN) then closed (angle <= CLOSED) cycles; 3 succeed,
    with the scissors lifted off their stand and still held (by the grip alone)."""

    name = "scissors"
    # The thumb piece, whose handle bar the ring and little fingers grip.
    held_object = "scissors_thumb_piece"
    cycles_needed = 3

    def __init__(self, model: mujoco.MjModel, hand: HandDescription = HAND) -> None:
        super().__init__(model, hand)
        self._adr = int(model.joint("scissors_hinge").qposadr[0])
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.cycles = 0
        self.is_open = False
        self.angle = 0.0
        self.max_angle = -np.inf

    def update(self, data: mujoco.MjData) -> None:
        super().update(data)
        self.angle = float(data.qpos[self._adr])
        self.max_angle = max(self.max_angle, self.angle)
        if not self.is_open and self.angle >= scissors_asset.OPEN_ANGLE:
            self.is_open = True
        elif self.is_open and self.angle <= scissors_asset.CLOSED_ANGLE:
            self.is_open = False
            self.cycles += 1
        self._latch(self.cycles >= self.cycles_needed, data)

    def status(self) -> TaskStatus:
        done = self.cycles >= self.cycles_needed
        text = "scissors cycles 3/3 ✓" if done else f"scissors cycles {self.cycles}/3"
        detail = {
            "cycles": self.cycles,
            "open": self.is_open,
            "angle": round(self.angle, 4),
            "max_angle": round(self.max_angle, 4) if np.isfinite(self.max_angle) else None,
            "open_angle": scissors_asset.OPEN_ANGLE,
            "closed_angle": scissors_asset.CLOSED_ANGLE,
            # Share of the opening threshold reached (1.0 = one opening).
            "actuation": round(max(self.max_angle, 0.0) / scissors_asset.OPEN_ANGLE, 4),
        }
        return self._with_hold(done, text, detail)


DETECTORS: dict[str, type[TaskDetector]] = {
    "bare": TaskDetector,
    "switch": SwitchDetector,
    "scissors": ScissorsDetector,
    "spray": SprayDetector,
    "pen": PenDetector,
}


def make_detector(scene: str, model: mujoco.MjModel, hand: HandDescription = HAND) -> TaskDetector:
    """The scene's detector; ``hand`` is the hand in ``model`` (the simulation's)."""
    return DETECTORS.get(scene, TaskDetector)(model, hand)

"""The teleop core's replay-aware half: deferred changes, Reset scene, phase following.

A mixin of :class:`~app.dashboard.core.TeleopCore` (it uses the core's lock, switcher,
source and simulation). Three rules, one per complaint of issue 23:

- **Changes wait for a replay's next start** while a replay drives the scene (see
  ``app.dashboard.pending``): the Synergy panel lists them with the seconds left, and
  *Apply now* applies them and restarts the replay.
- **Reset scene restores the start in every mode**: the replay that drives the scene
  starts over from its beginning with the scene where it begins (a recording: as
  recorded then); otherwise the scene goes back to its keyframe. Either way the
  fixed fingers lock again at the start posture, *by task phase* goes back to its
  first step and automatic selection starts over, so nothing latched during the run
  (fingers locked shut, a later phase) survives into the restored start.
- **By task phase follows a replayed demonstration** (``follow_demo``, on by default):
  the plan step in force is the one of the demonstration's phase (``app.dashboard.
  phases``), switched bumplessly as the replay crosses a boundary, like an evaluation
  replay. Stepping by hand (◀/▶) turns following off.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.dashboard.auto import AUTO
from app.dashboard.labels import synergy_label
from app.dashboard.pending import FINGER, PCS, PHASE, SELECT, PendingChanges
from app.dashboard.phases import BY_PHASE
from synergies.errors import FdmsError
from synergies.units import parse_unit

# Switch time for "before the first sample of a new time base": the blend of the
# approximation offset is over at once (see core._NO_BLEND_T).
NO_BLEND_T = -1e9


class SceneControl:
    # Provided by TeleopCore.
    lock: Any
    sim: Any
    source: Any
    switcher: Any
    selection: str
    plan: Any
    demo_arm: Any
    auto_mode: Any
    slider_coords: np.ndarray
    start_posture: np.ndarray
    paused: bool

    def _init_scene_control(self) -> None:
        self.pending = PendingChanges()
        self.pending_error: str | None = None  # why a deferred change could not apply
        self.follow_demo = True
        self._announce = False  # a switch made on the live loop, to tell the tabs

    # ---- the synergy actions: now, or at the replay's next start ------------------------
    def select_synergy(self, selection: str) -> None:
        self._act(SELECT, selection)

    def set_finger(self, finger: str, function: str) -> None:
        """M or F for one finger: rebuild the FDMS of the new unit at once."""
        self._act(FINGER, (finger, function))

    def set_pcs(self, pcs: int) -> None:
        self._act(PCS, int(pcs))

    def advance_phase(self, step: int = 1) -> None:
        self._act(PHASE, int(step))

    def _apply(self, kind: str, value: Any) -> None:
        """One synergy change, now (under the lock; ``_act`` decides when)."""
        {
            SELECT: self._select_now,  # type: ignore[attr-defined]
            FINGER: lambda v: self._finger_now(*v),  # type: ignore[attr-defined]
            PCS: self._pcs_now,  # type: ignore[attr-defined]
            PHASE: self._phase_now,  # type: ignore[attr-defined]
        }[kind](value)

    def _pending_fields(self) -> dict[str, Any]:
        if not self.pending:
            return {"pending_error": self.pending_error}
        names = self.synergy_choices()  # type: ignore[attr-defined]
        return {
            "pending": self.pending.describe(
                {n: synergy_label(n, self.hand.n_fingers) for n in names}
            ),
            "pending_unit": self.pending.predicted_unit(
                self.switcher.unit.code,
                self._unit_of(),
                tuple(self.hand.fingers),  # type: ignore[attr-defined]
            ),
            "pending_in_s": self.seconds_to_start(),
            "pending_error": self.pending_error,
        }

    # ---- hooks the core's actions call ----------------------------------------------------
    def drives_scene(self) -> bool:
        """Does the current source replay a run through a scene with a task object?"""
        detector = getattr(self.sim, "detector", None)
        return self.demo_arm.drives(self.source) and getattr(detector, "hold", None) is not None

    def _act(self, kind: str, value: object) -> None:
        """Apply a synergy change now, or keep it for the replay's next start."""
        with self.lock:
            self._check_change(kind, value)
            if kind == PHASE and self.drives_scene():
                self.follow_demo = False  # stepping by hand ends following
            if self.drives_scene():
                if kind == FINGER:
                    # The unit the toggle makes from what is pending, kept whole: at the
                    # replay's start it is this unit, whatever the plan is in by then.
                    unit = self.pending.predicted_unit(
                        self.switcher.unit.code,
                        self._unit_of(),
                        tuple(self.hand.fingers),  # type: ignore[attr-defined]
                    )
                    finger, role = value  # type: ignore[misc]
                    value = (finger, role, parse_unit(unit).with_finger(finger, role).code)
                self.pending.add(kind, value)
                self.pending_error = None
            else:
                self._apply(kind, value)
        self._changed("synergy")  # type: ignore[attr-defined]

    def _check_change(self, kind: str, value: object) -> None:
        """Refuse a bad change at once, deferred or not."""
        if kind == SELECT and value not in self.synergy_choices():  # type: ignore[attr-defined]
            self.switcher.database.get(str(value))  # any valid fdms:UNIT; else one line
        elif kind == FINGER:
            finger, role = value  # type: ignore[misc]
            self.switcher.unit.with_finger(finger, role)  # a bad finger or role: one line
        elif kind == PCS and not 0 <= int(value) <= len(self.start_posture):  # type: ignore[call-overload]
            raise FdmsError(f"PCs {value}: must be 0..{len(self.start_posture)}")
        elif kind == PHASE and self._expected_selection() != BY_PHASE:
            raise FdmsError("choose 'by task phase' first")

    def _unit_of(self) -> dict[str, str]:
        """The M/F code of each synergy choice (by task phase: its first step's)."""
        db = self.switcher.database
        names = self.synergy_choices()  # type: ignore[attr-defined]
        unit_of = {n: db.get(n).unit.code for n in names if n not in (BY_PHASE, AUTO)}
        unit_of[BY_PHASE] = db.get(self.plan.phases[0].synergy).unit.code
        return unit_of

    def _expected_selection(self) -> str:
        """The selection once the pending changes are applied (a toggle leaves a plan)."""
        selection = self.selection
        for change in self.pending._changes:
            if change.kind == SELECT:
                selection = str(change.value)
            elif change.kind == FINGER:
                selection = "fdms"
        return selection

    def apply_pending(self) -> bool:
        """Apply the deferred changes in order (under the lock); True if any."""
        changes = self.pending.take()
        for change in changes:
            try:
                self._apply(change.kind, change.value)
            except FdmsError as err:  # e.g. more PCs than the new synergy has
                self.pending_error = f"{change.describe({})}: {err}"
        return bool(changes)

    def apply_now(self) -> None:
        """The panel's *Apply now*: the deferred changes, then the replay from its start."""
        self.reset_scene()

    # ---- Reset scene ----------------------------------------------------------------------
    def reset_scene(self) -> None:
        with self.lock:
            self.apply_pending()
            source = self.source
            posture = self.demo_arm.restart(source)
            if posture is None:
                self.sim.reset()
                restart = getattr(source, "restart", None)
                if callable(restart):
                    restart()  # a synthetic glove's motion from its start too
            if source is not None:
                source.drain()  # samples made before the restart
            if posture is None:
                posture = self.start_posture
            self.follow_demo = True
            self._relock(np.asarray(posture, dtype=float))
        self._changed("reset")  # type: ignore[attr-defined]

    def _start_replay(self, source: Any) -> None:
        """A new source (under the lock): a replay starts with the scene at its start."""
        # Binding a demonstration solves its arm path by IK the first time (seconds):
        # the source waits meanwhile, or it would burst through its start afterwards.
        pausable = hasattr(source, "pause") and hasattr(source, "play")
        if pausable:
            source.pause()
        try:
            posture = self.demo_arm.start(source)
        finally:
            if pausable and not getattr(self.sim, "paused", False):
                source.play()
        if pausable and getattr(self.sim, "paused", False):
            self.paused = True  # the physics is paused: so is the new replay
        if hasattr(source, "follow") and getattr(self.sim, "running", False):
            # A replay runs on the physics' time, not the wall clock's: a machine too
            # slow for real time would otherwise play the demonstration faster than its
            # physics (the scissors' cycles then outrun the fingers); the physics' speed
            # (x0.25..x2) is then the replay's too. (Physics stepped by hand, with no
            # real-time loop, leaves the replay on the wall clock.)
            source.follow(self.sim.physics_seconds)
        elif hasattr(source, "speed") and getattr(self.sim, "speed", 1.0) != 1.0:
            source.speed = self.sim.speed  # the replay keeps pace with the physics
        if posture is None and source is not None and hasattr(source, "seek"):
            self.sim.reset()  # a recording of elsewhere: from the scene's own start
        if posture is not None:
            self.follow_demo = True
            self._relock(posture)

    def _relock(self, posture: np.ndarray) -> None:
        """Lock the F fingers at ``posture`` again, the plan at its first step, a fresh
        automatic selection; the sliders show the posture's projection."""
        sw = self.switcher
        if self.selection == BY_PHASE and sw.plan is not None:
            sw.start_plan(sw.plan, posture, NO_BLEND_T)
        else:
            sw.activate(sw.active, None, posture, NO_BLEND_T)
        if self.selection == AUTO and self.auto_mode is not None:
            self.auto_mode = self.auto_mode.restarted(NO_BLEND_T)
            self.auto_mode.attach(self.pipeline)  # type: ignore[attr-defined]
        self._after_switch()  # type: ignore[attr-defined]
        if self.source is None:
            self._command(sw.from_coords(self.slider_coords, self._now()))  # type: ignore[attr-defined]

    # ---- on the live loop -----------------------------------------------------------------
    def _after_output(self, t: float, started_over: bool) -> None:
        """After each projected sample (under the lock): a replay that started over
        applies what was deferred; by task phase follows the demonstration."""
        if started_over:
            # F fingers lock again at the replay's start posture, not at the last target
            # (a fist still locked from the manipulation would knock the object over).
            start = self.demo_arm.start_posture
            posture = self.switcher.last_target if start is None else start
            self.apply_pending()
            self.follow_demo = self.follow_demo or not self.drives_scene()
            self._relock(posture)
            self._announce = True
        if self.selection != BY_PHASE or not self.follow_demo:
            return
        step = self.phases.step_of(self.demo_arm.phase_of(self.source))  # type: ignore[attr-defined]
        sw = self.switcher
        if step is not None and sw.plan is not None and step != sw.phase_index:
            sw.go_to_phase(step, sw.last_target, t)
            self._after_switch()  # type: ignore[attr-defined]
            self._announce = True

    def take_announcement(self) -> bool:
        announce, self._announce = self._announce, False
        return announce

    def set_follow_demo(self, follow: bool) -> None:
        with self.lock:
            if self.selection != BY_PHASE:
                raise FdmsError("choose 'by task phase' first")
            self.follow_demo = bool(follow)
        self._changed("synergy")  # type: ignore[attr-defined]

    def seconds_to_start(self) -> float | None:
        return self.demo_arm.seconds_to_start(self.source)

    # ---- the simulation's own pace ----------------------------------------------------------
    def set_sim_paused(self, paused: bool) -> None:
        """Pause the physics and, with it, the stream (a replay's timeline waits; a live
        glove's samples are skipped), or run both again."""
        self.sim.set_paused(paused)
        self.set_paused(paused)  # type: ignore[attr-defined]

    def step_sim(self) -> None:
        """While paused: one 10 ms slice of physics and the stream's next sample."""
        with self.lock:
            if not self.sim.paused:
                raise FdmsError("pause the simulation first to step it")
            step = getattr(self.source, "step", None)
            if callable(step):
                step(1)
        self.sim.step_slice()

    def set_sim_speed(self, speed: float) -> None:
        """x0.25..x2 for the physics and a replay's timeline alike (a demonstration
        played faster than its physics would not be the demonstration)."""
        self.sim.set_speed(speed)
        with self.lock:
            source = self.source
            # A replay on the physics' time has the physics' speed already.
            on_wall_clock = getattr(source, "follows_wall_clock", True)
            if source is not None and hasattr(source, "speed") and on_wall_clock:
                source.speed = float(speed)
        self._changed("source")  # type: ignore[attr-defined]

"""The dashboard's shared state and the actions the panels call.

One :class:`TeleopCore` per server: every browser tab shows it, the controlling tab
changes it. It owns the synergy switcher, the current glove source and its projection
pipeline, and feeds hand targets to the simulation. It holds no synergy math: switches
go to :class:`~synergies.switching.SynergySwitcher`, samples to
:class:`~app.streams.pipeline.Pipeline`.

Threads: the live loop calls :meth:`control_tick` at 100 Hz; GUI callbacks call the
actions from viser's thread pool. Both take :attr:`lock`, which also serialises every
use of the switcher (the pipeline projects with it, the actions switch it).

Two halves live in their own modules, as mixins: what the control loop calls
(``live_control.py``) and what a replay that drives the scene changes
(``scene_control.py``). The panels draw the snapshots of ``core_views.py``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from app.dashboard.auto import AUTO, AutoMode
from app.dashboard.core_views import SourceView, SynergyView
from app.dashboard.demo_arm import DemoArmFollower
from app.dashboard.live_control import LiveControl
from app.dashboard.phases import PhaseMap, phase_word
from app.dashboard.scene_control import BY_PHASE, NO_BLEND_T, SceneControl
from app.dashboard.traces import TraceBuffer
from app.streams.base import QueueSource
from app.streams.pipeline import Pipeline
from app.streams.registry import open_source
from app.streams.spec import SourceSpec, parse_source_spec
from synergies.auto import plan_pcs
from synergies.database import SynergyDatabase
from synergies.errors import FdmsError
from synergies.hand import HAND
from synergies.switching import SynergySwitcher
from synergies.tasks import TaskPlan
from synergies.units import standard_units

DEFAULT_PCS = 2

# Switch time for "before the first sample of a new time base": the blend of the
# approximation offset is over at once instead of waiting for the new clock to reach
# the old one. A source change moves the hand to a new input anyway. Finite (not -inf)
# because switch events are recorded as JSON.
_NO_BLEND_T = NO_BLEND_T


class TeleopCore(LiveControl, SceneControl):
    def __init__(
        self,
        database: SynergyDatabase,
        sim: object,
        plan: TaskPlan,
        *,
        start_posture: np.ndarray | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.lock = threading.RLock()
        self.db = database
        self.sim = sim
        self.demo_arm = DemoArmFollower(sim)
        self.plan = plan
        self._clock = clock
        # The hand the database is over (the paper's, or a hand file's).
        self.hand = hand = database.hand
        start = hand.flat_posture() if start_posture is None else hand.clamp(start_posture)
        self.start_posture = start  # the scene's start: Reset scene locks F fingers here
        self.phases = PhaseMap.build(plan, str(getattr(sim, "scene", "")))
        self._init_scene_control()
        self.source_spec: SourceSpec = parse_source_spec("sliders")
        self.pipeline: Pipeline | None = None
        self.switcher = SynergySwitcher(database, "grasp", DEFAULT_PCS, start, t=self._now())
        # The sliders can only show postures of the synergy: blend from the scene's
        # start posture to its projection instead of jumping there.
        self.switcher.activate("grasp", DEFAULT_PCS, start, self._now())
        self.selection = "grasp"
        self.slider_coords = self.switcher.coords
        self.source: QueueSource | None = None
        self.paused = False
        self._discard_while_paused = False
        self.source_error: str | None = None
        self.traces = TraceBuffer(n_joints=hand.n_joints)
        self.input_posture: np.ndarray | None = None  # unprojected, for the ghost hand
        self.target = self.switcher.last_target
        # app.recording Recorder or Feeds (recorder + live Foxglove view), if any
        self.recorder: Any = None
        self._listeners: list[Callable[[str], None]] = []
        self.structure_version = 0  # bumps when sliders must be regenerated
        self.auto_mode: AutoMode | None = None  # automatic FDMS selection, when chosen

    # ---- listeners ------------------------------------------------------------------
    def on_change(self, listener: Callable[[str], None]) -> None:
        """``listener(what)`` after an action: "synergy", "coords", "reset" or "source"."""
        self._listeners.append(listener)

    def _changed(self, what: str) -> None:
        for listener in list(self._listeners):
            listener(what)

    # ---- clocks -----------------------------------------------------------------------
    def _now(self) -> float:
        """The switcher's clock: the pipeline projects with sample times, so a switch
        during a stream is stamped with the last sample's time; sliders use our clock."""
        if self.source_spec.is_stream:
            last = self.pipeline.last if self.pipeline is not None else None
            return last.t if last is not None else _NO_BLEND_T
        return self._clock()

    # ---- views ----------------------------------------------------------------------
    def synergy_view(self) -> SynergyView:
        with self.lock:
            sw = self.switcher
            syn = sw.active
            phase = sw.phase
            phase_text = None
            following = False
            if self.selection == BY_PHASE and phase is not None and sw.phase_index is not None:
                step = f"{self.phases.step_text(sw.phase_index)}: {phase.synergy}, {phase.pcs} PCs"
                demo_phase = self.demo_arm.phase_of(self.source)
                following = self.follow_demo and demo_phase is not None
                phase_text = (
                    f"Following the demonstration: **{phase_word(demo_phase)}** → {step}"
                    if following and demo_phase is not None
                    else f"{self.plan.task} {step}"
                )
            fit = syn.pca
            auto = self.auto_mode.view() if self.auto_mode is not None else None
            status = sw.status_line()
            if auto is not None and not self.source_spec.is_stream:
                status = f"Auto (Markov) needs a stream: {status} (stays)"
            elif auto is not None:
                held = " · unit held" if auto.hold else ""
                status = f"Auto (Markov): {status} · p {auto.p:.2f}{held}"
            return SynergyView(
                selection=self.selection,
                active=syn.name,
                kind=syn.kind,
                unit=syn.unit.code,
                n_joints=syn.unit.n_joints,
                pcs=sw.pcs,
                max_pcs=syn.max_pcs,
                coord_ranges=syn.coord_ranges(sw.pcs) if sw.pcs else np.zeros(0),
                contribution=np.asarray(fit.contribution_ratio, dtype=float),
                cumulative=np.asarray(fit.cumulative_ratio, dtype=float),
                status=status,
                phase_text=phase_text,
                phase_index=sw.phase_index if self.selection == BY_PHASE else None,
                n_phases=len(self.plan.phases),
                auto=auto,
                **self._pending_fields(),
                following=following,
            )

    def source_view(self) -> SourceView:
        with self.lock:
            source, pipeline, spec = self.source, self.pipeline, self.source_spec
            paused, error = self.paused, self.source_error
        # The figures outside the lock, which the control loop takes for every sample:
        # the percentiles are the slow part, and the stats and drops have their own.
        return SourceView(
            spec=str(spec),
            is_stream=spec.is_stream,
            paused=paused,
            stats=source.stats() if source is not None else None,
            latency_ms=pipeline.latency.percentiles_ms() if pipeline else {},
            pipeline_drops=pipeline.drops.snapshot() if pipeline else {},
            error=error,
        )

    def synergy_choices(self) -> tuple[str, ...]:
        """Grasp, the 12 standard FDMS units, task synergies, then by task phase. On
        another hand: its units (the 12 reduced), no task plan and no automatic choice
        (both are the paper's hand's)."""
        tasks = tuple(n for n in self.db.names if n.startswith("task:"))
        fdms = tuple(f"fdms:{u.code}" for u in standard_units(self.hand))
        if self.hand is not HAND:
            return ("grasp", *fdms, *tasks)
        return ("grasp", *fdms, *tasks, BY_PHASE, AUTO)

    # ---- synergy actions --------------------------------------------------------------
    def _current(self) -> np.ndarray:
        # Switch from the last commanded target, not the measured joints: the fixed
        # fingers then lock exactly where they were commanded, with no sag creeping in.
        return self.switcher.last_target

    def _select_now(self, selection: str) -> None:
        now = self._now()
        self._stop_auto()
        if selection == AUTO:
            self.switcher.stop_plan()
            self._start_auto(now)
        elif selection == BY_PHASE:
            self.switcher.start_plan(self.plan, self._current(), now)
        else:
            self.switcher.stop_plan()
            self.switcher.activate(selection, None, self._current(), now)
        self.selection = selection
        self._after_switch()

    def _finger_now(self, finger: str, function: str, unit_code: str | None = None) -> None:
        """``unit_code``: the whole unit a deferred toggle made (see scene_control)."""
        unit = self.switcher.unit.with_finger(finger, function) if unit_code is None else unit_code
        self._stop_auto()  # a unit chosen by hand ends automatic selection
        self.switcher.stop_plan()
        self.switcher.set_unit(unit, self._current(), self._now())
        self.selection = self.switcher.active.name
        self._after_switch()

    def _pcs_now(self, pcs: int) -> None:
        self.switcher.set_pcs(int(pcs), self._current(), self._now())
        if self.auto_mode is not None:
            self.auto_mode.set_pcs(int(pcs))
        self._after_switch()

    def _phase_now(self, step: int) -> None:
        if self.selection != BY_PHASE or self.switcher.phase_index is None:
            raise FdmsError("choose 'by task phase' first")
        index = self.switcher.phase_index + step
        index = max(0, min(index, len(self.plan.phases) - 1))
        self.switcher.go_to_phase(index, self._current(), self._now())
        self._after_switch()

    def _start_auto(self, t: float) -> None:
        # Each unit at the PCs the scene's plan gives it (the scissors scene grasps with 6).
        self.auto_mode = AutoMode(self.switcher, self.db.auto_selector(), t, plan_pcs(self.plan))
        self.auto_mode.attach(self.pipeline)

    def _stop_auto(self) -> None:
        AutoMode.detach(self.pipeline)
        self.auto_mode = None

    def set_auto_hold(self, hold: bool) -> None:
        """Freeze (or release) the automatically chosen unit; the posterior keeps filtering."""
        with self.lock:
            if self.auto_mode is None:
                raise FdmsError("choose 'Auto (Markov)' first")
            self.auto_mode.set_hold(hold)
        self._changed("synergy")

    def _after_switch(self) -> None:
        self.slider_coords = self.switcher.coords
        self.structure_version += 1

    # ---- coordinates (slider mode) ------------------------------------------------------
    def set_coord(self, index: int, value: float) -> None:
        with self.lock:
            if not 0 <= index < self.switcher.pcs:
                return  # a slider of a synergy that was just replaced
            # Within the range of the synergy active now: a tab's value was checked
            # against the slider it saw, which a synergy switch may since have re-ranged.
            limit = float(self.switcher.active.coord_ranges(self.switcher.pcs)[index])
            coords = self.slider_coords.copy()
            coords[index] = min(max(float(value), -limit), limit)
            self.slider_coords = coords
            if not self.source_spec.is_stream:
                self._command(self.switcher.from_coords(coords, self._now()))
        self._changed("coords")

    def reset_coords(self) -> None:
        with self.lock:
            self.slider_coords = np.zeros(self.switcher.pcs)
            if not self.source_spec.is_stream:
                self._command(self.switcher.from_coords(self.slider_coords, self._now()))
        self._changed("reset")

    # ---- sources ----------------------------------------------------------------------------
    def set_source(self, text: str) -> None:
        """Switch to ``sliders`` or open a stream; an unavailable kind raises FdmsError."""
        spec = parse_source_spec(text)
        self.install_source(spec, open_source(spec) if spec.is_stream else None)

    def install_source(self, spec: SourceSpec, new_source: QueueSource | None) -> None:
        """Switch to an already opened source (``app.dashboard.opener`` opens it)."""
        if new_source is not None:
            self.demo_arm.prepare(new_source)  # its IK here, not in the control loop
        with self.lock:
            old = self.source
            self.source = new_source
            self.pipeline = (
                # A replay brings the retargeting map it was recorded with.
                Pipeline.for_source(
                    new_source, self.switcher, retarget=getattr(new_source, "retarget", None)
                )
                if new_source is not None
                else None
            )
            self.source_spec = spec
            self.source_error = None
            self.paused = False
            self._discard_while_paused = False
            self.traces.clear()
            self.input_posture = None
            # A new time base: the blend clock starts over (see _NO_BLEND_T).
            self.switcher.activate(self.switcher.active, None, self._current(), _NO_BLEND_T)
            if self.auto_mode is not None:  # ... and the selector with its own window
                self.auto_mode = self.auto_mode.restarted(_NO_BLEND_T)
                self.auto_mode.attach(self.pipeline)
            self.slider_coords = self.switcher.coords
            self.apply_pending()  # what waited for the old replay's next start
            self._start_replay(new_source)
        if old is not None:
            old.close()
        if self.recorder is not None:
            self.recorder.record_event("source_change", text=str(spec), source=str(spec))
        self._changed("source")

    def set_paused(self, paused: bool) -> None:
        """Pause or play the stream. A replay pauses its own timeline (and can still be
        stepped); a live stream keeps arriving and is skipped while paused."""
        with self.lock:
            source = self.source
            own_control = hasattr(source, "pause") and hasattr(source, "play")
            if own_control:
                source.pause() if paused else source.play()  # type: ignore[union-attr]
            self.paused = bool(paused)
            self._discard_while_paused = bool(paused) and not own_control
        self._changed("source")

    @property
    def replay(self) -> Any:
        """The current source if it is a replay with a timeline, else None."""
        source = self.source
        return source if hasattr(source, "seek") and hasattr(source, "duration") else None

    # ---- the hand target -------------------------------------------------------------
    def _command(self, target: np.ndarray) -> None:
        self.target = np.asarray(target, dtype=float)
        self.sim.set_hand_target(self.target)  # type: ignore[attr-defined]

    # ---- shutdown ----------------------------------------------------------------------
    def close(self) -> None:
        with self.lock:
            source, self.source = self.source, None
            self.pipeline = None
        if source is not None:
            source.close()

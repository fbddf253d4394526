"""The arm's share of a replay in the dashboard, where each replay starts, and its phase.

A synthetic glove that replays a task demonstration also carries the demonstration's
arm path (``SyntheticGlove.arm_path``). While it plays in its own task's scene, the
arm follows that path (joint targets solved once by IK, ``app.sim.arm_path``), so the
whole task — reach, grasp, lift, manipulate, hold — plays live under whatever synergy
the operator chose. Each time the motion loops back to its start the scene is reset,
so the object stands where the demonstration picks it up; when its grasp phase ends
the object's drift starts counting from there, as in an evaluation replay
(``app.sim.posture_sequence``), so the Task panel shows what an evaluation would score.

A recorded session replayed in the scene it was recorded in does the same with what
it recorded (``app.dashboard.recorded_scene``): it starts from the scene as it was
when recording began, the arm follows the recorded angles, and a jump back on the
timeline restores the scene as recorded there.

Either replay *drives* the scene: the dashboard defers synergy changes made during
it to its next start (``app.dashboard.pending``), where :meth:`follow` reports the
start over.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from app.dashboard.phases import RETURN_PHASE
from app.dashboard.recorded_scene import RecordedScene, recorded_scene

MAX_RUNS = 100  # the runs' outcomes kept: a replay left looping for days stays small


class DemoArmFollower:
    def __init__(self, sim: Any) -> None:
        self.sim = sim
        self._source: object | None = None
        self._path: np.ndarray | None = None
        self._recorded: RecordedScene | None = None
        self._last_index = -1
        # The replayed demonstration's phase (None: no demonstration plays here).
        self.phase: str | None = None
        # The hand posture of the replay's last start (where F fingers lock again).
        self.start_posture: np.ndarray | None = None
        self.starts = 0  # how many times a replay started (over) here
        # The task's outcome of each run the replay played to its end (it looped), for
        # the source followed now: what a looping demonstration shows once it is gone.
        self.run_causes: list[str] = []

    # ---- what the current source is ------------------------------------------------------
    def drives(self, source: object | None) -> bool:
        """Does ``source`` (the one followed) move the arm through this scene?"""
        return source is not None and source is self._source and self._path is not None

    def is_demo(self, source: object | None) -> bool:
        """A synthetic demonstration of this scene's task (not a recording)?"""
        return self.drives(source) and self._recorded is None

    def phase_of(self, source: object | None) -> str | None:
        """The phase of the demonstration ``source`` replays here, if it is the one
        followed (a source opened since, or none, has no demonstration phase)."""
        return self.phase if source is not None and source is self._source else None

    def prepare(self, source: object) -> None:
        """Solve ``source``'s arm path now (mink's import and the IK take a second or
        more; the result is cached), so the control loop's first ``follow`` of it
        does not: call this before the source is installed, off the control loop."""
        self._path_for(source)

    def seconds_to_start(self, source: object | None) -> float | None:
        """Replay seconds until ``source`` starts over (None: not until asked to)."""
        if not self.drives(source) or self._path is None:
            return None
        # A replay on the physics' time runs at its own speed times the physics'.
        speed = float(source.speed)  # type: ignore[union-attr]
        if not getattr(source, "follows_wall_clock", True):
            speed *= float(getattr(self.sim, "speed", 1.0))
        if self._recorded is None:
            rate = float(source.config.rate_hz) * speed  # type: ignore[union-attr]
            return (len(self._path) - max(self._last_index, 0)) / rate
        if getattr(source, "loop", False) and getattr(source, "playing", False):
            left = float(source.duration) - float(source.position)  # type: ignore[union-attr]
            return left / speed
        return None

    # ---- following ------------------------------------------------------------------------
    def start(self, source: object | None) -> np.ndarray | None:
        """Follow ``source`` from now and put the scene where it starts; the hand
        posture it starts from (None when it does not drive the scene)."""
        self._bind(source)
        return self._to_start(0) if self.drives(source) else None

    def restart(self, source: object | None) -> np.ndarray | None:
        """Play ``source`` again from its start, the scene reset there (Reset scene)."""
        if source is not self._source:
            self._bind(source)
        if not self.drives(source):
            return None
        if self._recorded is None:
            source.restart()  # type: ignore[union-attr]  # the next loop, from now
        else:
            source.seek(0.0)  # type: ignore[union-attr]
        return self._to_start(0)

    def follow(self, source: object, t: float) -> bool:
        """Set the arm target for stream time ``t`` of ``source`` (if it has a path);
        True when the replay started over here (the scene was put back to its start)."""
        if source is not self._source:
            self._bind(source)
        if self._path is None:
            return False
        # A demonstration's sample at stream time t; a recording's last one emitted.
        recorded = self._recorded is not None
        index = max(int(source.index), 0) if recorded else int(source.motion_index(t))  # type: ignore[attr-defined]
        started_over = index < self._last_index
        if started_over:
            # A run ends when the replay loops: a demonstration only loops, a
            # recording also steps or seeks back (no run ended there).
            looped = not recorded or self._last_index >= len(self._path) - 1
            task = getattr(self.sim, "task", None)
            if looped and task is not None and task.name != "none":
                self.run_causes = [*self.run_causes[-(MAX_RUNS - 1) :], task.cause]
            self._reset_scene(index)
            self.start_posture = self._posture_at(index)
            self.starts += 1
        self._last_index = index
        self.sim.set_arm_target(self._path[index % len(self._path)])
        if self._recorded is None:
            self._follow_phase(source.phase_at(t) or RETURN_PHASE)  # type: ignore[attr-defined]
        return started_over

    def _follow_phase(self, phase: str) -> None:
        if self.phase == "grasp" and phase != "grasp":
            self.sim.mark_grasped()
        if self.phase != "hold" and phase == "hold":
            self.sim.mark_manipulated()
        self.phase = phase

    def _to_start(self, index: int) -> np.ndarray | None:
        self._reset_scene(index)
        self.starts += 1
        self._last_index = index - 1
        self.phase = None
        assert self._path is not None
        self.sim.set_arm_target(self._path[index])
        self.start_posture = self._posture_at(index)
        return self.start_posture

    def _posture_at(self, index: int) -> np.ndarray:
        if self._recorded is not None:
            return self._recorded.hand[index].copy()
        return np.asarray(self._source.posture_at(index), dtype=float)  # type: ignore[union-attr]

    def _reset_scene(self, index: int) -> None:
        if self._recorded is None:
            self.sim.reset()  # the motion looped: the object back on its support
        else:
            self.sim.reset(self._recorded.start_at(index))

    def _bind(self, source: object | None) -> None:

        self._source, self._path, self._recorded = source, None, None
        self.run_causes = []
        self._last_index, self.phase = -1, None
        if source is None:
            return
        if hasattr(source, "seek") and hasattr(source, "recording"):
            hand = tuple(getattr(getattr(self.sim, "hand", None), "joints", ()))
            recorded = recorded_scene(source.recording, self.sim.scene, self.sim.free_bodies, hand)
            if recorded is not None:
                self._recorded, self._path = recorded, recorded.arm
            return
        self._path = self._path_for(source)

    def _path_for(self, source: object) -> np.ndarray | None:
        from app.sim.arm_path import arm_joint_path

        offsets = getattr(source, "arm_path", None)
        scenario = getattr(getattr(source, "config", None), "scenario", None)
        has_arm = getattr(self.sim, "has_arm", True)  # a hand on a fixed mount has none
        if offsets is not None and scenario == self.sim.scene and has_arm:
            return arm_joint_path(self.sim.scene, offsets)
        return None

"""The arm's share of a replayed demonstration in the dashboard, and its phase.

A synthetic glove that replays a task demonstration also carries the demonstration's
arm path (``SyntheticGlove.arm_path``). While it plays in its own task's scene, the
arm follows that path (joint targets solved once by IK, ``app.sim.arm_path``), so the
whole task — reach, grasp, lift, manipulate, hold — plays live under whatever synergy
the operator chose. Each time the motion loops back to its start the scene is reset,
so the object stands where the demonstration picks it up; when its grasp phase ends
the object's drift starts counting from there, as in an evaluation replay
(``app.sim.posture_sequence``), so the Task panel shows what an evaluation would score.
"""

from __future__ import annotations

from typing import Any

import numpy as np

# Shown while the replay returns from its last posture to its start.
RETURN_PHASE = "return"


class DemoArmFollower:
    def __init__(self, sim: Any) -> None:
        self.sim = sim
        self._source: object | None = None
        self._path: np.ndarray | None = None
        self._last_index = -1
        # The replayed demonstration's phase (None: no demonstration plays here).
        self.phase: str | None = None

    def follow(self, source: object, t: float) -> None:
        """Set the arm target for stream time ``t`` of ``source`` (if it has a path)."""
        if source is not self._source:
            self._bind(source)
        if self._path is None:
            return
        index = int(source.motion_index(t))  # type: ignore[attr-defined]
        if index < self._last_index:
            self.sim.reset()  # the motion looped: the object back on its support
        self._last_index = index
        self.sim.set_arm_target(self._path[index % len(self._path)])
        phase = source.phase_at(t) or RETURN_PHASE  # type: ignore[attr-defined]
        if self.phase == "grasp" and phase != "grasp":
            self.sim.mark_grasped()
        if self.phase != "hold" and phase == "hold":
            self.sim.mark_manipulated()
        self.phase = phase

    def phase_of(self, source: object | None) -> str | None:
        """The phase of the demonstration ``source`` replays here, if it is the one
        followed (a source opened since, or none, has no demonstration phase)."""
        return self.phase if source is not None and source is self._source else None

    def prepare(self, source: object) -> None:
        """Solve ``source``'s arm path now (mink's import and the IK take a second or
        more; the result is cached), so the control loop's first ``follow`` of it
        does not: call this before the source is installed, off the control loop."""
        self._path_for(source)

    def _bind(self, source: object) -> None:
        self._source, self._path, self._last_index, self.phase = source, None, -1, None
        self._path = self._path_for(source)

    def _path_for(self, source: object) -> np.ndarray | None:
        from app.sim.arm_path import arm_joint_path

        offsets = getattr(source, "arm_path", None)
        scenario = getattr(getattr(source, "config", None), "scenario", None)
        has_arm = getattr(self.sim, "has_arm", True)  # a hand on a fixed mount has none
        if offsets is not None and scenario == self.sim.scene and has_arm:
            return arm_joint_path(self.sim.scene, offsets)
        return None

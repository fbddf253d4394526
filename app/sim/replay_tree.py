"""Many replays of one scene from one start, as a tree of rollouts.

An evaluation replays each demonstration under many synergy schedules, and schedules
that share their first entry give the same hand targets up to the sample where they
switch (a grasp synergy with k PCs, then this or that FDMS from the press on). Their
physics is the same up to there, to the bit: it is stepped once. The replays form a
tree: a node steps the control rows its replays have in common (``mujoco.rollout``,
one trajectory) and runs the detectors on that stretch once; where the rows part, each
branch goes on from the node's exact end state (state and solver warm start) with a
copy of the detectors. Branches that do not part again are stepped together, several
trajectories in one ``mujoco.rollout`` call (``threads`` threads). Each result is what
``replay_rollout`` (and the step loop) gives for that replay alone.

A trajectory that raises a MuJoCo warning (``mujoco.rollout`` freezes it there) is
replayed alone in the step loop.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np

from app.sim.replay import Replay, ReplayResult, step_loop
from app.sim.rollout_replay import (
    LOOK,
    STATE,
    LookData,
    StepPlan,
    _Start,
    copy_detector,
    get_state,
    replay_rollout,
    roll,
    step_controls,
    step_plan,
    warned,
)
from app.sim.simulation import Simulation
from app.sim.tasks import TaskDetector


def _same_timing(replays: Sequence[Replay]) -> bool:
    first = replays[0]
    return all(
        r.total == first.total
        and np.array_equal(r.change_steps, first.change_steps)
        and r.grasp_end == first.grasp_end
        and r.manipulation_end == first.manipulation_end
        and r.probe_at is None
        and r.release is None
        for r in replays
    )


def replay_tree(sim: Simulation, replays: Sequence[Replay], threads: int = 1) -> list[ReplayResult]:
    """Each replay from ``sim``'s current state, as ``replay_rollout`` (and the step
    loop) would give it; ``sim`` is left at that state. Replays of one timing (the
    same samples, steps and marks; no probe, no release) share their common physics;
    others run one by one, and with observers in the step loop."""
    if not replays:
        return []
    with sim.lock:
        sim._apply_pending()  # the inbox is older than the replays (as in replay_rollout)
        if sim.observers or not _same_timing(replays):
            start = _Start(sim)
            # One by one; observers see every look of the step loop (replay_postures).
            one = step_loop if sim.observers else replay_rollout
            results = []
            for replay in replays:
                start.restore(sim)
                results.append(one(sim, replay))
            start.restore(sim)
            return results
        # The tree steps data of its own and copies of the detector: sim stays at the
        # start unless a replay has to run in the step loop (which restores it).
        tree = _Tree(sim, replays, max(1, threads))
        try:
            return tree.run()
        finally:
            tree.close()


@dataclass
class _Node:
    step: int
    members: list[int]
    state: np.ndarray
    warmstart: np.ndarray
    detector: TaskDetector


class _Tree:
    def __init__(self, sim: Simulation, replays: Sequence[Replay], threads: int) -> None:
        self.sim, self.replays = sim, replays
        self.start: _Start | None = None  # taken before the step loop first runs
        self.model = sim.model
        # One timing for all (_same_timing): its events are counted once.
        self.plan: StepPlan = step_plan(sim, replays[0])
        self.ctrl = np.stack(
            [self.plan.ctrl, *(step_controls(sim, r, self.plan) for r in replays[1:])]
        )  # (replays, steps, nu)
        # The steps at which a sample's targets take over (one timing for all): the
        # control rows are constant between them, so rows that part, part at one of
        # them (or at a node's own first step).
        self.blocks = np.unique(
            [k for k, i in zip(self.plan.steps, self.plan.samples, strict=True)
             if i != LOOK and k < self.plan.total]
        ).astype(int)  # fmt: skip
        self.looks = LookData(sim.model, sim.detector)
        self.work = mujoco.MjData(sim.model)
        self.datas = [mujoco.MjData(sim.model) for _ in range(threads)]
        self.rollout = mujoco.rollout.Rollout(nthread=threads if threads > 1 else 0)
        self.start_time = float(sim.data.time)
        self.base_warnings = sim.warnings()
        self.results: list[ReplayResult | None] = [None] * len(replays)

    def close(self) -> None:
        self.rollout.close()

    def run(self) -> list[ReplayResult]:
        data = self.sim.data
        detector = copy_detector(self.sim.detector, self.model)
        # The first samples start on the start state itself.
        p = 0
        while p < len(self.plan.steps) and self.plan.steps[p] == 0:
            self._sample(detector, self.plan.samples[p], data)
            p += 1
        stack = [
            _Node(0, list(range(len(self.replays))), get_state(self.model, data),
                  data.qacc_warmstart.copy(), detector)
        ]  # fmt: skip
        while stack:
            self._node(stack.pop(), stack)
        return [r for r in self.results if r is not None]

    def _node(self, node: _Node, stack: list[_Node]) -> None:
        members, s = node.members, node.step
        first = self.ctrl[members[0], s:]
        end = self.plan.total
        if len(members) > 1:
            # The first step whose rows differ: s itself, or a block's first step.
            at = np.concatenate(([s], self.blocks[self.blocks > s]))
            rows = self.ctrl[np.ix_(np.asarray(members), at)]  # (members, len(at), nu)
            parts = np.any(rows[1:] != rows[0], axis=(0, 2))
            if parts.any():
                end = int(at[np.argmax(parts)])
        if end > s:
            states, sensors = roll(
                self.model, self.work, node.state, node.warmstart, first[: end - s]
            )
            if warned(self.work):
                for m in members:
                    self._alone(m)
                return
            self._events(node.detector, node.state, states, sensors, s, end)
            state, warmstart = get_state(self.model, self.work), self.work.qacc_warmstart.copy()
        else:
            state, warmstart = node.state, node.warmstart
        if end == self.plan.total:
            for m in members:
                self._finish(m, node.detector, state)
            return
        branches: dict[bytes, list[int]] = {}
        for m in members:
            branches.setdefault(self.ctrl[m, end].tobytes(), []).append(m)
        leaves = [ms[0] for ms in branches.values() if len(ms) == 1]
        for ms in branches.values():
            if len(ms) > 1:
                detector = copy_detector(node.detector, self.model)
                stack.append(_Node(end, ms, state, warmstart, detector))
        if leaves:
            self._leaves(leaves, node.detector, state, warmstart, end)

    def _leaves(
        self,
        leaves: list[int],
        detector: TaskDetector,
        state: np.ndarray,
        warmstart: np.ndarray,
        s: int,
    ) -> None:
        """Replays that part at step ``s`` and never meet again: one rollout call."""
        n = self.plan.total - s
        ctrl = np.empty((len(leaves), n + 1, self.model.nu))
        ctrl[:, :n] = self.ctrl[leaves, s:]
        # One step more than the replay: a trajectory that raised a warning in its last
        # real step is frozen in this one, so a warning shows in the states even when
        # the data that stepped it is not the last one to hold it.
        ctrl[:, n] = ctrl[:, n - 1]
        states = np.empty((len(leaves), n + 1, mujoco.mj_stateSize(self.model, STATE)))
        sensors = np.empty((len(leaves), n + 1, self.model.nsensordata))
        self.rollout.rollout(
            self.model, self.datas, np.tile(state, (len(leaves), 1)), ctrl,
            initial_warmstart=np.tile(warmstart, (len(leaves), 1)), state=states,
            sensordata=sensors,
        )  # fmt: skip
        for j, m in enumerate(leaves):
            trajectory = states[j]
            if not trajectory[n, 0] > trajectory[n - 1, 0]:
                self._alone(m)
                continue
            own = copy_detector(detector, self.model)
            self._events(own, state, trajectory[:n], sensors[j, :n], s, self.plan.total)
            self._finish(m, own, trajectory[n - 1])

    def _events(
        self,
        detector: TaskDetector,
        state0: np.ndarray,
        states: np.ndarray,
        sensors: np.ndarray,
        s: int,
        end: int,
    ) -> None:
        """The looks and sample starts in (s, end], ``states`` the n states after steps
        s+1..end and ``sensors`` those steps' sensor values: as ``step_loop`` would meet
        them."""
        steps, samples = self.plan.steps, self.plan.samples
        # The events at s were met before this stretch (by its parent).
        p = bisect.bisect_right(steps, s)
        looks = self.looks
        while p < len(steps) and steps[p] <= end:
            k = steps[p]
            if samples[p] == LOOK:
                before = state0 if k - 1 == s else states[k - 2 - s]
                detector.update(looks.at(before, states[k - 1 - s], sensors[k - 1 - s]))
            else:
                self._sample(detector, samples[p], looks.data)
            p += 1

    def _sample(self, detector: TaskDetector, i: int, source: mujoco.MjData) -> None:
        replay = self.replays[0]  # every replay has these marks (_same_timing)
        if replay.grasp_end is not None and i == replay.grasp_end:
            detector.mark_grasped(source)
        if replay.manipulation_end is not None and i == replay.manipulation_end:
            detector.mark_manipulated(source)

    def _finish(self, m: int, detector: TaskDetector, final: np.ndarray) -> None:
        seconds = float(final[0] - self.start_time)
        self.results[m] = ReplayResult(detector.status(), seconds, dict(self.base_warnings))

    def _alone(self, m: int) -> None:
        """Replay ``m`` in the step loop from the start (and put sim back there)."""
        if self.start is None:
            self.start = _Start(self.sim)
        self.results[m] = step_loop(self.sim, self.replays[m])
        self.start.restore(self.sim)

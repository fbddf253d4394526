"""Replays at the physics engine's own speed: ``mujoco.rollout`` steps a replay's
control sequence in C, the task detectors run afterwards on the recorded states.

A demonstration replay is open loop (each sample's targets held until the next), so
its whole per-step control sequence is known before the first step
(:func:`step_plan`). The result is the step loop's (``app.sim.replay.step_loop``),
to the bit, because everything the loop does between steps is reproduced:

* **What the detectors see.** The loop steps one detector period (and each ``step()``
  call's remainder) in one ``mj_step`` call and then hands the detectors its data:
  body poses and contacts from the last step's forward pass, i.e. at the state
  *before* that step, and joint angles and time *after* it. :class:`LookData`
  rebuilds exactly that on a scratch ``MjData`` from two recorded states
  (``mj_kinematics`` at the first, ``qpos`` and ``time`` of the second) and the
  sensor values the rollout recorded with the second (computed in that step's
  forward pass): the hold monitor's contacts come from the scene's touch sensors
  (``app.sim.touch_sensors``; a model without them gets ``mj_collision`` at the
  first state). It has no forces: the detectors need none (the grip probe is below).
* **Where the replay decides.** A sample's marks (grasp end, manipulation end) read the
  look at its first step. The grip probe reads contact forces, so the rollout stops
  at that sample and the probe reads the rollout's own data, which then holds the
  loop's data exactly. A servo release changes the model: the rollout stops at its
  sample and goes on with the changed model from the exact state (state and solver
  warm start). A release at lift-off depends on the detectors: the rollout goes on
  in chunks of LIFT_CHUNK_SECONDS, and when the detectors see the lift at a sample
  inside a chunk, that chunk is rolled again up to the sample.
* **Warnings.** ``mujoco.rollout`` freezes a trajectory at its first MuJoCo warning
  (it fills the rest with the last state); the loop steps on (and MuJoCo may reset
  the data). A replay that raises one is replayed by the step loop from its start.
* **Observers** (``Simulation.observers``) may read any field of the data, forces
  included; a simulation with observers replays in the step loop (``replay_postures``).

Several replays that share a model, a start and a timing run as one tree of rollouts
in ``app.sim.replay_tree``.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np

from app.sim.replay import Replay, ReplayResult, step_loop
from app.sim.simulation import DETECT_PERIOD, Simulation
from app.sim.tasks import TaskDetector

STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS
# Waiting for lift-off to release the servos: the rollout runs this much ahead of the
# detectors (at most this much is rolled twice).
LIFT_CHUNK_SECONDS = 0.25
LOOK = -1  # the sample index of a look in StepPlan.samples


@dataclass(frozen=True)
class StepPlan:
    """A replay step by step: the control of every step, and what the step loop does
    between steps, in its order: ``steps[e]`` is the number of steps taken before event
    ``e``; ``samples[e]`` the sample whose targets take over there, or LOOK where the
    detectors look."""

    ctrl: np.ndarray  # (total, nu)
    steps: list[int]
    samples: list[int]
    total: int
    # Steps taken with each sample's targets, in order, the first ``sampled`` samples
    # (then, if the samples end sooner, the last controls held to the end): ``ctrl``
    # is each of those rows repeated this often.
    counts: tuple[int, ...]
    sampled: int

    def sample_step(self, sample: int | None) -> int | None:
        """The step at which ``sample`` starts, if the replay reaches it."""
        if sample is None:
            return None
        for step, i in zip(self.steps, self.samples, strict=True):
            if i == sample:
                return step
        return None


def detect_every(model: mujoco.MjModel) -> int:
    """Steps per detector period (``Simulation.step``'s chunk)."""
    return max(1, int(round(DETECT_PERIOD / model.opt.timestep)))


def step_plan(sim: Simulation, replay: Replay) -> StepPlan:
    """The controls and events of ``step_loop(sim, replay)`` from ``sim``'s current
    controls, without stepping: the same loop, counting instead of stepping."""
    total = replay.total
    every = detect_every(sim.model)
    steps: list[int] = []
    samples: list[int] = []
    counts: list[int] = []  # steps taken with each sample's targets
    pos = 0  # steps taken

    def call(n: int) -> None:
        # Simulation.step(n): a look after every period and after the last step.
        nonlocal pos
        if n > 0:
            looks = [*range(pos + every, pos + n, every), pos + n]
            steps.extend(looks)
            samples.extend([LOOK] * len(looks))
        pos += n

    done = 0
    change = replay.change_steps.tolist()
    for i, begin in enumerate(change):
        if begin >= total:
            break
        stop = total if i + 1 == len(change) else min(total, change[i + 1])
        steps.append(pos)
        samples.append(i)
        counts.append(stop - max(begin, done))
        call(counts[-1])
        done = stop
    sampled = len(counts)
    if done < total:  # the last targets held to the end
        counts.append(total - done)
        call(counts[-1])
    ctrl = _controls(sim, replay, counts, sampled)
    return StepPlan(ctrl, steps, samples, pos, tuple(counts), sampled)


def step_controls(sim: Simulation, replay: Replay, timing: StepPlan) -> np.ndarray:
    """The per-step controls of ``replay`` on the steps of ``timing``, the plan of a
    replay of the same timing (samples, change steps and total): the events of a
    timing are counted once, however many replays share it (a replay tree)."""
    return _controls(sim, replay, timing.counts, timing.sampled)


def _controls(sim: Simulation, replay: Replay, counts: Sequence[int], n: int) -> np.ndarray:
    """Each count's control row, repeated that often: the first ``n`` with a sample's
    targets, the rest holding the last controls."""
    # Each sample's control row: the current controls with its hand and arm targets.
    rows = np.tile(sim.data.ctrl, (len(counts), 1))
    rows[:n, sim.hand_actuators] = replay.hand[:n]
    if replay.arm is not None:
        rows[:n, sim.arm_actuators] = replay.arm[:n]
    if 0 < n < len(counts):
        rows[n:] = rows[n - 1]
    return np.repeat(rows, counts, axis=0)


class LookData:
    """What the step loop's data shows the detectors after a step, rebuilt from the
    states before and after it (FULLPHYSICS vectors): joint angles and time after it,
    the sensor values of its forward pass, and, for a detector that reads them
    (``TaskDetector.reads_body_poses``, ``reads_contacts``: a model without the pose or
    touch sensors), kinematics and contacts at the state before it. A scene's model has
    the sensors, so its looks skip ``mj_kinematics``; their body poses are left stale."""

    def __init__(self, model: mujoco.MjModel, detector: TaskDetector) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self._qpos = self.data.qpos  # views into the data; kept to save the lookup
        self._sensordata = self.data.sensordata
        self._q = slice(
            mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME),
            mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME) + model.nq,
        )
        self._collide = detector.reads_contacts
        self._kinematics = self._collide or detector.reads_body_poses

    def at(self, before: np.ndarray, after: np.ndarray, sensors: np.ndarray) -> mujoco.MjData:
        """``sensors``: the sensor values recorded with ``after``."""
        if self._kinematics:
            self._qpos[:] = before[self._q]
            mujoco.mj_kinematics(self.model, self.data)
            if self._collide:
                mujoco.mj_collision(self.model, self.data)
        self._sensordata[:] = sensors
        self._qpos[:] = after[self._q]
        self.data.time = after[0]
        return self.data


def get_state(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    state = np.empty(mujoco.mj_stateSize(model, STATE))
    mujoco.mj_getState(model, data, state, STATE)
    return state


def roll(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    state: np.ndarray,
    warmstart: np.ndarray,
    ctrl: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Step ``ctrl`` (n, nu) from ``state`` with the solver's ``warmstart``, on ``data``
    (which then holds the last step exactly, as if stepped by mj_step); the n states
    after each step and the sensor values of each step (its forward pass)."""
    states, sensors = mujoco.rollout.rollout(
        model, data, state[None], ctrl[None], initial_warmstart=warmstart[None]
    )
    return states[0], sensors[0]


def warned(data: mujoco.MjData) -> bool:
    return any(w.number for w in data.warning)


def copy_detector(detector: TaskDetector, model: mujoco.MjModel) -> TaskDetector:
    """A detector's state, copied (sharing the model)."""
    return copy.deepcopy(detector, {id(model): model})


class _Start:
    """Everything a replay changes, as it was at its start: for the step loop to
    replay it again when the rollout cannot."""

    def __init__(self, sim: Simulation) -> None:
        self.data = copy.copy(sim.data)
        self.detector = copy_detector(sim.detector, sim.model)
        self.forcerange = sim.model.actuator_forcerange.copy()
        self.forcelimited = sim.model.actuator_forcelimited.copy()

    def restore(self, sim: Simulation) -> None:
        """Back to the start (again: the saved state is copied, never handed over)."""
        mujoco.mj_copyData(sim.data, sim.model, self.data)
        sim.detector = copy_detector(self.detector, sim.model)
        sim.model.actuator_forcerange[:] = self.forcerange
        sim.model.actuator_forcelimited[:] = self.forcelimited


def replay_rollout(sim: Simulation, replay: Replay) -> ReplayResult:
    """``step_loop(sim, replay)``'s result, the physics stepped by ``mujoco.rollout``."""
    with sim.lock:
        # The inbox first (targets or marks set before the replay are older than it),
        # as the step loop's first step_to does; the end state published, as step does.
        sim._apply_pending()
        result = _Walk(sim, replay).run()
        sim._publish()
        return result


class _Walk:
    def __init__(self, sim: Simulation, replay: Replay) -> None:
        self.sim = sim
        self.replay = replay
        self.plan = step_plan(sim, replay)
        self.looks = LookData(sim.model, sim.detector)
        self.release = replay.release
        self.grip = None
        self.released_at: float | None = None
        self.live = 0  # the step sim.data holds exactly

    def run(self) -> ReplayResult:
        sim, plan = self.sim, self.plan
        data = sim.data
        start = _Start(sim)
        warnings0 = [w.number for w in data.warning]
        start_time = data.time
        cuts = {plan.sample_step(self.replay.probe_at)}
        if self.release is not None and self.release.start is not None:
            cuts.add(plan.sample_step(self.release.start))
        stops = sorted(c for c in cuts if c is not None and c > 0)
        chunk = max(1, int(round(LIFT_CHUNK_SECONDS / sim.model.opt.timestep)))
        steps, samples, n_events = plan.steps, plan.samples, len(plan.steps)
        p = 0
        while True:
            # Samples that start where the data is exact.
            while p < n_events and steps[p] == self.live:
                self._start(samples[p], data, None)
                p += 1
            if self.live >= plan.total:
                break
            seg = self.live
            end = next((c for c in stops if c > seg), plan.total)
            if self.release is not None and self.release.start is None:
                end = min(end, seg + chunk)
            state0, warm0 = get_state(sim.model, data), data.qacc_warmstart.copy()
            states, sensors = roll(sim.model, data, state0, warm0, plan.ctrl[seg:end])
            if warned(data):
                start.restore(sim)
                return step_loop(sim, self.replay)
            self.live = end
            # Looks up to the segment's end, samples that start inside it.
            while p < n_events and (steps[p] < end or (steps[p] == end and samples[p] == LOOK)):
                k = steps[p]
                if samples[p] == LOOK:
                    before = state0 if k - 1 == seg else states[k - 2 - seg]
                    look = self.looks.at(before, states[k - 1 - seg], sensors[k - 1 - seg])
                    sim.detector.update(look)
                    p += 1
                    continue
                if not self._start(samples[p], self.looks.data, (state0, warm0, seg, k)):
                    start.restore(sim)
                    return step_loop(sim, self.replay)
                p += 1
                if self.live != end:
                    break  # rolled again up to this sample: the rest of the chunk is void
        for w, n in zip(data.warning, warnings0, strict=True):
            w.number += n
        return ReplayResult(
            sim.task, float(data.time - start_time), sim.warnings(), self.grip, self.released_at
        )

    def _start(
        self,
        i: int,
        source: mujoco.MjData,
        inside: tuple[np.ndarray, np.ndarray, int, int] | None,
    ) -> bool:
        """Sample ``i`` starts: its marks, release and probe, as ``step_loop`` does them.
        ``source`` is the look at its first step; ``inside`` (state, warm start and
        step of the segment's start, the sample's step) when that step lies inside a
        rolled segment. False if rolling again up to it raised a warning."""
        sim, replay, detector = self.sim, self.replay, self.sim.detector
        if replay.grasp_end is not None and i == replay.grasp_end:
            detector.mark_grasped(source)
        if replay.manipulation_end is not None and i == replay.manipulation_end:
            detector.mark_manipulated(source)
        release = self.release
        if release is not None and (
            i == release.start if release.start is not None else sim.object_lifted()
        ):
            if inside is not None:
                state0, warm0, seg, k = inside
                roll(sim.model, sim.data, state0, warm0, self.plan.ctrl[seg:k])
                if warned(sim.data):
                    return False
                self.live = k
            sim.release_hand(release.joints)
            self.released_at = float(sim.data.time)
            self.release = None
        if replay.probe_at is not None and i == replay.probe_at:
            if inside is not None and self.live != inside[3]:
                raise AssertionError("the grip probe's sample must end a rollout segment")
            self.grip = sim.grip_force()
        return True

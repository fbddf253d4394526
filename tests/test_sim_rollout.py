"""The rollout path replays to the bit what the step loop replays (issue 22).

Each test replays the same thing both ways in the same run, on the scenes and demos
as they are: the evaluation's cells (a tree of rollouts per demo), a randomized
trial, a sensitivity variant, ``fdms sim``'s grip probe and servo releases, a replay
that raises MuJoCo warnings, and one with observers. ``FDMS_REPLAY=loop`` is the step
loop (and the hold monitor's numpy contact classification, so the faster one is
checked against it too). Equal ``TaskStatus`` means the same cause, success, text and
every detail (drift, travel, held time) to the last bit.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable

import mujoco
import numpy as np
import pytest

from app.evaluation.sensitivity import VARIANTS
from app.evaluation.success import EXPERIMENTS, run_experiment, worker_database
from app.evaluation.trials import TrialSeed, find_line, replay_trial, trial_demo
from app.sim import rollout_replay
from app.sim.perturb import parse_release
from app.sim.posture_sequence import (
    ServoRelease,
    prepare_replay,
    replay_demo,
    run_demo,
    run_demos,
    step_loop,
)
from app.sim.replay_tree import replay_tree
from app.sim.rollout_replay import LOOK, step_controls, step_plan
from app.sim.scene_start import SceneStart
from app.sim.simulation import Simulation
from synergies.approximation import approximate_sequence
from synergies.datasets.demos import load_demo
from synergies.errors import FdmsError


@pytest.fixture
def loop(monkeypatch: pytest.MonkeyPatch):
    """Run the body of a ``with loop():`` block with the step loop engine."""

    class Loop:
        def __enter__(self) -> None:
            monkeypatch.setenv("FDMS_REPLAY", "loop")

        def __exit__(self, *exc: object) -> None:
            monkeypatch.delenv("FDMS_REPLAY")

    return Loop


@pytest.mark.parametrize(
    ("scene", "demo_name", "seconds", "variant"),
    [("spray", "spray-eval-2", None, None), ("pen", "pen-eval-5", 2.345, "1 ms step")],
)
def test_the_step_plan_is_what_the_step_loop_applies(
    monkeypatch: pytest.MonkeyPatch,
    scene: str,
    demo_name: str,
    seconds: float | None,
    variant: str | None,
) -> None:
    demo = load_demo(demo_name)
    sim = Simulation(scene)
    if variant is not None:
        VARIANTS[variant](sim.model, sim.hand_actuators)  # type: ignore[misc]
    replay = prepare_replay(sim, demo.t, demo.postures, palm_offset=demo.palm_offset,
                            seconds=seconds)  # fmt: skip
    plan = step_plan(sim, replay)
    applied: list[np.ndarray] = []
    looks: list[int] = []
    starts: list[int] = []
    real_step, real_step_to = mujoco.mj_step, sim.step_to

    def step(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1) -> None:
        for _ in range(nstep):
            applied.append(data.ctrl.copy())
            real_step(model, data)
        looks.append(len(applied))  # Simulation.step: the detectors look after each call

    def step_to(hand: np.ndarray, arm: np.ndarray | None, n: int) -> None:
        starts.append(len(applied))
        real_step_to(hand, arm, n)

    monkeypatch.setattr(mujoco, "mj_step", step)
    monkeypatch.setattr(sim, "step_to", step_to)
    step_loop(sim, replay)
    assert plan.total == replay.total == len(applied)
    assert np.array_equal(plan.ctrl, np.array(applied))
    assert [s for s, i in zip(plan.steps, plan.samples, strict=True) if i == LOOK] == looks
    assert [s for s, i in zip(plan.steps, plan.samples, strict=True) if i != LOOK] == starts


def test_a_shared_timing_gives_each_replay_its_own_controls() -> None:
    """A replay tree counts one timing's events once (``step_controls``): another
    replay's controls on that timing are its own plan's, and with no sample run (the
    replay ends before its first sample starts) the current controls are held."""
    demo = load_demo("switch-eval-1")
    sim = Simulation("switch", visuals=False)
    first = prepare_replay(sim, demo.t, demo.postures, palm_offset=demo.palm_offset)
    other = prepare_replay(sim, demo.t, demo.postures[::-1], palm_offset=demo.palm_offset)
    timing = step_plan(sim, first)
    assert np.array_equal(step_controls(sim, other, timing), step_plan(sim, other).ctrl)
    assert not np.array_equal(timing.ctrl, step_plan(sim, other).ctrl)
    late = dataclasses.replace(first, change_steps=first.change_steps + first.total)
    held = step_plan(sim, late)
    assert held.sampled == 0 and held.counts == (first.total,)
    assert np.array_equal(held.ctrl, np.tile(sim.data.ctrl, (first.total, 1)))


def test_the_evaluation_gives_the_same_results_with_both_engines(loop) -> None:
    # Every line of the switch task at k = 1: the grasp synergy, the two FDMS lines and
    # the same-k line share the grasp (a tree), the task synergy is a branch of its own.
    fast = run_experiment("switch", n_demos=1, pcs=[1], workers=1).to_dict()
    with loop():
        slow = run_experiment("switch", n_demos=1, pcs=[1], workers=1).to_dict()
    assert fast == slow
    assert sum(line["trials"] for line in fast["lines"]) == 5  # type: ignore[index, misc]


@pytest.mark.parametrize(
    ("task", "index", "k"), [("scissors", 5, 3), ("spray", 6, 1), ("pen", 7, 2)]
)
def test_a_demo_s_cells_replay_the_same_in_a_tree_of_rollouts(
    loop, task: str, index: int, k: int
) -> None:
    demo = load_demo(f"{task}-eval-{index}")
    schedules = [line.schedule(demo, k) for line in EXPERIMENTS[task].lines if k in line.pcs]
    postures = [approximate_sequence(worker_database(), demo.t, demo.postures, s)
                for s in schedules]  # fmt: skip
    tree = run_demos(task, demo, postures)
    with loop():
        steps = [run_demo(task, demo, p) for p in postures]
    assert [s.cause for s in tree] == [s.cause for s in steps]
    assert [s.success for s in tree] == [s.success for s in steps]
    for a, b in zip(tree, steps, strict=True):
        drift = abs(a.detail["object_drift_mm"] - b.detail["object_drift_mm"])
        assert drift <= 1e-9
        assert a == b  # every detail, to the bit


def test_a_sensitivity_variant_and_a_randomized_trial_replay_the_same(loop) -> None:
    demo = load_demo("spray-eval-3")
    grasp = approximate_sequence(worker_database(), demo.t, demo.postures,
                                 EXPERIMENTS["spray"].lines[0].schedule(demo, 2))  # fmt: skip
    variant = VARIANTS["1 ms step"]
    fast = run_demos("spray", demo, [None, grasp], adjust=variant)
    line = find_line("switch", "grasp -> FDMS MFFFF (1 PC)")
    trial = TrialSeed(7, 3)
    fast_trial = replay_trial("switch", load_demo(trial_demo("switch", 3)), line, 2, trial)
    with loop():
        slow = [run_demo("spray", demo, p, adjust=variant) for p in (None, grasp)]
        slow_trial = replay_trial("switch", load_demo(trial_demo("switch", 3)), line, 2, trial)
    assert fast == slow
    assert fast_trial == slow_trial


def _sim_replay(scene: str, demo_name: str, perturb: str | None, engine: str) -> tuple:
    demo = load_demo(demo_name)
    with Simulation(scene) as sim:
        release = None
        if perturb is not None:
            spec = parse_release(perturb, demo, sim.hand)
            release = ServoRelease(spec.start, spec.joints)
        result = replay_demo(sim, demo, release=release, engine=engine)
        d = sim.data
        final = (d.time, d.qpos.copy(), d.qvel.copy(), d.ctrl.copy(), sim.warnings())
        forces = sim.model.actuator_forcerange.copy()
    return result, final, forces


@pytest.mark.parametrize(
    ("scene", "demo_name", "perturb"),
    [
        ("switch", "switch-eval-2", None),  # the grip probe at mid-hold
        ("scissors", "scissors-eval-1", "release"),  # from lift-off: decided by the detectors
        ("spray", "spray-eval-4", "release:holding"),  # from the manipulation's first sample
    ],
)
def test_fdms_sim_s_replays_probe_and_release_the_same(
    monkeypatch: pytest.MonkeyPatch, scene: str, demo_name: str, perturb: str | None
) -> None:
    starts: list[float] = []
    real_roll = rollout_replay.roll

    def roll(model, data, state, warmstart, ctrl):  # type: ignore[no-untyped-def]
        starts.append(float(state[0]))
        return real_roll(model, data, state, warmstart, ctrl)

    monkeypatch.setattr(rollout_replay, "roll", roll)
    fast, fast_final, fast_forces = _sim_replay(scene, demo_name, perturb, "rollout")
    # The probe ends a segment; a release at lift-off rolls a chunk again up to it.
    assert len(starts) >= 2
    assert (len(set(starts)) < len(starts)) is (perturb == "release")
    slow, slow_final, slow_forces = _sim_replay(scene, demo_name, perturb, "loop")
    assert fast == slow  # status, simulated time, warnings and the grip probe
    assert fast.grip is not None
    assert fast_final[0] == slow_final[0] and fast_final[4] == slow_final[4]
    for a, b in zip(fast_final[1:4], slow_final[1:4], strict=True):
        assert np.array_equal(a, b)
    assert np.array_equal(fast_forces, slow_forces)
    if perturb is not None:
        assert (fast_forces[:10] == 0).any()  # the release did take the force away


def _unstable(sim: Simulation) -> None:
    # A 50 ms step: the switch scene blows up ~0.3 s in, MuJoCo warns (and resets the
    # data), and the step loop goes on where mujoco.rollout would stop.
    sim.model.opt.timestep = 0.05


def test_a_replay_that_raises_warnings_is_replayed_by_the_step_loop(
    monkeypatch: pytest.MonkeyPatch, tmp_path
) -> None:
    monkeypatch.chdir(tmp_path)
    demo = load_demo("switch-eval-0")
    results = []
    for engine in ("rollout", "loop"):
        with Simulation("switch") as sim:
            _unstable(sim)
            results.append(replay_demo(sim, demo, seconds=1.5, engine=engine))
    assert results[0].warnings, "the model was meant to warn"
    assert results[0] == results[1]
    # The warnings are counted, not appended to a log file in the working directory.
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_a_replay_from_a_scene_start_with_targets_in_the_inbox_is_the_same() -> None:
    # The dashboard's reset(SceneStart) and targets set before the replay (the inbox)
    # are where both engines start from.
    demo = load_demo("switch-eval-3")
    results = []
    for engine in ("rollout", "loop"):
        with Simulation("switch") as sim:
            now = sim.snapshot()
            switch = sim.model.body("switch").id
            start = SceneStart(
                demo.postures[0] * 0.5,
                now.arm_q + 0.01,
                {"switch": (now.xpos[switch] + [0.004, 0.0, 0.0], now.xquat[switch])},
            )
            sim.reset(start)
            sim.poses()  # publishing from now on
            # Set while another thread holds the lock (a physics slice): into the inbox.
            target = sim.data.ctrl[sim.arm_actuators] + 0.02
            _while_locked(sim, lambda: sim.set_arm_target(target))  # noqa: B023
            result = replay_demo(sim, demo, seconds=1.2, engine=engine)
            assert sim.poses().time == sim.data.time  # the end state is published
            results.append((result, sim.data.qpos.copy(), sim.data.ctrl.copy()))
    assert results[0][0] == results[1][0]
    for a, b in zip(results[0][1:], results[1][1:], strict=True):
        assert np.array_equal(a, b)


def _while_locked(sim: Simulation, call: Callable[[], None]) -> None:
    held, done = threading.Event(), threading.Event()

    def hold() -> None:
        with sim.lock:
            held.set()
            done.wait()

    thread = threading.Thread(target=hold)
    thread.start()
    held.wait()
    try:
        call()
    finally:
        done.set()
        thread.join()


def test_a_tree_of_replays_with_a_warning_or_other_timings_gives_each_its_own(loop) -> None:
    demo = load_demo("switch-eval-1")
    with Simulation("switch") as sim:
        _unstable(sim)
        warn = [prepare_replay(sim, demo.t, demo.postures, palm_offset=demo.palm_offset,
                               seconds=0.8)] * 2  # fmt: skip
        warned = replay_tree(sim, warn)
    with Simulation("switch") as sim:
        short = prepare_replay(sim, demo.t, demo.postures, palm_offset=demo.palm_offset,
                               seconds=0.6)  # fmt: skip
        longer = prepare_replay(sim, demo.t, demo.postures, palm_offset=demo.palm_offset,
                                seconds=0.9)  # fmt: skip
        mixed = replay_tree(sim, [short, longer])
    with loop():
        with Simulation("switch") as sim:
            _unstable(sim)
            slow_warned = step_loop(sim, warn[0])
        slow_mixed = []
        for replay in (short, longer):
            with Simulation("switch") as sim:
                slow_mixed.append(step_loop(sim, replay))
    assert warned == [slow_warned, slow_warned] and slow_warned.warnings
    assert mixed == slow_mixed


def test_observers_see_every_look_in_the_step_loop() -> None:
    demo = load_demo("spray-eval-1")
    with Simulation("spray") as sim:
        expected = step_plan(sim, prepare_replay(sim, demo.t, demo.postures,
                                                 palm_offset=demo.palm_offset, seconds=1.0))  # fmt: skip
        seen: list[tuple[float, int]] = []
        sim.observers.append(lambda data: seen.append((float(data.time), int(data.ncon))))
        observed = replay_demo(sim, demo, seconds=1.0)
    with Simulation("spray") as sim:
        plain = replay_demo(sim, demo, seconds=1.0)
    assert observed == plain
    assert len(seen) == expected.samples.count(LOOK)
    assert any(n for _, n in seen)  # the data they see has its contacts


def test_an_unknown_engine_is_a_one_line_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FDMS_REPLAY", "fast")
    with pytest.raises(FdmsError, match="FDMS_REPLAY.*'fast'.*rollout, loop"):
        run_demo("switch", load_demo("switch-eval-0"))

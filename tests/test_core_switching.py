"""Bumpless switching (Switching Synergy Framework at run time) and task plans.

A smoothly moving synthetic 100 Hz stream is projected through a SynergySwitcher; in
the middle of it the synergy, the unit, the number of PCs or the task phase changes,
with the hand's current posture (the last target) as the current posture. Checked:

* the target at the switch sample equals the previous target within the per-sample
  motion bound (the projection is non-expansive, so without a switch the target moves
  by at most |p_i - p_{i-1}|);
* during the blend each step is bounded by |p_i - p_{i-1}| plus the offset's share
  of one sample, |offset| * dt / blend_seconds;
* the F fingers of the new unit stay exactly (bit-identically) at their lock values;
* from blend_seconds after the switch on, the target is exactly the pure projection.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from synergies.database import SynergyDatabase
from synergies.datasets import grasp_set
from synergies.errors import (
    DatabaseError,
    FdmsError,
    InvalidUnitError,
    UnknownNameError,
    UnknownSynergyError,
)
from synergies.hand import HAND
from synergies.switching import EVENTS_KEPT, SynergySwitcher
from synergies.tasks import BUILTIN_PLANS, Phase, TaskPlan

PROPERTY = settings(max_examples=25, deadline=None)
DT = 0.01  # 100 Hz
MID = (HAND.lower + HAND.upper) / 2
HALF = (HAND.upper - HAND.lower) / 2


@pytest.fixture(scope="module")
def db() -> SynergyDatabase:
    rng = np.random.default_rng(3)
    demo = MID + 0.2 * np.sin(np.linspace(0, 12, 300)[:, None] + rng.uniform(0, 6, 10)) * HALF
    return SynergyDatabase.build(grasp_set(), {"toy": [demo + rng.normal(0, 0.01, demo.shape)]})


def stream(seed: int, n: int) -> np.ndarray:
    """(n, 10) smooth postures at 100 Hz: per-joint sines, inside the limits."""
    rng = np.random.default_rng(seed)
    freq = rng.uniform(0.3, 1.5, 10)
    phase = rng.uniform(0, 2 * np.pi, 10)
    amplitude = rng.uniform(0.2, 0.8, 10) * HALF
    t = np.arange(n)[:, None] * DT
    return MID + amplitude * np.sin(2 * np.pi * freq * t + phase)


Switch = Callable[[SynergySwitcher, np.ndarray, float], None]


def start_and_advance(sw: SynergySwitcher, plan: TaskPlan, posture: np.ndarray, t: float) -> None:
    """Start the plan half a sample before, then advance to its second phase at t."""
    sw.start_plan(plan, posture, t - 0.5 * DT)
    assert sw.advance(posture, t)


SCENARIOS: dict[str, tuple[str, int, Switch, str, int]] = {
    # name: (start synergy, start pcs, switch action, expected synergy, expected pcs)
    "activate-fdms": (
        "grasp",
        2,
        lambda sw, q, t: sw.activate("fdms:MFFFF", 2, q, t),
        "fdms:MFFFF",
        2,
    ),
    "activate-keep-pcs": (
        "grasp",
        3,
        lambda sw, q, t: sw.activate("fdms:FFMMM", None, q, t),
        "fdms:FFMMM",
        3,
    ),
    "activate-task": (
        "fdms:MMFFF",
        2,
        lambda sw, q, t: sw.activate("task:toy", 3, q, t),
        "task:toy",
        3,
    ),
    "activate-back-to-grasp": (
        "fdms:FMFFF",
        1,
        lambda sw, q, t: sw.activate("grasp", 2, q, t),
        "grasp",
        2,
    ),
    "set-unit": ("grasp", 2, lambda sw, q, t: sw.set_unit("MMMFF", q, t), "fdms:MMMFF", 2),
    "set-unit-on-demand": (
        "fdms:MMMMM",
        4,
        lambda sw, q, t: sw.set_unit("mfmfm", q, t),
        "fdms:MFMFM",
        4,
    ),
    "set-unit-capped": ("grasp", 5, lambda sw, q, t: sw.set_unit("FMFFF", q, t), "fdms:FMFFF", 2),
    "set-pcs-down": ("grasp", 4, lambda sw, q, t: sw.set_pcs(1, q, t), "grasp", 1),
    "set-pcs-up": ("fdms:FMMMM", 1, lambda sw, q, t: sw.set_pcs(5, q, t), "fdms:FMMMM", 5),
    "hold-everything": ("grasp", 2, lambda sw, q, t: sw.set_unit("FFFFF", q, t), "fdms:FFFFF", 0),
    "plan-advance": (
        "grasp",
        2,
        lambda sw, q, t: start_and_advance(sw, TaskPlan.builtin("switch"), q, t),
        "fdms:MFFFF",
        2,
    ),
}


def run(
    db: SynergyDatabase, scenario: str, seed: int, switch_at: int, blend: float, n: int = 120
) -> None:
    start, start_pcs, action, expected, expected_pcs = SCENARIOS[scenario]
    p = stream(seed, n)
    sw = SynergySwitcher(db, start, start_pcs, p[0], t=0.0, blend_seconds=blend)
    targets = np.empty((n, 10))
    for i in range(switch_at):
        targets[i] = sw.project(p[i], i * DT).target
    # before the switch: each step within the per-sample motion bound
    steps = np.linalg.norm(np.diff(targets[1:switch_at], axis=0), axis=1)
    motion = np.linalg.norm(np.diff(p[1:switch_at], axis=0), axis=1)
    assert np.all(steps <= motion + 1e-12)

    current = sw.last_target  # the hand's current posture
    assert np.array_equal(current, targets[switch_at - 1])
    t_switch = switch_at * DT
    action(sw, current, t_switch)
    new = sw.active
    assert (new.name, sw.pcs) == (expected, expected_pcs)
    assert np.array_equal(sw.lock_values, current)
    # the new coordinates start at the projection of the current posture
    assert np.array_equal(sw.coords, new.coords(current, expected_pcs))
    offset = current - new.project(p[switch_at], expected_pcs, current)
    fixed = list(new.unit.fixed_joint_indices)

    for i in range(switch_at, n):
        targets[i] = sw.project(p[i], i * DT).target
    step = np.linalg.norm(targets[switch_at] - targets[switch_at - 1])
    assert step <= np.linalg.norm(p[switch_at] - p[switch_at - 1]) + 1e-12, "jump at the switch"
    bound = np.linalg.norm(np.diff(p[switch_at - 1 :], axis=0), axis=1)
    bound += np.linalg.norm(offset) * DT / blend + 1e-12
    steps = np.linalg.norm(np.diff(targets[switch_at - 1 :], axis=0), axis=1)
    assert np.all(steps <= bound), f"step {steps.max()} over bound at {np.argmax(steps - bound)}"
    # F fingers exactly locked at the current posture
    assert np.array_equal(targets[switch_at:, fixed], np.tile(current[fixed], (n - switch_at, 1)))
    # after blend_seconds: exactly the pure projection
    done = [i for i in range(switch_at, n) if i * DT - t_switch >= blend + 1e-9]
    assert done, "stream too short for the blend"
    pure = np.array([new.project(p[i], expected_pcs, current) for i in done])
    assert np.array_equal(targets[done], pure)
    # in between it is within the linearly shrinking offset of the pure projection
    # (pure is inside the limits, so clamping the blended target cannot move it further)
    for i in range(switch_at, done[0]):
        weight = 1.0 - (i * DT - t_switch) / blend
        gap = np.linalg.norm(targets[i] - new.project(p[i], expected_pcs, current))
        assert gap <= weight * np.linalg.norm(offset) + 1e-12


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
@PROPERTY
@given(
    seed=st.integers(0, 2**32 - 1),
    switch_at=st.integers(3, 40),
    blend=st.sampled_from([0.05, 0.25, 0.5]),
)
def test_switching_causes_no_jump(
    db: SynergyDatabase, scenario: str, seed: int, switch_at: int, blend: float
) -> None:
    run(db, scenario, seed, switch_at, blend, n=switch_at + int(blend / DT) + 10)


def test_the_switch_is_a_real_change(db: SynergyDatabase) -> None:
    # Without the offset the first target of the new synergy would jump: make sure the
    # scenarios above are not trivially bumpless.
    p = stream(1, 40)
    sw = SynergySwitcher(db, "grasp", 2, p[0])
    for i in range(20):
        sw.project(p[i], i * DT)
    current = sw.last_target
    pure = db.get("fdms:MFFFF").project(p[20], 2, current)
    assert np.linalg.norm(pure - current) > 1.5 * np.linalg.norm(p[20] - p[19])
    sw.activate("fdms:MFFFF", 2, current, 20 * DT)
    assert np.array_equal(sw.project(p[20], 20 * DT).target, current)


def test_slider_mode_switch_is_bumpless(db: SynergyDatabase) -> None:
    p = stream(2, 10)
    sw = SynergySwitcher(db, "grasp", 2, p[0], blend_seconds=0.1)
    before = sw.project(p[5], 0.05).target
    sw.activate("fdms:MMFFF", 2, before, 0.06)
    z = sw.coords
    first = sw.from_coords(z, 0.06)
    np.testing.assert_allclose(first, before, rtol=0, atol=1e-12)
    fixed = list(sw.unit.fixed_joint_indices)
    later = sw.from_coords(z + 0.1, 0.2)
    assert np.array_equal(later[fixed], before[fixed])
    assert np.array_equal(later, sw.active.posture_from_coords(z + 0.1, before))


def test_zero_blend_switches_to_the_pure_projection_at_once(db: SynergyDatabase) -> None:
    p = stream(3, 10)
    sw = SynergySwitcher(db, "grasp", 2, p[0], blend_seconds=0.0)
    current = sw.project(p[1], 0.01).target
    sw.set_unit("FMMMM", current, 0.02)
    assert np.array_equal(
        sw.project(p[2], 0.02).target, db.get("fdms:FMMMM").project(p[2], 2, current)
    )


def test_projection_output_and_events(db: SynergyDatabase) -> None:
    p = stream(4, 5)
    sw = SynergySwitcher(db, "grasp", None, p[0])
    assert sw.pcs == 2  # default
    out = sw.project(p[1], 0.01)
    assert np.array_equal(out.target, db.get("grasp").project(p[1], 2, p[0]))
    assert np.array_equal(out.coords, db.get("grasp").coords(p[1], 2))
    assert sw.status_line() == "Grasp synergy MMMMM · 10 joints · 2 PCs"
    sw.set_unit("MMFFF", out.target, 0.02)
    assert sw.status_line() == "FDMS MMFFF · 4 joints · 2 PCs"
    sw.activate("task:toy", 3, out.target, 0.03)
    assert sw.status_line() == "Task synergy toy MMMMM · 10 joints · 3 PCs"
    assert [(e.synergy, e.pcs, e.t) for e in sw.events] == [
        ("grasp", 2, 0.0), ("fdms:MMFFF", 2, 0.02), ("task:toy", 3, 0.03),
    ]  # fmt: skip


def test_the_switch_history_is_bounded_and_counts_every_switch(db: SynergyDatabase) -> None:
    """A sender can force a switch every few samples (--synergy auto): the history
    keeps the last EVENTS_KEPT, and the count says how many there were."""
    sw = SynergySwitcher(db, "grasp", 2, HAND.flat_posture())
    switches = 3 * EVENTS_KEPT
    for i in range(switches):
        sw.set_unit("MFFFF" if i % 2 == 0 else "MMFFF", sw.last_target, 0.01 * (i + 1))
    assert sw.events_total == switches + 1 and len(sw.events) == EVENTS_KEPT
    assert sw.events[-1].t == pytest.approx(0.01 * switches)
    assert len(sw.fork().events) == EVENTS_KEPT


def test_plan_phases_advance_and_stop(db: SynergyDatabase) -> None:
    p = stream(5, 5)
    sw = SynergySwitcher(db, "grasp", 2, p[0])
    assert sw.phase is None and sw.advance(p[0], 0.0) is False
    plan = TaskPlan.builtin("scissors")
    sw.start_plan(plan, p[0], 0.0)
    assert sw.phase == plan.phases[0] and (sw.active.name, sw.pcs) == ("grasp", 2)
    assert sw.advance(p[1], 0.01) is True
    assert sw.phase == plan.phases[1] and (sw.active.name, sw.pcs) == ("fdms:MMMFF", 4)
    assert sw.advance(p[2], 0.02) is False
    assert sw.phase == plan.phases[1]
    sw.go_to_phase(0, p[3], 0.03)
    assert sw.active.name == "grasp"
    assert [e.phase for e in sw.events] == [None, "grasp", "cycle", "grasp"]
    with pytest.raises(FdmsError, match=r"phase index 2 out of range 0\.\.1"):
        sw.go_to_phase(2, p[3], 0.04)
    sw.stop_plan()
    assert sw.phase is None
    with pytest.raises(FdmsError, match="no task plan is active"):
        sw.go_to_phase(0, p[3], 0.05)


def test_switcher_rejects_bad_input(db: SynergyDatabase) -> None:
    with pytest.raises(
        UnknownSynergyError, match="unknown synergy 'task:nope'; valid: grasp, fdms:MMMMM"
    ):
        SynergySwitcher(db, "task:nope")
    with pytest.raises(FdmsError, match="blend_seconds -1.0 must be >= 0"):
        SynergySwitcher(db, blend_seconds=-1.0)
    sw = SynergySwitcher(db, "fdms:MFFFF", 2)
    with pytest.raises(UnknownSynergyError, match="valid: grasp"):
        sw.activate("grasp2", 2, MID, 0.0)
    with pytest.raises(FdmsError, match=r"2 PCs; number of PCs 3"):
        sw.set_pcs(3, MID, 0.0)
    with pytest.raises(InvalidUnitError, match="'X' at position 1"):
        sw.set_unit("XMFFF", MID, 0.0)
    with pytest.raises(FdmsError, match="10 finite angles"):
        sw.activate("grasp", 2, np.r_[MID[:9], np.nan], 0.0)
    with pytest.raises(FdmsError, match="10 finite angles"):
        sw.activate("grasp", 2, MID[:9], 0.0)
    with pytest.raises(FdmsError, match=r"expected 2 coordinates, got shape \(3,\)"):
        sw.from_coords(np.zeros(3), 0.0)
    # a rejected switch leaves the state alone
    assert (sw.active.name, sw.pcs) == ("fdms:MFFFF", 2)


# -- task plans ------------------------------------------------------------------------------------


def test_builtin_switch_plan_is_the_papers() -> None:
    plan = TaskPlan.builtin("switch")
    assert plan.phases == (Phase("grasp", "grasp", 2), Phase("press", "fdms:MFFFF", 2))
    assert plan.scene == "switch"
    assert set(BUILTIN_PLANS) == {"switch", "scissors", "spray", "pen"}
    with pytest.raises(
        UnknownNameError, match="unknown task 'jump'; valid: switch, scissors, spray, pen"
    ):
        TaskPlan.builtin("jump")


def test_task_file_round_trip_and_errors(tmp_path: Path) -> None:
    import yaml

    path = tmp_path / "switch.yaml"
    path.write_text(yaml.safe_dump(TaskPlan.builtin("switch").to_dict()))
    assert TaskPlan.load(path) == TaskPlan.builtin("switch")
    with pytest.raises(DatabaseError, match="no such task file"):
        TaskPlan.load(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    cases = {
        "task: x\nphases: []\n": "has no phases",
        "task: x\n": "missing or malformed field",
        "- a\n- b\n": "expected a mapping",
        "task: x\nphases: [{name: a, synergy: pca, pcs: 2}]\n": "must be 'grasp', 'fdms:UNIT' or 'task:NAME'",
        "task: x\nphases: [{name: a, synergy: grasp, pcs: -1}]\n": "pcs -1 must be an integer >= 0",
        "task: x\nphases: [{name: a, synergy: grasp, pcs: two}]\n": "pcs 'two' must be an integer",
        "task: x\nphases: [{name: '', synergy: grasp, pcs: 1}]\n": "phase name must not be empty",
        "task: [unclosed\n": "not valid YAML",
    }
    for text, message in cases.items():
        bad.write_text(text)
        with pytest.raises(DatabaseError, match=message):
            TaskPlan.load(bad)
    bad.write_text("task: x\nphases: [{name: a, synergy: 'fdms:MMFFZ', pcs: 1}]\n")
    with pytest.raises(InvalidUnitError, match=r"bad\.yaml: phase 'a': .*'Z' at position 5"):
        TaskPlan.load(bad)


def test_a_fork_goes_on_alone(db: SynergyDatabase) -> None:
    switcher = SynergySwitcher(db, "grasp", 2, HAND.flat_posture())
    fork = switcher.fork()
    posture = np.asarray(HAND.flat_posture()) + 0.3
    fork.activate("fdms:MFFFF", 1, fork.last_target, 0.01)
    fork.project(posture, 0.02)
    assert switcher.active.name != fork.active.name and len(switcher.events) == 1
    assert np.array_equal(switcher.project(posture, 0.02).target,
                          SynergySwitcher(db, "grasp", 2, HAND.flat_posture()).project(
                              posture, 0.02).target)  # fmt: skip


def test_shared_approximations_are_the_single_ones_to_the_bit(db: SynergyDatabase) -> None:
    from synergies.approximation import (
        ScheduleEntry,
        approximate_sequence,
        approximate_sequences,
    )
    from synergies.datasets.demos import load_demo

    demo = load_demo("switch-eval-3")
    press = dict(demo.phases)["press"]
    schedules = [
        (ScheduleEntry(0, "grasp", 2),),
        (ScheduleEntry(0, "grasp", 2), ScheduleEntry(press, "fdms:MFFFF", 1)),
        (ScheduleEntry(0, "grasp", 2), ScheduleEntry(press + 7, "fdms:MFFFF", 2)),
        (ScheduleEntry(0, "grasp", 3), ScheduleEntry(press, "fdms:MFFFF", 1)),
        (ScheduleEntry(0, "task:toy", 2),),
        (ScheduleEntry(0, "grasp", 2), ScheduleEntry(len(demo.t) + 5, "fdms:MFFFF", 1)),
    ]
    shared = approximate_sequences(db, demo.t, demo.postures, schedules)
    single = [approximate_sequence(db, demo.t, demo.postures, s) for s in schedules]
    assert len(shared) == len(schedules)
    for a, b in zip(shared, single, strict=True):
        assert np.array_equal(a, b)
    with pytest.raises(FdmsError, match="start at sample 0"):
        approximate_sequences(db, demo.t, demo.postures, [(ScheduleEntry(3, "grasp", 2),)])


def test_target_is_project_s_target_to_the_bit_and_leaves_the_coords(
    db: SynergyDatabase,
) -> None:
    """``target`` (what an approximation uses) against ``project`` on twin switchers,
    through a switch and its blend; the coordinates, computed on demand, are the same."""
    postures = stream(7, 60)
    a = SynergySwitcher(db, "grasp", 3, postures[0])
    b = SynergySwitcher(db, "grasp", 3, postures[0])
    for i, posture in enumerate(postures):
        t = i * DT
        if i == 20:
            a.activate("fdms:MFFFF", 2, a.last_target, t)
            b.activate("fdms:MFFFF", 2, b.last_target, t)
        projected = a.project(posture, t)
        target = b.target(posture, t)
        assert np.array_equal(projected.target, target)
        assert np.array_equal(a.last_target, b.last_target)
        if i % 7 == 0:  # now and then: the coords on demand, and a fork of the lazy state
            assert np.array_equal(a.coords, b.fork().coords)
            assert np.array_equal(a.coords, b.coords)
    assert np.array_equal(a.coords, b.coords)


@pytest.mark.parametrize("blend", [0.0, 0.05, 0.25])
def test_targets_are_target_one_by_one_to_the_bit(db: SynergyDatabase, blend: float) -> None:
    """``targets`` over stretches that cut through a switch's blend, on a twin of a
    switcher taking ``target`` sample by sample: the same bits, the same state after."""
    postures = stream(11, 90)
    times = np.arange(len(postures)) * DT
    a = SynergySwitcher(db, "grasp", 3, postures[0], blend_seconds=blend)
    b = SynergySwitcher(db, "grasp", 3, postures[0], blend_seconds=blend)
    one = np.array([a.target(p, t) for p, t in zip(postures[:30], times[:30], strict=True)])
    together = b.targets(postures[:30], times[:30])
    assert np.array_equal(one, together)
    a.activate("fdms:MFFFF", 2, a.last_target, times[30])
    b.activate("fdms:MFFFF", 2, b.last_target, times[30])
    stretches = [(30, 31), (31, 35), (35, 90)]  # the blend (25 samples at 0.25 s) and on
    for start, stop in stretches:
        one = np.array([a.target(postures[i], times[i]) for i in range(start, stop)])
        together = b.targets(postures[start:stop], times[start:stop])
        assert np.array_equal(one, together), (start, stop)
        assert np.array_equal(a.last_target, b.last_target)
        assert np.array_equal(a.coords, b.coords)
    assert b.targets(postures[:0], times[:0]).shape == (0, 10)

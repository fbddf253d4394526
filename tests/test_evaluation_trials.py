"""Randomized trials: the perturbation of (seed, i), applying it to the model and the
input, one trial reproduced by ``fdms sim --trial-seed``, and the statistics."""

from __future__ import annotations

import json
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from app.cli import main
from app.evaluation.stats import (
    compare,
    fdms_vs_grasp,
    holm,
    summarize,
    wilson_interval,
)
from app.evaluation.success import EXPERIMENTS
from app.evaluation.trials import (
    GLOVE_LEVELS,
    Condition,
    TrialRecord,
    TrialSeed,
    object_bodies,
    perturb_demo,
    perturb_model,
    perturbation,
    robot_bodies,
    run_trial,
    slug,
)
from app.sim.model import START_KEY, load_model
from synergies.datasets.demos import load_demo
from synergies.errors import FdmsError
from synergies.hand import HAND


def servos(model: mujoco.MjModel) -> list[int]:
    """The paper's hand's servos in a task scene, in its joint order."""
    return [model.actuator(f"act_{joint}").id for joint in HAND.joints]


def test_perturbation_is_a_function_of_seed_and_index_alone() -> None:
    assert perturbation(TrialSeed(7, 3), HAND) == perturbation(TrialSeed(7, 3), HAND)
    assert perturbation(TrialSeed(7, 3), HAND) != perturbation(TrialSeed(7, 4), HAND)
    assert perturbation(TrialSeed(7, 3), HAND) != perturbation(TrialSeed(8, 3), HAND)


def test_perturbations_span_their_ranges() -> None:
    draws = [perturbation(TrialSeed(1, i), HAND) for i in range(300)]
    for name, low, high in [
        ("friction_scale", 0.7, 1.3),
        ("mass_scale", 0.7, 1.3),
        ("dx_mm", -10, 10),
        ("dy_mm", -10, 10),
        ("yaw_deg", -10, 10),
    ]:
        values = np.array([getattr(d, name) for d in draws])
        assert values.min() >= low and values.max() <= high
        # Spread over the range, not a constant or a narrow band.
        assert values.min() < low + 0.1 * (high - low) and values.max() > high - 0.1 * (high - low)
    gains = np.array([d.gain_scales for d in draws])
    assert gains.min() >= 0.9 and gains.max() <= 1.1 and gains.std() > 0.04
    timing = np.array([d.phase_time_scales for d in draws])
    assert timing.min() >= 0.85 and timing.max() <= 1.15


@pytest.mark.parametrize("text", ["7", "a:1", "1:-2", "1:2:3", ""])
def test_trial_seed_parse_rejects(text: str) -> None:
    with pytest.raises(FdmsError, match="SEED:INDEX"):
        TrialSeed.parse(text)


def test_robot_and_objects_are_told_apart_by_the_shoulder_joint() -> None:
    model = load_model("spray")
    robot = robot_bodies(model)
    objects = object_bodies(model)
    names = {model.body(b).name for b in objects}
    assert "spray" in names and "spray_trigger" in names
    assert model.body(int(model.jnt_bodyid[model.joint("index_mcp").id])).id in robot
    assert not robot & set(objects)


def test_perturb_model_changes_the_physics_it_names_and_nothing_else() -> None:
    nominal, model = load_model("spray"), load_model("spray")
    pert = replace(perturbation(TrialSeed(0, 0), HAND), friction_scale=1.2, mass_scale=0.8)
    pert = replace(pert, dx_mm=5.0, dy_mm=-3.0, yaw_deg=8.0)
    key = model.key(START_KEY).id
    perturb_model(model, pert, key, HAND, servos(model))
    np.testing.assert_allclose(model.geom_friction, 1.2 * nominal.geom_friction)
    objects = object_bodies(model)
    robot = sorted(robot_bodies(model))
    np.testing.assert_allclose(model.body_mass[objects], 0.8 * nominal.body_mass[objects])
    np.testing.assert_allclose(model.body_inertia[objects], 0.8 * nominal.body_inertia[objects])
    np.testing.assert_array_equal(model.body_mass[robot], nominal.body_mass[robot])
    # The bottle's free joint starts 5 mm / -3 mm away, yawed by 8 degrees.
    adr = int(model.joint(model.body("spray").jntadr[0]).qposadr[0])
    moved, start = model.key_qpos[key], nominal.key_qpos[key]
    np.testing.assert_allclose(moved[adr : adr + 3] - start[adr : adr + 3], [0.005, -0.003, 0])
    dot = abs(float(np.dot(moved[adr + 3 : adr + 7], start[adr + 3 : adr + 7])))
    assert np.rad2deg(2 * np.arccos(min(1.0, dot))) == pytest.approx(8.0, abs=1e-6)
    others = np.r_[0:adr, adr + 7 : model.nq]
    np.testing.assert_array_equal(moved[others], start[others])
    for i, joint in enumerate(HAND.joints):
        act = model.actuator(f"act_{joint}").id
        assert model.actuator_gainprm[act, 0] == pytest.approx(
            pert.gain_scales[i] * nominal.actuator_gainprm[act, 0]
        )
        # Bias scaled alike: the servo still aims at the commanded angle.
        assert -model.actuator_biasprm[act, 1] == pytest.approx(model.actuator_gainprm[act, 0])
    arm = model.actuator("act_elbow").id
    assert model.actuator_gainprm[arm, 0] == nominal.actuator_gainprm[arm, 0]


def test_the_holder_moves_with_the_object_and_a_held_object_keeps_its_pose() -> None:
    nominal, model = load_model("pen"), load_model("pen")
    pert = replace(perturbation(TrialSeed(0, 0), HAND), dx_mm=-4.0, dy_mm=2.0, yaw_deg=0.0)
    assert perturb_model(model, pert, model.key(START_KEY).id, HAND, servos(model))
    for name in ("pen_holder", "pen_cup_wall0", "pen_cup_wall3"):
        geom = model.geom(name).id
        np.testing.assert_allclose(
            model.geom_pos[geom] - nominal.geom_pos[geom], [-0.004, 0.002, 0]
        )
    table = model.geom("table").id
    np.testing.assert_array_equal(model.geom_pos[table], nominal.geom_pos[table])
    # The scissors stand on the table away from the hand: moved with their stand.
    nominal, model = load_model("scissors"), load_model("scissors")
    assert perturb_model(model, pert, model.key(START_KEY).id, HAND, servos(model))
    for name in ("scissors_pedestal", "scissors_blade_rest"):
        geom = model.geom(name).id
        np.testing.assert_allclose(
            model.geom_pos[geom] - nominal.geom_pos[geom], [-0.004, 0.002, 0]
        )
    # An object the hand touches at the start cannot move without it and keeps its
    # pose: the scissors put into the palm in the keyframe.
    nominal, model = load_model("scissors"), load_model("scissors")
    adr = model.joint("scissors_free").qposadr[0]
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(START_KEY).id)
    mujoco.mj_kinematics(model, data)
    model.key_qpos[0, adr : adr + 3] = data.body("palm").xpos
    held = model.key_qpos.copy()
    assert not perturb_model(model, pert, model.key(START_KEY).id, HAND, servos(model))
    np.testing.assert_array_equal(model.key_qpos, held)


def test_perturb_demo_stretches_phases_and_adds_glove_error() -> None:
    demo = load_demo("switch-eval-2")
    pert = perturbation(TrialSeed(5, 1), HAND)
    performed = perturb_demo(demo, pert, HAND)
    assert performed.phases == demo.phases
    assert np.all(np.diff(performed.t) > 0)
    np.testing.assert_array_equal(performed.palm_offset, demo.palm_offset)  # same samples
    # Phase j (reach, grasp, lift, press, ...) lasts phase factor j times as long.
    starts = [start for _, start in demo.phases]
    for j, (a, b) in enumerate(zip(starts[:-1], starts[1:], strict=True)):
        assert performed.t[b] - performed.t[a] == pytest.approx(
            pert.phase_time_scales[j] * (demo.t[b] - demo.t[a])
        )
    error = performed.postures - demo.postures
    assert 0.005 < np.abs(error).mean() < np.deg2rad(3)  # about a degree, never zero
    assert np.all(performed.postures >= HAND.lower) and np.all(performed.postures <= HAND.upper)
    steps = (performed.postures - HAND.lower) / ((HAND.upper - HAND.lower) / GLOVE_LEVELS)
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)


def test_a_trial_is_reproducible_and_its_perturbation_matters() -> None:
    condition = Condition("spray", "grasp synergy", 10)
    first = run_trial(condition, TrialSeed(2, 0))
    assert first.same_outcome(run_trial(condition, TrialSeed(2, 0)))
    # Trial 10 replays the same demo (eval-0) under another perturbation: the bottle
    # ends somewhere else.
    other = run_trial(condition, TrialSeed(2, 10))
    assert other.demo == first.demo
    assert other.drift_mm != first.drift_mm


def test_fdms_sim_trial_seed_prints_the_record_of_that_trial(
    capsys: pytest.CaptureFixture[str],
) -> None:
    record = run_trial(Condition("spray", "grasp -> FDMS FMFFF (1 PC)", 2), TrialSeed(4, 13))
    assert record.demo == "spray-eval-3"
    argv = ["sim", "--scene", "spray", "--demo", "spray-eval-3", "--trial-seed", "4:13",
            "--line", slug(record.line), "--pcs", "2", "--format", "json"]  # fmt: skip
    assert main(argv) == 0
    printed = TrialRecord(**json.loads(capsys.readouterr().out))
    assert printed.same_outcome(record)


@pytest.mark.parametrize(
    "extra",
    [
        ["--trial-seed", "x"],
        ["--trial-seed", "1:2", "--line", "nope", "--pcs", "2"],
        ["--trial-seed", "1:2", "--line", "grasp-synergy"],
        ["--trial-seed", "1:2", "--line", "grasp-synergy", "--pcs", "11"],
        ["--line", "grasp-synergy", "--pcs", "2"],
        ["--trial-seed", "1:2", "--seconds", "1"],
    ],
)
def test_fdms_sim_trial_seed_bad_input_exits_2(
    extra: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sim", "--scene", "spray", "--demo", "spray-eval-0", *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err


# -- statistics ------------------------------------------------------------------------
def test_wilson_interval_known_values() -> None:
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    low, high = wilson_interval(50, 100)
    assert high - low < wilson_interval(5, 10)[1] - wilson_interval(5, 10)[0]


def _record(line: str, k: int, index: int, success: bool) -> TrialRecord:
    return TrialRecord("switch", line, k, 0, index, "d", success, "ok" if success else "x",
                       0.0, 0.0, "", 1.0, 0.1, "{}")  # fmt: skip


FDMS = EXPERIMENTS["switch"].lines[1].label


def test_fdms_beats_grasp_only_where_the_paired_trials_say_so() -> None:
    records = []
    for i in range(20):
        # k=2: FDMS succeeds in 18, grasp in 4 of the same trials; k=3: both alike.
        records.append(_record(FDMS, 2, i, i < 18))
        records.append(_record("grasp synergy", 2, i, i < 4))
        records.append(_record(FDMS, 3, i, i % 2 == 0))
        records.append(_record("grasp synergy", 3, i, i % 2 == 0))
    tests = {t.k: t for t in fdms_vs_grasp(records)}
    assert tests[2].beats and tests[2].line_wins == 14 and tests[2].baseline_wins == 0
    assert tests[2].p_mcnemar == pytest.approx(0.5**14)
    assert tests[2].p_holm == pytest.approx(2 * 0.5**14)
    assert not tests[3].beats and tests[3].p_mcnemar == 1.0
    summary = {(s.line, s.k): s for s in summarize(records)}
    assert summary[(FDMS, 2)].successes == 18 and summary[(FDMS, 2)].trials == 20


def test_fdms_worse_than_grasp_is_not_a_win() -> None:
    records = [_record(FDMS, 2, i, False) for i in range(10)]
    records += [_record("grasp synergy", 2, i, True) for i in range(10)]
    (test,) = fdms_vs_grasp(records)
    assert not test.beats and test.p_mcnemar == 1.0 and test.p_fisher == 1.0


def test_holm_adjustment() -> None:
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])


def test_compare_two_sweeps() -> None:
    a = [_record(FDMS, 2, i, i < 2) for i in range(20)]
    b = [_record(FDMS, 2, i, i < 18) for i in range(20)]
    (row,) = compare(a, b)
    assert row.a is not None and row.b is not None
    assert row.a.successes == 2 and row.b.successes == 18
    assert row.p_fisher is not None and row.p_fisher < 1e-4
    (same,) = compare(a, a)
    assert same.p_fisher == 1.0


def test_trial_physics_seen_by_mujoco() -> None:
    """The perturbed model is what the physics integrates: a heavier bottle weighs more."""
    model = load_model("spray")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    spray = model.body("spray").id
    before = float(data.cinert[spray][9])  # mass entry of the composite inertia
    pert = replace(perturbation(TrialSeed(0, 0), HAND), mass_scale=1.25)
    perturb_model(model, pert, 0, HAND, servos(model))
    mujoco.mj_forward(model, data)
    assert float(data.cinert[spray][9]) == pytest.approx(1.25 * before)


def test_a_perturbed_trial_still_fails_with_the_manipulating_digit_held(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Negative control: the perturbation does not make a task succeed by itself."""
    argv = ["sim", "--scene", "spray", "--demo", "spray-eval-0", "--trial-seed", "1:0",
            "--format", "json"]  # fmt: skip
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["success"] is True
    assert main([*argv, "--broken"]) == 0
    broken = json.loads(capsys.readouterr().out)
    assert broken["success"] is False and broken["cause"] == "not_actuated"

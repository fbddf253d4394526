"""Below the CLI a hand is a value: another hand than the paper's through each path.

The replay, the servo release, the hand–object contact split (hold monitor, grasp
analyzer), a trial's perturbation and sensitivity variant, and the reprojection of a
recording, each with the four-fingered (16 joints) and where cheap the five-fingered
hand (18 actuated joints) -- and the part that is the paper's alone (the tasks' holding
fingers) refusing another hand in one line.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from app.evaluation.sensitivity import VARIANTS
from app.evaluation.trials import (
    GLOVE_LEVELS,
    TrialSeed,
    perturb_demo,
    perturb_model,
    perturbation,
)
from app.mcapfile.errors import CorruptRecordingError
from app.mcapfile.metadata import (
    DATABASE_NPZ_ATTACHMENT,
    DATABASE_YAML_ATTACHMENT,
    SessionInfo,
    recorded_database,
)
from app.mcapfile.reader import load_recording
from app.mcapfile.schemas import HAND_TARGET
from app.recording.recorder import Recorder
from app.recording.reprojection import reproject
from app.sim.grasp import GraspAnalyzer
from app.sim.hold import HoldMonitor
from app.sim.perturb import parse_release
from app.sim.posture_sequence import ServoRelease, replay_postures
from app.sim.simulation import Simulation
from app.streams.pipeline import Pipeline
from app.streams.registry import open_source
from hand_assets.handfile import HANDS_DIR, LoadedHand, builtin_hand_path, load_hand
from synergies.database import SynergyDatabase
from synergies.datasets.demos import Demo, load_demo
from synergies.errors import FdmsError, UnknownNameError, UnsupportedHandError
from synergies.hand import HAND
from synergies.switching import SynergySwitcher


@pytest.fixture(scope="module")
def four() -> LoadedHand:
    return load_hand(builtin_hand_path("four_finger"))


def _hand(name: str) -> LoadedHand:
    return load_hand(builtin_hand_path(name))


# -- the replay ------------------------------------------------------------------------
def _replay(hand: LoadedHand, engine: str) -> tuple[object, np.ndarray, np.ndarray]:
    desc = hand.description
    t = np.arange(0.0, 0.5, 0.01)
    goal = desc.lower + 0.5 * (desc.upper - desc.lower)
    postures = np.linspace(desc.flat_posture(), goal, len(t))
    with Simulation("bare", hand) as sim:
        result = replay_postures(sim, t, postures, engine=engine)
        q = sim.snapshot().hand_q.copy()
    return result, q, goal


@pytest.mark.parametrize("name", ["four_finger", "five_finger"])
def test_replay_postures_drives_the_simulations_hand_in_both_engines(name: str) -> None:
    hand = _hand(name)
    loop, q_loop, goal = _replay(hand, "loop")
    rollout, q_rollout, _ = _replay(hand, "rollout")
    assert loop == rollout
    np.testing.assert_allclose(q_loop, q_rollout, rtol=0, atol=1e-9)
    assert loop.sim_seconds == pytest.approx(0.49 + 0.3, abs=0.01)  # the samples and the settle
    start = hand.description.flat_posture()
    # Every joint went most of the way from the flat hand to the last posture.
    moved = np.abs(q_loop - start)
    wanted = np.abs(goal - start)
    assert np.all(moved[wanted > 0.1] > 0.5 * wanted[wanted > 0.1]), (q_loop, goal)


def test_a_replay_refuses_postures_of_another_hand(four: LoadedHand) -> None:
    t = np.arange(0.0, 0.1, 0.01)
    refused = r"postures must be \(n, 16\) for hand 'four_finger'"
    with Simulation("bare", four) as sim, pytest.raises(FdmsError, match=refused):
        replay_postures(sim, t, np.zeros((len(t), HAND.n_joints)), engine="loop")


# -- the servo release -------------------------------------------------------------------
def test_release_names_the_fingers_of_the_hand_it_is_given(four: LoadedHand) -> None:
    demo = load_demo("switch-eval-0")  # its phases; the fingers are the hand's
    desc = four.description
    spec = parse_release("release:index", demo, desc)
    assert spec.fingers == ("index",)
    assert spec.joints == desc.finger_joint_indices("index") == (4, 5, 6, 7)
    assert parse_release("release:index", demo, HAND).joints == (2, 3)  # the paper's
    assert parse_release("release", demo, desc).joints == tuple(range(16))
    five = _hand("five_finger").description  # 18 actuated joints, a little finger
    pinky = parse_release("release:pinky", demo, five)
    assert pinky.joints == five.finger_joint_indices("pinky") and max(pinky.joints) == 17
    with pytest.raises(UnknownNameError, match=r"unknown finger 'pinky'; valid: thumb, index, "
                       r"middle, ring, all"):  # fmt: skip
        parse_release("release:pinky", demo, desc)
    with pytest.raises(UnsupportedHandError, match=r"supports hand 'paper' only, not hand "
                       r"'four_finger'"):  # fmt: skip
        parse_release("release:holding", demo, desc)

    # The release takes exactly that finger's servos' force away in the simulation.
    with Simulation("bare", four) as sim:
        before = sim.model.actuator_forcerange[sim.hand_actuators].copy()
        t = np.arange(0.0, 0.05, 0.01)
        flat = np.tile(desc.flat_posture(), (len(t), 1))
        result = replay_postures(
            sim, t, flat, release=ServoRelease(0, spec.joints), engine="loop", settle=0.0
        )
        after = sim.model.actuator_forcerange[sim.hand_actuators]
    assert result.released_at == 0.0
    index = list(spec.joints)
    others = [i for i in range(16) if i not in index]
    assert np.all(after[index] == 0.0) and np.all(before[index] != 0.0)
    np.testing.assert_array_equal(after[others], before[others])


# -- the hand–object contact split -----------------------------------------------------------
def _renamed_hand(tmp_path: Path) -> LoadedHand:
    """The four-fingered hand with its fingers named otherwise than any human finger
    (its bodies keep their index_/middle_/ring_ names): digits must come from the hand's
    joints, not from body names."""
    document = yaml.safe_load((HANDS_DIR / "four_finger.yaml").read_text())
    document["name"] = "renamed"
    document["mjcf"] = str(HANDS_DIR / document["mjcf"])
    document["scene"] = str(HANDS_DIR / document["scene"])
    names = {"index": "fore", "middle": "long", "ring": "third"}
    for finger in document["fingers"]:
        if finger["name"] in names:
            finger["human"] = finger["name"]
            finger["name"] = names[finger["name"]]
    path = tmp_path / "renamed.yaml"
    path.write_text(yaml.safe_dump(document))
    return load_hand(path)


def _ball_on(hand: LoadedHand, body: str, radius: float = 0.004) -> mujoco.MjModel:
    """The hand's bare scene with a free ball overlapping ``body``'s collision geom."""
    model = hand.bare_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geom = next(
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == model.body(body).id and model.geom_contype[g]
    )
    spec = mujoco.MjSpec.from_file(str(hand.scene_file))
    ball = spec.worldbody.add_body(name="ball", pos=data.geom_xpos[geom].tolist())
    ball.add_freejoint()
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], mass=0.01)
    return spec.compile()


def test_the_contact_split_names_the_given_hands_digits(tmp_path: Path) -> None:
    hand = _renamed_hand(tmp_path)
    desc = hand.description
    assert desc.fingers == ("thumb", "fore", "long", "third")
    model = _ball_on(hand, "middle_pip_link")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    long_digit = desc.fingers.index("long") + 1  # 3: the hand's order, palm 0
    monitor = HoldMonitor(model, "ball", hand=desc)
    found = monitor.contacts.contact_forces(data)
    assert len(found.index) and set(found.digit.tolist()) == {long_digit}
    assert monitor.contacts.digits_touching(data) == 1
    for b in range(model.nbody):
        name = model.body(b).name
        if name.startswith(("index_", "middle_", "ring_")):
            finger = {"index": "fore", "middle": "long", "ring": "third"}[name.split("_")[0]]
            assert monitor.contacts.digit_of_body[b] == desc.fingers.index(finger) + 1, name
    analyzer = GraspAnalyzer(model, "ball", hand=desc)
    contacts = analyzer.read(data)
    assert contacts.count and set(contacts.digits.tolist()) == {long_digit}
    assert set(analyzer.hand_joints) >= set(desc.joints)  # the hand's joints, all 16


# -- a trial's perturbation, and a sensitivity variant --------------------------------------
def test_a_trial_perturbation_is_sized_to_the_hand(four: LoadedHand) -> None:
    desc = four.description
    trial = TrialSeed(7, 3)
    paper, other = perturbation(trial, HAND), perturbation(trial, desc)
    assert len(paper.gain_scales) == 10 and len(other.gain_scales) == 16
    assert all(0.9 <= g <= 1.1 for g in other.gain_scales)
    # The hand sizes the gains alone: every other draw is the paper's.
    assert (other.friction_scale, other.mass_scale, other.dx_mm, other.phase_time_scales) == (
        paper.friction_scale, paper.mass_scale, paper.dx_mm, paper.phase_time_scales,
    )  # fmt: skip

    with Simulation("bare", four) as sim:
        model, ids = sim.model, sim.hand_actuators
        gain, bias = model.actuator_gainprm[ids, 0].copy(), model.actuator_biasprm[ids, 1].copy()
        # The bare hand on its mount: no objects to move, every one of its servos scaled.
        assert not perturb_model(model, other, 0, desc, ids)
        np.testing.assert_allclose(model.actuator_gainprm[ids, 0], gain * other.gain_scales)
        np.testing.assert_allclose(model.actuator_biasprm[ids, 1], bias * other.gain_scales)
        with pytest.raises(FdmsError, match=r"10 servo gains for hand 'four_finger'"):
            perturb_model(model, paper, 0, desc, ids)

    # The glove's error on this hand's joints: within its limits, on its 254 levels.
    t = np.arange(0.0, 1.0, 0.01)
    postures = np.linspace(desc.flat_posture(), desc.upper * 0.6, len(t))
    demo = Demo("four", "bare", t, postures, (("reach", 0), ("hold", 50)), np.zeros((len(t), 3)))
    read = perturb_demo(demo, other, desc).postures
    assert read.shape == (len(t), 16) and np.all(read >= desc.lower) and np.all(read <= desc.upper)
    levels = (read - desc.lower) / ((desc.upper - desc.lower) / GLOVE_LEVELS)
    np.testing.assert_allclose(levels, np.round(levels), atol=1e-6)
    assert 0.005 < np.abs(read - postures).mean() < np.deg2rad(3)
    with pytest.raises(FdmsError, match=r"has 10 joints; hand 'four_finger' has 16"):
        perturb_demo(load_demo("switch-eval-0"), other, desc)


@pytest.mark.parametrize("name", ["four_finger", "five_finger"])
def test_the_servo_variant_halves_the_simulations_hand_servos(name: str) -> None:
    with Simulation("bare", _hand(name)) as sim:
        ids = sim.hand_actuators
        before = sim.model.actuator_forcerange.copy()
        VARIANTS["servo force x0.5"](sim.model, ids)  # type: ignore[misc]
        np.testing.assert_allclose(sim.model.actuator_forcerange[ids], 0.5 * before[ids])
        assert len(ids) == sim.hand.n_joints and sim.model.nu == len(ids)  # no arm here


# -- the reprojection of a recording ---------------------------------------------------------
def _record(path: Path, database: SynergyDatabase, database_path: str | None) -> None:
    """A real synthetic glove through the real pipeline onto the database's hand, one
    synergy switch midway (the recorder's events carry 16-joint locks)."""
    hand = database.hand
    source = open_source("synthetic:switch?realtime=0&seed=3")
    switcher = SynergySwitcher(database, "grasp", 3, hand.flat_posture())
    pipeline = Pipeline.for_source(source, switcher)
    recorder = Recorder()
    session = SessionInfo(name="test", source="synthetic:switch", database=database,
                          database_path=database_path)  # fmt: skip
    recorder.start(path, session)
    done, switched = 0, False
    try:
        while done < 300:
            done += len(recorder.process(pipeline, source, max_items=37))
            if done >= 150 and not switched:
                with pipeline.lock:
                    switcher.activate("fdms:MMFF", 2, pipeline.hold_posture, pipeline.last.t)
                switched = True
    finally:
        source.close()
    assert recorder.stop().error is None


@pytest.fixture(scope="module")
def four_database(four: LoadedHand) -> SynergyDatabase:
    return SynergyDatabase.build_default(hand=four.description)


@pytest.mark.parametrize("from_file", [True, False], ids=["attached", "embedded"])
def test_a_recording_of_another_hand_is_reprojected_over_its_joints(
    tmp_path: Path, four: LoadedHand, four_database: SynergyDatabase, from_file: bool
) -> None:
    desc = four.description
    database_path = None
    if from_file:  # a stem of its own: the attached YAML names its arrays "hand16.npz"
        database_path = str(tmp_path / "hand16.yaml")
        four_database.save(database_path)
    _record(tmp_path / "four.mcap", four_database, database_path)
    rec = load_recording(tmp_path / "four.mcap")
    recorded = np.asarray(rec[HAND_TARGET]["position"])
    assert recorded.shape[1] == 16

    again = reproject(rec, hand=desc)
    assert again.targets.shape == again.postures.shape == (len(again.t), 16)
    assert again.accepted.sum() == len(recorded)
    np.testing.assert_allclose(again.targets[again.accepted], recorded, rtol=0, atol=1e-9)

    other = reproject(rec, database=four_database, synergy="fdms:MFFF", pcs=1)
    fixed = list(four_database.get("fdms:MFFF").unit.fixed_joint_indices)
    held = other.targets[other.accepted][:, fixed]
    assert len(fixed) == 12 and np.all(held == held[0])

    with pytest.raises(FdmsError, match=r"made with hand 'four_finger': give that hand"):
        reproject(rec)
    with pytest.raises(FdmsError, match=r"made with hand 'four_finger', not hand 'paper'"):
        reproject(rec, hand=HAND)


@pytest.mark.parametrize("arrays", ["../outside.npz", "sub/dir.npz", "arrays.txt", None])
def test_a_recorded_database_names_its_arrays_by_a_bare_file_name(arrays: str | None) -> None:
    document = {"format": "fdms-synergy-database", "arrays": arrays}
    attachments = {
        DATABASE_YAML_ATTACHMENT: yaml.safe_dump(document).encode(),
        DATABASE_NPZ_ATTACHMENT: b"PK",
    }
    with pytest.raises(CorruptRecordingError, match="names no arrays file"):
        recorded_database(attachments, {})

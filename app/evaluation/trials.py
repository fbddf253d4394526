"""Randomized trials: one perturbed replay per (condition, trial seed).

A *condition* is one point of a figure: a task, a synergy line and a number of PCs.
A *trial seed* ``S:i`` is the sweep's seed ``S`` and the trial's index ``i``; the
perturbation of trial ``i`` is a function of ``(S, i)`` alone (numpy ``SeedSequence``
of ``[S, i]``, one child stream per kind of perturbation, so adding a kind never
changes the others). Every condition sees the same perturbation for the same ``i``
(common random numbers), and trial ``i`` replays evaluation demo ``i mod 10``; so
"FDMS vs grasp synergy at k" compares the two under identical trials, and a paired
test applies (:mod:`app.evaluation.stats`).

Perturbation (:class:`Perturbation`):

* physics -- friction x U(0.7, 1.3), object mass and inertia x U(0.7, 1.3), object
  start pose +-10 mm in x and y and +-10 deg of yaw, each hand actuator's gain
  x U(0.9, 1.1) (one factor per joint of the hand: the simulation's, ``sim.hand``);
* input -- CyberGlove-level noise on the operator's postures (before the synergy
  projects them, as a glove's error would be), and the operator's timing: each
  phase of the demonstration lasts U(0.85, 1.15) times as long.

:func:`run_trial` is the one narrow entry point the sweep backends call.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from app.evaluation.success import EXPERIMENTS, Line, worker_database
from app.sim.model import START_KEY
from app.sim.posture_sequence import replay_demo
from app.sim.simulation import Simulation
from app.sim.tasks import TaskStatus
from synergies.approximation import approximate_sequence
from synergies.datasets.demos import EVAL_COUNT, Demo, load_demo
from synergies.errors import FdmsError, UnknownNameError
from synergies.hand import HandDescription

FRICTION_RANGE = 0.30  # +-30 %
MASS_RANGE = 0.30
POSE_OFFSET_M = 0.010  # +-10 mm in x and y
POSE_YAW_DEG = 10.0
GAIN_RANGE = 0.10
TIMING_RANGE = 0.15
# The glove: a CyberGlove's sensors resolve < 1 deg, and a calibrated glove is off by
# about a degree per joint between wearings (repeatability). Model: per trial and
# joint a constant offset, N(0, 1 deg); per sample white noise N(0, 0.5 deg); then
# 8-bit quantisation over each joint's range (the classic protocol's resolution).
GLOVE_OFFSET_RAD = np.deg2rad(1.0)
GLOVE_NOISE_RAD = np.deg2rad(0.5)
GLOVE_LEVELS = 254
MAX_PHASES = 16  # timing factors drawn per trial; demos have at most a handful of phases

ROBOT_MARKER_JOINT = "shoulder_pan"  # the robot is the tree holding this joint (the arm)


@dataclass(frozen=True)
class TrialSeed:
    seed: int
    index: int

    @classmethod
    def parse(cls, text: str) -> TrialSeed:
        match = re.fullmatch(r"\s*(\d+)\s*:\s*(\d+)\s*", text)
        if match is None:
            raise FdmsError(f"trial seed {text!r}: expected SEED:INDEX, e.g. 7:42")
        return cls(int(match.group(1)), int(match.group(2)))

    def __str__(self) -> str:
        return f"{self.seed}:{self.index}"


@dataclass(frozen=True)
class Condition:
    task: str
    line: str  # the line's label in EXPERIMENTS[task]
    k: int

    @property
    def key(self) -> str:
        return f"{self.task}/{slug(self.line)}/{self.k}"


def slug(label: str) -> str:
    """``grasp -> FDMS MFFFF (1 PC)`` -> ``grasp-fdms-mffff-1-pc``: a shell-safe line name."""
    return re.sub(r"[^a-z0-9]+", "-", label.lower()).strip("-")


def find_line(task: str, name: str) -> Line:
    """A line of ``task`` by its label or its slug."""
    try:
        experiment = EXPERIMENTS[task]
    except KeyError:
        raise UnknownNameError("evaluation task", task, EXPERIMENTS) from None
    for line in experiment.lines:
        if name in (line.label, slug(line.label)):
            return line
    raise UnknownNameError(f"line of {task}", name, [slug(line.label) for line in experiment.lines])


def trial_demo(task: str, index: int) -> str:
    return f"{task}-eval-{index % EVAL_COUNT}"


@dataclass(frozen=True)
class Perturbation:
    friction_scale: float
    mass_scale: float
    dx_mm: float
    dy_mm: float
    yaw_deg: float
    gain_scales: tuple[float, ...]  # one per joint of the hand, in its order
    phase_time_scales: tuple[float, ...]  # MAX_PHASES factors; a demo uses the first few
    glove_seed: int  # seeds the glove noise, whose length depends on the demo

    def to_json(self) -> str:
        return json.dumps(asdict(self), separators=(",", ":"))


def perturbation(trial: TrialSeed, hand: HandDescription) -> Perturbation:
    """The perturbation of trial ``trial.index`` of the sweep seeded ``trial.seed``, on
    ``hand`` (one servo gain per joint; the other draws do not depend on the hand)."""
    if trial.seed < 0 or trial.index < 0:
        raise FdmsError(f"trial seed {trial}: seed and index must be >= 0")
    physics, pose, gains, timing, glove = np.random.SeedSequence([trial.seed, trial.index]).spawn(5)
    p = np.random.default_rng(physics).uniform(-1.0, 1.0, 2)
    q = np.random.default_rng(pose).uniform(-1.0, 1.0, 3)
    g = np.random.default_rng(gains).uniform(-1.0, 1.0, hand.n_joints)
    t = np.random.default_rng(timing).uniform(-1.0, 1.0, MAX_PHASES)
    return Perturbation(
        friction_scale=float(1.0 + FRICTION_RANGE * p[0]),
        mass_scale=float(1.0 + MASS_RANGE * p[1]),
        dx_mm=float(1000 * POSE_OFFSET_M * q[0]),
        dy_mm=float(1000 * POSE_OFFSET_M * q[1]),
        yaw_deg=float(POSE_YAW_DEG * q[2]),
        gain_scales=tuple(float(1.0 + GAIN_RANGE * v) for v in g),
        phase_time_scales=tuple(float(1.0 + TIMING_RANGE * v) for v in t),
        glove_seed=int(glove.generate_state(1)[0]),
    )


# -- the input: what the operator and the glove do ---------------------------------
def perturb_demo(demo: Demo, pert: Perturbation, hand: HandDescription) -> Demo:
    """The demo as this trial's operator performs it, read through a noisy glove, in
    ``hand``'s joints (its limits clamp and quantise the reading).

    Timing stretches each phase (sample indices, so the phases' first samples, stay
    where they were); the glove adds its error to every sample, clamped to the joints'
    limits and quantised like a glove reading.
    """
    starts = [0, *(int(s) for _, s in demo.phases if int(s) > 0), len(demo.t) - 1]
    starts = sorted(set(starts))
    dt = np.diff(demo.t)
    scale = np.ones_like(dt)
    for segment, (a, b) in enumerate(zip(starts[:-1], starts[1:], strict=True)):
        scale[a:b] = pert.phase_time_scales[min(segment, MAX_PHASES - 1)]
    t = demo.t[0] + np.concatenate([[0.0], np.cumsum(dt * scale)])
    if demo.postures.shape[1:] != (hand.n_joints,):
        raise FdmsError(
            f"demo {demo.name!r} has {demo.postures.shape[1]} joints; "
            f"hand {hand.name!r} has {hand.n_joints}"
        )
    rng = np.random.default_rng(pert.glove_seed)
    offset = rng.normal(0.0, GLOVE_OFFSET_RAD, hand.n_joints)
    noise = rng.normal(0.0, GLOVE_NOISE_RAD, demo.postures.shape)
    lower, upper = np.asarray(hand.lower, dtype=float), np.asarray(hand.upper, dtype=float)
    step = (upper - lower) / GLOVE_LEVELS
    read = np.clip(demo.postures + offset + noise, lower, upper)
    read = lower + np.round((read - lower) / step) * step
    # The arm path keeps its samples, so it stretches with the hand's.
    return Demo(demo.name, demo.task, t, read, demo.phases, demo.palm_offset)


# -- the physics: what differs from the nominal model -------------------------------
def robot_bodies(model: mujoco.MjModel, palm: str | None = None) -> set[int]:
    """The robot's bodies: the tree that holds the arm's first joint, or (``palm``, a
    hand on a fixed mount has no arm) the tree that holds the hand's palm."""
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_MARKER_JOINT)
    if joint >= 0:
        root = int(model.body_rootid[int(model.jnt_bodyid[joint])])
    elif palm is not None and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, palm) >= 0:
        root = int(model.body_rootid[model.body(palm).id])
    else:
        raise FdmsError(f"scene has no joint {ROBOT_MARKER_JOINT}: cannot tell robot from objects")
    return {b for b in range(model.nbody) if int(model.body_rootid[b]) == root}


def object_bodies(model: mujoco.MjModel, palm: str | None = None) -> list[int]:
    """Every body that is neither the world nor the robot: task objects (and furniture)."""
    robot = robot_bodies(model, palm)
    return [b for b in range(1, model.nbody) if b not in robot]


def _yaw_quat(deg: float) -> np.ndarray:
    half = np.deg2rad(deg) / 2.0
    return np.array([np.cos(half), 0.0, 0.0, np.sin(half)])


def _rotate_about_z(quat: np.ndarray, deg: float) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_mulQuat(out, _yaw_quat(deg), np.asarray(quat, dtype=float))
    return out


ROOM_GEOMS = ("floor", "table")  # the world's geoms that stay put; any other is a holder


def _touches_robot(
    model: mujoco.MjModel, start_key: int, bodies: set[int], palm: str | None = None
) -> bool:
    """Does the robot touch any of ``bodies`` at the start keyframe?"""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, start_key)
    mujoco.mj_forward(model, data)
    robot = robot_bodies(model, palm)
    for contact in data.contact[: data.ncon]:
        pair = {int(model.geom_bodyid[contact.geom1]), int(model.geom_bodyid[contact.geom2])}
        if pair & robot and pair & bodies:
            return True
    return False


def perturb_model(
    model: mujoco.MjModel,
    pert: Perturbation,
    start_key: int,
    hand: HandDescription,
    actuators: Sequence[int] | np.ndarray,
) -> bool:
    """Apply ``pert`` to ``model`` in place (before the data is reset to ``start_key``).
    ``hand`` is the hand in ``model`` and ``actuators`` its servos' ids, in its joint
    order (``Simulation.hand_actuators``).

    Friction scales every geom (and explicit contact pair): MuJoCo takes the larger
    of two geoms' friction, so scaling only the object's would leave a contact with a
    grippier finger unchanged. Mass scales the object bodies (inertia with it, same
    density). Gains scale each hand position servo's kp and its bias alike, so it still
    aims at the same angle, only stiffer or softer.

    The start-pose offset moves the object (its free joint's start qpos) *with its
    holder* (every world geom but the floor and the table: a pedestal, a pen cup),
    turned about the object's start position: where the operator finds the object on
    the table, not the object shifted inside its cup (the scissors with their stand:
    the hand, coming down along a fixed path, then meets their forks off centre). An
    object the hand already touches at the start cannot move without the hand and
    keeps its pose. Returns whether the pose was offset.
    """
    if not len(actuators) == hand.n_joints == len(pert.gain_scales):
        raise FdmsError(
            f"a perturbation of {len(pert.gain_scales)} servo gains for hand {hand.name!r} "
            f"({hand.n_joints} joints, {len(actuators)} actuators)"
        )
    model.geom_friction[:] *= pert.friction_scale
    if model.npair:
        model.pair_friction[:] *= pert.friction_scale
    objects = object_bodies(model, hand.palm)
    for body in objects:
        model.body_mass[body] *= pert.mass_scale
        model.body_inertia[body] *= pert.mass_scale
    for actuator, scale in zip(actuators, pert.gain_scales, strict=True):
        model.actuator_gainprm[actuator, 0] *= scale
        model.actuator_biasprm[actuator, 1:3] *= scale

    if _touches_robot(model, start_key, set(objects), hand.palm):
        return False
    free = int(mujoco.mjtJoint.mjJNT_FREE)
    offset = np.array([pert.dx_mm, pert.dy_mm, 0.0]) / 1000.0
    yaw = _yaw_quat(pert.yaw_deg)
    turn = np.empty(9)
    mujoco.mju_quat2Mat(turn, yaw)
    turn = turn.reshape(3, 3)
    pivot: np.ndarray | None = None
    for body in objects:
        if int(model.body_parentid[body]) != 0:
            continue  # moves with its root
        joints = range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body])
        free_joint = next((j for j in joints if int(model.jnt_type[j]) == free), None)
        if free_joint is None:
            continue  # fixed to the world: not a task object (scene_honesty forbids it)
        adr = int(model.jnt_qposadr[free_joint])
        qpos = model.key_qpos[start_key]
        if pivot is None:
            pivot = qpos[adr : adr + 3].copy()
        qpos[adr : adr + 3] = pivot + turn @ (qpos[adr : adr + 3] - pivot) + offset
        qpos[adr + 3 : adr + 7] = _rotate_about_z(qpos[adr + 3 : adr + 7], pert.yaw_deg)
    if pivot is None:
        return False
    for geom in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom)
        if int(model.geom_bodyid[geom]) != 0 or name in ROOM_GEOMS:
            continue
        model.geom_pos[geom] = pivot + turn @ (model.geom_pos[geom] - pivot) + offset
        model.geom_quat[geom] = _rotate_about_z(model.geom_quat[geom], pert.yaw_deg)
    return True


# -- one trial -----------------------------------------------------------------------
@dataclass(frozen=True)
class TrialRecord:
    task: str
    line: str
    k: int
    seed: int
    index: int
    demo: str
    success: bool
    cause: str  # ok | not_grasped | dropped | slipped | not_actuated
    drift_mm: float | None  # the held object's pose relative to the palm since the grasp
    drift_deg: float | None
    text: str  # the detector's verdict
    sim_seconds: float
    wall_seconds: float
    perturbation: str  # Perturbation.to_json()

    @property
    def condition(self) -> Condition:
        return Condition(self.task, self.line, self.k)

    def same_outcome(self, other: TrialRecord) -> bool:
        """Equal in everything but the wall time (which no two runs share)."""
        mine, theirs = asdict(self), asdict(other)
        mine.pop("wall_seconds")
        theirs.pop("wall_seconds")
        return mine == theirs


def replay_trial(
    scene: str, demo: Demo, line: Line | None, k: int, trial: TrialSeed
) -> tuple[TaskStatus, float, str]:
    """Perturb, approximate (``line`` at ``k`` PCs; None: the raw demo), replay the
    whole task (the demo's arm path with the approximated hand postures).

    Returns (status, simulated s, perturbation JSON); the status carries the trial's
    cause and the held object's drift relative to the palm.
    """
    with Simulation(scene, visuals=False) as sim:
        # The simulation's hand sizes the perturbation (the task scenes hold the
        # paper's, and so do the demonstrations and the worker's database).
        pert = perturbation(trial, sim.hand)
        performed = perturb_demo(demo, pert, sim.hand)
        postures = performed.postures
        if line is not None:
            schedule = line.schedule(performed, k)
            postures = approximate_sequence(worker_database(), performed.t, postures, schedule)
        perturb_model(sim.model, pert, sim.model.key(START_KEY).id, sim.hand, sim.hand_actuators)
        mujoco.mj_setConst(sim.model, sim.data)
        sim.reset()
        # The rollout engine; no grip probe (a trial records its status).
        result = replay_demo(sim, performed, postures, probe_at=None)
    return result.status, result.sim_seconds, pert.to_json()


def run_trial(condition: Condition, trial: TrialSeed) -> TrialRecord:
    """Trial ``trial`` of ``condition``: the sweep's unit of work, a pure function of
    its arguments (but for the wall time)."""
    line = find_line(condition.task, condition.line)
    if condition.k not in line.pcs:
        raise FdmsError(f"{line.label!r} has no {condition.k} PCs (it has {list(line.pcs)})")
    demo = load_demo(trial_demo(condition.task, trial.index))
    return run_demo_trial(condition.task, demo, line, condition.k, trial)


def run_demo_trial(
    task: str, demo: Demo, line: Line | None, k: int, trial: TrialSeed
) -> TrialRecord:
    """Any demo of ``task`` as trial ``trial``; ``line`` None replays it unapproximated."""
    wall0 = time.perf_counter()
    status, sim_seconds, pert = replay_trial(EXPERIMENTS[task].scene, demo, line, k, trial)
    drift_mm = status.detail.get("object_drift_mm")
    drift_deg = status.detail.get("object_drift_deg")
    return TrialRecord(
        task=task,
        line=line.label if line is not None else "demonstration",
        k=k if line is not None else 0,
        seed=trial.seed,
        index=trial.index,
        demo=demo.name,
        success=bool(status.success),
        cause=str(status.detail["cause"]),
        drift_mm=None if drift_mm is None else round(float(drift_mm), 3),
        drift_deg=None if drift_deg is None else round(float(drift_deg), 3),
        text=status.text,
        sim_seconds=round(sim_seconds, 4),
        wall_seconds=round(time.perf_counter() - wall0, 4),
        perturbation=pert,
    )


def reproduce_command(record: TrialRecord) -> str:
    scene = EXPERIMENTS[record.task].scene
    return (
        f"fdms sim --scene {scene} --demo {record.demo} --trial-seed {record.seed}:{record.index}"
        f" --line {slug(record.line)} --pcs {record.k}"
    )

"""Grasp analysis of a running scene: the hand–object contacts of ``MjData``, their forces
and the grasp's quality (``app.sim.grasp_math`` has the math and its conventions).

``GraspAnalyzer.read(data)`` copies what one step's contacts are (cheap: the physics
thread can afford it at every detector look); ``analyse`` turns that copy into a
``GraspSample`` (the convex hull: the costly part, on any thread). Which geoms are the
hand and which the object is ``HandObjectContacts``' job (``app.sim.grip``); so is
each contact's force.

What a sample holds, all of the held object (the free body's whole subtree):

* ``epsilon``, ``volume``, ``force_closure``: Ferrari–Canny L1 quality of the contacts'
  wrench space, friction cones linearised into ``edges`` edges, torques divided by the
  object's radius of gyration (``torque_scale_m``): a geometric measure, as GraspIt!'s,
  of what the contacts *could* resist with unit total normal force;
* ``epsilon_actuated``, ``force_closure_actuated``: the same of the contacts the hand's
  actuation can press (``actuated_contacts`` of them; ``app.sim.actuation``: a finger
  whose servos have no force cannot push, SynGrasp's view). Equal to ``epsilon`` while
  every servo has force; after ``--perturb release`` the limp hand that still cradles
  the object is out of this closure at once;
* ``slip_margin``: the loaded contacts' smallest ``1 - |f_t| / (mu f_n)``, of the forces
  the hand *does* apply (mu: MuJoCo's sliding friction of the contact), and
  ``slip_margin_weighted``, their mean weighted by normal force (the minimum is 0 as
  soon as one light contact slides, which in a MuJoCo grip is most of the time);
* ``grip_force_n``: the total normal force (``GripForce.normal_n``);
* ``weight_share``: the hand's net force on the object against gravity over its
  weight (~1 in a still hold by the grip; ~0 resting on the table; the rest is
  inertia or another support).

``GraspObserver`` is a ``Simulation.observers`` entry that samples at a fixed rate of
simulated time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from app.sim import grasp_math as gm
from app.sim.actuation import HandActuation
from app.sim.grip import HandObjectContacts, free_root, subtree
from synergies.hand import HAND, HandDescription

ANALYSIS_HZ = 100.0
# A sample's fields as recorded (/grasp/quality) and written (--analysis-csv).
SAMPLE_FIELDS = (
    "t",
    "epsilon",
    "force_closure",
    "slip_margin",
    "slip_margin_weighted",
    "contacts",
    "digits",
    "grip_force_n",
    "weight_share",
)


@dataclass(frozen=True)
class ContactSet:
    """One step's hand–object contacts. Object frame: origin at the object's centre of
    mass, axes of its free body. Frames' rows: normal into the object, two tangents."""

    time: float
    points: np.ndarray  # (n, 3) object frame
    frames: np.ndarray  # (n, 3, 3) object frame
    forces: np.ndarray  # (n, 3) force on the object in its contact frame (f_n, f_t1, f_t2)
    torsion_torque: np.ndarray  # (n,) torque on the object about the normal
    mu: np.ndarray  # (n,) sliding friction
    torsion: np.ndarray  # (n,) torsional friction (m) of a soft finger (condim >= 4), else 0
    digits: np.ndarray  # (n,) 0 palm, 1.. the fingers (the hand's fingers, in order)
    actuated: np.ndarray  # (n,) bool: the hand's actuation can press it (HandActuation)
    world_points: np.ndarray  # (n, 3)
    world_normals: np.ndarray  # (n, 3) into the object
    rotation: np.ndarray  # (3, 3) object frame -> world

    @property
    def count(self) -> int:
        return len(self.points)


@dataclass(frozen=True)
class GraspSample:
    time: float
    epsilon: float
    volume: float | None  # None: not computed (it needs the whole hull: volume=True)
    force_closure: bool
    epsilon_actuated: float  # epsilon of the actuated contacts alone
    force_closure_actuated: bool
    actuated_contacts: int
    slip_margin: float  # the loaded contacts' smallest
    slip_margin_weighted: float  # their normal-force-weighted mean
    contacts: int
    digits: int  # digits (palm, thumb, fingers) touching
    grip_force_n: float
    weight_share: float
    net_wrench: tuple[float, ...]  # hand's net force and torque on the object, world frame

    def to_row(self) -> dict[str, float | int | bool | None]:
        return {
            "t": round(self.time, 4),
            "epsilon": round(self.epsilon, 6),
            "volume": None if self.volume is None else float(f"{self.volume:.6g}"),
            "force_closure": self.force_closure,
            "epsilon_actuated": round(self.epsilon_actuated, 6),
            "force_closure_actuated": self.force_closure_actuated,
            "actuated_contacts": self.actuated_contacts,
            "slip_margin": round(self.slip_margin, 4) + 0.0,  # + 0.0: no "-0.0"
            "slip_margin_weighted": round(self.slip_margin_weighted, 4) + 0.0,
            "contacts": self.contacts,
            "digits": self.digits,
            "grip_force_n": round(self.grip_force_n, 4),
            "weight_share": round(self.weight_share, 4),
        }


class GraspAnalyzer:
    """Grasp quality of the hand holding the free object that ``held_body`` is part of."""

    def __init__(
        self,
        model: mujoco.MjModel,
        held_body: str,
        edges: int = gm.DEFAULT_EDGES,
        *,
        volume: bool = False,
        hand: HandDescription = HAND,
    ) -> None:
        """``volume``: also the hull's volume, which needs the whole hull (~5x the time
        of epsilon alone, ``grasp_math.epsilon``). ``hand``: the hand in ``model`` (its
        palm, and its fingers for the contacts' digits)."""
        if edges < 3:
            raise ValueError(f"a friction cone needs at least 3 edges, got {edges}")
        self.model = model
        self.edges = edges
        self.volume = volume
        self._hint: np.ndarray | None = None  # warm start of the next epsilon
        self.contacts = HandObjectContacts(model, held_body, hand)
        self.actuation = HandActuation(model, hand.palm)
        self.root = free_root(model, model.body(held_body).id)
        self._bodies = np.array(sorted(subtree(model, self.root)))
        self._masses = model.body_mass[self._bodies].copy()
        self.mass, self.torque_scale_m = self._inertia_scale()
        self._gravity = np.asarray(model.opt.gravity, dtype=float).copy()
        # The hand Jacobian's columns: every dof of the palm's subtree, in model order
        # (the hand's servoed joints and the joints coupled to them).
        bodies = subtree(model, model.body(hand.palm).id)
        joints = [j for j in range(model.njnt) if int(model.jnt_bodyid[j]) in bodies]
        self.hand_joints = tuple(model.joint(j).name for j in joints)
        self._hand_dofs = np.array(
            [int(model.jnt_dofadr[j]) + k for j in joints for k in range(_dof_count(model, j))],
            dtype=int,
        )

    def _inertia_scale(self) -> tuple[float, float]:
        """Mass and radius of gyration of the object at the model's start pose (a tool
        with moving parts changes it a little as they move; the scale stays fixed so
        epsilon is comparable over a run)."""
        data = mujoco.MjData(self.model)
        if self.model.nkey:
            mujoco.mj_resetDataKeyframe(self.model, data, 0)
        mujoco.mj_kinematics(self.model, data)
        b = self._bodies
        rot = data.ximat[b].reshape(-1, 3, 3)
        inertia = np.einsum("kij,kj,klj->kil", rot, self.model.body_inertia[b], rot)
        mass, _, total = gm.composite_inertia(self.model.body_mass[b], data.xipos[b], inertia)
        return mass, gm.radius_of_gyration(mass, total)

    @property
    def weight_n(self) -> float:
        return self.contacts.weight_n

    # -- physics side: copy the contacts ------------------------------------------------
    def read(self, data: mujoco.MjData) -> ContactSet:
        found = self.contacts.contact_forces(data)
        idx, sign = found.index, found.sign.astype(float)
        rotation = data.xmat[self.root].reshape(3, 3).copy()
        # The centre of mass from the bodies' own (kinematics only, not mj_comPos: an
        # observer may be handed data that only had its kinematics and contacts redone).
        centre = self._masses @ data.xipos[self._bodies] / self.mass
        if len(idx):
            con = data.contact
            mj_frame = con.frame[idx].reshape(-1, 3, 3)
            # MuJoCo's normal points from geom1 to geom2 and the force is geom1's on
            # geom2; where the object is geom1 both flip.
            world_force = sign[:, None] * np.einsum("ni,nij->nj", found.forces[:, :3], mj_frame)
            normal_obj = (sign[:, None] * mj_frame[:, 0]) @ rotation
            # Tangents chosen in the object frame, not MuJoCo's (which depend on the
            # world direction of the normal): the cone's edges, and so epsilon, are
            # then the same in every pose of the object.
            frame_obj = gm.tangent_frames(normal_obj)
            frame = frame_obj @ rotation.T  # world
            forces = np.einsum("nij,nj->ni", frame, world_force)
            world_points = con.pos[idx].copy()
            mu = con.friction[idx, 0].copy()
            dim = con.dim[idx]
            torsion = np.where(dim >= 4, con.friction[idx, 1], 0.0)
            torsion_torque = np.where(dim >= 4, found.forces[:, 3], 0.0)
            # The object is geom2 where sign > 0: the hand's geom is then geom1.
            hand_geom = np.where(found.sign > 0, con.geom1[idx], con.geom2[idx])
            actuated = self.actuation.actuated_bodies()[self.model.geom_bodyid[hand_geom]]
        else:
            frame = frame_obj = np.zeros((0, 3, 3))
            forces = world_points = np.zeros((0, 3))
            mu = torsion = torsion_torque = np.zeros(0)
            actuated = np.zeros(0, dtype=bool)
        return ContactSet(
            time=float(data.time),
            points=(world_points - centre) @ rotation,
            frames=frame_obj,
            forces=forces,
            torsion_torque=torsion_torque,
            mu=mu,
            torsion=torsion,
            digits=found.digit.copy(),
            actuated=actuated,
            world_points=world_points,
            world_normals=frame[:, 0].copy(),
            rotation=rotation,
        )

    def hand_jacobian(self, data: mujoco.MjData, contacts: ContactSet | None = None) -> np.ndarray:
        """(3n, len(hand_joints)) J_h: the hand's joint velocities -> the velocity of each
        hand contact point along its (normal, t1, t2): the hand's side of ``data``'s
        contacts. Read with the simulation's lock held (it uses ``data``'s kinematics)."""
        contacts = self.read(data) if contacts is None else contacts
        found = self.contacts.contact_forces(data)
        rows = []
        jacp = np.zeros((3, self.model.nv))
        for k, i in enumerate(found.index):
            con = data.contact[int(i)]
            hand_geom = con.geom1 if found.sign[k] > 0 else con.geom2
            body = int(self.model.geom_bodyid[hand_geom])
            mujoco.mj_jac(self.model, data, jacp, None, contacts.world_points[k], body)
            world_frame = contacts.frames[k] @ contacts.rotation.T
            rows.append(world_frame @ jacp[:, self._hand_dofs])
        return np.vstack(rows) if rows else np.zeros((0, len(self._hand_dofs)))

    # -- any thread: the quality -------------------------------------------------------
    def grasp_matrix(self, contacts: ContactSet) -> np.ndarray:
        return gm.grasp_matrix(contacts.points, contacts.frames, contacts.torsion > 0)

    def _wrenches(self, contacts: ContactSet, keep: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The primitive wrenches of the contacts ``keep`` selects."""
        return gm.primitive_wrenches(
            contacts.points[keep],
            contacts.frames[keep],
            contacts.mu[keep],
            self.torque_scale_m,
            self.edges,
            contacts.torsion[keep],
        )

    def analyse(self, contacts: ContactSet) -> GraspSample:
        wrenches = self._wrenches(contacts)
        volume = None
        if self.volume:
            quality = gm.wrench_space_quality(wrenches)
            eps, closure, volume = quality.epsilon, quality.force_closure, quality.volume
        else:
            # The last answer's facets start the search: any hint gives the exact
            # epsilon, so a stale one (another thread's) costs time, never accuracy.
            found = gm.epsilon(wrenches, self._hint)
            eps, closure, self._hint = found.epsilon, found.force_closure, found.normals
        eps_actuated, closure_actuated = self._actuated_epsilon(contacts, eps, closure)
        margins = gm.slip_margins(
            contacts.forces, contacts.mu, contacts.torsion_torque, contacts.torsion
        )
        # Force vectors on the object in the object frame: the frame rows weighted by
        # the components.
        vectors = np.einsum("ni,nij->nj", contacts.forces, contacts.frames)
        torques = contacts.torsion_torque[:, None] * contacts.frames[:, 0]
        wrench = gm.net_wrench(contacts.points, vectors, torques)
        rot = contacts.rotation
        world = np.concatenate([rot @ wrench[:3], rot @ wrench[3:]])
        return GraspSample(
            time=contacts.time,
            epsilon=eps,
            volume=volume,
            force_closure=closure,
            epsilon_actuated=eps_actuated,
            force_closure_actuated=closure_actuated,
            actuated_contacts=int(np.count_nonzero(contacts.actuated)),
            slip_margin=gm.min_slip_margin(margins),
            slip_margin_weighted=gm.weighted_slip_margin(margins, contacts.forces[:, 0]),
            contacts=contacts.count,
            digits=len(set(contacts.digits.tolist())),
            grip_force_n=float(np.abs(contacts.forces[:, 0]).sum()),
            weight_share=gm.weight_share(world[:3], self._gravity, self.mass),
            net_wrench=tuple(float(v) for v in world),
        )

    def _actuated_epsilon(
        self, contacts: ContactSet, eps: float, closure: bool
    ) -> tuple[float, bool]:
        """Epsilon and force closure of the contacts the hand can press: the grasp's
        own while every contact is actuated (no second hull in a normal run)."""
        act = contacts.actuated
        if act.all():
            return eps, closure
        if not act.any():
            return 0.0, False
        found = gm.epsilon(self._wrenches(contacts, act))
        return found.epsilon, found.force_closure

    def sample(self, data: mujoco.MjData) -> GraspSample:
        return self.analyse(self.read(data))


def _dof_count(model: mujoco.MjModel, joint: int) -> int:
    kind = mujoco.mjtJoint(int(model.jnt_type[joint]))
    return {mujoco.mjtJoint.mjJNT_FREE: 6, mujoco.mjtJoint.mjJNT_BALL: 3}.get(kind, 1)


class GraspObserver:
    """A ``Simulation.observers`` entry: every ``1 / rate_hz`` s of simulated time (the
    first look at or after each due time) a ``GraspSample`` to ``sink``, or with
    ``analyse=False`` just the ``ContactSet`` (the hull is then the sink's to compute,
    on its own thread). ``active``: sample only while it returns True."""

    def __init__(
        self,
        analyzer: GraspAnalyzer,
        sink: Callable[[Any], None],
        rate_hz: float = ANALYSIS_HZ,
        *,
        analyse: bool = True,
        active: Callable[[], bool] | None = None,
    ) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        self.analyzer = analyzer
        self.sink = sink
        self.period = 1.0 / rate_hz
        self._analyse = analyse
        self._active = active
        self._due = -np.inf

    def reset(self) -> None:
        self._due = -np.inf

    def __call__(self, data: mujoco.MjData) -> None:
        t = float(data.time)
        # Half a physics step of slack: a look at 0.0299999 is the 0.03 s sample.
        slack = 0.5 * self.analyzer.model.opt.timestep
        if t + slack < self._due and t + self.period >= self._due:
            return
        if self._active is not None and not self._active():
            return
        # The first look, a look after a gap, or after the time went back (a reset):
        # on from now, no burst of catch-up samples.
        due = self._due + self.period
        self._due = due if t - self.period < due <= t + self.period else t + self.period
        contacts = self.analyzer.read(data)
        self.sink(self.analyzer.analyse(contacts) if self._analyse else contacts)


def analyzer_for(sim: object, **options: object) -> GraspAnalyzer | None:
    """The analyzer of a ``Simulation``'s held object (None: a scene without one), for
    the simulation's hand; ``options`` go to ``GraspAnalyzer``."""
    held = getattr(getattr(sim, "detector", None), "held_object", None)
    if held is None:
        return None
    hand = sim.hand  # type: ignore[attr-defined]
    return GraspAnalyzer(sim.model, held, hand=hand, **options)  # type: ignore[attr-defined, arg-type]

"""The translucent ghost hand: where the *unprojected* glove posture would put the fingers.

Drawn over the simulated (synergy-projected) hand so the approximation error is
visible. Its poses come from forward kinematics of the same model (no physics): the
arm at its simulated angles, the ten hand joints at the input posture, and the
coupled joints (DIP from PIP, thumb IP from MCP) following the model's own joint
equalities, so the ghost bends exactly as the real hand would.
"""

from __future__ import annotations

import mujoco
import numpy as np
import viser

from app.dashboard.meshes import subtree_body_ids
from app.dashboard.scene import BodySceneSync, KinematicPoser
from synergies.hand import HAND


def joint_couplings(model: mujoco.MjModel) -> list[tuple[int, int, np.ndarray]]:
    """``(qpos address of joint1, of joint2, polycoef (5,))`` of each joint equality.

    MuJoCo's joint equality holds ``y - y0 = a0 + a1 (x - x0) + a2 (x - x0)^2 + ...``
    with y joint1, x joint2 and ``y0``, ``x0`` their reference positions (qpos0).
    """
    couplings = []
    for eq in range(model.neq):
        if int(model.eq_type[eq]) == mujoco.mjtEq.mjEQ_TENDON and int(model.eq_obj2id[eq]) < 0:
            coupling = _tendon_coupling(model, eq)
            if coupling is not None:
                couplings.append(coupling)
            continue
        if int(model.eq_type[eq]) != mujoco.mjtEq.mjEQ_JOINT or int(model.eq_obj2id[eq]) < 0:
            continue
        j1, j2 = int(model.eq_obj1id[eq]), int(model.eq_obj2id[eq])
        couplings.append(
            (
                int(model.jnt_qposadr[j1]),
                int(model.jnt_qposadr[j2]),
                np.array(model.eq_data[eq][:5]),
            )
        )
    return couplings


def _tendon_coupling(model: mujoco.MjModel, eq: int) -> tuple[int, int, np.ndarray] | None:
    """A tendon held at its reference length that ties two joints (``c1 q1 + c2 q2``, the
    Shadow hand's way of coupling DIP to PIP) as a joint coupling of its first joint:
    ``q1 - q1_0 = a0 / c1 - (c2 / c1) (q2 - q2_0)``. Other tendons: None."""
    tendon = int(model.eq_obj1id[eq])
    adr, num = int(model.tendon_adr[tendon]), int(model.tendon_num[tendon])
    if num != 2 or any(
        int(model.wrap_type[adr + i]) != mujoco.mjtWrap.mjWRAP_JOINT for i in range(2)
    ):
        return None
    (j1, j2), (c1, c2) = model.wrap_objid[adr : adr + 2], model.wrap_prm[adr : adr + 2]
    if c1 == 0:
        return None
    coef = np.zeros(5)
    coef[0], coef[1] = float(model.eq_data[eq][0]) / c1, -float(c2) / c1
    return int(model.jnt_qposadr[j1]), int(model.jnt_qposadr[j2]), coef


def apply_couplings(
    qpos: np.ndarray, qpos0: np.ndarray, couplings: list[tuple[int, int, np.ndarray]]
) -> None:
    for y_adr, x_adr, coef in couplings:
        dx = qpos[x_adr] - qpos0[x_adr]
        qpos[y_adr] = qpos0[y_adr] + float(np.polyval(coef[::-1], dx))


class CouplingTable:
    """``apply_couplings`` for all equalities at once, for the ghost's 20 Hz update.

    One ``np.polyval`` per coupling costs ~10 us each; the same Horner steps on arrays
    give the same numbers (same operations, same order). Only valid when no coupled
    joint drives another coupling (a chain must be applied in order): then this falls
    back to the loop.
    """

    def __init__(self, couplings: list[tuple[int, int, np.ndarray]]) -> None:
        self._couplings = couplings
        self._y = np.array([y for y, _, _ in couplings], dtype=int)
        self._x = np.array([x for _, x, _ in couplings], dtype=int)
        # Horner order: highest power first, as np.polyval(coef[::-1], ...) takes them.
        self._coef = (
            np.array([c[::-1] for _, _, c in couplings], dtype=float)
            if couplings
            else np.zeros((0, 0))
        )
        self._chained = bool(set(self._y.tolist()) & set(self._x.tolist()))

    def apply(self, qpos: np.ndarray, qpos0: np.ndarray) -> None:
        if self._chained:
            apply_couplings(qpos, qpos0, self._couplings)
            return
        if not self._couplings:
            return
        dx = qpos[self._x] - qpos0[self._x]
        y = np.zeros_like(dx)
        for column in self._coef.T:
            y = y * dx + column
        qpos[self._y] = qpos0[self._y] + y


class GhostHand:
    def __init__(
        self,
        server: viser.ViserServer,
        model: mujoco.MjModel,
        arm_joints: tuple[str, ...],
        hand_root_body: str = "palm",
        hand_joints: tuple[str, ...] = HAND.joints,
    ) -> None:
        self._model = model
        self._poser = KinematicPoser(model)
        self._qpos = model.qpos0.copy()
        self._hand_qadr = np.array([model.joint(n).qposadr[0] for n in hand_joints], dtype=int)
        self._arm_qadr = np.array([model.joint(n).qposadr[0] for n in arm_joints], dtype=int)
        self._couplings = CouplingTable(joint_couplings(model))
        root = model.body(hand_root_body).id
        self.sync = BodySceneSync(
            server, model, root="/ghost", body_ids=subtree_body_ids(model, root), ghost=True
        )
        self.visible = True

    def set_visible(self, visible: bool) -> None:
        self.visible = bool(visible)
        self.sync.set_visible(self.visible)

    def update(self, arm_q: np.ndarray, hand_posture: np.ndarray) -> int:
        if not self.visible:
            return 0
        self._qpos[self._arm_qadr] = arm_q
        self._qpos[self._hand_qadr] = hand_posture
        self._couplings.apply(self._qpos, self._model.qpos0)
        xpos, xquat = self._poser.poses(self._qpos)
        return self.sync.update(xpos, xquat)

"""The camera's looks change how the hand is drawn, never its physics.

``app.sim.hand_look`` edits the in-memory MJCF of the camera's model; these build the
real MuJoCo models of every look (no rendering, so no GL) and compare them with the
stock one: the same bodies, masses and inertias, joints, couplings and collision geoms,
the same joint centres (the benchmark's truth) at a posture, and visual geoms that do
differ where the look says they do.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from app.sim import hand_look
from app.sim.hand_camera import LOOKS, VIEWS, HandCamera, build_camera_mjcf
from app.sim.hand_look import FingerLook
from app.streams.calibration import FIST_POSTURE
from hand_assets import hand
from synergies.errors import FdmsError

VISUAL_GROUP = 2


def _model(look: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(build_camera_mjcf(look))


def _physics(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Everything the simulation would see: bodies, joints, equalities, collision geoms."""
    collide = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    return {
        "body_mass": model.body_mass,
        "body_inertia": model.body_inertia,
        "body_ipos": model.body_ipos,
        "body_iquat": model.body_iquat,
        "body_pos": model.body_pos,
        "body_quat": model.body_quat,
        "jnt_axis": model.jnt_axis,
        "jnt_range": model.jnt_range,
        "jnt_bodyid": model.jnt_bodyid,
        "dof_damping": model.dof_damping,
        "dof_armature": model.dof_armature,
        "eq_data": model.eq_data,
        "eq_obj1id": model.eq_obj1id,
        "col_type": model.geom_type[collide],
        "col_size": model.geom_size[collide],
        "col_pos": model.geom_pos[collide],
        "col_quat": model.geom_quat[collide],
        "col_body": model.geom_bodyid[collide],
        "col_friction": model.geom_friction[collide],
        "col_contype": model.geom_contype[collide],
        "col_conaffinity": model.geom_conaffinity[collide],
    }


# The hand look as the camera uses it, and with every option that was measured and not
# kept (mesh shafts, creases, tapered capsules, no thumb nail).
VARIANTS = [
    ("skin", None),
    ("hand", None),
    ("hand", FingerLook(shafts=True, creases=True, tip_overshoot=0.3)),
    ("hand", FingerLook(creases=True, capsule_scale=(1.06, 0.98, 0.9), thumb_nail_deg=None)),
]


@pytest.mark.parametrize(("look", "finger_look"), VARIANTS)
def test_a_look_leaves_the_physics_untouched(
    look: str, finger_look: FingerLook | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    if finger_look is not None:
        monkeypatch.setattr(hand_look, "FINGER_LOOK", finger_look)
    stock, dressed = _model("stock"), _model(look)
    assert (stock.nbody, stock.njnt, stock.nq, stock.neq) == (
        dressed.nbody,
        dressed.njnt,
        dressed.nq,
        dressed.neq,
    )
    for name in (stock.body(i).name for i in range(stock.nbody)):
        assert dressed.body(name).id == stock.body(name).id
    before, after = _physics(stock), _physics(dressed)
    for key, value in before.items():
        np.testing.assert_allclose(after[key], value, atol=1e-12, err_msg=key)
    # Every geom the look added is a visual one: drawn in group 2, no contacts.
    added = dressed.geom_group == VISUAL_GROUP
    assert not np.any(dressed.geom_contype[added]) and not np.any(dressed.geom_conaffinity[added])
    assert dressed.ngeom != stock.ngeom or look == "skin"


def test_the_hand_look_gives_every_digit_knuckles_and_a_nail() -> None:
    stock, dressed = _model("stock"), _model("hand")
    ellipsoid = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
    for digit in [spec.name for spec in hand.FINGERS] + ["thumb"]:
        for part in ("proximal", "distal"):
            body = dressed.body(f"{digit}_{part}").id
            visual = (dressed.geom_bodyid == body) & (dressed.geom_group == VISUAL_GROUP)
            # A knuckle over the joint beyond the proximal segment, a nail on the distal
            # one, on top of the capsule the stock model draws there.
            assert ellipsoid in set(dressed.geom_type[visual].tolist()), (digit, part)
            stock_visual = (stock.geom_bodyid == body) & (stock.geom_group == VISUAL_GROUP)
            assert set(stock.geom_type[stock_visual].tolist()) == {
                int(mujoco.mjtGeom.mjGEOM_CAPSULE)
            }
        nail = dressed.geom_rgba[
            (dressed.geom_bodyid == dressed.body(f"{digit}_distal").id)
            & (dressed.geom_type == ellipsoid)
        ]
        assert len(nail) == 1 and nail[0][0] > float(hand.SKIN.split()[0])  # lighter


def test_the_truth_is_the_same_in_every_look() -> None:
    """The benchmark's ground truth (joint centres) does not depend on the look."""
    truths = []
    for look in LOOKS:
        camera = HandCamera(look=look)  # no render: the model and its kinematics only
        camera.pose(FIST_POSTURE, VIEWS[-1])
        truths.append(camera.landmarks())
        camera.close()
    for other in truths[1:]:
        np.testing.assert_allclose(other, truths[0], atol=1e-12)


def test_an_unknown_look_is_one_clear_error() -> None:
    with pytest.raises(FdmsError, match="unknown look 'glove'; valid: skin, stock, hand"):
        build_camera_mjcf("glove")

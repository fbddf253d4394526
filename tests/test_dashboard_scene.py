"""Scene sync: nodes built once per body, poses relative to the parent node, only changes sent."""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np
import pytest
import viser
from test_dashboard_meshes import MJCF

from app.dashboard.ghost import CouplingTable, apply_couplings
from app.dashboard.meshes import quat_multiply, quat_multiply_many, quat_to_matrices, quat_to_matrix
from app.dashboard.scene import BodySceneSync, KinematicPoser, PerGeomSceneSync, PoseWriter
from app.dashboard.server import start_viser


@pytest.fixture(scope="module")
def server() -> Iterator[viser.ViserServer]:
    srv = start_viser("127.0.0.1", 0)
    yield srv
    srv.stop()


@pytest.fixture()
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(MJCF)


def _world_pose(sync: BodySceneSync, pos: np.ndarray, quat: np.ndarray, i: int) -> tuple:
    """Compose node i's relative pose up its parent chain, as the browser does."""
    p, q = pos[i], quat[i]
    parent = sync.parent_index[i]
    while parent >= 0:
        p = pos[parent] + quat_to_matrix(quat[parent]) @ p
        q = quat_multiply(quat[parent], q)
        parent = sync.parent_index[parent]
    return p, q


def test_tree_of_nodes_reproduces_world_poses(server: viser.ViserServer, model) -> None:
    sync = BodySceneSync(server, model, root="/t_tree")
    data = mujoco.MjData(model)
    data.qpos[0] = 0.9
    mujoco.mj_forward(model, data)
    pos, quat = sync.relative_poses(data.xpos, data.xquat)
    for i, body_id in enumerate(sync.body_ids):
        p, q = _world_pose(sync, pos, quat, i)
        np.testing.assert_allclose(p, data.xpos[body_id], atol=1e-12)
        # Same rotation (q and -q are equal rotations).
        assert abs(abs(np.dot(q, data.xquat[body_id])) - 1.0) < 1e-12
    assert sync.paths[list(sync.body_ids).index(3)] == "/t_tree/world/base/link/tip"
    sync.remove()


def test_only_changed_poses_are_sent(server: viser.ViserServer, model) -> None:
    sync = BodySceneSync(server, model, root="/t_changes")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    first = sync.update(data.xpos, data.xquat)
    assert first == 2 * sync.node_count  # everything once
    assert sync.update(data.xpos, data.xquat) == 0
    data.qpos[0] = 0.3  # the hinge of "link": one orientation changes, nothing below it
    mujoco.mj_forward(model, data)
    assert sync.update(data.xpos, data.xquat) == 1
    link = sync.meshes[[m.name for m in sync.meshes].index("link")]
    index = [m.body_id for m in sync.meshes].index(link.body_id)
    np.testing.assert_allclose(
        sync.handles[index].wxyz, [np.cos(0.15), 0, np.sin(0.15), 0], atol=1e-9
    )
    sync.remove()


def test_per_geom_baseline_places_geoms_like_mujoco(server: viser.ViserServer, model) -> None:
    per_geom = PerGeomSceneSync(server, model, root="/t_geoms")
    data = mujoco.MjData(model)
    data.qpos[0] = -0.4
    mujoco.mj_forward(model, data)
    per_geom.update(data.xpos, data.xquat)
    for handle, geom_id in zip(per_geom.handles, per_geom.geom_ids, strict=True):
        np.testing.assert_allclose(handle.position, data.geom_xpos[geom_id], atol=1e-9)
    per_geom.remove()


def test_kinematic_poser_does_not_step_physics(model) -> None:
    poser = KinematicPoser(model)
    qpos = np.array([0.5])
    xpos, _ = poser.poses(qpos)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(xpos, data.xpos)


def test_pose_updates_reach_a_client(server: viser.ViserServer, model) -> None:
    """What the sync sends is what a browser receives (the direct message path)."""
    from test_dashboard_wire import receive_until

    sync = BodySceneSync(server, model, root="/t_wire")
    data = mujoco.MjData(model)
    data.qpos[0] = 1.1
    mujoco.mj_forward(model, data)
    sync.update(data.xpos, data.xquat)
    link = sync.paths[[m.name for m in sync.meshes].index("link")]
    message = receive_until(
        server.get_port(),
        lambda m: m["type"] == "SetOrientationMessage" and m["name"] == link,
    )
    np.testing.assert_allclose(message["wxyz"], [np.cos(0.55), 0, np.sin(0.55), 0], atol=1e-9)
    sync.remove()


def _reference_relative_poses(sync: BodySceneSync, xpos: np.ndarray, xquat: np.ndarray) -> tuple:
    """The relative poses written out with rotation matrices (the sync's first version)."""
    pos, quat = np.array(xpos[sync.body_ids]), np.array(xquat[sync.body_ids])
    child = np.flatnonzero(sync.parent_index >= 0)
    parent = sync.parent_index[child]
    rot_t = np.transpose(quat_to_matrices(quat[parent]), (0, 2, 1))
    local_pos = np.einsum("nij,nj->ni", rot_t, pos[child] - pos[parent])
    local_quat = quat_multiply_many(quat[parent] * [1.0, -1.0, -1.0, -1.0], quat[child])
    pos[child], quat[child] = local_pos, local_quat
    quat[quat[:, 0] < 0] *= -1.0
    return pos, quat


def test_relative_poses_match_rotation_matrix_formula(server: viser.ViserServer) -> None:
    from app.sim.model import load_model

    model = load_model("switch")  # the real tree: arm, hand, undrawn bodies between
    sync = BodySceneSync(server, model, root="/t_formula")
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    for _ in range(20):
        data.qpos[:] = model.qpos0 + rng.uniform(-0.5, 0.5, model.nq)
        mujoco.mj_kinematics(model, data)
        pos, quat = sync.relative_poses(data.xpos, data.xquat)
        ref_pos, ref_quat = _reference_relative_poses(sync, data.xpos, data.xquat)
        np.testing.assert_allclose(pos, ref_pos, atol=1e-12)
        np.testing.assert_allclose(quat, ref_quat, atol=1e-12)
        assert np.all(quat[:, 0] >= 0)
    # The caller's arrays are its own: the next frame does not overwrite them.
    held = pos.copy()
    sync.relative_poses(data.xpos * 2.0, data.xquat)
    np.testing.assert_array_equal(pos, held)
    sync.remove()


def test_public_setter_writer_sets_the_same_poses(server: viser.ViserServer, model) -> None:
    direct = BodySceneSync(server, model, root="/t_direct")
    public = BodySceneSync(server, model, root="/t_public")
    public._writer = PoseWriter(public.handles, direct=False)
    assert PoseWriter([])._direct is False  # no handles: nothing claims the direct path
    data = mujoco.MjData(model)
    data.qpos[0] = 0.7
    mujoco.mj_forward(model, data)
    assert direct.update(data.xpos, data.xquat) == public.update(data.xpos, data.xquat)
    for a, b in zip(direct.handles, public.handles, strict=True):
        np.testing.assert_allclose(a.position, b.position, atol=1e-12)
        np.testing.assert_allclose(a.wxyz, b.wxyz, atol=1e-12)
    direct.remove()
    public.remove()


def test_coupling_table_equals_the_loop() -> None:
    qpos0 = np.array([0.1, 0.0, 0.2, -0.1])
    couplings = [
        (1, 0, np.array([0.0, 0.9, 0.0, 0.0, 0.0])),
        (3, 2, np.array([0.05, -0.4, 0.3, 0.0, 0.01])),
    ]
    chained = [*couplings, (0, 3, np.array([0.0, 1.0, 0.0, 0.0, 0.0]))]
    rng = np.random.default_rng(5)
    for table in (couplings, chained, []):
        for _ in range(10):
            qpos = rng.normal(size=4)
            expected = qpos.copy()
            apply_couplings(expected, qpos0, table)
            CouplingTable(table).apply(qpos, qpos0)
            np.testing.assert_array_equal(qpos, expected)

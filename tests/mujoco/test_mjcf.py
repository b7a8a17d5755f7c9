"""The committed MJCF: generated from the shared table, same frames and masses as PyBullet."""

from __future__ import annotations

import mujoco
import numpy as np
import pybullet as pb
import pytest
from lookahead_mujoco import mjcf
from lookahead_mujoco.options import MuJoCoOptions
from lookahead_mujoco.scene import build_model
from lookahead_rh8d import rh8d


def test_committed_mjcf_is_what_the_table_generates(tmp_path) -> None:
    committed = mjcf.repo_mjcf_path()
    assert committed.is_file(), "urdf/rh8dr_right.xml is missing"
    assert committed.read_text() == mjcf.mjcf_text(), (
        "urdf/rh8dr_right.xml is stale: regenerate with "
        "python -m lookahead_mujoco.mjcf --out urdf/rh8dr_right.xml")
    out = mjcf.write(tmp_path / "hand.xml")
    assert out.read_text() == committed.read_text()


def test_rpy_quaternion_matches_mujocos_euler() -> None:
    rpy = (0.3, -1.1, 2.4)
    q = np.zeros(4)
    mujoco.mju_euler2Quat(q, np.array(rpy), "XYZ")  # fixed axes x, y, z: URDF's rpy
    ours = np.array(mjcf.quat_of_rpy(rpy))
    assert min(np.abs(q - ours).max(), np.abs(q + ours).max()) < 1e-12


def _pybullet_hand():
    cid = pb.connect(pb.DIRECT)
    hand = pb.loadURDF(str(rh8d.fixed_wrist_path(rh8d.hand_urdf_path())),
                       rh8d.MOUNT_POSITION, rh8d.MOUNT_QUAT, useFixedBase=True,
                       flags=pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_MERGE_FIXED_LINKS,
                       physicsClientId=cid)
    n = pb.getNumJoints(hand, physicsClientId=cid)
    infos = [pb.getJointInfo(hand, j, physicsClientId=cid) for j in range(n)]
    joints = {i[1].decode(): i[0] for i in infos}
    links = {i[12].decode(): i[0] for i in infos}
    return cid, hand, joints, links


def test_link_frames_match_pybullets_for_random_joint_vectors() -> None:
    model = mujoco.MjModel.from_xml_path(str(mjcf.repo_mjcf_path()))
    data = mujoco.MjData(model)
    cid, hand, joints, links = _pybullet_hand()
    lower, upper = map(np.asarray, rh8d.joint_limits())
    child = {j.name: j.child for j in rh8d.JOINTS}
    rng = np.random.default_rng(0)
    worst_pos = worst_rot = 0.0
    try:
        for _ in range(5):
            q = lower + rng.random(17) * (upper - lower)
            for name, value in zip(rh8d.ACTUATED_JOINTS, q):
                pb.resetJointState(hand, joints[name], value, physicsClientId=cid)
                data.joint(name).qpos[0] = value
            mujoco.mj_kinematics(model, data)
            for name in rh8d.ACTUATED_JOINTS:
                link = child[name]
                state = pb.getLinkState(hand, links[link], computeForwardKinematics=1,
                                        physicsClientId=cid)
                pos, xyzw = np.asarray(state[4]), np.asarray(state[5])
                wxyz = np.array([xyzw[3], *xyzw[:3]])
                body = data.body(link)
                worst_pos = max(worst_pos, float(np.abs(body.xpos - pos).max()))
                worst_rot = max(worst_rot, float(min(np.abs(body.xquat - wxyz).max(),
                                                     np.abs(body.xquat + wxyz).max())))
    finally:
        pb.disconnect(physicsClientId=cid)
    assert worst_pos < 1e-6 and worst_rot < 1e-6, (worst_pos, worst_rot)


def test_masses_and_inertias_match_the_table_and_pybullets_objects() -> None:
    from lookahead_pybullet import objects as pb_objects

    for name in ("cube", "egg", "parallelepiped"):
        scene = build_model(MuJoCoOptions(object=name, density=2.0, size=1.2))
        body = scene.model.body("object")
        asset = pb_objects.build(name, 2.0, 1.2)
        assert body.mass[0] == pytest.approx(asset.mass, rel=1e-9)
        np.testing.assert_allclose(scene.model.body_inertia[body.id], asset.inertia,
                                   rtol=1e-6)
    model = build_model(MuJoCoOptions()).model
    for link in rh8d.LINKS:
        if link.mass > 0 and link.name not in ("forearm", "palm_axis"):
            assert model.body(link.name).mass[0] == pytest.approx(link.mass)

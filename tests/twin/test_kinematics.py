import numpy as np
import pybullet as pb
import pytest
from scipy.spatial.transform import Rotation

from cbtools.sim import robots
from cbtools.twin.constants import FRAME_JOINTS, ROBOT_URDF
from cbtools.twin.kinematics import chain, slerp_poses


@pytest.mark.parametrize("robot", ["kr120", "kr5"])
def test_fk_matches_pybullet(robot):
    ch = chain(robot)
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(robots.urdf_path(ROBOT_URDF[robot])), useFixedBase=True, physicsClientId=cid)
        idx = {pb.getJointInfo(body, i, physicsClientId=cid)[1].decode(): i
               for i in range(pb.getNumJoints(body, physicsClientId=cid))}
        tool = {pb.getJointInfo(body, i, physicsClientId=cid)[12].decode(): i
                for i in range(pb.getNumJoints(body, physicsClientId=cid))}["tool0"]
        rng = np.random.default_rng(3)
        for _ in range(20):
            q = ch.home.copy()
            s = ch.slots
            q[s] = rng.uniform(ch.lower[s], ch.upper[s])
            for n in ch.names:
                pb.resetJointState(body, idx[n], q[FRAME_JOINTS.index(n)], physicsClientId=cid)
            st = pb.getLinkState(body, tool, computeForwardKinematics=True, physicsClientId=cid)
            T = ch.fk(q)
            np.testing.assert_allclose(T[:3, 3], st[4], atol=1e-6)
            quat_dot = Rotation.from_matrix(T[:3, :3]).as_quat() @ np.array(st[5])   # both x, y, z, w
            assert abs(quat_dot) == pytest.approx(1.0, abs=1e-6)
    finally:
        pb.disconnect(cid)


def test_fk_batch_equals_single_and_ik_recovers_a_reachable_pose():
    ch = chain("kr120")
    q0 = ch.home.copy()
    q1 = q0 + np.array([0.3, 0.2, -0.2, 0.4, 0.3, -0.5, 0.0])
    np.testing.assert_allclose(ch.fk(np.stack([q0, q1]))[1], ch.fk(q1), atol=1e-12)
    q, err = ch.ik(ch.fk(q1), seed=q0 + 0.5 * (q1 - q0))
    assert err < 1e-6
    np.testing.assert_allclose(ch.fk(q), ch.fk(q1), atol=1e-5)


def test_jacobian_matches_finite_differences():
    ch = chain("kr120")
    q = ch.home + 0.2
    J = ch.jacobian(q)
    h = 1e-7
    for s in ch.slots:
        dq = np.zeros(7); dq[s] = h
        dp = (ch.fk(q + dq)[:3, 3] - ch.fk(q - dq)[:3, 3]) / (2 * h)
        np.testing.assert_allclose(J[:3, s], dp, atol=1e-6)


def test_slerp_poses_are_straight_lines():
    a = np.eye(4); b = np.eye(4)
    b[:3, 3] = [1, 2, 3]; b[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    P = slerp_poses(a, b, 5)
    np.testing.assert_allclose(P[2, :3, 3], [0.5, 1, 1.5])
    assert Rotation.from_matrix(P[2, :3, :3]).magnitude() == pytest.approx(np.pi / 4)

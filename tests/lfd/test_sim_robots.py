"""Robot descriptions: names, limits, and FK of pytorch-kinematics against pybullet."""

import subprocess
import sys

import numpy as np
import pytest

from cbtools.errors import BadInput
from cbtools.sim import robots


@pytest.mark.parametrize("name", robots.ROBOTS)
def test_joint_names_and_limits(name):
    names = robots.joint_names(name)
    expect = ["A1", "A2", "A3", "A4", "A5", "A6"]
    assert names == (["E1"] + expect if name.endswith("_e1") else expect)
    lo, hi, vmax = robots.joint_limits(name)
    assert lo.shape == hi.shape == vmax.shape == (len(names),)
    assert np.all(lo < hi) and np.all(vmax > 0)
    home = robots.home_position(name)
    assert np.all(home >= lo) and np.all(home <= hi)


def test_kr120_datasheet_limits():
    lo, hi, vmax = robots.joint_limits("kr120")
    np.testing.assert_allclose(np.degrees(lo), [-185, -140, -120, -350, -125, -350], atol=1e-4)
    np.testing.assert_allclose(np.degrees(hi), [185, -5, 168, 350, 125, 350], atol=1e-4)
    np.testing.assert_allclose(np.degrees(vmax), [136, 130, 120, 292, 258, 284], atol=1e-4)


def test_unknown_robot_is_bad_input():
    with pytest.raises(BadInput, match="unknown robot 'kr1000'"):
        robots.urdf_path("kr1000")
    with pytest.raises(BadInput):
        robots.joint_limits("kr1000")


def test_import_is_light():
    code = ("import sys, cbtools.sim.robots, cbtools.sim.ceiling; "
            "print('pybullet' in sys.modules or 'torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _pybullet_fk(name, qs):
    import pybullet as pb
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(robots.urdf_path(name)), useFixedBase=True, physicsClientId=cid)
        idx = {pb.getJointInfo(body, i, physicsClientId=cid)[1].decode(): i
               for i in range(pb.getNumJoints(body, physicsClientId=cid))}
        tool = next(i for i in range(pb.getNumJoints(body, physicsClientId=cid))
                if pb.getJointInfo(body, i, physicsClientId=cid)[12].decode() == "tool0")
        out = []
        for q in qs:
            for jn, v in zip(robots.joint_names(name), q):
                pb.resetJointState(body, idx[jn], float(v), physicsClientId=cid)
            st = pb.getLinkState(body, tool, computeForwardKinematics=True, physicsClientId=cid)
            out.append(np.r_[st[4], st[5]])
        return np.array(out)
    finally:
        pb.disconnect(cid)


@pytest.mark.parametrize("name", robots.ROBOTS)
def test_fk_pytorch_kinematics_matches_pybullet(name):
    import pytorch_kinematics as pk
    import torch
    from scipy.spatial.transform import Rotation

    lo, hi, _ = robots.joint_limits(name)
    rng = np.random.default_rng(3)
    qs = np.vstack([robots.home_position(name), rng.uniform(lo, hi, size=(20, len(lo)))])
    ref = _pybullet_fk(name, qs)
    chain = pk.build_serial_chain_from_urdf(robots.urdf_path(name).read_bytes(), robots.TOOL_LINK)
    chain = chain.to(dtype=torch.float64)
    assert chain.get_joint_parameter_names() == robots.joint_names(name)
    m = chain.forward_kinematics(torch.tensor(qs)).get_matrix().numpy()
    np.testing.assert_allclose(m[:, :3, 3], ref[:, :3], atol=1e-6)
    r_ref = Rotation.from_quat(ref[:, 3:]).as_matrix()
    np.testing.assert_allclose(m[:, :3, :3], r_ref, atol=1e-6)


def test_kr120_home_flange_from_datasheet_offsets():
    # home: flange = A1-A2 330 + A3-wrist 1220 + wrist-flange 215 forward, 645 + 1150 - 115 up
    ref = _pybullet_fk("kr120", [robots.home_position("kr120")])[0]
    np.testing.assert_allclose(ref[:3], [1.765, 0.0, 1.680], atol=1e-6)

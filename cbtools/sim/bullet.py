"""pybullet, imported once without its 'build time' banner on stderr, so a command's
one-line error stays one line."""

from __future__ import annotations

import os
import sys


def import_pybullet():
    if "pybullet" not in sys.modules:
        sys.stderr.flush()
        saved, null = os.dup(2), os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
            import pybullet  # noqa: F401
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            os.close(null)
    return sys.modules["pybullet"]


def robot_joints(pb, body: int, cid: int, robot: str) -> tuple[list[int], int]:
    """(pybullet joint indices of `robot`'s joints in cbtools.sim.robots order, index of the
    tool0 link, -1 if absent) of the loaded URDF `body` in client `cid`."""
    from cbtools.sim import robots

    by_name, tool = {}, -1
    for i in range(pb.getNumJoints(body, physicsClientId=cid)):
        info = pb.getJointInfo(body, i, physicsClientId=cid)
        by_name[info[1].decode()] = i
        if info[12].decode() == robots.TOOL_LINK:
            tool = i
    return [by_name[n] for n in robots.joint_names(robot)], tool

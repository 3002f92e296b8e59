"""The ceiling-tile cell in pybullet: the arm, the grid flanges, ducts, deck and the tile.

Built from `cbtools.sim.ceiling.CellSpec` (the same numbers the pure-geometry code uses).
The static scene is one multibody whose links are the boxes, so one closest-points query
tells which box the tile is near. The tile follows tool0 while gripped (kinematic replay of
the joint trajectory) and becomes a free rigid body when released.
"""

from __future__ import annotations

import numpy as np

from cbtools.sim import ceiling as C
from cbtools.sim import robots

TILE_MASS = 4.0
"""kg, a 595 x 595 x 10 mm mineral-fibre tile."""


class CeilingWorld:
    """One pybullet DIRECT client holding robot + scene + tile; reusable across trials."""

    def __init__(self, cell: C.CellSpec, robot: str = "kr120"):
        from cbtools.sim.bullet import import_pybullet, robot_joints

        pb = import_pybullet()

        self.pb = pb
        self.cid = pb.connect(pb.DIRECT)
        pb.setGravity(0, 0, -9.81, physicsClientId=self.cid)
        pb.setTimeStep(1 / 240, physicsClientId=self.cid)
        self.robot_name = robot
        self.robot = pb.loadURDF(str(robots.urdf_path(robot)), useFixedBase=True,
                                 flags=pb.URDF_USE_SELF_COLLISION * 0, physicsClientId=self.cid)
        self.joints, self.tool = robot_joints(pb, self.robot, self.cid, robot)
        self.tile = None
        self.new_tile()
        self.scene = None
        self.cell = None
        self.set_cell(cell)

    def new_tile(self) -> None:
        """A fresh tile body (no contact history: every release starts from the same state)."""
        pb = self.pb
        if self.tile is not None:
            pb.removeBody(self.tile, physicsClientId=self.cid)
        half = (np.asarray(C.TILE_SIZE) / 2).tolist()
        self.tile = pb.createMultiBody(
            TILE_MASS, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=self.cid),
            pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.95, 0.95, 0.9, 1],
                                 physicsClientId=self.cid),
            physicsClientId=self.cid)
        pb.changeDynamics(self.tile, -1, lateralFriction=0.6, physicsClientId=self.cid)
        # robot links never collide with the tile (it is held by the gripper)
        for link in range(-1, pb.getNumJoints(self.robot, physicsClientId=self.cid)):
            pb.setCollisionFilterPair(self.robot, self.tile, link, -1, 0, physicsClientId=self.cid)

    def set_cell(self, cell: C.CellSpec) -> None:
        """(Re)build the static scene for `cell` (no-op when the boxes are unchanged)."""
        pb = self.pb
        if self.cell is not None and self.cell.boxes() == cell.boxes():
            self.cell = cell
            return
        if self.scene is not None:
            pb.removeBody(self.scene, physicsClientId=self.cid)
        self.cell = cell
        self.boxes = cell.boxes()
        shapes = [pb.createCollisionShape(pb.GEOM_BOX, halfExtents=b.half_extents.tolist(),
                                          physicsClientId=self.cid) for b in self.boxes]
        n = len(self.boxes)
        self.scene = pb.createMultiBody(
            0, -1, -1, [0, 0, 0], [0, 0, 0, 1],
            linkMasses=[0] * n, linkCollisionShapeIndices=shapes, linkVisualShapeIndices=[-1] * n,
            linkPositions=[b.center.tolist() for b in self.boxes], linkOrientations=[[0, 0, 0, 1]] * n,
            linkInertialFramePositions=[[0, 0, 0]] * n, linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
            linkParentIndices=[0] * n, linkJointTypes=[pb.JOINT_FIXED] * n, linkJointAxis=[[0, 0, 1]] * n,
            physicsClientId=self.cid)
        for link in range(n):
            pb.changeDynamics(self.scene, link, lateralFriction=0.6, physicsClientId=self.cid)
        for link in range(-1, pb.getNumJoints(self.robot, physicsClientId=self.cid)):
            for s in range(n):
                pb.setCollisionFilterPair(self.robot, self.scene, link, s, 0, physicsClientId=self.cid)

    def close(self) -> None:
        if self.cid is not None:
            self.pb.disconnect(self.cid)
            self.cid = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- robot ------------------------------------------------------------------------------
    def set_joints(self, q: np.ndarray) -> None:
        self.pb.resetJointStatesMultiDof(self.robot, self.joints, [[float(v)] for v in q],
                                         physicsClientId=self.cid)

    def tool_pose(self) -> np.ndarray:
        st = self.pb.getLinkState(self.robot, self.tool, computeForwardKinematics=True, physicsClientId=self.cid)
        return np.r_[st[4], st[5]]

    # -- tile -------------------------------------------------------------------------------
    def hold_tile(self) -> np.ndarray:
        """Put the gripped tile where tool0 holds it; returns the tile pose (7,)."""
        pose = C.tile_from_tool(self.tool_pose())
        self.place_tile(pose)
        return pose

    def place_tile(self, pose: np.ndarray) -> None:
        """Put the tile at `pose` (7,), at rest."""
        self.pb.resetBasePositionAndOrientation(self.tile, pose[:3].tolist(), pose[3:].tolist(),
                                                physicsClientId=self.cid)
        self.pb.resetBaseVelocity(self.tile, [0, 0, 0], [0, 0, 0], physicsClientId=self.cid)

    def tile_pose(self) -> np.ndarray:
        p, q = self.pb.getBasePositionAndOrientation(self.tile, physicsClientId=self.cid)
        return np.r_[p, q]

    def closest(self, within: float = 0.05) -> tuple[float, str]:
        """Smallest tile-to-scene distance (m, negative = penetration) within `within`, and the
        box it is to ("" and `within` if nothing is that close)."""
        pts = self.pb.getClosestPoints(self.tile, self.scene, within, physicsClientId=self.cid)
        if not pts:
            return within, ""
        best = min(pts, key=lambda c: c[8])
        return float(best[8]), self.boxes[best[4]].name


def settle(pose: np.ndarray, boxes, seconds: float = 0.75) -> np.ndarray:
    """Release the tile at `pose` (7,) among `boxes` and simulate `seconds`; its rest pose (7,).

    Runs in a fresh pybullet client holding only the boxes within 1 m of the tile, so the
    outcome depends on nothing but its inputs (no contact history, no body-id order)."""
    from cbtools.sim.bullet import import_pybullet

    pb = import_pybullet()

    cid = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        pb.setTimeStep(1 / 240, physicsClientId=cid)
        for b in boxes:
            if np.linalg.norm(b.center[:2] - pose[:2]) - np.linalg.norm(b.half_extents[:2]) > 1.0:
                continue
            body = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=b.half_extents.tolist(),
                                                                 physicsClientId=cid),
                                      basePosition=b.center.tolist(), physicsClientId=cid)
            pb.changeDynamics(body, -1, lateralFriction=0.6, physicsClientId=cid)
        half = (np.asarray(C.TILE_SIZE) / 2).tolist()
        tile = pb.createMultiBody(TILE_MASS, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half,
                                                                     physicsClientId=cid),
                                  basePosition=pose[:3].tolist(), baseOrientation=pose[3:7].tolist(),
                                  physicsClientId=cid)
        pb.changeDynamics(tile, -1, lateralFriction=0.6, physicsClientId=cid)
        for _ in range(int(seconds * 240)):
            pb.stepSimulation(physicsClientId=cid)
        p, q = pb.getBasePositionAndOrientation(tile, physicsClientId=cid)
        return np.r_[p, q]
    finally:
        pb.disconnect(cid)

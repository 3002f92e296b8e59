"""A pybullet world for one rig: renders RGB, metric depth and a per-link label image.

Rendering is pybullet's CPU TinyRenderer (``ER_TINY_RENDERER``), which is deterministic and
needs no display. One World per process; shards of a collection each build their own.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from cbtools.sim.bullet import import_pybullet
from cbtools.sim.camera import Pinhole, view_matrix
from cbtools.sim.excavator import (
    LABEL_CAMERA_ARM,
    LABEL_DISTRACTOR,
    LABEL_GROUND,
    LABEL_MOUND,
    LABEL_TRUCK,
    RIG_DIR,
    Rig,
)
from cbtools.sim.excavator_scene import Scene

PAINTED = {"excavator": ("excavator/upper", "excavator/boom", "excavator/stick"),
           "kuka-bucket": ("kr120/link_1", "kr120/link_2", "kr120/link_3", "kr120/link_4")}
"""Links whose colour domain randomisation repaints."""


class World:
    """The rig, its ground and the run's scene in one pybullet DIRECT connection."""

    def __init__(self, rig: Rig, cam: Pinhole):
        p = import_pybullet()
        self.p, self.rig, self.cam = p, rig, cam
        self.cid = p.connect(p.DIRECT)
        self._tmp = tempfile.TemporaryDirectory(prefix="cbtools-tex-")
        self._labels: dict[int, int] = {}
        half = 60.0 if rig.name == "excavator" else 15.0
        self.ground = self._body(p.createVisualShape(p.GEOM_BOX, halfExtents=[half, half, 0.05],
                                                     physicsClientId=self.cid), (0, 0, -0.05))
        self._label(self.ground, -1, LABEL_GROUND)
        self.machine = p.loadURDF(str(rig.machine.tree.path), useFixedBase=True, physicsClientId=self.cid)
        self._link_index = self._links(self.machine, rig.machine.prefix)
        for i, name in enumerate(rig.links):
            if name in self._link_index:
                self._label(self.machine, self._link_index[name], i + 1)
        self.tool = None
        if rig.tool is not None:
            self.tool = p.loadURDF(str(rig.tool.urdf), useFixedBase=True, physicsClientId=self.cid)
            self._label(self.tool, -1, rig.links.index(rig.tool.frame) + 1)
        self.cam_arm = None
        if rig.camera_arm is not None:
            b = rig.camera_arm.base
            self.cam_arm = p.loadURDF(str(rig.camera_arm.tree.path), b[:3, 3].tolist(), self._quat(b),
                                      useFixedBase=True, physicsClientId=self.cid)
            for idx in self._links(self.cam_arm, "").values():
                self._label(self.cam_arm, idx, LABEL_CAMERA_ARM)
        self.truck = None
        if rig.name == "excavator":
            self.truck = p.loadURDF(str(RIG_DIR / "truck.urdf"), [0, 0, -50], useFixedBase=True,
                                    physicsClientId=self.cid)
            self._label(self.truck, -1, LABEL_TRUCK)
        self._scene_bodies: list[int] = []
        self._light: dict = {}

    # -- setup helpers --------------------------------------------------------------------
    def _body(self, visual: int, pos, orn=(0, 0, 0, 1)) -> int:
        return self.p.createMultiBody(0, -1, visual, list(pos), list(orn), physicsClientId=self.cid)

    @staticmethod
    def _quat(T: np.ndarray) -> list[float]:
        from scipy.spatial.transform import Rotation
        return Rotation.from_matrix(T[:3, :3]).as_quat().tolist()  # x, y, z, w

    def _links(self, body: int, prefix: str) -> dict[str, int]:
        p = self.p
        out = {prefix + p.getBodyInfo(body, physicsClientId=self.cid)[0].decode(): -1}
        for j in range(p.getNumJoints(body, physicsClientId=self.cid)):
            info = p.getJointInfo(body, j, physicsClientId=self.cid)
            out[prefix + info[12].decode()] = j
        return out

    def _label(self, body: int, link: int, label: int) -> None:
        # Segmentation value with ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX: body + (link+1) << 24.
        self._labels[body + ((link + 1) << 24)] = label

    # -- per run ----------------------------------------------------------------------------
    def set_scene(self, scene: Scene) -> None:
        """Replace the previous run's scene (mounds, distractors, truck, colours, light)."""
        p, cid = self.p, self.cid
        for b in self._scene_bodies:
            p.removeBody(b, physicsClientId=cid)
            self._labels = {k: v for k, v in self._labels.items() if (k & 0xFFFFFF) != b}
        self._scene_bodies = []
        for x, y, z, r in scene.mounds:
            vis = p.createVisualShape(p.GEOM_SPHERE, radius=r, rgbaColor=[0.45, 0.34, 0.22, 1],
                                      physicsClientId=cid)
            b = self._body(vis, (x, y, z))
            self._scene_bodies.append(b)
            self._label(b, -1, LABEL_MOUND)
        for kind, size, pos, rgba in scene.distractors:
            if kind == "box":
                vis = p.createVisualShape(p.GEOM_BOX, halfExtents=list(size), rgbaColor=list(rgba),
                                          physicsClientId=cid)
            else:
                vis = p.createVisualShape(p.GEOM_CYLINDER, radius=size[0], length=2 * size[1],
                                          rgbaColor=list(rgba), physicsClientId=cid)
            b = self._body(vis, pos)
            self._scene_bodies.append(b)
            self._label(b, -1, LABEL_DISTRACTOR)
        if self.truck is not None:
            x, y, yaw = scene.truck if scene.truck is not None else (0.0, 0.0, 0.0)
            z = 0.0 if scene.truck is not None else -50.0
            p.resetBasePositionAndOrientation(self.truck, [x, y, z], [0, 0, np.sin(yaw / 2), np.cos(yaw / 2)],
                                              physicsClientId=cid)
        if scene.machine_rgba is not None:  # repaints whole links (pybullet has no per-shape colour)
            for name in PAINTED[self.rig.name]:
                p.changeVisualShape(self.machine, self._link_index[name],
                                    rgbaColor=list(scene.machine_rgba), physicsClientId=cid)
        p.changeVisualShape(self.ground, -1, rgbaColor=list(scene.ground_rgba), physicsClientId=cid)
        if scene.ground_texture_seed is not None:
            p.changeVisualShape(self.ground, -1, textureUniqueId=self._texture(scene.ground_texture_seed),
                                physicsClientId=cid)
        if self.cam_arm is not None and scene.cam_arm_joints is not None:
            for j in range(p.getNumJoints(self.cam_arm, physicsClientId=cid)):
                name = p.getJointInfo(self.cam_arm, j, physicsClientId=cid)[1].decode()
                if name in scene.cam_arm_joints:
                    p.resetJointState(self.cam_arm, j, scene.cam_arm_joints[name], physicsClientId=cid)
        self._light = dict(scene.light)

    def _texture(self, seed: int) -> int:
        from PIL import Image

        rng = np.random.default_rng(seed)
        base = rng.uniform(0.3, 0.7, (16, 16, 1)) * rng.uniform(0.6, 1.0, (1, 1, 3))
        img = np.kron(base, np.ones((8, 8, 1))) + rng.normal(0, 0.05, (128, 128, 3))
        path = Path(self._tmp.name) / f"soil_{seed}.png"
        Image.fromarray((np.clip(img, 0, 1) * 255).astype(np.uint8)).save(path)
        return self.p.loadTexture(str(path), physicsClientId=self.cid)

    # -- per frame ------------------------------------------------------------------------
    def set_joints(self, joints: dict[str, float], frames: dict[str, np.ndarray] | None = None) -> None:
        """Pose the machine; ``frames`` (world_T_frame (4, 4)) places the tool if there is one."""
        p = self.p
        for j in range(p.getNumJoints(self.machine, physicsClientId=self.cid)):
            name = p.getJointInfo(self.machine, j, physicsClientId=self.cid)[1].decode()
            if name in joints:
                p.resetJointState(self.machine, j, float(joints[name]), physicsClientId=self.cid)
        if self.tool is not None and frames is not None:
            T = frames[self.rig.tool.frame]
            p.resetBasePositionAndOrientation(self.tool, T[:3, 3].tolist(), self._quat(T),
                                              physicsClientId=self.cid)

    def render(self, world_T_optical: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rgb (H, W, 3) uint8, depth (H, W) float32 m along optical z, 0 = nothing,
        labels (H, W) uint8: 0 background, 1..N machine links, 100+ scene objects)."""
        p, cam = self.p, self.cam
        _, _, rgba, zbuf, seg = p.getCameraImage(
            cam.width, cam.height, view_matrix(world_T_optical), cam.gl_projection(),
            renderer=p.ER_TINY_RENDERER, flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
            physicsClientId=self.cid, **self._light)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[:, :, :3].copy()
        seg = np.asarray(seg, dtype=np.int64).reshape(cam.height, cam.width)
        keys = np.array(sorted(self._labels), dtype=np.int64)
        vals = np.array([self._labels[k] for k in keys], dtype=np.uint8)
        i = np.clip(np.searchsorted(keys, seg), 0, len(keys) - 1)
        labels = np.where(keys[i] == seg, vals[i], 0).astype(np.uint8)
        depth = cam.linear_depth(np.asarray(zbuf).reshape(cam.height, cam.width)).astype(np.float32)
        depth[(seg < 0) | (depth >= cam.far * 0.999)] = 0.0
        return rgb, depth, labels

    def close(self) -> None:
        self.p.disconnect(physicsClientId=self.cid)
        self._tmp.cleanup()

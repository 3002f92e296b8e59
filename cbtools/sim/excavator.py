"""The two pose-dataset rigs: kinematics, keypoints, IMU mounts and arm poses (no pybullet).

* ``excavator``   — a 20-t class hydraulic excavator (``excavator/excavator.urdf``, dimensions
  documented there) on a site with soil mounds and a dump truck that can occlude it.
* ``kuka-bucket`` — the lab rig of §2.5.1: a KUKA KR120 playing the excavator (A1 swing,
  A2 boom, A3 stick, A5 bucket; A4 and A6 held at 0 so the bucket profile stays perpendicular
  to the ground) with a bucket on its flange, and a camera on a second KR120.

Frame names: machine links carry a prefix (``excavator/boom``, ``kr120/link_2``, camera arm
``cam_arm/link_3``); keypoint frames are the bare keypoint names (``cabin``, ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cbtools.sim.excavator_fk import UrdfTree

RIG_DIR = Path(__file__).resolve().parent / "excavator"
MACHINES = ("excavator", "kuka-bucket")
KEYPOINTS = ("cabin", "boom_stick", "stick_bucket", "bucket_tip")
IMU_BODIES = ("cabin", "boom", "stick", "bucket")
CAMERA_MODES = {"excavator": ("stationary", "drone45", "drone70", "drone90"),
                "kuka-bucket": ("arm",)}
"""Camera placements per machine: stationary tripod, drones at 45/70/90 deg, lab camera arm."""
WORLD = "world"

# Segmentation label ids (mono8): machine links are 1..N in Rig.links order.
LABEL_BACKGROUND = 0
LABEL_GROUND = 100
LABEL_MOUND = 101
LABEL_TRUCK = 102
LABEL_DISTRACTOR = 103
LABEL_CAMERA_ARM = 104
SCENE_LABELS = {LABEL_BACKGROUND: "background", LABEL_GROUND: "ground", LABEL_MOUND: "mound",
                LABEL_TRUCK: "truck", LABEL_DISTRACTOR: "distractor",
                LABEL_CAMERA_ARM: "camera_arm"}


@dataclass(frozen=True)
class Keypoint:
    name: str
    link: str
    """Frame the keypoint is fixed to."""
    offset: tuple[float, float, float]
    """Keypoint position in that frame, m."""
    owners: tuple[str, ...]
    """Links whose pixels at the keypoint count as the keypoint itself (it lies inside them)."""
    radius: float
    """How far (m) in front of the keypoint its owners' surface may lie and still show it:
    about the links' half thickness at the joint, with room for oblique views."""


@dataclass(frozen=True)
class Chain:
    """One URDF instance placed in the world; frame names are prefix + URDF link name."""

    prefix: str
    tree: UrdfTree
    base: np.ndarray = field(default_factory=lambda: np.eye(4))

    def fk(self, q: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {self.prefix + k: v for k, v in self.tree.fk(q, self.base).items()}

    def parents(self) -> dict[str, str]:
        out = {self.prefix + self.tree.root: WORLD}
        out.update({self.prefix + j.child: self.prefix + j.parent for j in self.tree.joints})
        return out


@dataclass(frozen=True)
class Tool:
    """A rigid body (its own URDF) bolted to a machine frame."""

    urdf: Path
    frame: str
    parent: str
    parent_T_tool: np.ndarray


class Rig:
    """Kinematics of one machine rig; ``joint_angles`` maps semantic angles to URDF joints."""

    def __init__(self, name: str, machine: Chain, drive: tuple[str, str, str, str],
                 fixed: dict[str, float], keypoints: tuple[Keypoint, ...],
                 imu_frames: dict[str, str], poses: dict[str, tuple[float, float, float]],
                 tool: Tool | None = None, camera_arm: Chain | None = None,
                 camera_mount: np.ndarray | None = None):
        self.name, self.machine, self.drive, self.fixed = name, machine, drive, fixed
        self.keypoints, self.imu_frames, self.poses = keypoints, imu_frames, poses
        self.tool, self.camera_arm, self.camera_mount = tool, camera_arm, camera_mount
        self.links: tuple[str, ...] = tuple(machine.parents()) + ((tool.frame,) if tool else ())
        """Machine frames with geometry; segmentation label of links[i] is i + 1."""
        self._calibrate()

    # -- kinematics ---------------------------------------------------------------------
    def fk(self, joints: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """world_T_frame (N, 4, 4) for every machine link, the tool and every keypoint."""
        frames = self.machine.fk(joints)
        if self.tool is not None:
            frames[self.tool.frame] = frames[self.tool.parent] @ self.tool.parent_T_tool
        for kp in self.keypoints:
            off = np.eye(4)
            off[:3, 3] = kp.offset
            frames[kp.name] = frames[kp.link] @ off
        return frames

    def parents(self) -> dict[str, str]:
        """TF tree of fk()'s frames: child -> parent."""
        out = self.machine.parents()
        if self.tool is not None:
            out[self.tool.frame] = self.tool.parent
        out.update({kp.name: kp.link for kp in self.keypoints})
        return out

    def keypoint_positions(self, joints: dict[str, np.ndarray]) -> np.ndarray:
        """(N, K, 3) keypoint positions in the world, KEYPOINTS order."""
        frames = self.fk(joints)
        return np.stack([frames[k][:, :3, 3] for k in KEYPOINTS], axis=1)

    def _elevations(self, q: dict[str, np.ndarray]) -> np.ndarray:
        """(N, 4): arm azimuth and the elevations of the boom, stick and bucket vectors."""
        p = self.keypoint_positions(q)
        d = np.diff(p, axis=1)                          # boom, stick, bucket vectors
        reach = p[:, 3] - p[:, 0]
        az = np.arctan2(reach[:, 1], reach[:, 0])
        fwd = np.stack([np.cos(az), np.sin(az)], axis=1)
        horiz = np.einsum("nkj,nj->nk", d[:, :, :2], fwd)
        return np.column_stack([az, np.arctan2(d[:, :, 2], horiz)])

    def _calibrate(self) -> None:
        # Semantic angles are affine in the driven joints (parallel pitch axes, one swing
        # axis): e = e0 + M q. Measure e0 and M by finite differences at a mid pose.
        q0 = {j: np.array([0.5 * (self._lim(j)[0] + self._lim(j)[1])]) if np.isfinite(
            self._lim(j)).all() else np.array([0.0]) for j in self.drive}
        q0.update({k: np.array([v]) for k, v in self.fixed.items()})
        e_ref = self._elevations(q0)[0]
        M = np.zeros((4, 4))
        for i, j in enumerate(self.drive):
            q = dict(q0)
            q[j] = q0[j] + 1e-4
            M[:, i] = np.angle(np.exp(1j * (self._elevations(q)[0] - e_ref))) / 1e-4
        self._M = M
        self._q_ref = np.array([q0[j][0] for j in self.drive])
        self._e_ref = e_ref

    def _lim(self, joint: str) -> np.ndarray:
        j = self.machine.tree.joint(joint)
        return np.array([j.lower, j.upper])

    def joint_angles(self, semantic: np.ndarray) -> dict[str, np.ndarray]:
        """Semantic (N, 4) (swing, boom, stick, bucket; see excavator_tasks) -> URDF joints.

        Driven joints are clipped to their URDF limits; held joints get their fixed values.
        """
        s = np.atleast_2d(semantic)
        de = s - self._e_ref[None]
        de[:, 0] = np.angle(np.exp(1j * de[:, 0]))
        q = self._q_ref[None] + np.linalg.solve(self._M, de.T).T
        out = {}
        for i, j in enumerate(self.drive):
            lo, hi = self._lim(j)
            out[j] = np.clip(q[:, i], lo, hi)
        out.update({k: np.full(len(s), v) for k, v in self.fixed.items()})
        return out


def _T(xyz=(0.0, 0.0, 0.0), yaw: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = xyz
    return T


def _excavator() -> Rig:
    tree = UrdfTree(RIG_DIR / "excavator.urdf")
    p = "excavator/"
    kps = (Keypoint("cabin", p + "boom", (0.0, 0.0, 0.0), (p + "boom", p + "upper"), 1.3),
           Keypoint("boom_stick", p + "stick", (0.0, 0.0, 0.0), (p + "boom", p + "stick"), 0.8),
           Keypoint("stick_bucket", p + "bucket", (0.0, 0.0, 0.0), (p + "stick", p + "bucket"), 0.8),
           Keypoint("bucket_tip", p + "bucket", (1.45, 0.0, 0.0), (p + "bucket",), 0.7))
    poses = {"carry": (0.85, -1.2, -2.7), "dig_start": (0.2, -0.8, -1.1),
             "dig_end": (0.35, -1.75, -2.9), "dump": (0.8, -0.6, -1.2)}
    return Rig("excavator", Chain("", tree), ("swing", "boom", "stick", "bucket"), {}, kps,
               {"cabin": p + "upper", "boom": p + "boom", "stick": p + "stick",
                "bucket": p + "bucket"}, poses)


def kuka_camera_mount() -> np.ndarray:
    """tool0_T_camera_link of the lab camera: 8 cm out of the flange, looking along tool z."""
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    T[:3, 3] = (0.0, 0.0, 0.08)
    return T


def _kuka_bucket() -> Rig:
    from cbtools.sim.robots import urdf_path

    tree = UrdfTree(urdf_path("kr120"))
    p = "kr120/"
    kps = (Keypoint("cabin", p + "link_2", (0.0, 0.0, 0.0), (p + "link_1", p + "link_2"), 0.45),
           Keypoint("boom_stick", p + "link_3", (0.0, 0.0, 0.0), (p + "link_2", p + "link_3"), 0.45),
           Keypoint("stick_bucket", p + "link_5", (0.0, 0.0, 0.0),
                    (p + "link_4", p + "link_5", p + "link_6", "bucket"), 0.3),
           Keypoint("bucket_tip", "bucket", (0.10, 0.0, 0.40), ("bucket",), 0.2))
    poses = {"carry": (1.1, -0.4, -2.3), "dig_start": (0.9, -0.55, -1.2),
             "dig_end": (1.2, -1.0, -2.5), "dump": (1.3, -0.1, -1.0)}
    tool = Tool(RIG_DIR / "kuka_bucket.urdf", "bucket", p + "tool0", np.eye(4))
    cam_arm = Chain("cam_arm/", tree, _T((5.4, -0.4, 0.0), np.pi))
    return Rig("kuka-bucket", Chain(p, tree), ("A1", "A2", "A3", "A5"), {"A4": 0.0, "A6": 0.0},
               kps, {"cabin": p + "link_1", "boom": p + "link_2", "stick": p + "link_3",
                     "bucket": "bucket"}, poses, tool=tool, camera_arm=cam_arm,
               camera_mount=kuka_camera_mount())


def make_rig(machine: str) -> Rig:
    """The rig called ``machine`` (one of MACHINES); ValueError for any other name."""
    if machine == "excavator":
        return _excavator()
    if machine == "kuka-bucket":
        return _kuka_bucket()
    raise ValueError(f"unknown machine '{machine}'; known machines: {', '.join(MACHINES)}")

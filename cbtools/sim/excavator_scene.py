"""What changes between runs of a rig: the scene (truck, mounds, distractors, colours, light)
and the camera pose (stationary / drone 45-70-90 deg on site, the second arm in the lab).

Everything is drawn from a numpy Generator, so a run is fixed by its seed. No pybullet here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cbtools.sim.camera import Pinhole, link_to_optical, pose_from_campose, project
from cbtools.sim.excavator import Rig


@dataclass(frozen=True)
class Scene:
    truck: tuple[float, float, float] | None
    """Truck (x, y, yaw) on the ground, m and rad; None: no truck."""
    mounds: tuple[tuple[float, float, float, float], ...]
    """Soil mounds as spheres (x, y, z_centre, radius) m, mostly buried."""
    distractors: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float],
                             tuple[float, float, float, float]], ...]
    """(box|cylinder, size (half extents | radius, half length, 0), position, rgba)."""
    machine_rgba: tuple[float, float, float, float] | None
    """Paint of the machine; None keeps the URDF colours."""
    ground_rgba: tuple[float, float, float, float]
    ground_texture_seed: int | None
    """Seed of a procedural soil texture; None: plain ground."""
    light: dict
    """Keyword arguments for pybullet getCameraImage's lighting."""
    cam_arm_joints: dict[str, float] | None = None
    """Lab camera arm joint angles (rad); None: no camera arm."""


DEFAULT_LIGHT = {"lightDirection": [0.4, -0.3, 1.0], "lightColor": [1.0, 1.0, 1.0],
                 "lightAmbientCoeff": 0.55, "lightDiffuseCoeff": 0.45,
                 "lightSpecularCoeff": 0.05}


def sample_scene(rig: Rig, rng: np.random.Generator, randomize: bool, dig_az: float,
                 dump_az: float) -> Scene:
    """The scene of one run; with ``randomize`` lighting, colours, texture, distractors vary."""
    site = rig.name == "excavator"
    truck = None
    mounds: list[tuple[float, float, float, float]] = []
    if site:
        # Truck bed under the dump point (about 7 m out along dump_az), parked tangentially.
        d = rng.uniform(6.6, 7.4)
        bed = np.array([np.cos(dump_az), np.sin(dump_az)]) * d
        yaw = dump_az + np.pi / 2 + rng.uniform(-0.15, 0.15)
        centre = bed + 1.0 * np.array([np.cos(yaw), np.sin(yaw)])  # bed sits 1 m behind centre
        truck = (float(centre[0]), float(centre[1]), float(yaw))
        for _ in range(int(rng.integers(3, 7))):
            for _try in range(20):
                az, r = rng.uniform(0, 2 * np.pi), rng.uniform(8.5, 20.0)
                x, y = r * np.cos(az), r * np.sin(az)
                if np.hypot(x - centre[0], y - centre[1]) > 6.0:
                    break
            rad = rng.uniform(1.5, 3.5)
            mounds.append((float(x), float(y), float(-rad * rng.uniform(0.55, 0.8)), float(rad)))
        # The dig spot is a mound the bucket digs into.
        rad = rng.uniform(1.6, 2.2)
        mounds.append((float(8.0 * np.cos(dig_az)), float(8.0 * np.sin(dig_az)), -rad * 0.75, rad))
    ground = (0.50, 0.42, 0.33, 1.0) if site else (0.62, 0.62, 0.60, 1.0)
    if not randomize:
        return Scene(truck, tuple(mounds), (), None, ground, None, dict(DEFAULT_LIGHT))
    distractors = []
    for _ in range(int(rng.integers(2, 7))):
        az, r = rng.uniform(0, 2 * np.pi), rng.uniform(4.0, 14.0) if site else rng.uniform(2.8, 5.0)
        s = rng.uniform(0.2, 1.2) if site else rng.uniform(0.1, 0.4)
        kind = str(rng.choice(["box", "cylinder"]))
        size = ((s, s * rng.uniform(0.5, 1.5), s * rng.uniform(0.5, 2.0)) if kind == "box"
                else (s, s * rng.uniform(1, 3), 0.0))
        z = size[2] if kind == "box" else size[1]
        distractors.append((kind, tuple(float(v) for v in size),
                            (float(r * np.cos(az)), float(r * np.sin(az)), float(z)),
                            tuple(float(v) for v in (*rng.uniform(0.1, 0.9, 3), 1.0))))
    el, laz = rng.uniform(0.3, 1.5), rng.uniform(0, 2 * np.pi)
    light = {"lightDirection": [float(np.cos(el) * np.cos(laz)), float(np.cos(el) * np.sin(laz)), float(np.sin(el))],
             "lightColor": [float(v) for v in rng.uniform(0.75, 1.0, 3)],
             "lightAmbientCoeff": float(rng.uniform(0.35, 0.7)),
             "lightDiffuseCoeff": float(rng.uniform(0.3, 0.6)),
             "lightSpecularCoeff": float(rng.uniform(0.0, 0.2))}
    paints = [(0.95, 0.72, 0.05), (1.0, 0.45, 0.0), (0.85, 0.15, 0.1), (0.2, 0.55, 0.25), (0.9, 0.9, 0.85)]
    paint = paints[int(rng.integers(len(paints)))]
    ground = tuple(float(v) for v in (*np.clip(np.array(ground[:3]) + rng.uniform(-0.12, 0.12, 3), 0, 1), 1.0))
    return Scene(truck, tuple(mounds), tuple(distractors), (*paint, 1.0), ground,
                 int(rng.integers(2 ** 31)), light)


def keypoints_in_view(cam: Pinhole, world_T_optical: np.ndarray, kp_world: np.ndarray) -> np.ndarray:
    """(N, K) bool: keypoint in front of the camera and inside the image. kp_world (N, K, 3)."""
    opt_T_world = np.linalg.inv(world_T_optical)
    pts = kp_world.reshape(-1, 3) @ opt_T_world[:3, :3].T + opt_T_world[:3, 3]
    uv, z = project(cam.P, pts)
    inside = (z > cam.near) & (uv[:, 0] >= 0) & (uv[:, 0] <= cam.width - 1) & \
             (uv[:, 1] >= 0) & (uv[:, 1] <= cam.height - 1)
    return inside.reshape(kp_world.shape[:2])


def _look(eye: np.ndarray, target: np.ndarray, roll: float, yaw_if_vertical: float) -> np.ndarray:
    d = target - eye
    h = np.hypot(d[0], d[1])
    yaw = float(np.arctan2(d[1], d[0])) if h > 1e-6 else yaw_if_vertical
    pitch = float(np.arctan2(-d[2], h))
    return pose_from_campose((*eye, yaw, pitch, roll))


def _site_pose(mode: str, rng: np.random.Generator, target: np.ndarray) -> np.ndarray:
    az = rng.uniform(0, 2 * np.pi)
    aim = target + rng.uniform(-0.8, 0.8, 3)
    if mode == "stationary":
        d = rng.uniform(14.0, 22.0)
        eye = np.array([target[0] + d * np.cos(az), target[1] + d * np.sin(az), rng.uniform(1.5, 3.0)])
        return _look(eye, aim, rng.uniform(-0.03, 0.03), az)
    elev = np.radians(float(mode.removeprefix("drone")))
    d = rng.uniform(17.0, 24.0)
    eye = target + d * np.array([np.cos(elev) * np.cos(az), np.cos(elev) * np.sin(az), np.sin(elev)])
    return _look(eye, aim, rng.uniform(-0.05, 0.05), az + np.pi)


def _arm_pose(rig: Rig, rng: np.random.Generator, target: np.ndarray):
    """Camera on the second arm: sample a reachable look-at pose, solve IK, use what FK gives."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    arm = rig.camera_arm
    names = arm.tree.movable
    lo = np.array([arm.tree.joint(n).lower for n in names])
    hi = np.array([arm.tree.joint(n).upper for n in names])
    base = arm.base
    a, r, h = rng.uniform(-0.7, 0.7), rng.uniform(1.2, 2.1), rng.uniform(0.7, 2.3)
    eye = base[:3, :3] @ np.array([r * np.cos(a), r * np.sin(a), h]) + base[:3, 3]
    want = _look(eye, target + rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.15, 0.15), 0.0)
    want_tool = want @ np.linalg.inv(rig.camera_mount)
    tool = arm.prefix + "tool0"

    def residual(q):
        T = arm.fk({n: np.array([v]) for n, v in zip(names, q)})[tool][0]
        rot = Rotation.from_matrix(want_tool[:3, :3].T @ T[:3, :3]).as_rotvec()
        return np.concatenate([T[:3, 3] - want_tool[:3, 3], 0.5 * rot])

    home = np.clip(np.array([0.0, -np.pi / 2, np.pi / 2, 0.0, 0.0, 0.0])[:len(names)], lo, hi)
    for start in [home] + [rng.uniform(lo * 0.5, hi * 0.5) for _ in range(3)]:
        sol = least_squares(residual, np.clip(start, lo + 1e-6, hi - 1e-6), bounds=(lo, hi),
                            xtol=1e-12, ftol=1e-12)
        if np.max(np.abs(sol.fun)) < 1e-4:
            q = {n: float(v) for n, v in zip(names, sol.x)}
            T = arm.fk({n: np.array([v]) for n, v in q.items()})[tool][0] @ rig.camera_mount
            return T, q
    return None, None


def sample_camera(rig: Rig, mode: str, rng: np.random.Generator, cam: Pinhole,
                  kp_world: np.ndarray, tries: int = 200):
    """A camera pose seeing the machine: world_T_camera_link (4, 4) and camera-arm joints.

    kp_world : (N, K, 3) keypoints at the run's triggers. Accepted when every trigger shows
    at least 3 of the K keypoints inside the image.
    """
    target = kp_world.reshape(-1, 3).mean(axis=0)
    for _ in range(tries):
        if mode == "arm":
            T, q = _arm_pose(rig, rng, target)
            if T is None:
                continue
        else:
            T, q = _site_pose(mode, rng, target), None
        seen = keypoints_in_view(cam, link_to_optical(T), kp_world)
        if (seen.sum(axis=1) >= min(3, kp_world.shape[1])).all():
            return T, q
    raise RuntimeError(f"no {mode} camera pose seeing the {rig.name} in {tries} tries")

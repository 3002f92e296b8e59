"""Camera model: ROS optical convention, K/P, and the pybullet rendering it describes."""

import numpy as np
import pytest

from cbtools.sim.camera import (
    Pinhole,
    campose_from_pose,
    link_to_optical,
    look_at,
    pose_from_campose,
    project,
    view_matrix,
)


def test_optical_axes_follow_rep103():
    T = link_to_optical(np.eye(4))  # camera_link = world: x forward, y left, z up
    R = T[:3, :3]
    assert np.allclose(R[:, 2], [1, 0, 0])   # optical z = forward
    assert np.allclose(R[:, 0], [0, -1, 0])  # optical x = right
    assert np.allclose(R[:, 1], [0, 0, -1])  # optical y = down


def test_principal_point_and_projection():
    cam = Pinhole(64, 48, vfov_deg=60.0)
    assert cam.K[0, 2] == pytest.approx(32.0) and cam.K[1, 2] == pytest.approx(23.0)  # TinyRenderer
    assert cam.fy == pytest.approx(24.0 / np.tan(np.radians(30.0)))
    uv, z = project(cam.P, np.array([[0.0, 0.0, 5.0], [1.0, -1.0, 2.0], [0.0, 0.0, -1.0]]))
    assert np.allclose(uv[0], [32.0, 23.0])
    assert np.allclose(uv[1], [32.0 + cam.fx / 2, 23.0 - cam.fy / 2])
    assert np.isnan(uv[2]).all() and z[2] < 0


def test_gl_matrices_match_pybullet():
    import pybullet as p

    cam = Pinhole(80, 60, vfov_deg=45.0, near=0.2, far=40.0)
    assert np.allclose(cam.gl_projection(), p.computeProjectionMatrixFOV(45.0, 80 / 60, 0.2, 40.0), atol=1e-6)
    eye, target = np.array([4.0, -3.0, 2.0]), np.array([0.5, 0.2, 1.0])
    ours = view_matrix(link_to_optical(look_at(eye, target)))
    theirs = p.computeViewMatrix(eye.tolist(), target.tolist(), [0, 0, 1])
    assert np.allclose(ours, theirs, atol=1e-6)


@pytest.mark.parametrize("campose", [(0.3, -0.2, 0.1, 0.0, 0.0, 0.0), (1.0, 2.0, 3.0, 0.4, 0.7, -0.2),
                                     (0, 0, 20, 1.0, np.pi / 2 - 1e-6, 0.0)])
def test_campose_round_trip(campose):
    back = campose_from_pose(pose_from_campose(campose))
    assert np.allclose(pose_from_campose(back), pose_from_campose(campose), atol=1e-9)


@pytest.mark.parametrize("size", [64, 97])
def test_rendered_sphere_centre_matches_K(size):
    """The segmentation centroids of spheres land where CameraInfo K says (< 0.5 px)."""
    import pybullet as p

    cam = Pinhole(size, size, vfov_deg=50.0)
    cid = p.connect(p.DIRECT)
    try:
        world_T_opt = link_to_optical(look_at([-6.0, 0.5, 1.0], [0.0, 0.0, 0.8]))
        rng = np.random.default_rng(size)
        grid = np.array([(x, y, z) for y in (-1.5, -0.5, 0.5, 1.5) for x, z in ((0.0, 0.1), (0.4, 1.5))])
        centres = grid + rng.uniform(-0.1, 0.1, grid.shape)  # sub-pixel positions vary
        bodies = [p.createMultiBody(0, -1, p.createVisualShape(p.GEOM_SPHERE, radius=0.3, physicsClientId=cid),
                                    c.tolist(), physicsClientId=cid) for c in centres]
        *_, seg = p.getCameraImage(cam.width, cam.height, view_matrix(world_T_opt), cam.gl_projection(),
                                   renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
        seg = np.asarray(seg).reshape(cam.height, cam.width)
        opt_T_world = np.linalg.inv(world_T_opt)
        uv, _ = project(cam.P, centres @ opt_T_world[:3, :3].T + opt_T_world[:3, 3])
        err = []
        for b, (u, v) in zip(bodies, uv):
            rows, cols = np.nonzero(seg == b)
            assert len(rows) > 10
            err.append((cols.mean() - u, rows.mean() - v))
        err = np.array(err)
        assert np.abs(err).max() < 0.5
        assert np.abs(err.mean(axis=0)).max() < 0.2  # no systematic half-pixel shift
    finally:
        p.disconnect(cid)

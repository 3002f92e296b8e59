"""Algorithm 4: bounding-box collision check and refinement with one more demonstration."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cbtools.lfd.gc.gc import build_gc
from cbtools.lfd.reproduce.refine import boxes_array, check_collision, obb_aabb_overlap, refine
from cbtools.lfd.reproduce.reproduce import reproduce
from cbtools.sim import ceiling as C

from lfd_synth import tube_demos


def test_obb_test_matches_ceiling_separating_axes():
    rng = np.random.default_rng(0)
    cell = C.site(C.DEMO_TARGETS[1])
    boxes = cell.bars()[:6] + (cell.deck(),)
    centre = C.cell_center(*cell.target)
    poses = np.hstack([centre + rng.normal(0, 0.25, (400, 3)) * [1, 1, 0.1],
                       Rotation.random(400, random_state=1).as_quat()])
    want = C.tile_overlaps(poses, boxes, margin=0.002)
    got = obb_aabb_overlap(poses, C.TILE_SIZE, boxes_array(boxes), margin=0.002)
    assert got.any() and not got.all()
    assert np.array_equal(got, want)


def test_obb_rotated_box_misses_where_its_aabb_would_hit():
    # A 0.6 m square yawed 45 deg reaches 0.42 m along x (its corner), square on only 0.3 m.
    box = np.array([[[0.39, -0.01, -0.01], [0.41, 0.01, 0.01]]])
    yawed = np.r_[0, 0, 0, Rotation.from_euler("z", 45, degrees=True).as_quat()]
    square = np.r_[0, 0, 0, 0, 0, 0, 1.0]
    assert obb_aabb_overlap(yawed, (0.6, 0.6, 0.01), box)[0, 0]
    assert not obb_aabb_overlap(square, (0.6, 0.6, 0.01), box)[0, 0]
    # Its AABB would also cover a box off the corner, in the empty triangle; the OBB does not.
    corner = np.array([[[0.3, 0.3, -0.01], [0.32, 0.32, 0.01]]])
    assert not obb_aabb_overlap(yawed, (0.6, 0.6, 0.01), corner)[0, 0]


@pytest.fixture()
def tube():
    return build_gc(tube_demos(m=6, n=200, radius=0.05), object_size=(0.1, 0.1, 0.01))


def test_tube_collision_and_object_collision(tube):
    inside = np.array([[[0.03, -0.01, 0.4], [0.2, 0.01, 0.45]]])  # reaches into the tube wall
    c = check_collision(tube, inside)
    assert c.collides and c.kind == "tube" and c.box == 0
    beside = np.array([[[0.09, -0.01, 0.4], [0.2, 0.01, 0.45]]])  # outside the tube, near the object
    traj = reproduce(tube, tube.directrix[0], method="gc")
    assert not check_collision(tube, beside, traj).collides  # a 0.1 m object misses it
    c = check_collision(tube, beside, traj, object_size=(0.3, 0.3, 0.01))
    assert c.collides and c.kind == "object" and 0.39 < traj[c.index, 2] < 0.46
    far = np.array([[[0.5, 0.5, 0.4], [0.6, 0.6, 0.45]]])
    assert not check_collision(tube, far, traj).collides


def test_landing_on_the_plane_is_not_a_collision():
    down = tube_demos(m=6, n=200, radius=0.05)[:, ::-1].copy()  # lowered from z = 1 onto z = 0
    tube = build_gc(down, object_size=(0.1, 0.1, 0.01))
    end = tube.directrix[-1]
    # A shelf whose top is 3 mm under the object's centre: the 10 mm object sinks 2 mm in.
    shelf = np.array([[end - [0.2, 0.2, 0.02], end + [0.2, 0.2, -0.003]]])
    traj = reproduce(tube, tube.directrix[0], method="gco")
    assert not check_collision(tube, shelf, traj).collides  # level over the target: placement
    wall = shelf + [0.0, 0.0, 0.25]  # the same box higher up crosses the motion itself
    assert check_collision(tube, wall, traj, tube=False).collides


def test_refine_follows_new_demo_around_obstacle(tube):
    traj = reproduce(tube, tube.directrix[0], method="gco")
    obstacle = np.array([[[-0.08, -0.08, 0.45], [0.08, 0.08, 0.55]]])  # blocks the tube
    assert check_collision(tube, obstacle, traj).collides
    # The person's new demonstration detours at x = +0.2 around the block.
    z = np.linspace(0, 1, 500)
    x = 0.2 * np.exp(-((z - 0.5) / 0.12) ** 2)
    new = np.hstack([np.stack([x, np.zeros_like(z), z], 1), np.tile([0, 0, 0, 1.0], (500, 1))])
    r = refine(tube, obstacle, new, traj, epsilon=0.0005)
    assert r.refined and r.before.collides and not r.after.collides
    assert len(r.gc.demos) == len(tube.demos) + 1
    d_m = r.gc.demos[-1]
    # Eq 3.20: rho = n / |Gamma(1) D^m(1)|, and p_1 sits 1 / rho from D^m(1) towards Gamma(1).
    gap = np.linalg.norm(r.gc.directrix[1] - d_m[1, :3])
    assert r.rho == pytest.approx(r.gc.n / gap)
    assert np.linalg.norm(r.trajectory[1, :3] - d_m[1, :3]) == pytest.approx(1 / r.rho, rel=1e-6)
    assert np.linalg.norm(r.trajectory[1:, :3] - d_m[1:, :3], axis=1).max() < 0.01


def test_no_collision_keeps_trajectory(tube):
    traj = reproduce(tube, tube.directrix[0])
    r = refine(tube, np.array([[[1, 1, 1], [2, 2, 2]]], float), None, traj)
    assert not r.refined and r.gc is tube and r.trajectory is traj and np.isnan(r.rho)

"""The ceiling cell as data: grid geometry, tile corners, SAT overlap (vs pybullet), volume."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cbtools.sim import ceiling as C


def _pose(xyz, rot=None):
    q = (rot or Rotation.identity()).as_quat()
    return np.r_[xyz, q]


def test_opening_is_narrower_than_tile():
    assert C.CLEAR_OPENING == pytest.approx(0.576)
    assert C.TILE_SIZE[0] > C.CLEAR_OPENING
    cell = C.CellSpec(target=(2, 0))
    op = cell.opening()
    np.testing.assert_allclose(op.hi[:2], [1.2 + 0.288, 0.288])


def test_flat_tile_cannot_pass_but_tilted_yawed_tile_can():
    cell = C.CellSpec(target=(2, 0))
    mid = C.cell_center(2, 0) - [0, 0, C.FLANGE_THICKNESS / 2]
    bars = cell.bars()
    assert C.tile_overlaps(_pose(mid), bars).any()
    # tilted about an edge only: the other edge (595 mm) still spans the 576 mm opening
    assert C.tile_overlaps(_pose(mid, Rotation.from_euler("x", 55, degrees=True)), bars).any()
    # yawed only: a square does not shrink
    assert C.tile_overlaps(_pose(mid, Rotation.from_euler("z", 45, degrees=True)), bars).any()
    tilted_yawed = Rotation.from_euler("z", 45, degrees=True) * Rotation.from_euler("x", 55, degrees=True)
    assert not C.tile_overlaps(_pose(mid, tilted_yawed), bars).any()


def test_resting_tile_rests_on_the_flanges():
    cell = C.CellSpec(target=(2, 0))
    rest = cell.target_pose()
    lo, _hi = C.tile_aabb(rest)
    assert lo[2] == pytest.approx(C.GRID_Z)
    assert not C.tile_overlaps(rest + [0, 0, 1e-4, 0, 0, 0, 0], cell.boxes()).any()
    assert C.tile_overlaps(rest - [0, 0, 1e-3, 0, 0, 0, 0], cell.bars()).any()


def test_tile_corners_match_scipy():
    rng = np.random.default_rng(0)
    rot = Rotation.random(5, random_state=1)
    poses = np.c_[rng.normal(size=(5, 3)), rot.as_quat()]
    corners = C.tile_corners(poses)
    assert corners.shape == (5, 8, 3)
    local = C._CORNER_SIGNS * np.asarray(C.TILE_SIZE) / 2
    for k in range(5):
        np.testing.assert_allclose(corners[k], poses[k, :3] + rot[k].apply(local), atol=1e-12)


def test_sat_overlap_agrees_with_pybullet():
    import pybullet as pb
    cid = pb.connect(pb.DIRECT)
    try:
        half = np.asarray(C.TILE_SIZE) / 2
        tile = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half.tolist(),
                                                             physicsClientId=cid), physicsClientId=cid)
        box = C.Box("b", (-0.1, -0.2, -0.05), (0.1, 0.2, 0.05))
        bid = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_BOX, halfExtents=box.half_extents.tolist(),
                                                            physicsClientId=cid),
                                 basePosition=box.center.tolist(), physicsClientId=cid)
        rng = np.random.default_rng(5)
        poses = np.c_[rng.uniform(-0.45, 0.45, size=(300, 3)), Rotation.random(300, random_state=2).as_quat()]
        ours = C.tile_overlaps(poses, [box])[:, 0]
        theirs, margins = [], []
        for p in poses:
            pb.resetBasePositionAndOrientation(tile, p[:3].tolist(), p[3:].tolist(), physicsClientId=cid)
            pts = pb.getClosestPoints(tile, bid, 0.05, physicsClientId=cid)
            dist = min((c[8] for c in pts), default=1.0)
            theirs.append(dist < 0)
            margins.append(abs(dist))
        theirs, margins = np.array(theirs), np.array(margins)
        clear = margins > 2e-3          # pybullet's contact margin blurs the touching cases
        assert clear.sum() > 250 and 0 < theirs.sum() < 300
        np.testing.assert_array_equal(ours[clear], theirs[clear])
    finally:
        pb.disconnect(cid)


@pytest.mark.parametrize("shift_mm", [0.0, 2.0, 5.0, 10.0])
def test_non_overlap_volume_of_a_shift(shift_mm):
    target = C.CellSpec().target_pose()
    v = C.non_overlap_volume(target + [shift_mm / 1000, 0, 0, 0, 0, 0, 0], target)
    # analytic: shift x width x thickness
    assert v == pytest.approx(shift_mm / 10 * 59.5 * 1.0, abs=0.6)


def test_non_overlap_volume_of_a_yaw():
    target = C.CellSpec().target_pose()
    yawed = np.r_[target[:3], Rotation.from_euler("z", 1, degrees=True).as_quat()]
    v = C.non_overlap_volume(yawed, target)
    # small yaw: the 4 corner triangles outside, each ~ (a/2)^2 tan(yaw)/2 per unit thickness
    a = C.TILE_SIZE[0] * 100
    assert v == pytest.approx(4 * (a / 2) ** 2 * np.tan(np.radians(1)) / 2 * 1.0, rel=0.05)


def test_gripper_transform_round_trip():
    rng = np.random.default_rng(1)
    poses = np.c_[rng.normal(size=(4, 3)), Rotation.random(4, random_state=3).as_quat()]
    back = C.tool_from_tile(C.tile_from_tool(poses))
    np.testing.assert_allclose(back, poses, atol=1e-12)
    up = C.tile_from_tool(_pose([1, 0, 2]))
    np.testing.assert_allclose(up[:3], [1, 0, 2 + C.GRIPPER_OFFSET])


def test_cell_spec_round_trip_and_validation():
    cell = C.site((3, 1))
    assert C.CellSpec.from_dict(cell.to_dict()) == cell
    with pytest.raises(ValueError, match="outside the grid"):
        C.CellSpec(target=(9, 0))

"""The CTRL renderer (cbtools.ctrl.videos.render): determinism, what the fixed views show, where the
tile appears, and read_tile's accuracy on the renderer's own frames."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from cbtools.ctrl.videos import render as R
from cbtools.ctrl.videos.scene import PHASE2_BOX, TRAIN_CELLS, phase_scenes, random_scenes
from cbtools.lfd.experiment.experiment import phase2_starts
from cbtools.sim import ceiling as C

SIZE = 48


@pytest.fixture(scope="module")
def renderer():
    r = R.Renderer(SIZE)
    yield r
    r.close()


def test_views_match_names():
    from cbtools.ctrl import names

    assert tuple(R.VIEWS) == names.VIEWS


def test_deterministic(renderer):
    pose = np.r_[1.1, 0.2, 1.7, 0.05, 0.0, 0.2, 0.98]
    a = renderer.render(pose, (2, 0), "iso")
    renderer.render(np.r_[0.5, -1.0, 2.0, 0, 0, 0, 1], (1, 1), "bottom")   # other state in between
    b = renderer.render(pose, (2, 0), "iso")
    with R.Renderer(SIZE) as other:
        c = other.render(pose, (2, 0), "iso")
    assert a.dtype == np.uint8 and a.shape == (SIZE, SIZE, 3)
    assert np.array_equal(a, b) and np.array_equal(a, c)
    many = renderer.render_many(np.stack([pose, pose]), (2, 0), "iso")
    assert many.shape == (2, SIZE, SIZE, 3) and np.array_equal(many[1], a)


def test_target_marker_moves(renderer):
    away = np.r_[0.0, 0.0, 0.5, 0, 0, 0, 1]                 # the tile out of the way
    a = renderer.render(away, (2, 0), "bottom")
    b = renderer.render(away, (2, 1), "bottom")
    def green(im):
        return (im[..., 1].astype(int) - np.maximum(im[..., 0], im[..., 2]) > 60)
    assert green(a).sum() > 3 and green(b).sum() > 3
    assert not np.array_equal(green(a), green(b))


def _starts() -> np.ndarray:
    rng = np.random.default_rng(0)
    s = [sc.start for p in (1, 2) for sc in phase_scenes(p, 30, rng)]
    s += [sc.start for sc in random_scenes(100, rng)]
    lo, hi = PHASE2_BOX                               # and the corners of the phase-2 box
    s += [np.where(np.array(c, bool), hi, lo) for c in itertools.product((0, 1), repeat=3)]
    return np.array(s)


def test_phase2_box_is_phase2_starts():
    s = phase2_starts(500, np.random.default_rng(1))
    lo, hi = PHASE2_BOX
    assert np.all(s >= lo) and np.all(s <= hi)
    assert np.all(s.min(0) < lo + 0.05) and np.all(s.max(0) > hi - 0.05)


@pytest.mark.parametrize("view", list(R.VIEWS))
def test_view_shows_cells_and_starts(view):
    cells = [(ix, iy) for ix in (1, 2, 3) for iy in range(-3, 4)]
    corners = np.array([C.cell_center(ix, iy) + [sx * 0.3, sy * 0.3, 0.0]
                        for ix, iy in cells for sx in (-1, 1) for sy in (-1, 1)])
    starts = _starts()
    assert starts[:, 2].min() > 1.45 and starts[:, 2].max() < 1.85
    tiles = C.tile_corners(np.c_[starts, np.zeros((len(starts), 3)), np.ones(len(starts))]).reshape(-1, 3)
    for pts in (corners, tiles):
        uv, depth = R.project_world(pts, view, SIZE)
        assert np.all(depth > 0.5)
        assert np.all(uv >= 0.0) and np.all(uv <= SIZE - 1.0), (uv.min(0), uv.max(0))


@pytest.mark.parametrize("view", list(R.VIEWS))
def test_tile_appears_where_projected(renderer, view):
    for start in ([1.0, 0.0, 1.65], [0.5, -1.5, 1.6], [1.6, 1.2, 1.75]):
        pose = np.r_[start, 0, 0, 0, 1]
        img = renderer.render(pose, (2, 0), view)
        w = R.tile_weight(img)
        assert w.sum() > 4
        vv, uu = np.nonzero(w > 0.5)
        uv, _ = R.project_world(C.tile_corners(pose), view, SIZE)
        lo, hi = uv.min(0) - 1.0, uv.max(0) + 1.0
        assert np.all((uu >= lo[0]) & (uu <= hi[0]) & (vv >= lo[1]) & (vv <= hi[1]))
        centre, _ = R.project_world(pose[None, :3], view, SIZE)
        cu, cv = (w * np.mgrid[0:SIZE, 0:SIZE][1]).sum() / w.sum(), (w * np.mgrid[0:SIZE, 0:SIZE][0]).sum() / w.sum()
        assert np.hypot(cu - centre[0, 0], cv - centre[0, 1]) < 1.0


def test_back_projection_inverts_projection():
    for view in R.VIEWS:
        p = np.array([1.3, -0.4, R.READ_Z])
        uv, _ = R.project_world(p[None], view, SIZE)
        assert np.allclose(R.back_project(uv[0], view, SIZE), p, atol=1e-9)


@pytest.mark.parametrize("view", list(R.VIEWS))
def test_read_tile_on_true_frames(renderer, view):
    """Measured (48 px, both views, 17 cells): 0 mm at rest; offsets under ~3 cm are below
    what 48 px frames resolve (a pixel is 9-11 cm on the grid and the flanges hide the tile's
    edges), so read_tile reads the rest position (error = the offset); 5-30 cm offsets:
    mean ~40 mm, max ~90 mm. Asserted with margin."""
    rng = np.random.default_rng(2)
    cells = [(2, 0), (1, 1), (3, -2), (2, -3), (1, -1)]
    for t in cells:
        spec = C.site(t)
        xy, found = R.read_tile(renderer.render(spec.target_pose(), t, view), t, view, SIZE)
        assert found and np.linalg.norm(xy - spec.target_center()[:2]) < 1e-3
    for off, bound_mm in ((0.005, 7.0), (0.02, 25.0)):
        for t in cells:
            spec = C.site(t)
            ang = rng.uniform(0, 2 * np.pi)
            p = spec.target_pose().copy()
            p[:2] += off * np.array([np.cos(ang), np.sin(ang)])
            xy, found = R.read_tile(renderer.render(p, t, view), t, view, SIZE)
            assert found and np.linalg.norm(xy - p[:2]) * 1000 < bound_mm
    errs = []
    for t in cells:
        spec = C.site(t)
        for off in (0.1, 0.2, 0.3):
            ang = rng.uniform(0, 2 * np.pi)
            p = spec.target_pose().copy()
            p[:2] += off * np.array([np.cos(ang), np.sin(ang)])
            xy, found = R.read_tile(renderer.render(p, t, view), t, view, SIZE)
            assert found
            errs.append(np.linalg.norm(xy - p[:2]) * 1000)
    assert np.mean(errs) < 70.0 and np.max(errs) < 130.0, errs


def test_read_tile_without_tile(renderer):
    img = renderer.render(np.r_[0.0, 0.0, -5.0, 0, 0, 0, 1], (2, 0), "iso")     # behind the camera
    xy, found = R.read_tile(img, (2, 0), "iso", SIZE)
    assert not found and np.all(np.isnan(xy))
    with pytest.raises(ValueError):
        R.read_tile(img[:10], (2, 0), "iso", SIZE)


def test_non_overlap_cm2():
    assert R.non_overlap_cm2(0.0, 0.0) == 0.0
    assert R.non_overlap_cm2(0.005, 0.0) == pytest.approx(29.75)
    assert R.non_overlap_cm2(0.0, -0.005) == pytest.approx(29.75)
    assert R.non_overlap_cm2(0.01, 0.01) == pytest.approx(59.5**2 - 58.5**2)
    assert R.non_overlap_cm2(1.0, 0.0) == pytest.approx(59.5**2)


def test_unknown_view(renderer):
    with pytest.raises(ValueError, match="unknown view"):
        renderer.render(np.r_[1, 0, 1.6, 0, 0, 0, 1], (2, 0), "top")


def test_train_cells():
    assert set(C.DEMO_TARGETS) <= set(TRAIN_CELLS)
    assert not set(TRAIN_CELLS) & set(C.NEW_TARGETS)
    assert all(1 <= ix <= 3 and -3 <= iy <= 3 for ix, iy in TRAIN_CELLS)

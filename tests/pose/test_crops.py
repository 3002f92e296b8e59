"""Network crops: box, image warp, keypoints original <-> crop <-> heatmap px."""

import numpy as np
import pytest
import torch

from cbtools.pose.hourglass import crops
from cbtools.pose.hourglass.heatmaps import decode, render

torch.set_num_threads(1)


def test_box_square_padded_and_centred():
    b = crops.crop_box(np.array([10.0, 20.0, 49.0, 99.0]), (200, 300), pad=1.25)
    # inclusive pixel centres: 40 x 80 px, side 1.25 * 80
    assert (b.cx, b.cy, b.side) == (29.5, 59.5, 100.0)


def test_box_shift_keeps_inside_or_centres():
    b = crops.crop_box(np.array([0.0, 0.0, 19.0, 19.0]), (100, 100), pad=2.0, fit="shift")
    assert (b.cx, b.cy, b.side) == (19.5, 19.5, 40.0)  # spans -0.5 .. 39.5
    big = crops.crop_box(np.array([0.0, 0.0, 99.0, 49.0]), (50, 100), pad=1.5, fit="shift")
    assert big.cy == 24.5 and big.side == 150.0  # taller than the image: centred on it
    pad = crops.crop_box(np.array([0.0, 0.0, 19.0, 19.0]), (100, 100), pad=2.0)
    assert (pad.cx, pad.cy) == (9.5, 9.5)


@pytest.mark.parametrize("bbox", [[0, 0, 5], [np.nan, 0, 1, 1], [5, 0, 1, 1]])
def test_box_refuses_bad_bbox(bbox):
    with pytest.raises(ValueError, match="bbox"):
        crops.crop_box(np.array(bbox, dtype=float), (10, 10))


@pytest.mark.parametrize("rot,scale", [(0.0, 1.0), (23.0, 1.2), (-170.0, 0.8)])
def test_keypoints_round_trip_through_crop_and_heatmap(rot, scale):
    rng = np.random.default_rng(0)
    box = crops.crop_box(np.array([100.0, 40.0, 380.0, 300.0]), (480, 640))
    m = crops.crop_transform(box, 128, rotation_deg=rot, scale=scale)
    pts = rng.uniform(0, 480, size=(50, 2))
    c = crops.image_to_crop(pts, m)
    h = crops.crop_to_heatmap(c, 128, 32)
    back = crops.crop_to_image(crops.heatmap_to_crop(h, 128, 32), m)
    assert np.abs(back - pts).max() < 1e-9


def test_crop_maps_box_to_crop_and_heatmap_centres():
    box = crops.Box(cx=50.0, cy=70.0, side=64.0)
    m = crops.crop_transform(box, 128)
    assert crops.image_to_crop(np.array([50.0, 70.0]), m).tolist() == [63.5, 63.5]
    # the box's outer edge is the crop's outer edge
    assert np.allclose(crops.image_to_crop(np.array([18.0, 38.0]), m), [-0.5, -0.5])
    assert np.allclose(crops.crop_to_heatmap(np.array([63.5, -0.5]), 128, 32), [15.5, -0.5])
    # a heatmap pixel centre is the centre of its 4 x 4 crop pixels
    assert np.allclose(crops.heatmap_to_crop(np.array([0.0, 0.0]), 128, 32), [1.5, 1.5])


def test_rotation_turns_counter_clockwise_on_screen():
    box = crops.Box(cx=0.0, cy=0.0, side=10.0)
    m = crops.crop_transform(box, 10, rotation_deg=90.0)
    # content turned +90 deg on screen: a point right of centre goes up (smaller row)
    p = crops.image_to_crop(np.array([1.0, 0.0]), m) - 4.5
    assert np.allclose(p, [0.0, -1.0])


def test_warp_samples_the_pixels_the_keypoints_land_on():
    # bright dots at known pixels; after the warp each dot is brightest where its keypoint went
    img = np.zeros((300, 400, 3), np.float32)
    pts = np.array([[120.0, 80.0], [250.0, 200.0], [300.0, 100.0]])
    for x, y in pts.astype(int):
        img[y - 1:y + 2, x - 1:x + 2] = 255.0
    box = crops.crop_box(np.array([100.0, 60.0, 320.0, 220.0]), img.shape[:2])
    m = crops.crop_transform(box, 128, rotation_deg=17.0, scale=1.1)
    crop = crops.warp_image(img, m, 128)
    c = crops.image_to_crop(pts, m)
    for u, v in c:
        win = crop[round(v) - 3:round(v) + 4, round(u) - 3:round(u) + 4, 0]
        r, q = np.unravel_index(win.argmax(), win.shape)
        assert abs(r - 3) <= 1 and abs(q - 3) <= 1


def test_warp_identity_is_exact_and_fill_outside():
    rng = np.random.default_rng(1)
    img = rng.uniform(0, 255, size=(32, 32, 3)).astype(np.float32)
    same = crops.warp_image(img, crops.crop_transform(crops.Box(15.5, 15.5, 32.0), 32), 32)
    assert np.abs(same - img).max() < 1e-3
    # a box half outside the top-left corner: the outside is the fill colour
    m = crops.crop_transform(crops.Box(0.5, 0.5, 32.0), 32)  # crop px j -> image px j - 15
    out = crops.warp_image(img, m, 32, fill=np.array([10.0, 20.0, 30.0]))
    assert np.allclose(out[:10, :10], [10.0, 20.0, 30.0])
    assert np.allclose(out[15:, 15:], img[:17, :17], atol=1e-3)
    # entirely outside
    far = crops.warp_image(img, crops.crop_transform(crops.Box(500.0, 500.0, 10.0), 8), 8, fill=7.0)
    assert np.all(far == 7.0) and far.shape == (8, 8, 3)


def test_warp_antialiases_when_shrinking():
    # a one-pixel checkerboard shrunk 8x: averaged to grey, not aliased to black or white
    img = ((np.indices((512, 512)).sum(0) % 2) * 255.0).astype(np.float32)
    m = crops.crop_transform(crops.Box(256.0, 256.0, 512.0), 64)  # samples land on pixel centres
    out = crops.warp_image(img, m, 64)
    assert out.shape == (64, 64)
    assert np.abs(out[4:-4, 4:-4] - 127.5).max() < 10
    raw = crops.warp_image(img, m, 64, antialias=False)
    assert np.abs(raw[4:-4, 4:-4] - 127.5).max() > 100


def test_heatmap_decoded_in_crop_lands_on_original_pixel():
    box = crops.crop_box(np.array([200.0, 150.0, 711.0, 650.0]), (1024, 1024))
    m = crops.crop_transform(box, 128)
    pts = np.array([[300.3, 200.9], [555.5, 444.4], [650.0, 600.0], [410.7, 333.1]])
    hm_pts = crops.crop_to_heatmap(crops.image_to_crop(pts, m), 128, 32)
    dec = decode(render(hm_pts, 32))
    back = crops.crop_to_image(crops.heatmap_to_crop(dec.points, 128, 32), m)
    # 0.1 heatmap px is 0.1 * 4 * 512 / 128 = 1.6 original px at most; DARK does far better
    assert np.abs(back - pts).max() < 0.05


def test_inside():
    assert crops.inside(np.array([[-0.5, 0.0], [127.4, 3.0], [127.5, 3.0], [np.nan, 1.0]]), 128).tolist() \
        == [True, True, False, False]

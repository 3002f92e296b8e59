"""The networks of §2.4: shapes of both presets, and real learning: the stacked hourglass
overfits 8 synthetic images, the lifting net a small set, and the fusion branch uses the IMU
only where its mask lets it."""

import itertools
import json

import numpy as np
import pytest
import torch

from cbtools.pose import metrics as M
from cbtools.pose import train_core as T
from cbtools.pose.hourglass import crops
from cbtools.pose.hourglass.augment import Augmentation, augment
from cbtools.pose.hourglass.heatmaps import decode, render
from cbtools.pose.hourglass.net import PRESETS, StackedHourglass
from cbtools.pose.lifting.net import LiftingNet

torch.set_num_threads(1)

COLOURS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0]])


def _arm_image(kp, size, rng):
    """A grey arm (three bones) on a noisy background, a coloured dot on each keypoint."""
    yy, xx = np.mgrid[0:size, 0:size]
    img = 0.2 + rng.normal(0.0, 0.02, (size, size, 3))
    for p, q in itertools.pairwise(kp):
        d = q - p
        t = np.clip(((xx - p[0]) * d[0] + (yy - p[1]) * d[1]) / (d @ d), 0.0, 1.0)
        img[np.hypot(xx - p[0] - t * d[0], yy - p[1] - t * d[1]) < 1.5] = 0.6
    for k, c in enumerate(COLOURS):
        img[np.hypot(xx - kp[k, 0], yy - kp[k, 1]) < 3.0] = c
    return img.astype(np.float32)


def _arms(n, size, rng):
    kps = []
    for _ in range(n):
        p = [rng.uniform(0.15, 0.4, 2) * size]
        for a, length in zip(rng.uniform(-1, 1, 3) + [0.0, 1.2, 2.0], np.array([40, 30, 22]) * size / 128):
            p.append(p[-1] + length * np.array([np.cos(a), np.sin(a)]))
        kps.append(np.clip(p, 3, size - 4))
    kps = np.array(kps)
    return np.stack([_arm_image(k, size, rng) for k in kps]), kps


@pytest.mark.parametrize("name", ["cpu", "paper"])
def test_preset_shapes(name):
    p = PRESETS[name]
    assert p.heatmap_px * 4 == p.input_px and p.n_stacks == 4
    net = StackedHourglass.from_preset(p).eval()
    with torch.no_grad():
        out = net(torch.zeros(1, 3, p.input_px, p.input_px))
    assert out.shape == (1, 4, 4, p.heatmap_px, p.heatmap_px)


def test_paper_preset_widths_are_the_seeds():
    net = StackedHourglass.from_preset(PRESETS["paper"])
    hg = net.hourglasses[0]
    # §2.4.1: 256 channels through the stack, 384 in the hourglass's lower route
    assert hg.up.body[-1].out_channels == 256 and hg.low1.body[-1].out_channels == 384
    assert net.stem[0][0].stride == (2, 2) and len(net.stem) == 6  # conv, res, pool, 3 res
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in net.heads.modules())


def test_odd_input_keeps_heatmap_side():
    net = StackedHourglass(n_stacks=1, width=16, n_joints=4).eval()
    with torch.no_grad():
        assert net(torch.zeros(1, 3, 100, 100)).shape == (1, 1, 4, 25, 25)


def test_hourglass_overfits_eight_images():
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    size, hm = 64, 16  # the cpu preset's layers at half its input side, two stacks, for speed
    imgs, kps = _arms(8, size, rng)
    hm_pts = crops.crop_to_heatmap(kps, size, hm)
    x = torch.from_numpy(imgs.transpose(0, 3, 1, 2).copy())
    y = torch.from_numpy(render(hm_pts, hm, sigma=1.0))
    net = StackedHourglass(n_stacks=2, width=32, n_joints=4)
    opt = T.optimizer_2d(net)  # RMSprop at the paper's 2e-4
    assert isinstance(opt, torch.optim.RMSprop) and opt.param_groups[0]["lr"] == 2e-4
    losses = [T.step_2d(net, opt, x, y) for _ in range(50)]
    T.refresh_batchnorm(net, [x])
    assert not net.training
    with torch.no_grad():
        out = net(x)
    final = float(((out[:, -1] - y) ** 2).sum(dim=(1, 2, 3)).mean())
    zero = float((y ** 2).sum(dim=(1, 2, 3)).mean())  # the loss of predicting nothing
    assert losses[-1] < losses[0] / 10
    assert final < zero / 10
    pred = crops.heatmap_to_crop(decode(out[:, -1].numpy()).points, size, hm)
    r = M.table_2_3(pred, kps, depth_m=np.ones((8, 4)), focal_px=1.0)
    assert r.pck_all == 100.0
    assert r.px_all < 2.0  # crop px (0.5 heatmap px)


def test_lifting_net_overfits_small_set():
    torch.manual_seed(0)
    rng = np.random.default_rng(1)
    x = torch.tensor(rng.normal(size=(64, 8)), dtype=torch.float32)
    w = torch.tensor(rng.normal(size=(8, 12)), dtype=torch.float32)
    y = torch.tanh(x @ w) + 0.1 * (x @ w)
    net = LiftingNet(8, 12, width=256)
    opt, sched = T.optimizer_3d(net)
    with torch.no_grad():
        before = float(T.lift_loss(net.eval()(x), y))
    for _ in range(200):
        T.step_3d(net, opt, sched, x, y)
    with torch.no_grad():
        after = float(T.lift_loss(net.eval()(x), y))
    assert after < before / 20
    # exponential decay per step: 2e-3 * 0.96 ** (200 / 100000)
    assert opt.param_groups[0]["lr"] == pytest.approx(2e-3 * 0.96 ** (200 / 100_000), rel=1e-9)


def test_lifting_net_layers():
    net = LiftingNet(8, 12)
    assert len(net.blocks) == 2 and net.inp[0].out_features == 1024
    assert net.inp[3].p == 0.5 and isinstance(net.inp[1], torch.nn.BatchNorm1d)
    assert net.imu_branch is None


def test_fusion_mask_skips_the_imu_branch():
    torch.manual_seed(0)
    net = LiftingNet(8, 12, width=64, n_imu=12).eval()
    x = torch.randn(4, 8)
    imu = torch.randn(4, 12)
    mask = torch.tensor([True, False, True, False])
    other = imu.clone()
    other[~mask] = float("nan")  # missing IMU rows may hold anything, NaN included
    with torch.no_grad():
        a, b = net(x, imu, mask), net(x, other, mask)
        none = net(x)
        changed = net(x, imu + 1.0, mask)
    assert torch.equal(a[~mask], b[~mask]) and torch.equal(a[~mask], none[~mask])
    assert torch.isfinite(b).all()
    assert not torch.allclose(changed[mask], a[mask])  # used where unmasked
    # a masked sample sends no gradient into the branch
    net.train()
    net(x[~mask], imu[~mask], mask[~mask]).sum().backward()
    assert all(p.grad is None or not p.grad.any() for p in net.imu_branch.parameters())


def test_fusion_learns_to_use_the_imu_where_present():
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(0)
    n = 128
    x = torch.randn(n, 8, generator=g)
    imu = torch.randn(n, 12, generator=g)
    y = imu.clone()  # only the IMU knows the answer
    net = LiftingNet(8, 12, width=128, n_imu=12)
    opt, sched = T.optimizer_3d(net)
    for _ in range(200):
        # training drops IMU inputs at random so the net learns both cases
        T.step_3d(net, opt, sched, x, y, imu, torch.rand(n, generator=g) < 0.7)
    net.eval()
    with torch.no_grad():
        on = float(T.lift_loss(net(x, imu, torch.ones(n, dtype=torch.bool)), y))
        off = float(T.lift_loss(net(x, imu, torch.zeros(n, dtype=torch.bool)), y))
    assert on < off / 5


def test_bad_sizes_refused():
    with pytest.raises(ValueError):
        StackedHourglass(n_stacks=0)
    with pytest.raises(ValueError):
        LiftingNet(8, 12, dropout=1.0)


def test_heatmap_loss_sums_over_stacks_and_pixels():
    target = torch.zeros(2, 1, 2, 2)
    pred = torch.zeros(2, 3, 1, 2, 2)
    pred[0, 0, 0, 0, 0] = 1.0   # stack 0, sample 0: squared error 1
    pred[1, 2, 0, 1, 1] = 2.0   # stack 2, sample 1: squared error 4
    # per stack: the batch mean of the per-sample sum; then summed over stacks
    assert float(T.heatmap_loss(pred, target)) == pytest.approx(1 / 2 + 4 / 2)
    w = torch.tensor([[0.0], [1.0]])
    assert float(T.heatmap_loss(pred, target, w)) == pytest.approx(4 / 2)
    with pytest.raises(ValueError, match="disagree"):
        T.heatmap_loss(pred[:, :, :, :1], target)


def test_normalization_round_trips_through_a_dict():
    rng = np.random.default_rng(3)
    train = rng.normal([1.0, -2.0, 5.0], [0.5, 2.0, 1e-9], size=(500, 3))
    train[3, 0] = np.nan
    n = T.Normalization.fit(train)
    assert np.allclose(n.mean, np.nanmean(train, 0)) and n.std[2] == 1e-6  # floor
    z = n.apply(train[:10])
    assert np.allclose(n.invert(z), train[:10], equal_nan=True)
    back = T.Normalization.from_dict(json.loads(json.dumps(n.to_dict())))
    assert np.array_equal(back.mean, n.mean) and np.array_equal(back.std, n.std)
    imgs = rng.uniform(0, 255, size=(4, 8, 8, 3))
    assert T.Normalization.fit(imgs, axis=(0, 1, 2)).mean.shape == (3,)
    with pytest.raises(ValueError, match="std"):
        T.Normalization.from_dict({"mean": [0.0], "std": [0.0]})


def test_augmentation_moves_image_and_keypoints_together_and_is_seeded():
    rng = np.random.default_rng(4)
    img = np.zeros((200, 300, 3), np.float32)
    kps = np.array([[80.0, 60.0], [150.0, 120.0], [220.0, 90.0], [190.0, 150.0]])
    for x, y in kps.astype(int):
        img[y - 2:y + 3, x - 2:x + 3] = 200.0
    box = crops.crop_box(np.array([60.0, 40.0, 240.0, 170.0]), img.shape[:2])
    aug = Augmentation(rotation_p=1.0)
    seen = set()
    for _ in range(5):
        crop, kc, m = augment(img, kps, box, 128, rng, aug)
        assert crop.shape == (128, 128, 3) and crop.min() >= 0 and crop.max() <= 255
        seen.add(round(float(np.degrees(np.arctan2(m[1, 0], m[0, 0]))), 3))
        grey = crop.mean(axis=2)
        for u, v in kc[crops.inside(kc, 128)]:
            r, c = round(v), round(u)
            win = grey[max(r - 4, 0):r + 5, max(c - 4, 0):c + 5]
            assert win.max() > 100  # the dot is where its keypoint went
            assert grey[min(max(r, 0), 127), min(max(c, 0), 127)] > 0.4 * win.max()
    assert len(seen) == 5  # five different rotations
    a = augment(img, kps, box, 64, np.random.default_rng(9), aug)
    b = augment(img, kps, box, 64, np.random.default_rng(9), aug)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    with pytest.raises(ValueError, match="augmentation"):
        Augmentation(scale=(1.2, 0.8))

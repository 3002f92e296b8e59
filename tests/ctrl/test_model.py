"""The context translation model (cbtools.ctrl.translation.model): layer shapes, the three
losses against a numpy hand computation, a real overfitting test, and translated_context."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from cbtools.ctrl.translation.config import TrainCtrlConfig
from cbtools.ctrl.translation.model import (
    CtrlNet,
    losses,
    sample_triples,
    split_scenes,
    to_tensor,
    to_uint8,
    train,
    translated_context,
)


def square_videos(size: int = 16, frames: int = 6, scenes: int = 6, seed: int = 0):
    """A red 4-px square on grey, moving in a different direction per scene (and per view:
    the bottom view mirrors it); (scene, view, (T, H, W, 3) uint8)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(scenes):
        ang = 2 * np.pi * k / scenes + rng.uniform(-0.2, 0.2)
        start = np.array([size / 2 - 2, size / 2 - 2]) + rng.integers(-2, 3, 2)
        for view in ("iso", "bottom"):
            v = np.full((frames, size, size, 3), 90, np.uint8)
            for t in range(frames):
                p = start + t * 1.0 * np.array([np.cos(ang), np.sin(ang)])
                y, x = np.clip(np.rint(p).astype(int), 0, size - 4)
                if view == "bottom":
                    x = size - 4 - x
                v[t, y:y + 4, x:x + 4] = (230, 20, 20)
            out.append((f"s{k}", view, v))
    return out


@pytest.mark.parametrize("size", [48, 32])
def test_layer_shapes(size):
    net = CtrlNet(size=size, z=100)
    x = torch.zeros(2, 3, size, size)
    z_c, skips = net.encode_context(x)
    assert z_c.shape == (2, 100)
    assert [tuple(s.shape) for s in skips] == [(2, 32, size, size), (2, 16, size // 2, size // 2),
                                               (2, 16, size // 2, size // 2), (2, 8, size // 4, size // 4)]
    z_s = net.encode(x)
    assert z_s.shape == (2, 100)
    z_tr = net.translate(z_s, z_c)
    assert z_tr.shape == (2, 100)
    img = net.decode(z_tr, skips)
    assert img.shape == (2, 3, size, size)
    out, z = net(x, x)
    assert out.shape == (2, 3, size, size) and z.shape == (2, 100)
    # the reference's layers: 4 convs 5x5 (32, 16, 16, 8; strides 1, 2, 1, 2), 2 linear
    convs = [m for m in net.enc_s.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [(c.out_channels, c.stride[0], c.kernel_size[0]) for c in convs] == \
        [(32, 1, 5), (16, 2, 5), (16, 1, 5), (8, 2, 5)]
    lin = [m for m in net.enc_s.modules() if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in lin] == [(8 * (size // 4) ** 2, 100), (100, 100)]
    deconvs = [(d.in_channels, d.out_channels, d.stride[0]) for d in net.deconvs]
    assert deconvs == [(16, 16, 2), (32, 16, 1), (32, 32, 2), (64, 3, 1)]  # with the skips
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in net.modules())
    bn = CtrlNet(size=size, batch_norm=1)
    assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in bn.modules()) == 8


def test_size_not_divisible_by_4():
    with pytest.raises(ValueError, match="multiple of 4"):
        CtrlNet(size=30)


def test_tensor_round_trip():
    a = np.random.default_rng(0).integers(0, 256, (2, 5, 4, 4, 3), dtype=np.uint8)
    t = to_tensor(a)
    assert t.shape == (2, 5, 3, 4, 4) and t.dtype == torch.float32
    assert float(t.min()) >= -1 and float(t.max()) <= 1
    assert np.array_equal(to_uint8(t), a)


def test_losses_against_numpy():
    torch.manual_seed(0)
    net = CtrlNet(size=16, z=7).eval()
    rng = np.random.default_rng(1)
    src, ctx, tgt = (to_tensor(rng.integers(0, 256, (3, 16, 16, 3), dtype=np.uint8)) for _ in range(3))
    got = {k: float(v.detach()) for k, v in losses(net, src, ctx, tgt).items()}
    with torch.no_grad():
        z_c, skips = net.encode_context(ctx)
        z_tr = net.translate(net.encode(src), z_c).numpy().astype(np.float64)
        out = net.decode(torch.from_numpy(z_tr).float(), skips).numpy().astype(np.float64)
        z_t = net.encode(tgt).numpy().astype(np.float64)
        rec = net.decode(torch.from_numpy(z_t).float(), skips).numpy().astype(np.float64)
    y = tgt.numpy().astype(np.float64)
    trans = sum(0.5 * np.sum((out[i] - y[i]) ** 2) for i in range(3)) / 3
    recl = sum(0.5 * np.sum((rec[i] - y[i]) ** 2) for i in range(3)) / 3
    align = 1000 * np.mean((z_tr - z_t) ** 2)
    assert got["trans"] == pytest.approx(trans, rel=1e-4)
    assert got["rec"] == pytest.approx(recl, rel=1e-4)
    assert got["align"] == pytest.approx(align, rel=1e-4)
    assert got["total"] == pytest.approx(trans + recl + align, rel=1e-4)


def test_triples_pair_different_videos_of_one_view():
    vids = square_videos(scenes=3)
    by_view = {"iso": [0, 2, 4], "bottom": [1, 3, 5]}
    rng = np.random.default_rng(0)
    s, c, t = sample_triples(vids, by_view, 20, rng)
    assert s.shape == c.shape == t.shape == (20, 16, 16, 3)
    firsts = {v[2][0].tobytes() for v in vids}
    assert all(ci.tobytes() in firsts for ci in c)
    assert not any(np.array_equal(si, ti) for si, ti in zip(s, t))


def test_split_is_by_scene_and_seeded():
    vids = square_videos(scenes=10)
    a = split_scenes(vids, 0.2, 3)
    assert a == split_scenes(vids, 0.2, 3)
    assert len(a[1]) == 2 and not a[0] & a[1] and len(a[0]) == 8
    assert split_scenes(vids[:4], 0.1, 0)[1] == set()


def test_overfits_a_handful_of_videos():
    """~150 Adam steps on six scenes of a moving square: L_trans on a fixed sample of training
    triples (eval mode) falls by more than half from the untrained network's."""
    vids = square_videos(size=16, frames=6, scenes=6)
    cfg = TrainCtrlConfig(iterations=150, batch=8, lr=1e-3, dropout=0.0, eval_every=50,
                          held_out=0.0, threads=1)
    by_view = {"iso": [0, 2, 4, 6, 8, 10], "bottom": [1, 3, 5, 7, 9, 11]}
    fixed = [to_tensor(x) for x in sample_triples(vids, by_view, 32, np.random.default_rng(9))]
    torch.manual_seed(0)  # train seeds torch the same way before building its network
    before = float(losses(CtrlNet(size=16, dropout=0.0).eval(), *fixed)["trans"].detach())
    r = train(vids, cfg, seed=0)
    after = float(losses(r.net, *fixed)["trans"].detach())
    assert after < 0.5 * before, (before, after, [round(h["trans"], 1) for h in r.history])
    assert r.history[-1]["trans"] < r.history[0]["trans"]
    assert r.iterations_per_s > 0 and r.views == ("bottom", "iso")
    assert not r.net.training


def test_training_is_deterministic():
    vids = square_videos(size=16, frames=4, scenes=4)
    cfg = TrainCtrlConfig(iterations=3, batch=4, eval_every=1, held_out=0.0, threads=1)
    a, b = train(vids, cfg, seed=4), train(vids, cfg, seed=4)
    assert [h["loss"] for h in a.history] == [h["loss"] for h in b.history]
    sa, sb = a.net.state_dict(), b.net.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)


def test_held_out_curve():
    vids = square_videos(size=16, frames=4, scenes=6)
    cfg = TrainCtrlConfig(iterations=4, batch=4, eval_every=2, held_out=0.3, threads=1)
    r = train(vids, cfg, seed=1)
    assert len(r.history) == 2 and len(r.held_out_scenes) == 2
    assert all(np.isfinite(h["val_trans"]) for h in r.history)
    assert set(r.history[0]) >= {"loss", "trans", "rec", "align", "val_loss", "val_trans",
                                 "val_rec", "val_align"}


def test_translated_context_mean():
    torch.manual_seed(0)
    net = CtrlNet(size=16, z=9)  # training mode: translated_context must switch to eval
    vids = square_videos(size=16, frames=5, scenes=3)
    one = vids[0][2]
    ctx = vids[2][2][0]
    f1, i1 = translated_context(net, one[None], ctx)
    f3, i3 = translated_context(net, np.stack([one, one, one]), ctx)
    assert f1.shape == (5, 9) and i1.shape == (5, 3, 16, 16)
    assert f1.dtype == np.float32 and i1.dtype == np.float32
    np.testing.assert_allclose(f3, f1, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(i3, i1, rtol=1e-5, atol=1e-6)
    assert net.training
    # the mean of two different demonstrations is the mean of each translated singly
    two = vids[4][2]
    f2, i2 = translated_context(net, np.stack([one, two]), ctx)
    fb, ib = translated_context(net, two[None], ctx)
    np.testing.assert_allclose(f2, (f1 + fb) / 2, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(i2, (i1 + ib) / 2, rtol=1e-5, atol=1e-5)

"""The context translation model of CTRL (§3.4.2-3.4.3; Liu, Gupta, Abbeel, Levine 2018).

A network M(O_t^s, O_0^t) that predicts what a demonstration frame O_t^s (the *source*, seen
in the demonstration's context) would look like in another context, given that context's first
frame O_0^t. Architecture as in wyndwarrior/imitation_from_observation:

* source encoder En_s and context encoder En_t (same shape, separate weights): four 5x5
  convolutions, filters 32, 16, 16, 8, strides 1, 2, 1, 2, padding 2, each followed by
  LeakyReLU(0.2) (and BatchNorm2d before it with ``batch_norm=1``: §3.4.3 says BN, the
  reference code has none), then flatten -> dropout -> linear 100 -> LeakyReLU -> dropout ->
  linear z;
* translation T(z_s, z_t): concat -> linear 100 -> LeakyReLU -> linear z;
* decoder De_t(z, skips): dropout -> linear 8 (size/4)^2 -> LeakyReLU -> reshape (8, size/4,
  size/4) -> transposed convolutions 16 (stride 2), 16 (1), 32 (2), 3 (1), 5x5, LeakyReLU
  except after the last; before each the context encoder's activation of the same resolution
  is concatenated (the skip connections). The output is unbounded (no tanh), like the
  reference; images are compared in the network's pixel scale [-1, 1] (x / 127.5 - 1).

Everything here is pure torch (imported at module import): the stage modules import this
inside their functions.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

FILTERS = (32, 16, 16, 8)
STRIDES = (1, 2, 1, 2)
HIDDEN = 100
KERNEL = 5
LEAK = 0.2
ALIGN_WEIGHT = 1000.0


def to_tensor(images: np.ndarray) -> torch.Tensor:
    """uint8 images (..., H, W, 3) RGB -> float32 (N..., 3, H, W) in [-1, 1] (x / 127.5 - 1)."""
    a = np.asarray(images)
    t = torch.from_numpy(np.array(a, dtype=np.float32))      # a copy: inputs may be read-only
    t = t.movedim(-1, -3)
    return t / 127.5 - 1.0


def to_uint8(images: torch.Tensor | np.ndarray) -> np.ndarray:
    """float (..., 3, H, W) in [-1, 1] -> uint8 (..., H, W, 3), clipped and rounded."""
    a = images.detach().cpu().numpy() if isinstance(images, torch.Tensor) else np.asarray(images)
    a = np.moveaxis(a, -3, -1)
    return np.clip(np.rint((a + 1.0) * 127.5), 0, 255).astype(np.uint8)


class Encoder(nn.Module):
    """Four convolutions and two linear layers: (B, 3, size, size) -> (B, z), plus the
    convolutions' activations (the skips: (B, 32, s, s), (B, 16, s/2, s/2), (B, 16, s/2, s/2),
    (B, 8, s/4, s/4))."""

    def __init__(self, size: int, z: int, dropout: float, batch_norm: int):
        super().__init__()
        convs, c = [], 3
        for f, s in zip(FILTERS, STRIDES):
            layers = [nn.Conv2d(c, f, KERNEL, stride=s, padding=KERNEL // 2)]
            if batch_norm:
                layers.append(nn.BatchNorm2d(f))
            layers.append(nn.LeakyReLU(LEAK))
            convs.append(nn.Sequential(*layers))
            c = f
        self.convs = nn.ModuleList(convs)
        flat = FILTERS[-1] * (size // 4) ** 2
        self.head = nn.Sequential(nn.Flatten(), nn.Dropout(dropout), nn.Linear(flat, HIDDEN),
                                  nn.LeakyReLU(LEAK), nn.Dropout(dropout), nn.Linear(HIDDEN, z))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        skips = []
        for conv in self.convs:
            x = conv(x)
            skips.append(x)
        return self.head(x), skips


class CtrlNet(nn.Module):
    """M(source, context) -> (translated image, translated features); see the module docstring.

    ``size``: the square images' side, px (divisible by 4); ``z``: the feature size (100);
    ``dropout``: the dropout rate before the linear layers (Table 3.1: 0.5); ``batch_norm``:
    0 or 1 (an int so that model logs store it as one)."""

    def __init__(self, size: int = 48, z: int = 100, dropout: float = 0.5, batch_norm: int = 0):
        super().__init__()
        if size % 4 or size < 4:
            raise ValueError(f"CtrlNet size must be a positive multiple of 4 (two stride-2 "
                             f"convolutions), got {size}")
        self.size, self.z, self.dropout_p, self.batch_norm = int(size), int(z), float(dropout), int(batch_norm)
        self.enc_s = Encoder(size, z, dropout, batch_norm)
        self.enc_t = Encoder(size, z, dropout, batch_norm)
        self.trans = nn.Sequential(nn.Linear(2 * z, HIDDEN), nn.LeakyReLU(LEAK), nn.Linear(HIDDEN, z))
        q = size // 4
        self.dec_in = nn.Sequential(nn.Dropout(dropout), nn.Linear(z, FILTERS[-1] * q * q), nn.LeakyReLU(LEAK))
        # Mirror of the encoder: input channels = previous output + the matching skip.
        outs = (16, 16, 32, 3)
        strides = (2, 1, 2, 1)
        skip_ch = tuple(reversed(FILTERS))  # 8, 16, 16, 32
        prev = FILTERS[-1]
        deconvs = []
        for o, s, sc in zip(outs, strides, skip_ch):
            deconvs.append(nn.ConvTranspose2d(prev + sc, o, KERNEL, stride=s, padding=KERNEL // 2,
                                              output_padding=s - 1))
            prev = o
        self.deconvs = nn.ModuleList(deconvs)
        self.act = nn.LeakyReLU(LEAK)

    @property
    def arch(self) -> dict:
        """The constructor's keyword arguments (what a model log records)."""
        return {"size": self.size, "z": self.z, "dropout": self.dropout_p, "batch_norm": self.batch_norm}

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """En_s: (B, 3, H, W) in [-1, 1] -> (B, z)."""
        return self.enc_s(x)[0]

    def encode_context(self, x0: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """En_t of the context's first frame: (B, 3, H, W) -> ((B, z), the four skips)."""
        return self.enc_t(x0)

    def translate(self, z_s: torch.Tensor, z_c: torch.Tensor) -> torch.Tensor:
        """T(z_s, z_t): (B, z), (B, z) -> (B, z)."""
        return self.trans(torch.cat([z_s, z_c], dim=1))

    def decode(self, z: torch.Tensor, skips: Sequence[torch.Tensor]) -> torch.Tensor:
        """De_t: (B, z) and the context's skips -> (B, 3, H, W), unbounded ([-1, 1] scale)."""
        q = self.size // 4
        h = self.dec_in(z).view(-1, FILTERS[-1], q, q)
        if skips[0].is_contiguous(memory_format=torch.channels_last):
            h = h.contiguous(memory_format=torch.channels_last)
        n = len(self.deconvs)
        for i, (deconv, skip) in enumerate(zip(self.deconvs, reversed(skips))):
            if skip.shape[0] != h.shape[0]:
                skip = skip.expand(h.shape[0], *skip.shape[1:])
            h = deconv(torch.cat([h, skip], dim=1))
            if i < n - 1:
                h = self.act(h)
        return h

    def forward(self, src: torch.Tensor, ctx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """M(O_t^s, O_0^t): (translated image (B, 3, H, W), translated features (B, z))."""
        z_c, skips = self.encode_context(ctx)
        z_tr = self.translate(self.encode(src), z_c)
        return self.decode(z_tr, skips), z_tr


def losses(net: CtrlNet, src: torch.Tensor, ctx: torch.Tensor, tgt: torch.Tensor) -> dict[str, torch.Tensor]:
    """The seed's Eq 3.5-3.7, as the reference code computes them, for a batch of B triples
    (source frame O_t^i, context O_0^j, target frame O_t^j), pixels in [-1, 1]:

    * trans = 0.5 * sum((M(src, ctx) - tgt)^2) / B   (Eq 3.5; halved sum of squares per sample
      (tf.nn.l2_loss), averaged over the batch);
    * rec   = 0.5 * sum((De_t(En_s(tgt), skips of ctx) - tgt)^2) / B   (Eq 3.6);
    * align = 1000 * mean((T(En_s(src), En_t(ctx)) - En_s(tgt))^2)    (Eq 3.7, mean over batch and
      features, x 1000);
    * total = trans + rec + align.
    """
    b = src.shape[0]
    z_c, skips = net.encode_context(ctx)
    z_tr = net.translate(net.encode(src), z_c)
    out = net.decode(z_tr, skips)
    z_tgt = net.encode(tgt)
    rec_img = net.decode(z_tgt, skips)
    trans = 0.5 * ((out - tgt) ** 2).sum() / b
    rec = 0.5 * ((rec_img - tgt) ** 2).sum() / b
    align = ALIGN_WEIGHT * ((z_tr - z_tgt) ** 2).mean()
    return {"trans": trans, "rec": rec, "align": align, "total": trans + rec + align}


@torch.no_grad()
def translated_context(net: CtrlNet, demo_frames: np.ndarray, context: np.ndarray,
                       chunk: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Eq 3.9's mean over D demonstrations translated into one context (eval mode).

    ``demo_frames``: (D, T, H, W, 3) uint8; ``context``: the target scene's first frame
    (H, W, 3) uint8. Returns (feats (T, z) float32: mean over d of T(En_s(O_t^d), En_t(ctx)),
    images (T, 3, H, W) float32 in the [-1, 1] scale: mean over d of M(O_t^d, ctx)). The
    network's training mode is restored afterwards."""
    frames = np.asarray(demo_frames)
    if frames.ndim != 5 or frames.shape[-1] != 3:
        raise ValueError(f"demo_frames must be (D, T, H, W, 3), got {frames.shape}")
    _d, _t = frames.shape[:2]
    z_s = encode_sources(net, frames, chunk)
    f, im = translate_encoded(net, z_s, context, chunk)
    return f.mean(0), im.mean(0)


def _channels_last(x: torch.Tensor) -> torch.Tensor:
    return x.contiguous(memory_format=torch.channels_last)


def encode_sources(net: CtrlNet, demo_frames: np.ndarray, chunk: int = 256) -> torch.Tensor:
    """En_s of every frame of D demonstrations (D, T, H, W, 3) uint8 -> (D, T, z), eval mode,
    no gradients. They do not depend on the target scene: `translate` encodes them once."""
    frames = np.asarray(demo_frames)
    d, t = frames.shape[:2]
    was = net.training
    net.eval()
    try:
        with torch.no_grad():
            flat = frames.reshape(d * t, *frames.shape[2:])
            net.to(memory_format=torch.channels_last)       # ~2x faster convolutions on CPU
            z = torch.cat([net.encode(_channels_last(to_tensor(flat[i:i + chunk])))
                           for i in range(0, len(flat), chunk)])
    finally:
        net.train(was)
    return z.view(d, t, -1)


def translate_encoded(net: CtrlNet, z_s: torch.Tensor, context: np.ndarray,
                      chunk: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Encoded demonstrations (D, T, z) translated into one context frame (H, W, 3) uint8:
    (features T(z_s, z_t) (D, T, z), images M(O_t^d, O_0^t) (D, T, 3, H, W)) float32, eval mode."""
    d, t = z_s.shape[:2]
    was = net.training
    net.eval()
    try:
        with torch.no_grad():
            net.to(memory_format=torch.channels_last)       # the decoder follows its skips' layout
            z_c, skips = net.encode_context(_channels_last(to_tensor(np.asarray(context)[None])))
            flat = z_s.reshape(d * t, -1)
            feats, images = [], []
            for i in range(0, len(flat), chunk):
                n = len(flat[i:i + chunk])
                z_tr = net.translate(flat[i:i + chunk], z_c.expand(n, -1))
                images.append(net.decode(z_tr, [s.expand(n, *s.shape[1:]) for s in skips]))
                feats.append(z_tr)
            f = torch.cat(feats).view(d, t, -1)
            im = torch.cat(images).view(d, t, *images[0].shape[1:])
    finally:
        net.train(was)
    return f.numpy().astype(np.float32), im.numpy().astype(np.float32)


# ----------------------------------------------------------------------------- training

@dataclass
class TrainResult:
    """What `train` returns: the network (eval mode), the learning curve and the speed."""

    net: CtrlNet
    history: list[dict] = field(default_factory=list)
    """One row per eval_every iterations: iteration, loss, trans, rec, align (training, running
    mean since the previous row), val_loss, val_trans, val_rec, val_align (held-out, eval mode;
    NaN without held-out scenes)."""
    iterations_per_s: float = 0.0
    views: tuple[str, ...] = ()
    train_scenes: tuple[str, ...] = ()
    held_out_scenes: tuple[str, ...] = ()


Video = tuple[str, str, np.ndarray]
"""(scene name, view, frames (T, H, W, 3) uint8)."""


def split_scenes(videos: Sequence[Video], share: float, seed: int) -> tuple[set[str], set[str]]:
    """(training scenes, held-out scenes): round(share x scenes) whole scenes held out (at least
    two where share > 0, so that held-out pairs exist; none where fewer than four scenes are
    given: two training scenes are always kept), chosen by the seed."""
    scenes = sorted({v[0] for v in videos})
    rng = np.random.default_rng([seed, 1])
    n_out = round(share * len(scenes))
    if share > 0:
        n_out = max(n_out, 2)  # held-out pairs need two videos of a view
    n_out = min(n_out, max(len(scenes) - 2, 0))
    if n_out < 2:
        n_out = 0
    out = set(rng.choice(scenes, size=n_out, replace=False).tolist()) if n_out else set()
    return set(scenes) - out, out


def _pairs(videos: Sequence[Video]) -> dict[str, list[int]]:
    """view -> indices of its videos."""
    by_view: dict[str, list[int]] = {}
    for i, (_, view, _) in enumerate(videos):
        by_view.setdefault(view, []).append(i)
    return by_view


def sample_triples(videos: Sequence[Video], by_view: dict[str, list[int]], n: int,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n (source, context, target) uint8 triples: a view (with at least two videos), two
    different videos i != j of it, a frame index t: video_i[t], video_j[0], video_j[t]."""
    views = [v for v, idx in by_view.items() if len(idx) >= 2]
    src, ctx, tgt = [], [], []
    for _ in range(n):
        idx = by_view[views[int(rng.integers(len(views)))]]
        a, b = rng.choice(len(idx), size=2, replace=False)
        vi, vj = videos[idx[a]][2], videos[idx[b]][2]
        t = int(rng.integers(min(len(vi), len(vj))))
        src.append(vi[t])
        ctx.append(vj[0])
        tgt.append(vj[t])
    return np.stack(src), np.stack(ctx), np.stack(tgt)


def train(videos: Sequence[Video], cfg, seed: int = 0,
          progress: Callable[..., Iterable] | None = None) -> TrainResult:
    """Adam on L_trans + L_rec + L_align (`losses`) over triples from `videos`.

    ``cfg``: a `cbtools.ctrl.translation.config.TrainCtrlConfig` (iterations, batch, lr, dropout,
    batch_norm, eval_every, held_out, threads). Whole scenes (a share cfg.held_out, chosen by
    the seed) are kept out of training; the held-out losses use a fixed sample of triples
    among them (eval mode). Deterministic for a seed (torch.manual_seed, numpy Generator)."""
    if not videos:
        raise ValueError("train needs videos")
    sizes = {v[2].shape[1:] for v in videos}
    if len(sizes) != 1:
        raise ValueError(f"videos of several frame sizes: {sorted(sizes)}")
    h, w, _ = next(iter(sizes))
    if h != w:
        raise ValueError(f"frames must be square, got {h}x{w}")
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(seed)
    rng = np.random.default_rng([seed, 2])
    train_sc, held_sc = split_scenes(videos, cfg.held_out, seed)
    tr = [v for v in videos if v[0] in train_sc]
    va = [v for v in videos if v[0] in held_sc]
    by_tr, by_va = _pairs(tr), _pairs(va)
    if not any(len(i) >= 2 for i in by_tr.values()):
        raise ValueError("train needs at least two training videos of one view")
    val = None
    if any(len(i) >= 2 for i in by_va.values()):
        vs = sample_triples(va, by_va, max(cfg.batch, 64), np.random.default_rng([seed, 3]))
        val = tuple(to_tensor(x) for x in vs)
    net = CtrlNet(size=h, z=HIDDEN, dropout=cfg.dropout, batch_norm=int(cfg.batch_norm))
    # channels_last: the CPU (oneDNN) convolutions run ~10-20% faster in it.
    net = net.to(memory_format=torch.channels_last)
    cl = torch.channels_last
    if val is not None:
        val = tuple(x.contiguous(memory_format=cl) for x in val)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    history: list[dict] = []
    sums = dict.fromkeys(("total", "trans", "rec", "align"), 0.0)
    count = 0
    steps = range(1, cfg.iterations + 1)
    if progress is not None:
        steps = progress(steps, total=cfg.iterations, description="train-ctrl", unit="iteration",
                         postfix=lambda: {k: history[-1][k] for k in ("loss", "val_loss")} if history else {})
    t0 = time.perf_counter()
    train_time = 0.0
    for it in steps:
        ts = time.perf_counter()
        net.train()
        s, c, t = (to_tensor(x).contiguous(memory_format=cl)
                   for x in sample_triples(tr, by_tr, cfg.batch, rng))
        out = losses(net, s, c, t)
        opt.zero_grad()
        out["total"].backward()
        opt.step()
        train_time += time.perf_counter() - ts
        for k in sums:
            sums[k] += float(out[k].detach())
        count += 1
        if it % cfg.eval_every == 0 or it == cfg.iterations:
            row = {"iteration": it, "loss": sums["total"] / count, "trans": sums["trans"] / count,
                   "rec": sums["rec"] / count, "align": sums["align"] / count}
            row.update(evaluate(net, val))
            history.append(row)
            sums = dict.fromkeys(sums, 0.0)
            count = 0
    del t0
    net = net.to(memory_format=torch.contiguous_format).eval()
    return TrainResult(net, history, cfg.iterations / train_time if train_time > 0 else 0.0,
                       tuple(sorted(by_tr)), tuple(sorted(train_sc)), tuple(sorted(held_sc)))


@torch.no_grad()
def evaluate(net: CtrlNet, val) -> dict[str, float]:
    """Held-out losses (eval mode) on a fixed batch of triples; NaN without one."""
    if val is None:
        return {"val_loss": float("nan"), "val_trans": float("nan"), "val_rec": float("nan"),
                "val_align": float("nan")}
    was = net.training
    net.eval()
    out = losses(net, *val)
    net.train(was)
    return {"val_loss": float(out["total"]), "val_trans": float(out["trans"]),
            "val_rec": float(out["rec"]), "val_align": float(out["align"])}

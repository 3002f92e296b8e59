"""Speed of the visual method (issue 13): rendering frames/s at 48 px, context-translation-model
iterations/s, environment steps/s with and without rendering, TRPO steps/s; on 1 and 2 processes.

    .venv/bin/python benchmarks/bench_ctrl.py [--frames 400] [--iterations 10] [--steps 1000]

Everything is measured in this one run, so the 2-process figures are ratios against the
1-process ones of the same run (each process does the same work; the figure is the total rate).
Run it on a quiet machine: the two cores are shared, and a busy machine lowers every figure.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time

import numpy as np


def _scenes(n: int):
    from cbtools.ctrl.videos.scene import phase_scenes

    return phase_scenes(1, n, np.random.default_rng(0))


def render_rate(frames: int, view: str = "iso") -> float:
    """Frames/s of Renderer.render at 48 px along a tile path under one target cell."""
    from cbtools.ctrl.videos.render import Renderer
    from cbtools.sim import ceiling as C

    z = np.linspace(1.6, C.GRID_Z, frames)
    poses = np.c_[np.full(frames, 1.2), np.zeros(frames), z, np.zeros((frames, 3)), np.ones(frames)]
    with Renderer(48) as r:
        r.render(poses[0], (2, 0), view)
        t0 = time.perf_counter()
        for p in poses:
            r.render(p, (2, 0), view)
        return frames / (time.perf_counter() - t0)


def train_rate(iterations: int, batch: int = 32, threads: int = 1) -> float:
    """Adam iterations/s of CtrlNet on (source, context, target) triples at 48 px."""
    import torch

    from cbtools.ctrl.translation.model import CtrlNet, losses

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    net = CtrlNet(48).train()
    opt = torch.optim.Adam(net.parameters(), 1e-4)
    x = torch.rand(3, batch, 3, 48, 48) * 2 - 1
    for k in range(iterations + 1):
        if k == 1:
            t0 = time.perf_counter()
        opt.zero_grad()
        losses(net, x[0], x[1], x[2])["total"].backward()
        opt.step()
    return iterations / (time.perf_counter() - t0)


def env_rate(steps: int, rendering: bool) -> float:
    """Environment steps/s of TileEnv with random actions: oracle reward (no rendering) or the
    translated reward (a 48 px frame rendered and encoded every second step)."""
    import torch

    from cbtools.ctrl.policy import env as E

    torch.set_num_threads(1)
    scenes = _scenes(3)
    reward = None
    if rendering:
        from cbtools.ctrl.policy.reward import TranslatedReward
        from cbtools.ctrl.translation.model import CtrlNet
        from cbtools.ctrl.videos.render import Renderer

        net = CtrlNet(48).eval()
        ctx = [(np.zeros((25, 100), np.float32), np.zeros((25, 3, 48, 48), np.float32))] * len(scenes)
        reward = TranslatedReward(net, ctx, Renderer(48), [s.target for s in scenes])
    env = E.TileEnv(scenes, reward=reward)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, done, trunc, _ = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
        if done or trunc:
            env.reset()
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def trpo_rate(steps: int) -> float:
    """TRPO (sb3-contrib) steps/s on the oracle reward, updates included."""
    from cbtools.ctrl.policy import env as E
    from cbtools.ctrl.policy import policy as P
    from cbtools.ctrl.policy.config import TrainPolicyConfig

    env = E.TileEnv(_scenes(3))
    _, stats = P.train(env, TrainPolicyConfig(reward="oracle", timesteps=steps, n_steps=min(1024, steps)), seed=0)
    env.close()
    return steps / stats.seconds


def _job(args):
    fn, a = args
    return globals()[fn](*a)


def both(fn: str, *a) -> tuple[float, float]:
    """(rate in 1 process, total rate of 2 processes doing the same work at once)."""
    one = _job((fn, a))
    with mp.get_context("spawn").Pool(2) as pool:
        two = sum(pool.map(_job, [(fn, a)] * 2))
    return one, two


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=400, help="frames rendered per process")
    ap.add_argument("--iterations", type=int, default=10, help="translation-model iterations")
    ap.add_argument("--steps", type=int, default=1000, help="environment steps per process")
    ap.add_argument("--trpo-steps", type=int, default=2048)
    args = ap.parse_args()
    rows = [("render 48 px, iso (frames/s)", *both("render_rate", args.frames, "iso")),
            ("render 48 px, bottom (frames/s)", *both("render_rate", args.frames, "bottom")),
            ("train-ctrl, batch 32 (iterations/s)", *both("train_rate", args.iterations)),
            ("environment, oracle reward (steps/s)", *both("env_rate", args.steps, False)),
            ("environment, translated reward (steps/s)", *both("env_rate", args.steps, True)),
            ("TRPO, oracle reward (steps/s)", *both("trpo_rate", args.trpo_steps))]
    two_threads = train_rate(args.iterations, threads=2)
    print(f"{'':44s} {'1 process':>10s} {'2 processes':>12s} {'ratio':>6s}")
    for name, one, two in rows:
        print(f"{name:44s} {one:10.1f} {two:12.1f} {two / one:5.2f}x")
    print(f"{'train-ctrl, batch 32, 2 threads (it/s)':44s} {two_threads:10.2f}")


if __name__ == "__main__":
    main()

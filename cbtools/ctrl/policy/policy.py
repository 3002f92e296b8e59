"""The CTRL policy (§3.4.4-3.4.5): TRPO from sb3-contrib on a `TileEnv`, stored as a state_dict.

`PolicyNet` holds one stable-baselines3 `ActorCriticPolicy` per head (one head: the
conditioned policy, or the policy of one scene; several: the per-scene mode, head k for the
k-th scene trained on) with an MLP of `layers` x `width` (tanh) for the actor and the critic,
exactly the network sb3-contrib's TRPO "MlpPolicy" trains, so a trained policy's state_dict
loads into it and the policy log stores plain tensors (sb3's zip format unpickles arbitrary
objects; read back with `weights_only=True`). With `ctx_size > 0` it also holds the CTRL
model (`cbtools.ctrl.translation.model.CtrlNet`) whose context encoder En_t gives the conditioned
policy's context vector from a scene's first frame, and the mean / std that normalise it
(buffers): `run-ctrl` then needs only the policy log and the scenes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn


def _space(n: int, low: float, high: float):
    import gymnasium as gym

    return gym.spaces.Box(low, high, (n,), np.float32)


def make_policy(n_obs: int, n_act: int, width: int, layers: int):
    """sb3's ActorCriticPolicy for Box(n_obs) -> Box([-1, 1]^n_act), the network TRPO trains."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    from cbtools.ctrl.policy.env import OBS_LIMIT

    return ActorCriticPolicy(_space(n_obs, -OBS_LIMIT, OBS_LIMIT), _space(n_act, -1.0, 1.0),
                             lr_schedule=lambda _: 0.0, **policy_kwargs(width, layers))


def policy_kwargs(width: int, layers: int) -> dict:
    """The policy_kwargs of TRPO's MlpPolicy that match `make_policy`."""
    return {"net_arch": {"pi": [width] * layers, "vf": [width] * layers}, "activation_fn": nn.Tanh}


class PolicyNet(nn.Module):
    """heads x ActorCriticPolicy (+ the CTRL context encoder); see the module docstring.

    n_obs, n_act : observation and action sizes; width, layers : the MLPs; heads : policies
    (per-scene mode: one per scene); ctx_size, ctx_z, ctx_batch_norm : the CtrlNet whose
    En_t encodes a scene's first frame (ctx_size 0: none).
    """

    def __init__(self, n_obs: int, n_act: int, width: int = 64, layers: int = 2, heads: int = 1,
                 ctx_size: int = 0, ctx_z: int = 0, ctx_batch_norm: int = 0):
        super().__init__()
        self.heads = nn.ModuleList([make_policy(n_obs, n_act, width, layers) for _ in range(heads)])
        self.ctrl = None
        if ctx_size:
            from cbtools.ctrl.translation.model import CtrlNet

            self.ctrl = CtrlNet(size=ctx_size, z=ctx_z, dropout=0.0, batch_norm=ctx_batch_norm)
            self.register_buffer("ctx_mean", torch.zeros(ctx_z))
            self.register_buffer("ctx_std", torch.ones(ctx_z))
        self._arch = {"n_obs": n_obs, "n_act": n_act, "width": width, "layers": layers, "heads": heads,
                      "ctx_size": ctx_size, "ctx_z": ctx_z, "ctx_batch_norm": ctx_batch_norm}

    @property
    def arch(self) -> dict:
        """Constructor arguments (the model log's arch)."""
        return dict(self._arch)

    @torch.no_grad()
    def act(self, obs: np.ndarray, head: int = 0) -> np.ndarray:
        """Deterministic action(s) (the Gaussian's mean, clipped to [-1, 1]) for obs (n_obs,) or (B, n_obs)."""
        x = torch.as_tensor(np.asarray(obs, np.float32))
        one = x.ndim == 1
        pol = self.heads[head]
        pol.set_training_mode(False)
        a = pol._predict(x[None] if one else x, deterministic=True).numpy()
        a = np.clip(a, -1.0, 1.0)
        return a[0] if one else a

    @torch.no_grad()
    def context(self, first_frames: np.ndarray) -> np.ndarray:
        """Normalised context vectors (S, ctx_z) of the scenes' first frames (S, H, W, 3) uint8:
        (En_t(O_0) - mean) / std."""
        if self.ctrl is None:
            raise ValueError("this policy has no context encoder")
        z = raw_context(self.ctrl, first_frames)
        return ((z - self.ctx_mean.numpy()) / self.ctx_std.numpy()).astype(np.float32)


@torch.no_grad()
def raw_context(ctrl, first_frames: np.ndarray) -> np.ndarray:
    """En_t of first frames (S, H, W, 3) uint8 -> (S, z) (eval mode)."""
    from cbtools.ctrl.translation.model import to_tensor

    ctrl.eval()
    z, _ = ctrl.encode_context(to_tensor(first_frames))
    return z.numpy().astype(np.float64)


@dataclass
class TrainStats:
    """What one TRPO run measured."""

    history: list[dict] = field(default_factory=list)
    """One row per TRPO update: timesteps, mean_return, final_distance_m, success (proxy)."""
    seconds: float = 0.0
    """Wall time of the run, s."""

    @property
    def steps_per_s(self) -> float:
        steps = self.history[-1]["timesteps"] if self.history else 0
        return steps / self.seconds if self.seconds else float("nan")


def _history_callback(rows: list, on_rollout=None):
    from stable_baselines3.common.callbacks import BaseCallback

    class History(BaseCallback):
        """Episode returns, final distances and success proxies, summarised per rollout."""

        def _on_training_start(self):
            self.ret = None
            self.eps: list[tuple[float, float, float]] = []

        def _on_step(self) -> bool:
            r = np.asarray(self.locals["rewards"], float)
            self.ret = r.copy() if self.ret is None else self.ret + r
            for i, (done, info) in enumerate(zip(self.locals["dones"], self.locals["infos"])):
                if done:
                    self.eps.append((float(self.ret[i]), info.get("final_distance", np.nan),
                                     float(info.get("success", False))))
                    self.ret[i] = 0.0
            return True

        def _on_rollout_end(self):
            if self.eps:
                e = np.array(self.eps)
                rows.append({"timesteps": int(self.num_timesteps), "mean_return": float(e[:, 0].mean()),
                             "final_distance_m": float(e[:, 1].mean()), "success": float(e[:, 2].mean()),
                             "episodes": len(e)})
            if on_rollout is not None:
                on_rollout(int(self.num_timesteps), rows[-1] if rows else {})
            self.eps = []

    return History()


N_ENVS = 4
"""Copies of the environment stepped together (sb3 DummyVecEnv, one process): the policy's
forward pass is batched over them; cfg.n_steps is split between them."""


def train(env, cfg, seed: int = 0, width: int = 64, layers: int = 2,
          on_rollout=None) -> tuple[PolicyNet, TrainStats]:
    """TRPO (sb3-contrib) on `env` (a TileEnv; N_ENVS copies by `TileEnv.copy`) for cfg.timesteps
    steps (cfg: TrainPolicyConfig: timesteps, n_steps per update, threads); a one-head PolicyNet
    and the learning curve. Deterministic for a seed (torch threads fixed, sb3 seeded).
    `on_rollout(timesteps, row)` is called after each rollout (progress), `row` the learning
    curve's newest entry ({} before the first finished episode)."""
    from sb3_contrib import TRPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(cfg.threads)
    n_envs = N_ENVS if cfg.n_steps >= 4 * N_ENVS else 1
    n_steps = int(max(2, min(cfg.n_steps, max(cfg.timesteps, 16)) // n_envs))
    envs = [env] + [env.copy() for _ in range(n_envs - 1)]
    vec = DummyVecEnv([lambda e=e: e for e in envs])
    model = TRPO("MlpPolicy", vec, n_steps=n_steps, batch_size=min(128, n_steps * n_envs), gamma=0.99,
                 gae_lambda=0.95, target_kl=0.01, seed=seed, device="cpu", verbose=0,
                 policy_kwargs=policy_kwargs(width, layers))
    stats = TrainStats()
    t0 = time.perf_counter()
    model.learn(total_timesteps=cfg.timesteps, callback=_history_callback(stats.history, on_rollout))
    stats.seconds = time.perf_counter() - t0
    for e in envs[1:]:
        e.close()
    net = PolicyNet(env.observation_space.shape[0], env.action_space.shape[0], width, layers)
    net.heads[0].load_state_dict(model.policy.state_dict())
    return net.eval(), stats


def rollout(net: PolicyNet, env, scene: int, head: int = 0) -> tuple[np.ndarray, bool, float]:
    """Run the deterministic policy once in scene `scene`: (tile poses of the T frames (T, 7),
    ended in a contact, return)."""
    obs, _ = env.reset(seed=0, options={"scene": scene})
    done, ret = False, 0.0
    while not done:
        obs, r, done, _, _ = env.step(net.act(obs, head))
        ret += r
    return env.last_poses.copy(), env.last_contact, ret

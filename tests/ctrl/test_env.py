"""TileEnv (cbtools.ctrl.policy.env) and the CTRL reward (cbtools.ctrl.policy.reward):
gymnasium's checker, seeded resets, contact, and the reward's properties (Eq 3.8-3.10)."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from cbtools.ctrl.policy import env as E
from cbtools.sim import ceiling as C


def make_scenes(targets=C.DEMO_TARGETS, cell="realistic"):
    """One phase-1 scene per target, the tile at the expert's nominal start."""
    from cbtools.ctrl.videos.scene import Scene
    from cbtools.lfd.demos.expert import nominal_start

    return [Scene(f"s{k}", 1, nominal_start(C.site(t, cell)), tuple(t), cell) for k, t in enumerate(targets)]


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    scenes = make_scenes()
    env = E.TileEnv(scenes, contexts=E.target_contexts(scenes))
    check_env(env, skip_render_check=True)
    env.close()


def test_seeded_resets_are_deterministic():
    env = E.TileEnv(make_scenes())
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=7)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(6):
            out.append(env.step(rng.uniform(-1, 1, 5).astype(np.float32))[0])
        runs.append(np.array(out))
    np.testing.assert_array_equal(runs[0], runs[1])
    picked = {env.reset(seed=s)[1]["scene"] for s in range(20)}
    assert len(picked) > 1                     # the seed draws the scene
    env.close()


def test_tile_orientation_is_yaw_after_tilt():
    from scipy.spatial.transform import Rotation

    q = E.tile_quat(0.3, 0.8)
    ref = (Rotation.from_euler("z", 0.8) * Rotation.from_euler("x", 0.3)).as_quat()
    assert np.allclose(q, ref) or np.allclose(q, -ref)


def test_contact_stops_the_tile_and_terminates():
    scenes = make_scenes()
    env = E.TileEnv(scenes)
    env.reset(options={"scene": 1})
    done, ret, k = False, 0.0, 0
    while not done:     # straight up, level and square: the 595 mm tile meets the flanges
        _, r, done, _, info = env.step(np.array([0, 0, 1, 0, 0], np.float32))
        ret += r
        k += 1
    assert info["contact"] and env.last_contact
    assert k < env.cfg.frames - 1
    poses = env.last_poses
    assert poses.shape == (env.cfg.frames, 7)
    # it stopped at the first contact: touching, under the flanges' top, and frozen there
    assert C.tile_overlaps(poses[-1:], env.boxes[1]).any()
    assert poses[-1, 2] < C.GRID_Z
    assert np.allclose(poses[k:], poses[k])
    # the frames not reached are scored as the frozen one
    rew = E.oracle_reward(scenes, env.cfg.frames)
    assert ret == pytest.approx(sum(rew(1, j, poses[j]) for j in range(1, env.cfg.frames)))
    env.close()


def test_workspace_bounds_clip_the_position():
    env = E.TileEnv(make_scenes(), cfg=E.EnvConfig(ik=False))
    env.reset(options={"scene": 0})
    for _ in range(12):
        env.step(np.array([-1, 0, -1, 0, 0], np.float32))
    lo, _ = env._bounds(0)
    assert env.state[0] == pytest.approx(lo[0]) and env.state[2] == pytest.approx(lo[2])


def test_expert_keyframes_pass_without_contact():
    """The scripted expert's insertion, driven through the action space, passes the opening:
    the task is feasible within T - 1 steps."""
    from scipy.spatial.transform import Rotation

    from cbtools.lfd.demos.expert import keyframes_low

    scenes = make_scenes()
    env = E.TileEnv(scenes)
    key, _ = keyframes_low(E.cell_of(scenes[1]), np.asarray(scenes[1].start), 0, 22.0, 45.0,
                           offset=0.075, level_bottom=0.09)
    eul = Rotation.from_quat(key[:, 3:]).as_euler("ZYX")
    states = np.c_[key[:, :3], eul[:, 2], eul[:, 0]]
    env.reset(options={"scene": 1})
    path = []
    for a, b in pairwise(states):
        m = int(np.ceil(np.max(np.abs(b - a) / env.scale)))
        path += [a + (b - a) * i / m for i in range(1, m + 1)]
    assert len(path) <= env.cfg.frames - 1
    path += [path[-1]] * (env.cfg.frames - 1 - len(path))
    for s in path:
        _, _, done, _, info = env.step(((s - env.state) / env.scale).astype(np.float32))
    assert done and not info["contact"]
    assert info["success"] and info["final_distance"] < 0.01
    env.close()


# -- reward ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_net():
    import torch

    from cbtools.ctrl.translation.model import CtrlNet

    torch.manual_seed(0)
    return CtrlNet(size=48, z=16, dropout=0.5, batch_norm=0).eval()


@pytest.fixture(scope="module")
def frames():
    """The tile at rest in cell (2, 0), shifted 10 cm, and 30 cm aside and 30 cm lower, iso view,
    48 px (a pixel of the iso view spans several cm at the grid)."""
    from cbtools.ctrl.videos.render import Renderer

    rest = C.site((2, 0)).target_pose()
    poses = np.stack([rest, rest + [0.10, 0, 0, 0, 0, 0, 0], rest + [0.3, 0, -0.3, 0, 0, 0, 0]])
    with Renderer(size=48, cell="realistic") as r:
        return r.render_many(poses, (2, 0), "iso")


def test_reward_identical_observation_is_the_maximum(small_net, frames):
    import torch

    from cbtools.ctrl.policy.reward import reward_value
    from cbtools.ctrl.translation.model import to_tensor

    with torch.no_grad():
        feat = small_net.encode(to_tensor(frames[:1]))[0]
    img = to_tensor(frames[0])
    assert reward_value(small_net, feat, img, frames[0], 1.0) == pytest.approx(0.0, abs=1e-7)
    assert reward_value(small_net, feat, img, frames[1], 1.0) < 0.0


def test_reward_orders_a_nearer_frame_above_a_farther_one(small_net, frames):
    import torch

    from cbtools.ctrl.policy.reward import reward_value
    from cbtools.ctrl.translation.model import to_tensor

    with torch.no_grad():
        feat = small_net.encode(to_tensor(frames[:1]))[0]
    img = to_tensor(frames[0])
    for alpha in (0.0, 1.0):
        near = reward_value(small_net, feat, img, frames[1], alpha)
        far = reward_value(small_net, feat, img, frames[2], alpha)
        assert near > far


def test_translated_reward_schedule_and_weights(small_net, frames):
    import torch

    from cbtools.ctrl.policy.reward import TranslatedReward, reward_value
    from cbtools.ctrl.translation.model import to_tensor
    from cbtools.ctrl.videos.render import Renderer

    t = 5
    with torch.no_grad():
        feats = small_net.encode(to_tensor(np.repeat(frames[:1], t, 0))).numpy()
    images = to_tensor(np.repeat(frames[:1], t, 0)).numpy()
    rest = C.site((2, 0)).target_pose()
    shifted = rest + [0.10, 0, 0, 0, 0, 0, 0]
    with Renderer(size=48, cell="realistic") as r:
        rew = TranslatedReward(small_net, [(feats, images)], r, [(2, 0)], "iso", 1.0)
        assert rew(0, 1, shifted) == 0.0 and rew(0, 3, shifted) == 0.0     # every second frame
        assert rew(0, 4, rest) == pytest.approx(0.0, abs=1e-7)
        raw = reward_value(small_net, feats[2], images[2], frames[1], 1.0)
        assert rew(0, 2, shifted) == pytest.approx(raw * (2 / 4) ** 2, rel=1e-5)
        assert rew(0, 4, shifted) == pytest.approx(raw, rel=1e-5)
        assert rew.renders == 2                 # the same pose renders once

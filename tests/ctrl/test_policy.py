"""The CTRL policy (cbtools.ctrl.policy.policy): TRPO learns on the oracle reward, the PolicyNet
round-trips through a model log, and the train-policy / run-ctrl stages."""

from __future__ import annotations

import numpy as np
import pytest
from test_env import make_scenes

from cbtools.ctrl.policy import env as E
from cbtools.ctrl.policy.config import TrainPolicyConfig
from cbtools.sim import ceiling as C


def test_trpo_learns_on_the_oracle_reward():
    """A real learning test: the mean episode return of the last TRPO updates is clearly above
    that of the first (the random policy)."""
    from cbtools.ctrl.policy.policy import train

    env = E.TileEnv(make_scenes(C.DEMO_TARGETS[1:2]))
    cfg = TrainPolicyConfig(reward="oracle", timesteps=3072, n_steps=512)
    _, stats = train(env, cfg, seed=0)
    env.close()
    ret = [row["mean_return"] for row in stats.history]
    dist = [row["final_distance_m"] for row in stats.history]
    assert len(ret) == 6
    assert np.mean(ret[-2:]) > np.mean(ret[:2]) + 0.5
    assert np.mean(dist[-2:]) < 0.7 * np.mean(dist[:2])
    assert stats.steps_per_s > 0


def test_training_is_deterministic_for_a_seed():
    from cbtools.ctrl.policy.policy import train

    cfg = TrainPolicyConfig(reward="oracle", timesteps=256, n_steps=128)
    out = []
    for _ in range(2):
        env = E.TileEnv(make_scenes(C.DEMO_TARGETS[:1]))
        net, stats = train(env, cfg, seed=3)
        env.close()
        out.append((net.state_dict(), stats.history))
    assert out[0][1] == out[1][1]
    for k, v in out[0][0].items():
        assert np.array_equal(v.numpy(), out[1][0][k].numpy()), k


@pytest.mark.parametrize("arch", [{"heads": 1}, {"heads": 3}, {"ctx_size": 16, "ctx_z": 8}])
def test_policy_net_round_trips_through_a_model_log(tmp_path, arch):
    import torch

    from cbtools.ctrl.policy.policy import PolicyNet
    from cbtools.log import LogWriter
    from cbtools.model_log import read_model, write_model

    torch.manual_seed(0)
    net = PolicyNet(n_obs=13, n_act=5, width=16, layers=2, **arch)
    for p in net.parameters():
        p.data.normal_()
    with LogWriter(tmp_path / "p.mcap") as w:
        write_model(w, "ctrl_policy", net.arch, net.state_dict(), {"mode": "conditioned"})
    back = read_model(tmp_path / "p.mcap", "ctrl_policy", "run-ctrl")
    assert back.extra == {"mode": "conditioned"}
    net2 = back.build()
    obs = np.random.default_rng(0).normal(size=(4, 13)).astype(np.float32)
    for h in range(arch.get("heads", 1)):
        np.testing.assert_array_equal(net.act(obs, h), net2.act(obs, h))
        a = net2.act(obs[0], h)
        assert a.shape == (5,) and np.all(np.abs(a) <= 1)


# -- the stages -----------------------------------------------------------------------------


def _policy_log(path, size: int, n_obs: int, extra: dict | None = None, heads: int = 1) -> None:
    """A tiny untrained conditioned policy (oracle context: the target cell) as train-policy writes it."""
    import torch

    from cbtools.ctrl.policy.policy import PolicyNet
    from cbtools.log import LogWriter
    from cbtools.model_log import write_model

    torch.manual_seed(0)
    net = PolicyNet(n_obs=n_obs, n_act=5, width=8, layers=1, heads=heads)
    ext = {"mode": "conditioned", "reward": "oracle", "context": "target", "view": "iso", "size": size,
           "cell": "realistic", "env": {"frames": 5}, "scenes": ["s0", "s1"], **(extra or {})}
    with LogWriter(path) as w:
        write_model(w, "ctrl_policy", net.arch, net.state_dict(), ext)


@pytest.fixture(scope="module")
def scenes16(tmp_path_factory):
    from cbtools.stage import run_stage

    out = tmp_path_factory.mktemp("scenes") / "scenes.mcap"
    run_stage("make-scenes", [], out, {"phase": 1, "n": 2, "size": 16, "views": "iso"}, seed=0)
    return out


def test_run_ctrl_end_to_end_writes_trials(tmp_path, scenes16):
    from cbtools.ctrl import names as N
    from cbtools.lfd import names as LN
    from cbtools.log import LogReader
    from cbtools.stage import run_stage

    pol = tmp_path / "policy.mcap"
    _policy_log(pol, 16, n_obs=E.N_STATE + 6 + 1 + 2)
    out = tmp_path / "trials.mcap"
    figures = run_stage("run-ctrl", [pol, scenes16], out, {})
    assert figures["ctrl_trials"] == 2
    with LogReader(out) as r:
        results = [m.msg for m in r.messages(LN.TRIAL_TOPIC.format(method=LN.CTRL_METHOD[1]))]
        assert [m.method for m in results] == ["ctrl", "ctrl"]
        assert all(m.failure_reason in ("collision", "arm_collision", "threshold", "unreachable", "")
                   for m in results)
        topics = set(r.topics())
        assert N.TILE_PATH_TOPIC.format(scene="s0") in topics
        frames = list(r.messages(N.EXECUTED_TOPIC.format(scene="s0", view="iso")))
        assert len(frames) == 5 and frames[0].msg.header.frame_id == "iso_camera_optical"
        assert "/trials/ctrl/summary" in topics


def test_run_ctrl_scenes_of_another_image_size_exit_2(tmp_path, scenes16, cli):
    from cbtest import assert_clean_failure

    pol = tmp_path / "policy48.mcap"
    _policy_log(pol, 48, n_obs=E.N_STATE + 6 + 1 + 2)
    out = tmp_path / "trials.mcap"
    r = cli("run-ctrl", pol, scenes16, "-o", out)
    assert_clean_failure(r, "16 px", "48 px", str(pol), out=out)


def test_run_ctrl_per_scene_policy_on_other_scenes_exit_2(tmp_path, scenes16, cli):
    from cbtest import assert_clean_failure

    pol = tmp_path / "per_scene.mcap"
    _policy_log(pol, 16, n_obs=E.N_STATE + 6 + 1, heads=2,
                extra={"mode": "per-scene", "context": "none", "scenes": ["s0", "s1"],
                       "targets": [[2, -1], [2, 0]], "starts": [[0, 0, 1.6], [0, 0, 1.6]]})
    out = tmp_path / "trials.mcap"
    r = cli("run-ctrl", pol, scenes16, "-o", out)
    assert_clean_failure(r, "'s0'", "per-scene", out=out)


def _ctrl_model_and_videos(tmp_path):
    """An untrained 16 px CTRL model log and a one-scene render-demos log (train-policy's inputs)."""
    import torch

    from cbtools.ctrl.translation.model import CtrlNet
    from cbtools.log import LogWriter
    from cbtools.model_log import write_model
    from cbtools.stage import run_stage

    torch.manual_seed(0)
    net = CtrlNet(size=16, z=8, dropout=0.5, batch_norm=0)
    model = tmp_path / "ctrl.mcap"
    with LogWriter(model) as w:
        write_model(w, "ctrl", net.arch, net.state_dict(), {"size": 16, "views": ["iso"]})
    videos = tmp_path / "videos.mcap"
    run_stage("render-demos", [], videos, {"scenes": 1, "size": 16, "frames": 5, "views": "iso"}, seed=0)
    return model, videos


@pytest.mark.parametrize("reward,mode", [("translated", "conditioned"), ("oracle", "conditioned"),
                                         ("translated", "per-scene")])
def test_train_policy_stage_writes_a_policy_run_ctrl_reads(tmp_path, scenes16, reward, mode):
    from cbtools.ctrl import names as N
    from cbtools.log import LogReader
    from cbtools.model_log import read_model
    from cbtools.stage import run_stage

    model, videos = _ctrl_model_and_videos(tmp_path)
    pol = tmp_path / "policy.mcap"
    figures = run_stage("train-policy", [model, videos, scenes16], pol,
                        {"reward": reward, "mode": mode, "timesteps": 64, "n_steps": 32}, seed=0)
    runs = 2 if mode == "per-scene" else 1
    assert figures["steps_per_s"] > 0 and figures["timesteps"] == 64 * runs
    metric = "s0_mean_return" if mode == "per-scene" else "mean_return"
    with LogReader(pol) as r:
        curve = [m.msg.position[0] for m in r.messages(N.TRAIN_TOPIC.format(metric=metric))]
    assert len(curve) == 2
    log = read_model(pol, "ctrl_policy", "run-ctrl")
    assert log.extra["context"] == ("none" if mode == "per-scene" else "ctrl" if reward == "translated" else "target")
    assert len(log.build().heads) == runs
    out = tmp_path / "trials.mcap"
    assert run_stage("run-ctrl", [pol, scenes16], out, {"frames": False})["ctrl_trials"] == 2


def test_train_policy_reports_steps_and_the_mean_return(tmp_path, scenes16, monkeypatch, capsys):
    """Progress in environment steps, with the learning curve's latest mean return (off a
    terminal: a line per interval, here every update)."""
    from cbtools.stage import run_stage

    monkeypatch.setenv("CBTOOLS_PROGRESS_S", "0")
    model, videos = _ctrl_model_and_videos(tmp_path)
    capsys.readouterr()
    run_stage("train-policy", [model, videos, scenes16], tmp_path / "policy.mcap",
              {"reward": "oracle", "mode": "conditioned", "timesteps": 64, "n_steps": 32}, seed=0, quiet=False)
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("train-policy: steps")]
    assert lines, err
    assert any("32/64" in x for x in lines) and "64/64 (100%)" in lines[-1], err
    assert "mean_return" in lines[-1], err

"""The SB3 VecEnv over the batched env (agents.vec_env.BatchedVecEnv): DummyVecEnv's results bit for
bit (same-step autoreset, terminal_observation, TimeLimit.truncated, reset_infos, seeds), the VecEnv
methods, VecNormalize/VecMonitor on top, PPO trains, saves, reloads and evaluates; the train config's
vec_env option."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize  # noqa: E402

from agents.config import ConfigError, validate  # noqa: E402
from agents.envs import make_vec_env  # noqa: E402
from agents.vec_env import BatchedVecEnv  # noqa: E402
from tests.test_vector import assert_same  # noqa: E402
from tt_envs.wrappers import EnvFactory  # noqa: E402

ENV_ID = "TargetTrack-PUMA-v0"
KW = {"episode_length": 0.1, "agent_dt": 0.02, "randomize": True}


@pytest.mark.parametrize("action_mode", ["gains", "torque"])
def test_batched_vec_env_equals_dummy(action_mode):
    kw = {**KW, "action_mode": action_mode}
    n = 3
    ours = BatchedVecEnv(ENV_ID, n, kw)
    ref = DummyVecEnv([EnvFactory(ENV_ID, kw) for _ in range(n)])
    for venv in (ours, ref):
        venv.seed(5)
        venv.set_options({"scenario": {"stiffness": 2e4}})
    obs, obs_r = ours.reset(), ref.reset()
    np.testing.assert_array_equal(obs, obs_r)
    for info, info_r in zip(ours.reset_infos, ref.reset_infos, strict=True):
        assert_same(info, info_r)
    assert all(info["scenario"]["stiffness"] == 2e4 for info in ours.reset_infos)
    rng = np.random.default_rng(1)
    dones = 0
    for _ in range(13):
        a = (0.3 * rng.uniform(-1, 1, (n, *ours.action_space.shape))).astype(np.float32)
        out, out_r = ours.step(a), ref.step(a)
        for x, y in zip(out[:3], out_r[:3], strict=True):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(x, y)
        for info, info_r in zip(out[3], out_r[3], strict=True):
            assert_same(info, info_r)
        dones += int(out[2].sum())
        for info, info_r in zip(ours.reset_infos, ref.reset_infos, strict=True):
            assert_same(info, info_r)
    assert dones >= n  # episodes of 5 steps: every env ended and was reset inside the run
    assert ours.get_attr("n_physics") == ref.get_attr("n_physics")
    default = ours.get_attr("safety_penalty")[0]
    ours.set_attr("safety_penalty", 50.0, indices=[1])
    assert ours.get_attr("safety_penalty") == [default, 50.0, default]
    assert ours.env_method("episode_metrics", indices=0)[0]["cost"] == ref.env_method("episode_metrics",
                                                                                       indices=0)[0]["cost"]
    assert ours.env_is_wrapped(VecMonitor) == [False] * n
    assert ours.seed(3) == [3, 4, 5]
    ours.close()
    ref.close()


def test_ppo_trains_saves_reloads_and_evaluates(tmp_path):
    venv = VecNormalize(make_vec_env([EnvFactory(ENV_ID, KW)] * 4, kind="batched", reward_floor=-20.0))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=2, seed=0, device="cpu")
    model.learn(2048)
    model.save(tmp_path / "model.zip")
    venv.save(str(tmp_path / "vecnormalize.pkl"))
    eval_env = VecNormalize.load(str(tmp_path / "vecnormalize.pkl"),
                                 make_vec_env([EnvFactory(ENV_ID, KW)], kind="batched"))
    eval_env.training, eval_env.norm_reward = False, False
    loaded = PPO.load(tmp_path / "model.zip", device="cpu")
    mean, std = evaluate_policy(loaded, eval_env, n_eval_episodes=4)
    assert np.isfinite(mean) and mean < 0.0
    obs = eval_env.reset()
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0],
                                  model.predict(obs, deterministic=True)[0])
    venv.close()
    eval_env.close()


BASE = {"name": "t", "env_id": ENV_ID, "env_kwargs": {"agent_dt": 15.0}, "algorithm": "PPO",
        "total_timesteps": 10}


def test_train_config_vec_env(tmp_path, capsys):
    assert validate(BASE, check_env=False)["vec_env"] == "batched"
    for kind in ("batched", "subproc", "dummy"):
        assert validate({**BASE, "vec_env": kind}, check_env=False)["vec_env"] == kind
    with pytest.raises(ConfigError, match=r"vec_env='threads' is not allowed; choose one of \['batched', 'subproc', "
                                          r"'dummy'\]"):
        validate({**BASE, "vec_env": "threads"}, check_env=False)
    # tt-train refuses the Python loop on the batched env before anything runs (tt-tune reads the same
    # configs and builds no vector env, so the config reader itself accepts it).
    from agents.train import main as train_main

    validate({**BASE, "env_kwargs": {"inner_loop": "python"}}, check_env=False)
    assert train_main(["--config", "configs/train/puma_gains.yaml", "--env-kwargs", "inner_loop=python",
                       "--out", str(tmp_path / "run"), "--quiet"]) == 2
    assert "env_kwargs.inner_loop='python' needs vec_env: dummy or subproc" in capsys.readouterr().err
    with pytest.raises(ValueError, match="vec_env='batched' needs every env built alike"):
        make_vec_env([EnvFactory(ENV_ID, KW, [{"stiffness": 1e4}])], kind="batched")

"""What makes every action space learnable (issue 31): the bounded training reward, the refused reward
floor, the safe start of PPO and SAC, and the untrained policy of every study config on its held-out set."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import tt_envs
from agents.config import ConfigError, load_config, validate
from agents.envs import bounded_reward, make_vec_env, steps_per_episode
from agents.train import new_model, untrained_policy
from tt_envs.wrappers import EnvFactory

gym.register_envs(tt_envs)
REPO = Path(__file__).resolve().parents[1]
#: The action-space study's configs (scripts/make_action_space_configs.py), PPO and SAC.
STUDY = sorted(p for p in (REPO / "configs" / "train").glob("p*_*.yaml")
               if not p.stem.endswith(("_schedule", "_gains", "_residual")))
BASE = {"name": "t", "env_id": "TargetTrack-Planar-v0", "env_kwargs": {"episode_length": 1.0}, "algorithm": "PPO",
        "total_timesteps": 10}


def test_the_study_has_every_mode_with_both_algorithms():
    from tt_envs.envs.options import ACTION_MODES

    names = {p.stem for p in STUDY}
    for robot in ("puma", "planar"):
        for mode in ("torque", "impedance", "impedance_variable", "residual_tt", "residual_hc", "gains_step",
                     "gains_episode"):
            assert {f"{robot}_{mode}", f"{robot}_{mode}_sac"} <= names
    modes = {load_config(p, check_env=False)["env_kwargs"]["action_mode"] for p in STUDY}
    assert modes == set(ACTION_MODES)


@pytest.mark.parametrize("errors, stopped, step, expected", [
    (-0.01, False, 3, -0.01),     # a normal step: its error terms
    (-5.0, False, 3, -0.2),       # capped at cap = 10 / s x 0.02 s
    (-0.01, True, 3, -0.2 * 8),   # a stop at step 3 of 10: it and the 7 steps it cut off
    (-0.01, True, 10, -0.2),      # a stop on the last step: that step alone
])
def test_bounded_reward_of_one_step(errors, stopped, step, expected):
    assert bounded_reward(errors, stopped, step, cap=0.2, n_steps=10) == pytest.approx(expected)


def test_bounded_reward_keeps_a_stop_dearer_than_any_finish():
    """For every step at which an episode could stop, the charge is at least what finishing it costs, for
    any error terms; and the wrapper on a real env pays exactly that, while VecMonitor sees the env's."""
    rng = np.random.default_rng(0)
    n, cap = 12, 0.3
    for _ in range(200):
        errors = -rng.exponential(rng.choice([0.01, 1.0]), n)
        for c in range(1, n + 1):
            rest = zip(range(c, n + 1), errors[c - 1:], strict=True)
            finish = sum(bounded_reward(e, False, k, cap, n) for k, e in rest)
            assert bounded_reward(errors[c - 1], True, c, cap, n) <= finish + 1e-12  # sums round
    # A PUMA in torque mode at the motors' range, pushed into the wall: it stops on the force limit.
    kw = {"action_mode": "torque", "torque_scale": [300.0] * 3 + [60.0] * 3, "episode_length": 3.0, "agent_dt": 0.05}
    venv = make_vec_env([EnvFactory("TargetTrack-PUMA-v0", kw)], reward_cap=4.0, kind="dummy")
    assert venv.cap == pytest.approx(0.2) and venv.steps_per_episode == steps_per_episode(0.05, 3.0) == 60
    venv.seed(0)
    venv.reset()
    seen, k = [], 0
    while True:
        k += 1
        _, rewards, dones, infos = venv.step(np.full((1, 6), 0.3, dtype=np.float32))
        seen.append(float(rewards[0]))
        if dones[0]:
            break
    info = infos[0]
    assert info["force_limit_exceeded"] and k < 60
    assert seen[-1] == pytest.approx(-0.2 * (60 - k + 1))
    assert info["episode"]["r"] < seen[-1] - 100  # VecMonitor, below: the env's own charge, thousands
    venv.close()


def test_reward_floor_is_refused_where_it_reopens_the_loophole():
    per_step = {**BASE, "env_kwargs": {"episode_length": 1.0, "agent_dt": 0.02}}
    with pytest.raises(ConfigError, match=r"reward_floor=-20.0 on a per-step config \(agent_dt 0.02 s < "
                                          r"episode_length 1 s\) makes ending early cheaper than finishing; "
                                          "use reward_cap"):
        validate({**per_step, "reward_floor": -20.0})
    episode_level = {**BASE, "env_kwargs": {"episode_length": 1.0, "agent_dt": 1.0}}
    assert validate({**episode_level, "reward_floor": -20.0})["reward_floor"] == -20.0
    assert validate({**per_step, "reward_cap": 5})["reward_cap"] == 5.0
    with pytest.raises(ConfigError, match="reward_cap=0 must be null or a number > 0"):
        validate({**per_step, "reward_cap": 0})
    with pytest.raises(ConfigError, match="choose one"):
        validate({**episode_level, "reward_floor": -1.0, "reward_cap": 5.0})


@pytest.mark.parametrize("algorithm", ["PPO", "SAC"])
def test_safe_start_acts_exactly_zero_with_the_configured_spread(algorithm):
    cfg = validate({**BASE, "env_id": "TargetTrack-PUMA-v0", "env_kwargs": {"action_mode": "torque"},
                    "algorithm": algorithm, "policy_kwargs": {"log_std_init": -2.5}})
    if algorithm == "SAC":
        assert cfg["hyperparameters"]["learning_starts"] == 0  # no uniform warm-up over the box
    venv = make_vec_env([EnvFactory(cfg["env_id"], cfg["env_kwargs"])], kind="dummy")
    model = new_model(cfg, venv)
    obs = np.random.default_rng(0).normal(0, 3, (64, *venv.observation_space.shape)).astype(np.float32)
    action, _ = model.predict(obs, deterministic=True)
    assert np.abs(action).max() < 1e-6
    import torch

    with torch.no_grad():
        t = torch.as_tensor(obs)
        if algorithm == "SAC":
            _, log_std, _ = model.policy.actor.get_action_dist_params(t)
        else:
            log_std = model.policy.log_std.expand(64, -1)
    np.testing.assert_allclose(log_std.detach().numpy(), -2.5, atol=1e-6)
    venv.close()


@pytest.mark.parametrize("cfg_path", STUDY, ids=lambda p: p.stem)
def test_every_untrained_study_policy_is_the_zero_action(cfg_path):
    """The first point of every learning curve (PPO or SAC) acts exactly the zero action, on any observation,
    through its fresh observation statistics: what the next test runs on the held-out sets."""
    cfg = load_config(cfg_path)
    policy = untrained_policy(cfg)
    obs = np.random.default_rng(0).normal(0, 100, (32, *policy.observation_space.shape)).astype(np.float32)
    action, _ = policy.predict(obs)
    assert action.shape == (32, *policy.action_space.shape) and not action.any()


def _zero_action_settings() -> dict[str, tuple[str, dict, str]]:
    """The study's distinct (env, keywords, held-out set), the training draw left out."""
    out = {}
    for path in STUDY:
        cfg = load_config(path, check_env=False)
        kw = {k: v for k, v in cfg["env_kwargs"].items() if k != "randomize"}
        out[f"{cfg['env_id']} {sorted(kw.items())}"] = (cfg["env_id"], kw, cfg["eval"]["heldout"])
    return out


ZERO = _zero_action_settings()


@pytest.mark.parametrize("key", sorted(ZERO))
def test_no_untrained_study_policy_ends_a_heldout_episode_early(key):
    """The zero action (every untrained study policy, above) on each full held-out set, once per distinct
    env setting of the study's configs: no episode ends early."""
    from agents.config import load_heldout_set
    from agents.envs import heldout_env_kwargs
    from agents.heldout import evaluate_heldout

    env_id, kw, heldout = ZERO[key]
    hs = load_heldout_set(heldout, env_id)
    res = evaluate_heldout(None, env_id, heldout_env_kwargs(env_id, kw, hs.env_kwargs), hs.scenarios)
    assert res["n_scenarios"] == 20
    assert res["n_diverged"] + res["n_force_limit"] == 0, [r["name"] for r in res["per_scenario"]
                                                           if r["diverged"] or r["force_limit_exceeded"]]

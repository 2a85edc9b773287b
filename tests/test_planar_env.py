"""TargetTrack-Planar-v0 through the Gymnasium API: checkers, errors, determinism, the return identity."""

import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import tt_envs  # noqa: F401
from tests.test_protective_stop import assert_divergence_stop
from tt_envs.robots.planar.env import PlanarWallEnv


@pytest.mark.parametrize("controller", list(PlanarWallEnv.controllers))
def test_gymnasium_and_sb3_checkers_pass(controller):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("TargetTrack-Planar-v0", controller=controller, episode_length=0.5)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(PlanarWallEnv(controller=controller, episode_length=0.5), warn=True)
    env.close()


def test_make_by_module_path_in_a_fresh_process():
    code = ("import gymnasium as gym, sys; env = gym.make('tt_envs:TargetTrack-Planar-v0'); "
            "env.reset(seed=0); env.step(env.action_space.sample()); "
            "assert 'tt_envs' in sys.modules; print(type(env.unwrapped).__name__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "PlanarWallEnv"


def test_action_zero_is_exactly_the_nominal_controller_and_one_is_a_decade():
    env = PlanarWallEnv(controller="hybrid", episode_length=0.1, gain_decades=1.0)
    env.reset(seed=0)
    env.step(np.zeros(5))
    assert env.law.gains == PlanarWallEnv.controllers["hybrid"].nominal_gains
    env.step(np.array([1.0, -1.0, 0.0, 0.5, 0.0]))
    k0 = PlanarWallEnv.controllers["hybrid"].nominal_gains
    assert env.law.gains["kp"] == pytest.approx(10 * k0["kp"])
    assert env.law.gains["ki"] == pytest.approx(0.1 * k0["ki"])
    assert env.law.gains["c1"] == pytest.approx(math.sqrt(10) * k0["c1"])
    env_f = PlanarWallEnv(controller="force")
    assert env_f.action_space.shape == (len(PlanarWallEnv.controllers["force"].action_gains),)


def _run(env, actions):
    obs, _ = env.reset(seed=123)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_two_runs_with_one_seed_are_identical():
    rng = np.random.default_rng(7)
    actions = rng.uniform(-0.5, 0.5, size=(50, 5))
    o1, r1 = _run(PlanarWallEnv(controller="target_tracking", episode_length=1.0), actions)
    o2, r2 = _run(PlanarWallEnv(controller="target_tracking", episode_length=1.0), actions)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)


@pytest.mark.parametrize("controller", ["target_tracking", "hybrid"])
def test_return_equals_minus_weighted_error_integral_from_info(controller):
    """With one physics step per agent step, info gives the whole trajectory: integrate it ourselves."""
    wx, wf, sx, sf = 2.0, 0.5, 0.02, 4.0
    env = PlanarWallEnv(controller=controller, agent_dt=0.001, episode_length=0.8, position_weight=wx,
                        force_weight=wf, position_scale=sx, force_scale=sf, surface="ramp", ramp_start=0.0)
    env.reset(seed=0)
    ret, integral_x, integral_f = 0.0, 0.0, 0.0
    S = env.delta
    while True:
        _, r, term, trunc, info = env.step(np.zeros(env.action_space.shape))
        ret += r
        e = info["x_des"] - info["x"]
        e[2] = math.remainder(e[2], 2 * math.pi)
        integral_x += 0.001 * np.linalg.norm(S * e)
        integral_f += 0.001 * np.linalg.norm((1 - S) * (info["f_des"] - info["f"]))
        assert r == pytest.approx(info["reward_position"] + info["reward_force"], abs=1e-15)
        if term or trunc:
            break
    assert not term and trunc
    assert ret == pytest.approx(-(wx * integral_x / sx + wf * integral_f / sf), rel=1e-9)
    assert integral_x > 0 and integral_f > 0


def test_return_equals_metric_integral_with_default_agent_step():
    env = PlanarWallEnv(controller="hybrid", episode_length=1.03)  # last agent step is partial
    env.reset(seed=0)
    ret, steps = 0.0, 0
    while True:
        _, r, term, trunc, info = env.step(np.zeros(5))
        ret += r
        steps += 1
        if term or trunc:
            break
    m = info["episode_metrics"]
    assert steps == 52 and m["n_samples"] == 1030
    assert ret == pytest.approx(-(m["position_integral"] / 0.01 + m["force_integral"] / 10.0), rel=1e-12)


def test_divergence_terminates_with_flag_and_finite_observation():
    # Full motor torque with no controller spins the arm past max_joint_speed: a run-away simulation.
    # (A wall too stiff for the 1 ms explicit contact, 1e9 N/m, is now refused at the door.)
    env = PlanarWallEnv(action_mode="torque", torque_scale=150.0, episode_length=2.0, force_limit=1e12)
    obs, _ = env.reset(seed=0)
    for _ in range(100):
        obs, r, term, trunc, info = env.step(np.ones(3))
        if term or trunc:
            break
    assert term
    assert_divergence_stop(env, r, info)
    assert np.isfinite(obs).all() and env.observation_space.contains(obs)
    with pytest.raises(RuntimeError):
        env.step(np.zeros(3))
    env.reset(seed=0)  # and the env is usable again, with the flag cleared
    assert not env._diverged and env.data.time == 0.0


def test_observation_blocks_match_info():
    env = PlanarWallEnv(controller="target_tracking")
    env.reset(seed=0)
    for _ in range(10):
        obs, _, _, _, info = env.step(np.zeros(5))
    layout = env.observation_layout
    assert sum(size for _, size, _ in layout) == env.observation_space.shape[0]
    blocks, i = {}, 0
    for name, size, _ in layout:
        blocks[name] = obs[i:i + size]
        i += size
    np.testing.assert_allclose(blocks["x"], info["x"], rtol=1e-6)
    np.testing.assert_allclose(blocks["f"], info["f"], rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(blocks["qpos"], env.data.qpos, rtol=1e-6)
    assert blocks["phase"][2] == pytest.approx(info["time"] / 15.0, rel=1e-6)
    assert blocks["X_e"][0] == 0.0 and blocks["F_e"][1] == 0.0 and blocks["F_e"][2] == 0.0


@pytest.mark.parametrize("action, match", [
    (np.array([np.nan, 0, 0, 0, 0]), "non-finite"),
    (np.zeros(4), "shape"),
    (np.zeros((1, 5)), "shape"),
])
def test_bad_actions_raise_naming_the_problem(action, match):
    env = PlanarWallEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"wall_stifness": 1e4}, TypeError, "wall_stifness.*allowed keywords.*wall_stiffness"),
    ({"controller": "pid"}, ValueError, "controller='pid'.*target_tracking"),
    ({"surface": "bumpy"}, ValueError, "surface='bumpy'"),
    ({"gains": {"kp": -5.0}}, ValueError, "kp=-5.0"),
    ({"gains": {"kq": 5.0}}, ValueError, "kq"),
    ({"agent_dt": 0.0015}, ValueError, "agent_dt=0.0015"),
    ({"hand_angle": 2.0}, ValueError, "hand_angle=2.0"),
    ({"wall_stiffness": float("nan")}, ValueError, "wall_stiffness=nan"),
    ({"desired_force": -10}, ValueError, "desired_force=-10"),
    ({"render_mode": "ascii"}, ValueError, "render_mode='ascii'"),
    ({"episode_length": 1e-4}, ValueError, "episode_length=0.0001 is shorter than one physics step"),
])
def test_bad_keywords_raise_naming_the_value(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        gym.make("TargetTrack-Planar-v0", **kwargs)


def test_pickles_with_its_keywords():
    import pickle

    env = PlanarWallEnv(controller="hybrid", surface="ramp", hand_angle=0.5)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.controller == "hybrid" and clone.hand_angle == 0.5 and clone.surface.kind == "ramp"


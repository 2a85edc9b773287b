"""The core's structure: one robot registry, shared keywords declared once, Gymnasium's conventions,
named records with a batch axis, and the compiled step's outputs."""

import pickle

import gymnasium as gym
import numpy as np
import pytest

import tt_envs
from tt_envs.engine.records import Batch
from tt_envs.envs.options import SharedOptions
from tt_envs.registry import ROBOTS, robot


def test_registry_is_what_gymnasium_registered():
    assert list(tt_envs.ENV_IDS) == [r.env_id for r in ROBOTS]
    for r in ROBOTS:
        assert gym.spec(r.env_id).entry_point == r.entry_point
        assert isinstance(gym.make(r.env_id).unwrapped, r.env_class())
        assert robot(r.name) is r and robot(r.env_id) is r
    with pytest.raises(ValueError, match="no robot 'nope'"):
        robot("nope")


@pytest.mark.parametrize("r", ROBOTS, ids=lambda r: r.name)
def test_every_env_takes_every_shared_keyword_with_its_default(r):
    keywords = r.env_class().keywords()
    assert set(SharedOptions.names()) <= set(keywords)
    env = gym.make(r.env_id, agent_dt=0.05, episode_length=1.0).unwrapped
    assert env.options.agent_dt == 0.05 and env.options.episode_length == 1.0
    # Gymnasium's MujocoEnv names: dt is the agent step, frame_skip physics steps of model.opt.timestep.
    assert env.dt == pytest.approx(0.05) and env.frame_skip == 50
    assert env.frame_skip * env.model.opt.timestep == pytest.approx(env.dt)


@pytest.mark.parametrize("r", ROBOTS, ids=lambda r: r.name)
def test_pickle_keeps_robot_and_shared_keywords(r):
    env = gym.make(r.env_id, controller="hybrid", agent_dt=0.04, action_mode="residual", episode_length=0.2).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert (clone.controller, clone.agent_dt, clone.action_mode, clone.episode_length) == ("hybrid", 0.04,
                                                                                          "residual", 0.2)
    a = np.full(env.action_space.shape, 0.3)
    for e in (env, clone):
        e.reset(seed=5)
    np.testing.assert_array_equal(env.step(a)[0], clone.step(a)[0])


@pytest.mark.parametrize("kwargs, match", [
    ({"desired_force": "10"}, "desired_force='10' must be a number"),
    ({"agent_dt": True}, "agent_dt=True must be a number"),
    ({"gain_decades": 400.0}, "gain_decades=400.0 must be <= 6.0"),
    ({"action_mode": 1}, "action_mode=1 is not allowed"),
    ({"gains": {"kp": True}}, "gains: kp=True must be a number"),
    ({"physics_dt": 0.01}, "physics_dt=0.01 is too coarse"),
    ({"nope": 1}, "unknown keyword"),
])
def test_shared_keywords_are_checked_once_for_every_robot(kwargs, match):
    for r in ROBOTS:
        with pytest.raises((ValueError, TypeError), match=match):
            gym.make(r.env_id, **kwargs)


def test_env_buffers_are_rows_of_a_batch_of_one():
    env = gym.make("TargetTrack-PUMA-v0").unwrapped
    full = env._batch.arrays
    assert full["st.x"].shape == (1, 6) and np.shares_memory(full["st.x"], env._x)
    assert full["out.obs"].shape == (1, env.observation_space.shape[0])
    assert full["log.x"].shape == (1, env.n_physics, 6)


def test_batch_rows_share_one_buffer_per_name():
    batch = Batch(3, 0)
    rows = [batch.row(i) for i in range(3)]
    views = [b.zeros("x", 4) for b in rows]
    views[2][:] = 7.0
    assert batch.arrays["x"].shape == (3, 4) and (batch.arrays["x"][2] == 7.0).all() and (views[0] == 0).all()
    with pytest.raises(ValueError, match="batch buffer 'x'"):
        rows[1].zeros("x", 5)
    with pytest.raises(ValueError, match="needs size >= 1"):
        Batch(0, 0)


@pytest.mark.parametrize("r", ROBOTS, ids=lambda r: r.name)
def test_compiled_step_returns_fresh_observations_and_refuses_bad_actions_unchanged(r):
    env = gym.make(r.env_id, episode_length=0.1).unwrapped
    obs0, _ = env.reset(seed=1)
    a = np.full(env.action_space.shape, 0.2)
    obs1, *_ = env.step(a)
    assert obs1.dtype == np.float32 and not np.shares_memory(obs0, obs1) and not np.shares_memory(obs1, env._out.obs)
    state = (env.data.qpos.copy(), env._k, env.law.gain_vector.copy())
    bad = a.copy()
    bad[0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(env.action_space.shape[0] + 1))
    np.testing.assert_array_equal(env.data.qpos, state[0])
    assert env._k == state[1]
    np.testing.assert_array_equal(env.law.gain_vector, state[2])
    # Out-of-range actions are clipped as SB3 does: the same step as the clipped action.
    twin = gym.make(r.env_id, episode_length=0.1).unwrapped
    twin.reset(seed=1)
    twin.step(a)
    big = np.full(env.action_space.shape, 5.0)
    np.testing.assert_array_equal(env.step(big)[0], twin.step(np.ones(env.action_space.shape))[0])

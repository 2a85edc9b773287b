"""The public seams other packages use instead of the envs' private buffers (issue 32): the episode
flags' one rule, ``control_inputs``, the platform's ``leg_readings`` and the vector env's
``step_envs``, each against an independent computation."""

from __future__ import annotations

import itertools

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import tt_envs  # noqa: F401
from tt_envs.engine.episode import episode_flags, episode_flags_py
from tt_envs.jit import njit
from tt_envs.vector import TargetTrackVectorEnv


@njit
def _compiled_flags(diverged, force_exceeded, k, n_physics):
    return episode_flags(diverged, force_exceeded, k, n_physics)


FLAG_CASES = list(itertools.product([False, True], [False, True], [0, 9, 10, 11]))


@pytest.mark.parametrize("diverged, force_exceeded, k", FLAG_CASES)
def test_episode_flags_follow_the_episode_end_rule(diverged, force_exceeded, k):
    """Terminated by a stop, truncated at the last physics step otherwise, never both; compiled and
    Python agree."""
    expected = (diverged or force_exceeded, not (diverged or force_exceeded) and k >= 10)
    assert episode_flags_py(diverged, force_exceeded, k, 10) == expected
    assert tuple(bool(v) for v in _compiled_flags(diverged, force_exceeded, k, 10)) == expected


def test_an_env_reports_the_flags_its_step_returned():
    env = gym.make("TargetTrack-Planar-v0", episode_length=0.05)
    env.reset(seed=0)
    base, done = env.unwrapped, False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        done = terminated or truncated
        assert base.episode_flags() == (terminated, truncated)
    assert truncated and not terminated and "episode_metrics" in info


def test_control_inputs_are_copies_of_what_the_law_reads():
    """After a reset (sensed at the state MuJoCo holds; a step senses before its last ``mj_step``):
    ``x`` and ``J`` against MuJoCo's own tool site and site Jacobian (the planar task: x, y and the
    tool's angle); changing the record leaves the env alone."""
    env = gym.make("TargetTrack-Planar-v0")
    env.reset(seed=1)
    base = env.unwrapped
    now = base.control_inputs()
    m, d = base.model, base.data
    np.testing.assert_allclose(now.x[:2], d.site("tool").xpos[:2], atol=1e-12)
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, jacr, m.site("tool").id)
    np.testing.assert_allclose(now.J, np.vstack([jacp[:2], jacr[2:]]), atol=1e-9)
    assert now.dt == base.dt_physics and now.desired_force.shape == (3,)
    now.J[:] = 0.0
    assert np.abs(base.control_inputs().J).max() > 0.1


def test_leg_readings_are_the_simulated_leg_lengths():
    env = gym.make("TargetTrack-Stewart-v0", pose_source="fk")
    env.reset(seed=2)
    base = env.unwrapped
    legs = base.leg_readings()
    np.testing.assert_allclose(legs.lengths, base.platform.home_lengths + base.data.qpos[base._slide_qadr_i],
                               atol=1e-12)
    assert base.fk_tolerance == 1e-12 and base.fk_max_iterations == 20


def test_step_envs_is_the_single_envs_step():
    vec = TargetTrackVectorEnv(2, robot="planar", autoreset_mode=AutoresetMode.DISABLED, episode_length=0.02)
    single = gym.make("TargetTrack-Planar-v0", episode_length=0.02)
    for i in range(2):
        vec.reset_env(i, seed=5 + i)
    single.reset(seed=5)
    a = np.full((2, *vec.single_action_space.shape), 0.3)
    done = False
    while not done:
        out = vec.step_envs(a)
        obs, reward, terminated, truncated, info = single.step(a[0])
        np.testing.assert_array_equal(out.obs[0], obs)
        assert out.rewards[0] == reward and (out.terminated[0], out.truncated[0]) == (terminated, truncated)
        assert out.infos[0].keys() == info.keys()
        np.testing.assert_array_equal(out.infos[0]["x"], info["x"])
        done = terminated or truncated
    assert "episode_metrics" in out.infos[0] and out.infos[0]["episode_metrics"] == info["episode_metrics"]
    with pytest.raises(RuntimeError, match="have ended and were not reset"):
        vec.step_envs(a)
    vec.close()


def test_step_envs_needs_the_callers_resets():
    vec = TargetTrackVectorEnv(1, robot="planar")
    vec.reset(seed=0)
    with pytest.raises(RuntimeError, match="autoreset_mode=DISABLED"):
        vec.step_envs(np.zeros((1, *vec.single_action_space.shape)))
    vec.close()

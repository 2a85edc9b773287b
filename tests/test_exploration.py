"""Safe first exploration in every env and action mode, and where the torque mode's scale comes from.

SB3's first rollouts explore with a per-step Gaussian of std ``exp(-2) = 0.135`` about the policy's
(near-zero) mean. In every env and action mode at least 9 of 10 nominal episodes must survive that, and
the zero action must finish: otherwise training starts from a stream of protective stops (issue 31).
"""

import gymnasium as gym
import numpy as np
import pytest

import tt_envs  # noqa: F401
from tt_envs.envs.options import ACTION_MODES
from tt_envs.envs.scales import EXPLORATION_STD, derive_torque_scale, gaussian_finishes, round_up
from tt_envs.registry import ROBOTS

CASES = [(r.env_id, mode) for r in ROBOTS for mode in ACTION_MODES]


@pytest.mark.parametrize("env_id, mode", CASES)
def test_gaussian_exploration_at_sb3s_initial_std_finishes_and_the_zero_action_finishes(env_id, mode):
    assert EXPLORATION_STD == pytest.approx(0.1353, abs=1e-4)
    finished = gaussian_finishes(env_id, {"action_mode": mode}, episodes=10, seed=100)
    assert finished >= 9, f"{env_id} {mode}: {finished} of 10 episodes finished under exploration noise"
    env = gym.make(env_id, action_mode=mode)
    env.reset(seed=0)
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
        if terminated or truncated:
            break
    assert truncated and not terminated, info


@pytest.mark.parametrize("robot", ROBOTS, ids=[r.name for r in ROBOTS])
def test_the_stored_torque_scale_is_the_derived_one(robot):
    """``nominal_torque_scale`` is what ``derive_torque_scale`` measures (the nominal controller's 99th
    percentile torques beyond g(q), halved until exploration is safe), and the env's default."""
    cls = robot.env_class()
    assert derive_torque_scale(robot.env_id) == cls.nominal_torque_scale
    env = gym.make(robot.env_id, action_mode="torque").unwrapped
    np.testing.assert_array_equal(env.torque_scale, cls.nominal_torque_scale)
    assert (env.torque_scale <= env.torque_limit).all()


def test_torque_scale_keyword():
    env = gym.make("TargetTrack-PUMA-v0", action_mode="torque", torque_scale=2.0).unwrapped
    np.testing.assert_array_equal(env.torque_scale, np.full(6, 2.0))
    raw = gym.make("TargetTrack-PUMA-v0", action_mode="torque", gravity_compensation=False).unwrapped
    np.testing.assert_array_equal(raw.torque_scale, raw.torque_limit)
    with pytest.raises(ValueError, match=r"torque_scale=\[1.0, 2.0\] must be None, a number > 0 or 6 numbers"):
        gym.make("TargetTrack-PUMA-v0", action_mode="torque", torque_scale=[1.0, 2.0])
    with pytest.raises(ValueError, match="torque_scale=1000.0 must be > 0 and at most each motor's torque limit"):
        gym.make("TargetTrack-PUMA-v0", action_mode="torque", torque_scale=1000.0)


def test_round_up():
    assert round_up(3.181) == 3.2 and round_up(0.00401) == 0.0041 and round_up(4.5) == 4.5 and round_up(0) == 0.0


def test_the_platforms_safe_torque_scale_cannot_press_the_task_force():
    """The Stewart page's note, measured: at the derived scale the legs push at most 3.6 N along z, under
    the 10 N asked; 3 x the scale reaches it, and exploration then finishes 11 of 20 nominal episodes."""
    env = gym.make("TargetTrack-Stewart-v0", action_mode="torque").unwrapped
    env.reset(seed=0)
    push = float(np.abs(env._J[:, 2]) @ env.torque_scale)  # W = J^-T f, every leg at |a| = 1
    assert push == pytest.approx(3.6, abs=0.05) and push < np.linalg.norm(env.desired_force) < 3 * push
    triple = {"action_mode": "torque", "torque_scale": (3 * env.torque_scale).tolist()}
    assert gaussian_finishes("TargetTrack-Stewart-v0", triple) == 11

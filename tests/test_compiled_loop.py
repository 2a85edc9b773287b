"""The compiled inner loop (envs/compiled.py) is the Python reference loop, statement for statement."""

import gymnasium as gym
import numpy as np
import pytest

import tt_envs  # noqa: F401

CASES = [
    ("TargetTrack-Planar-v0", c, dict(surface="ramp", ramp_start=0.0, disturbance="force", friction=0.2))
    for c in ("target_tracking", "hybrid", "position", "force")
] + [("TargetTrack-PUMA-v0", c, dict(friction=0.2)) for c in ("target_tracking", "hybrid")]


@pytest.mark.parametrize("env_id, controller, kwargs", CASES)
def test_compiled_loop_equals_python_reference_loop(env_id, controller, kwargs):
    logs, returns = [], []
    for inner_loop in ("python", "compiled"):
        env = gym.make(env_id, controller=controller, inner_loop=inner_loop, episode_length=1.5, **kwargs).unwrapped
        env.reset(seed=0)
        rng = np.random.default_rng(3)
        total = 0.0
        while True:
            _, r, term, trunc, _ = env.step(rng.uniform(-0.3, 0.3, size=env.action_space.shape))
            total += r
            if term or trunc:
                break
        assert not term
        logs.append(env.episode_log())
        returns.append(total)
    assert logs[0]["t"].size == 1500
    for key in logs[0]:
        scale = max(1.0, float(np.abs(logs[0][key]).max()))
        np.testing.assert_allclose(logs[1][key], logs[0][key], rtol=0, atol=1e-9 * scale, err_msg=key)
    assert returns[1] == pytest.approx(returns[0], rel=1e-9)

"""The compiled inner loop (engine/build.py) is the Python reference loop, statement for statement."""

import gymnasium as gym
import numpy as np
import pytest

import tt_envs  # noqa: F401
from tt_envs.robots.planar import env as planar

CASES = [
    ("TargetTrack-Planar-v0", c, dict(surface="ramp", ramp_start=0.0, disturbance="force", friction=0.2))
    for c in planar.PlanarWallEnv.controllers
] + [("TargetTrack-PUMA-v0", c, dict(friction=0.2)) for c in ("target_tracking", "hybrid")] + [
    # Both pose sources and both laws; gravity (with its compensation) and friction on in some.
    ("TargetTrack-Stewart-v0", "target_tracking", dict(pose_source="fk")),
    ("TargetTrack-Stewart-v0", "hybrid", dict(pose_source="fk", gravity=True)),
    ("TargetTrack-Stewart-v0", "target_tracking", dict(pose_source="simulator", gravity=True, friction=0.2)),
    ("TargetTrack-Stewart-v0", "hybrid", dict(pose_source="simulator")),
    ("TargetTrack-Stewart-v0", "position", dict(pose_source="fk")),
]


def _assert_close(a, b, what):
    """Equal within 1e-9 of the reference's magnitude (at least 1), exactly for flags and counts."""
    if isinstance(a, dict):
        assert set(a) == set(b), what
        for key in a:
            _assert_close(a[key], b[key], f"{what}[{key!r}]")
    elif isinstance(a, (bool, int, str, np.bool_)):
        assert a == b, what
    else:
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        scale = max(1.0, float(np.abs(a).max(initial=0.0)))
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * scale, err_msg=what)


@pytest.mark.parametrize("env_id, controller, kwargs", CASES)
def test_compiled_loop_equals_python_reference_loop(env_id, controller, kwargs):
    logs, returns, infos, fk_logs, observations = [], [], [], [], []
    for inner_loop in ("python", "compiled"):
        env = gym.make(env_id, controller=controller, inner_loop=inner_loop, episode_length=1.5, **kwargs).unwrapped
        obs, info = env.reset(seed=0)
        step_infos, step_obs = [info], [obs]
        rng = np.random.default_rng(3)
        total = 0.0
        while True:
            obs, r, term, trunc, info = env.step(rng.uniform(-0.3, 0.3, size=env.action_space.shape))
            step_infos.append(info)
            step_obs.append(obs)
            total += r
            if term or trunc:
                break
        assert not term
        logs.append(env.episode_log())
        returns.append(total)
        infos.append(step_infos)
        observations.append(np.array(step_obs))
        if hasattr(env, "_fk_iters"):   # Stewart: FK iterations and residual of every physics step
            fk_logs.append((env._fk_iters.copy(), env._fk_res.copy()))
    assert logs[0]["t"].size == 1500
    for key in logs[0]:
        _assert_close(logs[0][key], logs[1][key], key)
    assert returns[1] == pytest.approx(returns[0], rel=1e-9)
    # Every info (the Stewart env's FK iteration counts and residuals included) and the episode metrics.
    assert len(infos[0]) == len(infos[1])
    for i, (a, b) in enumerate(zip(*infos, strict=True)):
        _assert_close(a, b, f"info of step {i}")
    # The compiled step builds the observation itself: the same float32 vector at every step.
    assert observations[1].dtype == np.float32 and observations[1].shape == observations[0].shape
    _assert_close(observations[0], observations[1], "observations")
    if fk_logs:
        (it_py, res_py), (it_c, res_c) = fk_logs
        np.testing.assert_array_equal(it_c, it_py)
        np.testing.assert_allclose(res_c, res_py, rtol=0, atol=1e-15)   # residuals are ~1e-13 m
        assert (it_py.max() >= 1) == (kwargs["pose_source"] == "fk")   # the FK ran (and was logged) or not


@pytest.mark.parametrize("inner_loop", ["python", "compiled"])
def test_logged_torque_is_what_the_motors_applied(inner_loop):
    """MuJoCo's own actuator force (gear 1) equals the logged torque, saturated steps included."""
    env = gym.make("TargetTrack-PUMA-v0", controller="hybrid", inner_loop=inner_loop, agent_dt=0.001,
                   episode_length=0.05).unwrapped
    env.reset(seed=0)
    saturated = 0
    for k in range(50):
        env.step(np.zeros(env.action_space.shape))
        tau = env.episode_log()["tau"][k]
        np.testing.assert_allclose(env.data.actuator_force, tau, rtol=0, atol=1e-9)
        saturated += bool(np.any(np.abs(tau) >= env._ctrl_hi - 1e-12))
    assert saturated > 0  # the first milliseconds push ~1000 N into the wall: the limits bind


@pytest.mark.parametrize("controller", ["hybrid", "target_tracking"])
def test_puma_full_range_random_gains_keep_the_loops_bit_identical(controller):
    """Full-range random gains make HC's loop chaotic, so any last-bit difference between the loops
    (as BLAS's matrix-vector product once gave) grows to percent-level reward differences: the
    logged physics must be identical, and the rewards equal to summation order."""
    logs, rewards = [], []
    for inner_loop in ("python", "compiled"):
        env = gym.make("TargetTrack-PUMA-v0", controller=controller, inner_loop=inner_loop,
                       episode_length=1.0).unwrapped
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        r = []
        for _ in range(50):
            _, reward, term, trunc, _ = env.step(rng.uniform(-1.0, 1.0, size=env.action_space.shape))
            r.append(reward)
            if term or trunc:
                break
        logs.append(env.episode_log())
        rewards.append(np.array(r))
    for key in ("x", "f", "tau", "normal_force"):
        np.testing.assert_array_equal(logs[1][key], logs[0][key], err_msg=key)
    np.testing.assert_allclose(rewards[1], rewards[0], rtol=1e-12, atol=0)

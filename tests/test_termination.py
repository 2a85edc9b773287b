"""Ending an episode early never pays: an early end costs its penalty plus the time it cut off.

An episode that ends by the force limit or divergence is charged ``termination_cost_rate`` (default
``env.worst_cost_rate``) times the time it cut off, on top of the step's penalty (default
``worst_cost_rate * episode_length``, the most a finished episode can cost). These tests run
policies that end early in every env and action mode (constant +-1 actions, random actions, random
gains) and compare each such episode with the finished episodes of the nominal controller and of the
zero-torque policy (torque mode with and without gravity compensation; only the ones that finish).
"""

import math

import gymnasium as gym
import numpy as np
import pytest

import tt_envs  # noqa: F401
from tt_envs.metrics import masked_norms
from tt_envs.registry import ROBOTS

ENV_IDS = [r.env_id for r in ROBOTS]


def _run(env, policy, seed: int, rng: np.random.Generator):
    """One whole episode; (cost, terminated, the episode's last info, per-physics-step cost rate)."""
    env.reset(seed=seed)
    fixed = rng.uniform(-1.0, 1.0, env.action_space.shape)  # "random gains": one draw held all episode
    total = 0.0
    while True:
        a = {"zero": np.zeros_like(fixed), "+1": np.ones_like(fixed), "-1": -np.ones_like(fixed),
             "random": rng.uniform(-1.0, 1.0, fixed.shape), "random gains": fixed}[policy]
        _, r, terminated, truncated, info = env.step(a)
        total += r
        if terminated or truncated:
            break
    u = env.unwrapped
    log = u.episode_log()
    rate = (u.position_weight * masked_norms(log["X_e"], u.delta) / u.position_scale
            + u.force_weight * masked_norms(log["F_e"], u.force_mask) / u.force_scale)
    assert info["episode_metrics"]["cost"] == pytest.approx(-total, rel=1e-12)  # return = -cost, exactly
    # The log ends at the protective stop: a diverged physics step is not in it (its errors do not
    # count); an over-force step is, and its force is what tripped the check.
    running = rate[:-1] if info["force_limit_exceeded"] else rate
    return -total, terminated, info, running


# Per action mode: (extra keywords, policies) that end episodes early; "limit" stands for the env's torque limit.
EARLY = {
    "gains": [({}, ["+1", "-1", "random"]), ({"gain_decades": 2.0}, ["random gains"]),
              ({"gain_decades": 3.0}, ["random gains", "random"])],
    "residual": [({}, ["+1", "-1", "random"]), ({"residual_scale": "limit"}, ["+1", "-1", "random"])],
    "torque": [({}, ["+1", "-1", "random"]), ({"gravity_compensation": False}, ["+1", "-1", "random"])],
}


@pytest.fixture(scope="module", params=ENV_IDS)
def references(request):
    """The env id and the finished episodes' costs an early end is compared with."""
    env_id = request.param
    rng = np.random.default_rng(0)
    refs = {}
    for name, kw in (("nominal", {}), ("zero torque", {"action_mode": "torque"}),
                     ("zero torque, no gravity compensation", {"action_mode": "torque",
                                                               "gravity_compensation": False})):
        cost, terminated, _, _ = _run(gym.make(env_id, **kw), "zero", 0, rng)
        if not terminated:  # only a finished episode is a reference (the PUMA falls onto the wall without g)
            refs[name] = cost
    assert "nominal" in refs and "zero torque" in refs
    return env_id, refs


@pytest.mark.parametrize("mode", list(EARLY))
def test_an_early_end_costs_more_than_finishing(references, mode):
    env_id, refs = references
    rng = np.random.default_rng(1)
    early = 0
    for kw, policies in EARLY[mode]:
        if kw.get("residual_scale") == "limit":
            kw = {**kw, "residual_scale": gym.make(env_id).unwrapped.torque_limit.tolist()}
        env = gym.make(env_id, action_mode=mode, **kw)
        u = env.unwrapped
        for policy in policies:
            for seed in range(4 if policy.startswith("random") else 1):
                cost, terminated, info, running = _run(env, policy, seed, rng)
                # Every running physics step stays within the worst-case rate (beyond max_pose_error the
                # simulation counts as diverged, so the bound holds by construction).
                assert running.max(initial=0.0) <= u.worst_cost_rate, (kw, policy, seed)
                if not terminated:
                    continue
                early += 1
                # Physics steps cut off: every step from the first whose errors do not count (u._k).
                left = (u.n_physics - u._k) * u.dt_physics
                assert u._k == info["stop_step"] + (0 if info["diverged"] else 1)
                assert info["remaining_cost"] == pytest.approx(u.worst_cost_rate * left, rel=1e-6, abs=1e-9)
                assert cost >= u.worst_episode_cost  # the penalty alone is the most a finished episode can cost
                for name, ref in refs.items():
                    assert cost >= ref, f"{kw} {policy} (seed {seed}) ended at {info['time']:.2f} s costing " \
                                        f"{cost:.1f}, less than the finished {name} episode ({ref:.1f})"
    assert early > 0, f"no policy ended an episode early in {mode} mode: the test would check nothing"


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_worst_cost_rate_follows_its_definition(env_id):
    u = gym.make(env_id).unwrapped
    rot = [n not in ("x", "y", "z") for n in u.axis_names]
    pairs = list(zip(u.delta, rot, strict=True))
    pose = math.hypot(u.workspace_diameter if any(d and not r for d, r in pairs) else 0.0,
                      math.pi if any(d and r for d, r in pairs) else 0.0)
    expected = pose / u.position_scale + 2 * u.force_limit / u.force_scale
    assert u.worst_cost_rate == pytest.approx(expected, rel=1e-12)
    assert u.termination_cost_rate == u.worst_cost_rate
    assert u.worst_episode_cost == pytest.approx(u.worst_cost_rate * u.episode_length, rel=1e-12)
    assert u.safety_penalty == u.divergence_penalty == u.worst_episode_cost
    assert gym.make(env_id, safety_penalty=5.0, divergence_penalty=0.0).unwrapped.safety_penalty == 5.0
    # The weights scale their terms; a force-only reward keeps only the force term.
    w = gym.make(env_id, position_weight=0.0, force_weight=2.0).unwrapped
    assert w.worst_cost_rate == pytest.approx(2 * 2 * u.force_limit / u.force_scale, rel=1e-12)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("loop", ["compiled", "python"])
def test_termination_cost_rate_keyword_sets_the_charge(env_id, loop):
    """``termination_cost_rate=0`` restores the rule before it (the penalty alone); another value is
    charged per second cut off, the same in both inner loops."""
    f0 = 10.0
    costs = {}
    for rate in (0.0, 3.0):
        env = gym.make(env_id, termination_cost_rate=rate, force_limit=1.05 * f0, episode_length=3.0,
                       agent_dt=0.05, inner_loop=loop)
        env.reset(seed=0)
        while True:
            _, r, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            if terminated or truncated:
                break
        assert terminated and info["force_limit_exceeded"]
        assert info["remaining_cost"] == pytest.approx(rate * (3.0 - info["time"]), rel=1e-9, abs=1e-12)
        costs[rate] = info["episode_metrics"]["cost"]
    assert costs[3.0] - costs[0.0] == pytest.approx(3.0 * (3.0 - info["time"]), rel=1e-9)


@pytest.mark.parametrize("bad, match", [
    (dict(termination_cost_rate=-1.0), "termination_cost_rate=-1.0 must be finite and >= 0"),
    (dict(termination_cost_rate=float("inf")), "termination_cost_rate=inf"),
    (dict(termination_cost_rate="high"), "termination_cost_rate='high' must be a number"),
    (dict(termination_cost_rate=True), "termination_cost_rate=True must be a number"),
])
def test_bad_termination_cost_rate_is_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        gym.make("TargetTrack-Planar-v0", **bad)

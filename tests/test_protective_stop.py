"""The protective stop acts at the physics step: the same over-force or diverging run ends on the same
physics step and costs the same whatever ``agent_dt`` is, in both inner loops and in the batched vector
env; and the benchmark metrics (``episode_metrics``: over-force time, force band, pose tolerance,
success) agree with an independent computation from the episode log."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import tt_envs
from tt_envs.metrics import SuccessCriteria
from tt_envs.registry import ROBOTS

gym.register_envs(tt_envs)

EPISODE = 1.5  # s: every run below stops well before it
AGENT_DTS = (0.001, 0.02, 1.0, EPISODE)  # physics_dt, the default, a long step, one decision per episode

#: Per robot and kind, (keywords, constant action value) of a run that stops. Over-force: the paper's
#: gains and a limit of 10.5 N, which the contact transient crosses (planar 8 ms, PUMA 9 ms, platform
#: 45 ms: inside an agent step at 20 ms, not at its end). A later over-force: the PUMA driven by a
#: constant torque (0.3 of each motor's limit: ``torque_scale`` at the limits) into the wall, which it hits
#: at 1.39 s above 50 N.
#: Diverging: full torques fling each robot past ``max_joint_speed``: the planar arm's raw torques at
#: 15 ms, the platform's legs pulling in at 32 ms, the PUMA's raw torques (which reach the wall before
#: 100 rad/s) past 5 rad/s at 34 ms.
RUNS = {
    ("planar", "over-force"): ({"force_limit": 10.5}, 0.0),
    ("puma", "over-force"): ({"force_limit": 10.5}, 0.0),
    ("stewart", "over-force"): ({"force_limit": 10.5}, 0.0),
    ("puma", "over-force later"): ({"action_mode": "torque", "torque_scale": [300.0] * 3 + [60.0] * 3}, 0.3),
    ("planar", "diverging"): ({"action_mode": "torque", "gravity_compensation": False}, 1.0),
    ("puma", "diverging"): ({"action_mode": "torque", "gravity_compensation": False, "max_joint_speed": 5.0}, 1.0),
    ("stewart", "diverging"): ({"action_mode": "torque", "torque_scale": 1000.0}, -1.0),
}
ENV_ID = {r.name: r.env_id for r in ROBOTS}
#: The step ``info`` entries of the stop compared between the loops and the vector env, bit for bit.
STOP_INFO = ("x", "x_des", "f", "f_des", "reward_position", "reward_force", "in_contact", "contact_fraction",
             "max_normal_force", "diverged", "force_limit_exceeded", "penalty", "remaining_cost", "stop_step",
             "stop_time")


def _single(env_id: str, kw: dict, value: float, agent_dt: float, loop: str) -> dict:
    env = gym.make(env_id, episode_length=EPISODE, agent_dt=agent_dt, inner_loop=loop, **kw)
    env.reset(seed=3)
    action = np.full(env.action_space.shape, value)
    total = 0.0
    while True:
        obs, r, terminated, truncated, info = env.step(action)
        total += r
        if terminated or truncated:
            break
    m = info["episode_metrics"]
    u = env.unwrapped
    out = {"terminated": terminated, "diverged": info["diverged"], "force": info["force_limit_exceeded"],
           "stop_step": info["stop_step"], "stop_time": info["stop_time"], "cost": -total,
           "metrics_cost": m["cost"], "k": u._k, "log": u.episode_log(), "metrics": m, "env": u, "obs": obs,
           "info": {k: v for k, v in info.items() if k in STOP_INFO}}
    env.close()
    return out


def _vector(env_id: str, kw: dict, value: float, agent_dt: float) -> dict:
    """Two envs of one batch on two threads, both running the same run; env 1's outcome."""
    vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", num_threads=2,
                       episode_length=EPISODE, agent_dt=agent_dt, **kw)
    vec.reset(seed=[3, 3])
    actions = np.full((2, *vec.single_action_space.shape), value)
    total = np.zeros(2)
    while True:
        obs, r, terminated, truncated, infos = vec.step(actions)
        total += r
        if terminated[1] or truncated[1]:
            break
    out = {"obs": obs[1], "info": {k: infos[k][1] for k in STOP_INFO},
           "terminated": bool(terminated[1]), "diverged": bool(infos["diverged"][1]),
           "force": bool(infos["force_limit_exceeded"][1]), "stop_step": float(infos["stop_step"][1]),
           "stop_time": float(infos["stop_time"][1]), "cost": -float(total[1]),
           "metrics_cost": float(infos["episode_metrics"]["cost"][1]), "k": int(vec.envs[1]._k)}
    assert total[0] == total[1]  # the two rows of the batch ran the same episode
    vec.close()
    return out


@pytest.mark.parametrize(("robot", "kind"), list(RUNS))
def test_a_stop_ends_at_the_same_physics_step_and_cost_at_every_agent_dt(robot, kind):
    kw, value = RUNS[(robot, kind)]
    env_id = ENV_ID[robot]
    runs = {}
    for dt in AGENT_DTS:
        for loop in ("compiled", "python"):
            runs[(dt, loop)] = _single(env_id, kw, value, dt, loop)
        runs[(dt, "vector")] = _vector(env_id, kw, value, dt)
    ref = runs[(0.001, "compiled")]
    assert ref["terminated"] and ref["stop_step"] >= 0
    assert ref["diverged"] if kind == "diverging" else ref["force"]
    # The over-force runs stop inside an agent step of 20 ms (not at its end), the later one after 1 s.
    if kind.startswith("over-force"):
        assert (ref["stop_step"] + 1) % 20 != 0
    if kind == "over-force later":
        assert ref["stop_time"] > 1.0
    u = ref["env"]
    for where, r in runs.items():
        assert r["terminated"], where
        assert (r["diverged"], r["force"]) == (ref["diverged"], ref["force"]), where
        assert r["stop_step"] == ref["stop_step"], where
        assert r["stop_time"] == pytest.approx(ref["stop_time"], abs=1e-12), where
        assert r["k"] == ref["k"], where
        assert r["cost"] == pytest.approx(ref["cost"], rel=1e-9), where
        assert r["metrics_cost"] == pytest.approx(r["cost"], rel=1e-12), where  # return = -cost
        # At one agent_dt the loops and the vector env are the same computation: the stop's observation
        # and info agree bit for bit.
        same = runs[(where[0], "compiled")]
        np.testing.assert_array_equal(r["obs"], same["obs"], err_msg=str(where))
        for key in STOP_INFO:
            np.testing.assert_array_equal(r["info"][key], same["info"][key], err_msg=f"{where} {key}")
    # The errors count up to the stop and the charge runs from there: cost = the log's weighted error
    # integral + the penalty + the rate times the time cut off.
    log = ref["log"]
    assert len(log["t"]) == ref["k"] == ref["stop_step"] + (0 if ref["diverged"] else 1)
    err = sum(u.position_weight * math.sqrt(sum((xe * d) ** 2 for xe, d in zip(row, u.delta, strict=True)))
              / u.position_scale for row in log["X_e"]) + \
        sum(u.force_weight * math.sqrt(sum((fe * m) ** 2 for fe, m in zip(row, u.force_mask, strict=True)))
            / u.force_scale for row in log["F_e"])
    penalty = u.divergence_penalty if ref["diverged"] else u.safety_penalty
    expected = err * u.dt_physics + penalty + u.termination_cost_rate * (u.n_physics - ref["k"]) * u.dt_physics
    assert ref["cost"] == pytest.approx(expected, rel=1e-9)
    if ref["force"]:  # the stop's step is the first whose normal force exceeds the limit
        fn = log["normal_force"]
        assert fn[-1] > u.force_limit and (fn[:-1] <= u.force_limit).all()
        assert ref["stop_time"] == pytest.approx(log["t"][-1], abs=1e-12)


def assert_divergence_stop(env, reward: float, info: dict) -> None:
    """The last step of an episode that diverged: the stop acts on the diverged physics step, so the
    agent step's errors count up to it (not its own), then its penalty and the charge for the time cut
    off from that step on (the robots' own divergence tests call this)."""
    assert info["diverged"]
    assert reward == pytest.approx(info["reward_position"] + info["reward_force"] - info["penalty"]
                                   - info["remaining_cost"], rel=1e-12)
    assert info["penalty"] == env.divergence_penalty == env.worst_episode_cost
    assert info["reward_position"] < 0.0  # the errors before the stop counted
    assert env._k == info["stop_step"] and len(env.episode_log()["t"]) == env._k
    assert info["remaining_cost"] == env.termination_cost_rate * (env.n_physics - env._k) * env.dt_physics


def _independent_metrics(log: dict, u, criteria: SuccessCriteria, stopped: bool) -> dict:
    """The benchmark metrics from the log, step by step in plain Python (``f_d``: the desired force the
    law holds, the env's F_d in its force axes)."""
    n = len(log["t"])
    force_task = any(m > 0 for m in u.force_mask)
    contact = in_band = in_tol = over = 0
    peak = 0.0
    for k in range(n):
        fn = float(log["normal_force"][k])
        fd = math.sqrt(sum((f * m) ** 2 for f, m in zip(log["f_des"][k], u.force_mask, strict=True)))
        pe = math.sqrt(sum((x * d) ** 2 for x, d in zip(log["X_e"][k], u.delta, strict=True)))
        peak = max(peak, fn)
        if fn > 0:
            contact += 1
            in_band += abs(fn - fd) <= criteria.force_band * fd
        over += fn > (1 + criteria.overforce_margin) * fd
        in_tol += pe <= criteria.position_tolerance
    band = in_band / contact if contact else 0.0
    tol = in_tol / n if n else 0.0
    success = not stopped and n > 0 and tol >= criteria.min_fraction
    if not force_task:
        return {"max_normal_force": peak, "overforce_time": math.nan, "force_in_band": math.nan,
                "position_in_tolerance": tol, "success": float(success)}
    success = success and contact / n >= criteria.min_fraction and band >= criteria.min_fraction
    return {"max_normal_force": peak, "overforce_time": over * u.dt_physics, "force_in_band": band,
            "position_in_tolerance": tol, "success": float(success)}


METRIC_RUNS = [
    ("planar", {"controller": "target_tracking"}, 0.0),   # succeeds
    ("puma", {"controller": "hybrid"}, 0.0),              # succeeds
    ("stewart", {"controller": "target_tracking"}, 0.0),  # fails: its pose error is above the tolerance
    ("stewart", {"controller": "hybrid"}, 0.0),           # succeeds
    ("puma", {"randomize": "surface_edges"}, 0.0),        # a harder scenario
    ("planar", {"action_mode": "torque"}, 0.0),           # holds the arm: no contact force
    ("puma", {"force_limit": 10.5}, 0.0),                 # stopped
    ("puma", {"action_mode": "torque"}, 0.3),             # stopped at 1.39 s, after the 1 s window below
    ("planar", {"controller": "position"}, 0.0),          # no force axis: no force metrics
    ("puma", {"controller": "position"}, 0.0),
]


@pytest.mark.parametrize(("robot", "kw", "value"), METRIC_RUNS)
def test_benchmark_metrics_match_an_independent_computation(robot, kw, value):
    env = gym.make(ENV_ID[robot], episode_length=3.0, **kw)
    env.reset(seed=5)
    while True:
        _, _, terminated, truncated, info = env.step(np.full(env.action_space.shape, value))
        if terminated or truncated:
            break
    u = env.unwrapped
    m = info["episode_metrics"]
    expected = _independent_metrics(u.episode_log(), u, u.success_criteria, stopped=terminated)
    for key, value in expected.items():
        assert m[key] == pytest.approx(value, rel=1e-12, abs=1e-12, nan_ok=True), key
    assert m["stop_step"] == info["stop_step"] and m["stop_time"] == info["stop_time"]
    assert (m["stop_step"] >= 0) == terminated
    # A window of the episode computes them over its own steps; a stop after the window does not count.
    half = u.episode_metrics(t_to=1.0)
    log = {k: v[u.episode_log()["t"] <= 1.0 + 1e-12] for k, v in u.episode_log().items()}
    stopped = terminated and info["stop_time"] <= 1.0
    for key, value in _independent_metrics(log, u, u.success_criteria, stopped=stopped).items():
        assert half[key] == pytest.approx(value, rel=1e-12, abs=1e-12, nan_ok=True), key


def test_success_reads_the_robots_tolerance_and_the_keyword():
    env = gym.make("TargetTrack-Stewart-v0", controller="target_tracking", episode_length=3.0)
    assert env.unwrapped.success_criteria.position_tolerance == env.unwrapped.position_tolerance == 0.05
    loose = gym.make("TargetTrack-Stewart-v0", controller="target_tracking", episode_length=3.0,
                     success={"position_tolerance": 1.0, "min_fraction": 0.5})
    results = []
    for e in (env, loose):
        e.reset(seed=0)
        while True:
            _, _, terminated, truncated, info = e.step(np.zeros(e.action_space.shape))
            if terminated or truncated:
                break
        results.append(info["episode_metrics"])
    assert results[0]["success"] == 0.0 and results[1]["success"] == 1.0
    assert results[1]["position_in_tolerance"] == 1.0 > results[0]["position_in_tolerance"]


@pytest.mark.parametrize("bad", [{"force_bnd": 0.1}, {"force_band": -0.1}, {"min_fraction": 1.5},
                                 {"position_tolerance": math.inf}, {"overforce_margin": True}, [0.1], "strict"])
def test_bad_success_criteria_are_refused_naming_them(bad):
    with pytest.raises(ValueError, match="success"):
        gym.make("TargetTrack-PUMA-v0", success=bad)


def test_a_stop_on_the_first_physics_step_counts_nothing():
    """The platform's legs pulled in at full force pass 1 m/s within the first physics step."""
    env = gym.make("TargetTrack-Stewart-v0", action_mode="torque", torque_scale=1000.0, max_joint_speed=1.0)
    env.reset(seed=0)
    _, r, terminated, truncated, info = env.step(-np.ones(env.action_space.shape))
    u = env.unwrapped
    assert terminated and not truncated and info["diverged"] and info["stop_step"] == 0 == u._k
    assert info["stop_time"] == 0.0 and len(u.episode_log()["t"]) == 0
    assert info["reward_position"] == info["reward_force"] == 0.0
    assert -r == pytest.approx(u.divergence_penalty + u.termination_cost_rate * u.episode_length, rel=1e-12)
    m = info["episode_metrics"]
    assert m["cost"] == -r and m["success"] == 0.0 and m["max_normal_force"] == 0.0


def test_a_force_stop_on_the_last_physics_step_terminates_with_nothing_left_to_charge():
    """The PUMA under a constant torque passes the force limit on physics step 1388; with the episode
    1389 steps long that is its last one: terminated, not truncated, and no time cut off."""
    env = gym.make("TargetTrack-PUMA-v0", action_mode="torque", torque_scale=[300.0] * 3 + [60.0] * 3,
                   episode_length=1.389, agent_dt=0.1)
    env.reset(seed=3)
    while True:
        _, r, terminated, truncated, info = env.step(np.full(env.action_space.shape, 0.3))
        if terminated or truncated:
            break
    u = env.unwrapped
    assert u.n_physics == 1389 and info["stop_step"] == 1388 and u._k == u.n_physics
    assert terminated and not truncated and info["force_limit_exceeded"]
    assert info["remaining_cost"] == 0.0 and info["penalty"] == u.safety_penalty


def test_a_zero_overforce_margin_is_allowed():
    env = gym.make("TargetTrack-PUMA-v0", success={"overforce_margin": 0}, episode_length=1.0)
    assert env.unwrapped.success_criteria.overforce_margin == 0.0
    env.reset(seed=0)
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        if terminated or truncated:
            break
    assert info["episode_metrics"]["overforce_time"] > 0.0  # any force above the desired one counts

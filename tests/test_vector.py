"""The batched vector env (tt_envs.vector): every env of a batch computes exactly what it computes
alone, and the Gymnasium 1.x vector conventions (autoreset, info with masks, seeds, options) are
those of Gymnasium's own SyncVectorEnv over single envs, held equal bit for bit, with resets inside
the runs (short episodes)."""

from __future__ import annotations

import math
import os
import threading
import time

import gymnasium as gym
import numba
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import tt_envs
from tt_envs.engine import sync
from tt_envs.envs.options import ACTION_MODES
from tt_envs.registry import ROBOTS
from tt_envs.vector import SPIN_US, StepTeam, TargetTrackVectorEnv, max_threads

gym.register_envs(tt_envs)

N = 3
STEPS = 16
#: Short episodes so that every run has resets inside it (5 agent steps per episode at 20 ms).
SHORT = {"episode_length": 0.1, "agent_dt": 0.02}


def assert_same(a, b, path="info"):
    """Recursive bit-for-bit equality of infos: same keys, same dtypes, same values (NaN == NaN)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{path}: keys {sorted(set(a) ^ set(b))} differ"
        for k in a:
            assert_same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert isinstance(b, np.ndarray) and a.shape == b.shape, path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype, f"{path}: {a.dtype} vs {getattr(b, 'dtype', b)}"
        np.testing.assert_array_equal(a, b, err_msg=path)
    else:
        assert type(a) is type(b) and (a == b or (a != a and b != b)), f"{path}: {a!r} vs {b!r}"


def sync_reference(robot, kwargs, mode):
    cls = robot.env_class()
    return SyncVectorEnv([lambda: cls(**kwargs) for _ in range(N)], autoreset_mode=mode)


def run_both(robot, kwargs, mode=AutoresetMode.NEXT_STEP, *, seed=7, steps=STEPS, scale=1.0, num_threads=None):
    """Step the batched env and SyncVectorEnv with the same seeds and actions; compare every output."""
    vec = gym.make_vec(robot.env_id, num_envs=N, vectorization_mode="vector_entry_point", autoreset_mode=mode,
                       num_threads=num_threads, **kwargs)
    ref = sync_reference(robot, kwargs, mode)
    assert vec.metadata["autoreset_mode"] == mode
    obs, info = vec.reset(seed=seed)
    obs_r, info_r = ref.reset(seed=seed)
    assert obs.dtype == np.float32 and obs.shape == (N, *vec.single_observation_space.shape)
    np.testing.assert_array_equal(obs, obs_r)
    assert_same(info, info_r)
    rng = np.random.default_rng(seed)
    ends = 0
    for _ in range(steps):
        a = (scale * rng.uniform(-1, 1, vec.action_space.shape)).astype(np.float32)
        out, out_r = vec.step(a), ref.step(a)
        for x, y in zip(out[:4], out_r[:4], strict=True):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(x, y)
        assert_same(out[4], out_r[4])
        assert vec.observation_space.contains(out[0])
        ends += int((out[2] | out[3]).sum())
    for e, e_r in zip(vec.unwrapped.envs, ref.envs, strict=True):
        log, log_r = e.episode_log(), e_r.episode_log()
        for k in log:
            np.testing.assert_array_equal(log[k], log_r[k], err_msg=k)
    vec.close()
    ref.close()
    return ends


@pytest.mark.parametrize("robot", ROBOTS, ids=[r.name for r in ROBOTS])
@pytest.mark.parametrize("action_mode", ACTION_MODES)
def test_batch_equals_single_envs(robot, action_mode):
    """Random actions, randomised scenarios, episodes of 5 steps: 16 steps of 3 envs see ends and resets."""
    kwargs = {**SHORT, "action_mode": action_mode, "randomize": True}
    scale = 0.2 if action_mode == "torque" else 1.0  # full random torques end most episodes at once
    assert run_both(robot, kwargs, scale=scale) >= N


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_autoreset_modes_equal_sync(mode):
    ends = run_both(ROBOTS[1], {**SHORT, "randomize": {"stiffness": [5e3, 2e4]}}, mode, seed=3)
    assert ends >= N


def test_threads_do_not_change_results():
    robot = ROBOTS[0]
    runs = []
    for threads in (1, max_threads()):
        vec = TargetTrackVectorEnv(4, robot=robot.name, num_threads=threads, **SHORT, randomize=True)
        obs = [vec.reset(seed=11)[0]]
        rng = np.random.default_rng(0)
        for _ in range(12):
            obs.append(vec.step(rng.uniform(-1, 1, vec.action_space.shape))[0])
        runs.append(np.stack(obs))
    np.testing.assert_array_equal(runs[0], runs[1])


def _run(vec, seed=11, steps=12):
    obs = [vec.reset(seed=seed)[0]]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        obs.append(vec.step(rng.uniform(-1, 1, vec.action_space.shape))[0])
    return np.stack(obs)


def test_vector_envs_stepped_from_several_python_threads_at_once():
    # Each vector env has its own helper threads (numba's workqueue layer aborted on this).
    robot = ROBOTS[0]
    vecs = [TargetTrackVectorEnv(4, robot=robot.name, num_threads=2, **SHORT) for _ in range(2)]
    alone = [_run(vec, seed=s) for vec, s in zip(vecs, (1, 2), strict=True)]
    together: list = [None, None]

    def work(i):
        together[i] = _run(vecs[i], seed=i + 1)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(alone, together, strict=True):
        np.testing.assert_array_equal(a, b)
    for vec in vecs:
        vec.close()


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_threaded_vector_env_works_in_a_forked_child():
    # Threads do not survive a fork: the child's team starts its own helpers (GNU OpenMP would hang).
    vec = TargetTrackVectorEnv(4, robot=ROBOTS[0].name, num_threads=2, **SHORT)
    expected = _run(vec)
    pid = os.fork()
    if pid == 0:  # the child: report equality through the exit status only
        try:
            ok = np.array_equal(_run(vec), expected)
        finally:
            os._exit(0 if ok else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    vec.close()


@numba.njit(nogil=True)
def _who_team(who, plan, ctl, helper, seen, spin_ns, fns):
    """A team function of the sync protocol (as engine/template.py's batch_step): item ``b`` records which
    thread took it (-1: the caller) after ``plan[2]`` iterations of work, so that every thread gets some;
    a helper that takes item ``plan[0]`` raises, and so does the caller that takes item ``plan[1]``."""
    n = who.shape[0]
    if helper < 0:
        sync.publish(ctl)
    while True:
        if helper >= 0:
            gen = sync.wait_for_work(ctl, helper, seen, spin_ns, fns)
            if gen == sync.STOPPED:
                return -1
            if gen == sync.ASLEEP:
                return seen
            seen = gen
        sync.enter(ctl)
        while True:
            b = sync.claim(ctl, n, helper)
            if b < 0:
                break
            if helper >= 0 and b == plan[0]:
                raise ZeroDivisionError("in a helper")
            if helper < 0 and b == plan[1]:
                raise ValueError("in the caller")
            s = 0.0
            for i in range(plan[2]):
                s += math.sin(i * 1e-3)
            who[b] = helper if s != 12345.0 else -9
        sync.leave(ctl)
        if helper < 0:
            sync.wait_idle(ctl, fns)
            return 0


@pytest.mark.parametrize("spin_us", [0.0, 1000.0])
def test_step_team_runs_every_thread_and_reports_errors(spin_us):
    who = np.full(64, -5, dtype=np.int64)
    plan = np.array([-1, -1, 20000])
    before = set(threading.enumerate())
    team = StepTeam(_who_team, (who, plan), helpers=2, spin_us=spin_us)
    helped = set()
    for _ in range(500):  # a helper that wakes late (a loaded machine) misses a call: each takes part in some
        who[:] = -5
        team.run()
        assert (who >= -1).all() and (who <= 1).all()  # every item taken exactly once, by a team thread
        helped |= set(who.tolist())
        if helped == {-1, 0, 1}:
            break
    helpers = set(threading.enumerate()) - before
    assert len(helpers) == 2 and helped == {-1, 0, 1}
    plan[0] = 40
    raised = 0
    for _ in range(500):  # item 40 raises when a helper takes it; the caller's run re-raises
        try:
            team.run()
        except ZeroDivisionError as exc:
            assert "in a helper" in str(exc)
            raised += 1
            break
    assert raised > 0
    plan[0] = -1
    who[:] = -5
    team.run()  # still usable after a helper's error
    assert (who >= -1).all()
    team.close()
    for t in helpers:
        t.join(timeout=5)
    assert not any(t.is_alive() for t in helpers)


def test_step_team_caller_error_waits_for_the_helpers():
    # The caller's own raise: no helper is still inside the work when run() re-raises.
    who = np.full(16, -5, dtype=np.int64)
    plan = np.array([-1, 2, 200000])  # the caller raises on item 2 (it takes items from the front)
    team = StepTeam(_who_team, (who, plan), helpers=1, spin_us=1000.0)
    with pytest.raises(ValueError, match="in the caller"):
        team.run()
    done = who.copy()
    time.sleep(0.05)
    np.testing.assert_array_equal(who, done)  # nothing moved after the raise
    assert team._ctl[sync.BUSY] == 0
    plan[1] = -1
    who[:] = -5
    team.run()  # still usable
    assert (who >= -1).all()
    team.close()


def test_seeds_options_and_reset_mask():
    robot = ROBOTS[1]
    vec = TargetTrackVectorEnv(N, robot=robot.name, autoreset_mode="Disabled", **SHORT, randomize=True)
    single = [robot.env_class()(**SHORT, randomize=True) for _ in range(N)]
    seeds = [5, None, 9]
    scenarios = [{"scenario": {"stiffness": 2e4}}, None, {"scenario": {"desired_force": 12.0}}]
    obs, info = vec.reset(seed=seeds, options=scenarios)
    single[1].reset(seed=4)
    vec.envs[1].reset(seed=4)  # env 1 had no seed: align it with its twin
    obs = vec.batch.arrays["out.obs"].copy()
    for i, env in enumerate(single):
        if i != 1:
            o, inf = env.reset(seed=seeds[i], options=scenarios[i])
            np.testing.assert_array_equal(o, obs[i])
            assert info["scenario"]["stiffness"][i] == inf["scenario"]["stiffness"]
    assert info["scenario"]["stiffness"][0] == 2e4 and info["scenario"]["desired_force"][2] == 12.0
    a = np.zeros(vec.action_space.shape)
    for _ in range(5):
        obs, r, term, trunc, info = vec.step(a)
    assert trunc.all() and "episode_metrics" in info and info["_episode_metrics"].all()
    with pytest.raises(RuntimeError, match=r"env\(s\) \[0, 1, 2\] have ended and were not reset"):
        vec.step(a)
    mask = np.array([True, False, False])
    obs2, info2 = vec.reset(seed=1, options={"reset_mask": mask})
    assert info2["_time"].tolist() == [True, False, False]
    np.testing.assert_array_equal(obs2[1:], obs[1:])
    with pytest.raises(RuntimeError, match=r"env\(s\) \[1, 2\]"):
        vec.step(a)
    vec.reset(options={"reset_mask": ~mask})
    vec.step(a)


def test_gymnasium_vector_wrappers():
    """Gymnasium's vector wrappers that need NEXT_STEP autoreset run on it."""
    vec = gym.make_vec("TargetTrack-Planar-v0", num_envs=2, **SHORT)
    assert isinstance(vec, TargetTrackVectorEnv) and vec.spec.id == "TargetTrack-Planar-v0"
    vec = gym.wrappers.vector.RecordEpisodeStatistics(gym.wrappers.vector.NormalizeObservation(vec))
    vec.reset(seed=0)
    seen = 0
    for _ in range(12):
        *_, info = vec.step(vec.action_space.sample())
        seen += int(info.get("_episode", np.zeros(2, bool)).sum())
    assert seen == 4  # two episodes of 5 steps per env in 12 steps (one step is the autoreset)
    vec.close()


@pytest.mark.parametrize("robot", ROBOTS, ids=[r.name for r in ROBOTS])
def test_every_id_has_the_vector_entry_point(robot):
    vec = gym.make_vec(robot.env_id, num_envs=2, vectorization_mode="vector_entry_point")
    assert type(vec).__name__ == robot.vector_entry_point.split(":")[1] and vec.num_envs == 2
    assert vec.spin_us == SPIN_US
    vec.close()
    # A custom vector env takes its own keywords among the env's (Gymnasium refuses vector_kwargs there).
    vec = gym.make_vec(robot.env_id, num_envs=2, vectorization_mode="vector_entry_point", spin_us=0, num_threads=1)
    assert vec.spin_us == 0.0 and vec.num_threads == 1
    assert vec.single_action_space == robot.env_class()().action_space
    vec.close()


def test_clear_errors():
    robot = ROBOTS[0]
    with pytest.raises(ValueError, match=r"num_envs=0 is not allowed; use an integer >= 1"):
        TargetTrackVectorEnv(0, robot=robot.name)
    with pytest.raises(ValueError, match=r"num_threads=99 is not allowed; use an integer >= 1 and <= "):
        TargetTrackVectorEnv(2, robot=robot.name, num_threads=99)
    with pytest.raises(ValueError, match=r"inner_loop='python': a vector env batches the compiled step only"):
        TargetTrackVectorEnv(2, robot=robot.name, inner_loop="python")
    with pytest.raises(ValueError, match=r"autoreset_mode='later' is not allowed"):
        TargetTrackVectorEnv(2, robot=robot.name, autoreset_mode="later")
    for bad in (-1.0, float("nan"), float("inf"), True, "fast", None):
        with pytest.raises(ValueError, match=r"spin_us=.* is not allowed; use a finite number of microseconds >= 0"):
            TargetTrackVectorEnv(2, robot=robot.name, spin_us=bad)
    assert TargetTrackVectorEnv(2, robot=robot.name, spin_us=np.int64(0)).spin_us == 0.0
    with pytest.raises(TypeError, match="unknown keyword"):
        TargetTrackVectorEnv(2, robot=robot.name, stifness=1.0)
    vec = TargetTrackVectorEnv(2, robot=robot.name, **SHORT)
    a = np.zeros(vec.action_space.shape)
    with pytest.raises(RuntimeError, match=r"step\(\) needs reset\(\) first"):
        vec.step(a)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions have shape \(3,\); expected \(2, 5\) \(num_envs, action size\)"):
        vec.step(np.zeros(3))
    bad = a.copy()
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"actions of env\(s\) \[1\] contain non-finite values"):
        vec.step(bad)
    with pytest.raises(ValueError, match=r"seed=\[1\] is not allowed"):
        vec.reset(seed=[1])
    with pytest.raises(ValueError, match=r"options\['reset_mask'\] must be a bool numpy array of shape \(2,\)"):
        vec.reset(options={"reset_mask": [True, False]})
    # Nothing stepped after the refused actions: the episode is still at its start.
    assert (vec.batch.arrays["out.k"] == 0).all()

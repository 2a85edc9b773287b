"""Fuzz (hypothesis) of actions on every env and action mode.

A bad action (NaN, inf, wrong shape, wrong dtype, strings, None, nested objects) raises a ValueError
that names the action and the expected shape, with the gain names in gains mode and the motor names
in residual and torque modes; a valid action (any finite reals, clipped to [-1, 1]) steps to a finite
reward. Each env is made once per (robot, mode), on the Python loop (no compile time).
"""

from __future__ import annotations

import functools
import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import tt_envs
from tt_envs.envs.options import ACTION_MODES

ENV_IDS = sorted(tt_envs.ENV_IDS)
MODES = ACTION_MODES
COMBOS = [(e, m) for e in ENV_IDS for m in MODES]
FAST = settings(max_examples=100)


@functools.cache
def env(env_id: str, mode: str):
    e = gym.make(env_id, action_mode=mode, episode_length=0.2, inner_loop="python").unwrapped
    e.reset(seed=0)
    return e


def entry_names(e) -> list[str]:
    if e.action_mode == "gains":
        return list(e.action_gains)
    if e.action_mode.startswith("impedance"):
        return list(e.axis_names)
    return [mujoco.mj_id2name(e.model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(e.model.nu)]


@st.composite
def bad_action(draw):
    env_id, mode = draw(st.sampled_from(COMBOS))
    n = env(env_id, mode).action_space.shape[0]
    kind = draw(st.sampled_from(["nonfinite", "shape", "dtype", "object"]))
    if kind == "nonfinite":
        a = draw(hnp.arrays(np.float64, n, elements=st.floats(-1, 1)))
        a[draw(st.integers(0, n - 1))] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        value = a if draw(st.booleans()) else a.tolist()
    elif kind == "shape":
        shape = draw(hnp.array_shapes(min_dims=0, max_dims=3, max_side=8).filter(lambda s: s != (n,)))
        value = draw(hnp.arrays(np.float32, shape, elements=st.floats(-1, 1, width=32)))
    elif kind == "dtype":
        dtype = draw(st.sampled_from([np.bool_, np.complex128, np.str_, object]))
        value = np.zeros(n, dtype=dtype)
    else:
        value = draw(st.one_of(st.text(max_size=6), st.none(), st.just([[0.0] * n, [0.0] * n]),
                               st.just({"kp": 0.1}), st.lists(st.text(max_size=2), min_size=n, max_size=n),
                               st.just([0.0, [0.0, 0.0]] + [0.0] * (n - 2))))   # ragged
    return env_id, mode, value


@FAST
@given(bad_action())
def test_a_bad_action_is_refused_naming_it_and_the_expected_entries(case):
    env_id, mode, value = case
    e = env(env_id, mode)
    k_before = e._k
    with pytest.raises(ValueError) as err:
        e.step(value)
    msg = str(err.value)
    assert "action" in msg and str(e.action_space.shape) in msg, msg
    assert all(name in msg for name in entry_names(e)), msg
    assert ("motor" in msg) == (mode in ("residual", "torque")), msg
    assert e._k == k_before   # nothing ran


@settings(max_examples=30)
@given(st.sampled_from(COMBOS), st.data())
def test_any_finite_action_steps_to_a_finite_reward(combo, data):
    e = env(*combo)
    n = e.action_space.shape[0]
    dtype = data.draw(st.sampled_from([np.float32, np.float64, np.int64]))
    elements = st.integers(-3, 3) if dtype is np.int64 else st.floats(-5, 5, width=32)  # clipped to [-1, 1]
    a = data.draw(hnp.arrays(dtype, n, elements=elements))
    if e._k >= e.n_physics or e._diverged or e._force_exceeded:
        e.reset(seed=0)
    _, r, *_ = e.step(a)
    assert math.isfinite(r)

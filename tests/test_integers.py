"""One integer rule (``tt_envs.validation.is_integer``) for every integer keyword, config value and CLI
number: an ``int`` or a NumPy integer works and gives what the Python int gives; a bool (``np.bool_``
too) or a float (``5.0`` too) is refused with a message naming the keyword and what is allowed."""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import inspect

import gymnasium as gym
import numpy as np
import pytest

import tt_envs  # noqa: F401  (registers the ids)
from agents.config import ConfigError, read_yaml, validate, yaml_dump
from baselines.cli import non_negative_int, positive_int
from tt_envs import validation as val
from tt_envs.envs.options import SharedOptions
from tt_envs.registry import ROBOTS
from tt_envs.resources import config_path

#: Every env built here adds the adapt block, so that an ``obs_history`` above 0 is allowed.
BASE = {"adaptation_obs": True}


def integer_keywords() -> list[tuple[str, str, int]]:
    """(env id, keyword, default) of every keyword annotated ``int``: each robot's own (its ``__init__``)
    and the shared ones (``SharedOptions``), read from the code rather than listed here."""
    shared = [(f.name, f.default) for f in dataclasses.fields(SharedOptions) if f.type == "int"]
    out = []
    for robot in ROBOTS:
        module, name = robot.entry_point.split(":")
        params = inspect.signature(getattr(importlib.import_module(module), name).__init__).parameters
        own = [(k, p.default) for k, p in params.items() if p.annotation == "int"]
        out += [(robot.env_id, k, d) for k, d in [*own, *shared]]
    return out


KEYWORDS = integer_keywords()


def test_the_keyword_tables_have_integers():
    names = {k for _, k, _ in KEYWORDS}
    assert {"obs_history", "fk_max_iterations"} <= names
    assert len({e for e, _, _ in KEYWORDS}) == len(ROBOTS)


def _rollout(env_id: str, **kwargs) -> list[np.ndarray]:
    env = gym.make(env_id, **BASE, **kwargs)
    try:
        obs, _ = env.reset(seed=3)
        out = [obs]
        for _ in range(2):
            obs, reward, *_ = env.step(np.zeros(env.action_space.shape, dtype=env.action_space.dtype))
            out += [obs, np.array([reward])]
        return out
    finally:
        env.close()


@pytest.mark.parametrize("env_id, keyword, default", KEYWORDS, ids=[f"{e}-{k}" for e, k, _ in KEYWORDS])
def test_numpy_integers_are_the_python_int(env_id, keyword, default):
    value = int(default) + 1
    ref = _rollout(env_id, **{keyword: value})
    for kind in (np.int64, np.int32):
        got = _rollout(env_id, **{keyword: kind(value)})
        assert all(np.array_equal(a, b) for a, b in zip(ref, got, strict=True)), kind


@pytest.mark.parametrize("env_id, keyword, default", KEYWORDS, ids=[f"{e}-{k}" for e, k, _ in KEYWORDS])
@pytest.mark.parametrize("bad", [True, np.bool_(True), 1.0, np.float64(1.0), 1.5])
def test_bools_and_floats_are_refused(env_id, keyword, default, bad):
    with pytest.raises((ValueError, TypeError)) as err:
        gym.make(env_id, **BASE, **{keyword: bad})
    assert keyword in str(err.value) and "integer" in str(err.value)


def test_the_issue_case():
    env = gym.make("TargetTrack-Stewart-v0", fk_max_iterations=np.int64(5), pose_source="fk")
    assert env.unwrapped._fk.max_iter == 5
    env.close()


@pytest.mark.parametrize("value, ok", [(5, True), (np.int64(5), True), (np.int8(5), True), (True, False),
                                       (np.bool_(True), False), (5.0, False), (np.float32(5), False), ("5", False)])
def test_the_rule(value, ok):
    assert val.is_integer(value) is ok


# ----------------------------------------------------------------------------- config files
CONFIG_INTS = [("total_timesteps",), ("n_envs",), ("seed",), ("checkpoint_freq",), ("hyperparameters", "n_steps"),
               ("hyperparameters", "batch_size"), ("tune", "budget_episodes")]


def _raw() -> dict:
    raw = read_yaml(config_path("train/puma_gains.yaml"))
    raw.setdefault("hyperparameters", {}).setdefault("n_steps", 64)
    raw["hyperparameters"].setdefault("batch_size", 32)
    raw["tune"] = {**(raw.get("tune") or {}), "budget_episodes": 16}
    raw["eval"] = None
    return raw


def _set(raw: dict, path: tuple[str, ...], value) -> dict:
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in raw.items()}
    (raw[path[0]] if len(path) == 2 else raw).__setitem__(path[-1], value)
    return raw


def _get(cfg: dict, path: tuple[str, ...]):
    return cfg[path[0]][path[1]] if len(path) == 2 else cfg[path[0]]


@pytest.mark.parametrize("path", CONFIG_INTS, ids=[".".join(p) for p in CONFIG_INTS])
def test_config_numpy_integers(path):
    raw = _raw()
    value = int(_get(raw, path))
    ref = validate(_set(raw, path, value), check_env=False)
    got = validate(_set(raw, path, np.int64(value)), check_env=False)
    assert got == ref and type(_get(got, path)) is int
    yaml_dump(got)  # the run's config.yaml: no NumPy scalar reaches the YAML dumper


@pytest.mark.parametrize("path", CONFIG_INTS, ids=[".".join(p) for p in CONFIG_INTS])
@pytest.mark.parametrize("bad", [True, np.bool_(True), 16.0])
def test_config_bools_and_floats_are_refused(path, bad):
    with pytest.raises(ConfigError) as err:
        validate(_set(_raw(), path, bad), check_env=False)
    assert path[-1] in str(err.value) and "integer" in str(err.value)


def test_config_env_kwargs_integers_reach_the_env():
    raw = _raw()
    raw["env_kwargs"] = {**raw["env_kwargs"], "adaptation_obs": True, "obs_history": np.int64(2)}
    cfg = validate(raw, check_env=True)
    assert type(cfg["env_kwargs"]["obs_history"]) is int
    raw["env_kwargs"]["obs_history"] = 2.0
    with pytest.raises(ConfigError, match="obs_history=2.0 must be an integer"):
        validate(raw, check_env=True)


# ----------------------------------------------------------------------------- CLI numbers
@pytest.mark.parametrize("parse", [non_negative_int, positive_int])
def test_cli_numbers(parse):
    assert parse("3") == parse(3) == parse(np.int64(3)) == parse(np.int32(3)) == 3
    assert type(parse(np.int64(3))) is int
    for bad in (True, np.bool_(True), 3.0, "3.0"):
        with pytest.raises(argparse.ArgumentTypeError, match="not an integer"):
            parse(bad)


def test_tt_eval_seed(capsys):
    """On the command line a number is text: ``--seed 2`` works, ``--seed 2.0`` is refused naming it."""
    from baselines.evaluate import main

    assert main(["--list", "--seed", "2"]) == 0
    with pytest.raises(SystemExit) as exc:
        main(["--list", "--seed", "2.0"])
    assert exc.value.code == 2 and "--seed" in capsys.readouterr().err

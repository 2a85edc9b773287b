"""Training-run YAML: load, apply overrides, validate strictly, and write back resolved.

A config (``configs/train/NAME.yaml``) names the env, the SB3 algorithm and everything the run needs;
every key is checked here, before any process starts or any model is built, so a typo fails in a
second with a message naming the bad key or value and what is allowed, not after ten minutes of
training. :class:`ConfigError` is a ``ValueError``.

Keys (``REQUIRED`` must be present, the others have the defaults in ``DEFAULTS``):

| key | type | meaning |
|---|---|---|
| name | str | run name; default out dir ``runs/NAME`` |
| env_id | str | a ``tt_envs`` env id |
| env_kwargs | dict | env keywords (``action_mode``, ``agent_dt``, ``controller``, ``randomize``, ...) |
| algorithm | str | ``PPO`` or ``SAC`` |
| policy | str | ``MlpPolicy`` |
| hyperparameters | dict | SB3 constructor arguments (checked against its signature) |
| policy_kwargs | dict | ``net_arch``, ``activation_fn`` (a name: ``tanh``, ``relu``, ...), ``log_std_init``, ... |
| total_timesteps | int | agent steps to train for |
| n_envs | int | envs stepped in parallel |
| vec_env | str | ``batched`` (one compiled threaded step over all envs), ``subproc`` or ``dummy`` (SB3's) |
| seed | int | worker ``i`` is seeded ``seed + i`` |
| normalize | dict or bool | ``VecNormalize`` keywords; ``true`` = its defaults, ``false`` = none |
| eval | dict or null | ``heldout`` (robot name or held-out YAML path), ``eval_freq`` (timesteps) |
| checkpoint_freq | int | timesteps between checkpoints (0: only at the end) |
| reward_floor | float or null | training only, one decision per episode: rewards below it are raised to it |
| reward_cap | float or null | training only: the bounded reward, cost per simulated second (``agents.envs``) |
| tune | dict | ``tt-tune`` defaults: ``episodes_per_trial``, ``sampler``, ``budget_episodes`` |
"""

from __future__ import annotations

import copy
import inspect
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from tt_envs import validation as val

ALGORITHMS = ("PPO", "SAC")
POLICIES = ("MlpPolicy",)
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "silu", "gelu")
NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
EVAL_KEYS = ("heldout", "eval_freq", "at_start")
TUNE_KEYS = ("episodes_per_trial", "sampler", "budget_episodes", "scenarios")
SAMPLERS = ("cmaes", "tpe")
SCENARIO_MODES = ("fixed", "fresh")
#: ``vec_env`` of a training config: the batched env (one process, one compiled threaded step over all
#: envs; ``agents.vec_env``), SB3's ``SubprocVecEnv`` (a process per env) or ``DummyVecEnv`` (a loop).
VEC_ENV_KINDS = ("batched", "subproc", "dummy")
#: Constructor arguments the trainer sets itself (not allowed under ``hyperparameters``).
RESERVED_HYPERPARAMETERS = ("policy", "env", "policy_kwargs", "seed", "tensorboard_log", "verbose", "device",
                            "_init_setup_model", "action_noise", "replay_buffer_class", "replay_buffer_kwargs",
                            "rollout_buffer_class", "rollout_buffer_kwargs")

#: Ranges SB3 does not check itself (it would train with them and produce NaNs or nothing):
#: name -> (lo, hi, lo_open, why).
HYPERPARAMETER_RANGES: dict[str, tuple[float, float, bool, str]] = {
    "learning_rate": (0.0, 1.0, True, "a step size > 0; above 1 Adam diverges"),
    "gamma": (0.0, 1.0, False, "a discount factor"),
    "gae_lambda": (0.0, 1.0, False, "GAE's lambda"),
    "clip_range": (0.0, math.inf, True, "PPO's clip range"),
    "ent_coef": (0.0, math.inf, False, "an entropy bonus weight"),
    "vf_coef": (0.0, math.inf, False, "a loss weight"),
    "max_grad_norm": (0.0, math.inf, True, "a gradient-clipping norm"),
    "tau": (0.0, 1.0, True, "the target network's soft-update rate"),
    "n_steps": (1, math.inf, False, "steps per worker per rollout"),
    "batch_size": (1, math.inf, False, "a minibatch size"),
    "n_epochs": (1, math.inf, False, "passes over each rollout"),
    "buffer_size": (1, math.inf, False, "a replay buffer size"),
}

REQUIRED = ("name", "env_id", "env_kwargs", "algorithm", "total_timesteps")
DEFAULTS: dict[str, Any] = {
    "policy": "MlpPolicy",
    "hyperparameters": {},
    "policy_kwargs": {},
    "n_envs": 1,
    "vec_env": "batched",
    "seed": 0,
    "normalize": True,
    "eval": None,
    "checkpoint_freq": 0,
    "reward_floor": None,
    "reward_cap": None,
    "tune": {},
}
ALLOWED_KEYS = (*REQUIRED, *DEFAULTS)


class ConfigError(ValueError):
    """A training or tuning config is malformed; the message names the key, the value and what is allowed."""


#: SafeLoader that also reads ``1e-4`` (no dot) as a float (YAML 1.1 reads it as a string); shared by
#: every reader of the project (tt_envs.validation).
_Loader = val.NumberLoader


def yaml_load(text: str) -> Any:
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


def yaml_dump(obj: Any) -> str:
    return yaml.safe_dump(obj, sort_keys=False, default_flow_style=None)


def read_yaml_doc(path: str | Path) -> val.YamlDoc:
    """The file's mapping and the line of every key (for messages); raises :class:`ConfigError`."""
    doc = val.read_yaml_file(path, what="config", error=ConfigError, loader=_Loader)
    if not isinstance(doc.data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys at the top level, got {type(doc.data).__name__}")
    return doc


def read_yaml(path: str | Path) -> dict[str, Any]:
    return read_yaml_doc(path).data


def parse_assignment(text: str) -> tuple[list[str], Any]:
    """``a.b.c=VALUE`` -> (["a", "b", "c"], VALUE parsed as YAML)."""
    key, sep, value = text.partition("=")
    if not sep or not key or any(not part for part in key.split(".")):
        raise ConfigError(f"override {text!r} must look like KEY=VALUE (KEY may be dotted: env_kwargs.agent_dt=1.0)")
    try:
        parsed = yaml_load(value) if value.strip() else None
    except yaml.YAMLError as exc:
        raise ConfigError(f"override {text!r}: value is not valid YAML: {exc}") from None
    return key.split("."), parsed


def cli_overrides(sets: Sequence[str], env_kwargs: Sequence[str], **values: Any) -> list[str]:
    """The ``dotted.key=value`` overrides a CLI's ``--set``, ``--env-kwargs`` and value options give
    (options left at None are not overrides)."""
    out = list(sets) + [f"env_kwargs.{kv}" for kv in env_kwargs]
    out += [f"{key}={value}" for key, value in values.items() if value is not None]
    return out


def apply_overrides(raw: Mapping[str, Any], assignments: Sequence[str]) -> dict[str, Any]:
    """A deep copy of ``raw`` with each ``dotted.key=value`` assignment applied (created if missing)."""
    out = copy.deepcopy(dict(raw))
    for text in assignments:
        keys, value = parse_assignment(text)
        node = out
        for k in keys[:-1]:
            nxt = node.get(k)
            if nxt is None or nxt is False or nxt is True:
                nxt = {}
                node[k] = nxt
            if not isinstance(nxt, dict):
                raise ConfigError(f"override {text!r}: {k!r} is a {type(nxt).__name__}, not a mapping")
            node = nxt
        node[keys[-1]] = value
    return out


# ------------------------------------------------------------------ checks
def _type_name(value: Any) -> str:
    return type(value).__name__


def _is_int(v: Any) -> bool:
    return val.is_integer(v)


def _plain(value: Any) -> Any:
    """``value`` with NumPy integers made ``int``: the resolved config is written as YAML (a run's
    ``config.yaml``), whose safe dumper knows no NumPy scalar."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_plain(v) for v in value)
    return int(value) if val.is_integer(value) and not isinstance(value, int) else value


def _is_number(v: Any) -> bool:
    return (isinstance(v, (int, float)) and not isinstance(v, bool)) and math.isfinite(float(v))


def _need(cond: bool, msg: str) -> None:
    if not cond:
        raise ConfigError(msg)


def _check_mapping(where: str, value: Any, allowed: Sequence[str] | None = None) -> dict[str, Any]:
    _need(isinstance(value, dict), f"{where} must be a mapping, got {_type_name(value)} {value!r}")
    bad = [k for k in value if not isinstance(k, str)]
    _need(not bad, f"{where}: keys must be strings, got {bad!r}")
    if allowed is not None:
        unknown = sorted(set(value) - set(allowed))
        _need(not unknown, f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    return dict(value)


def algorithm_class(name: str):
    """The SB3 class for ``name`` (imported lazily: torch is slow to import)."""
    import stable_baselines3

    return getattr(stable_baselines3, name)


def _check_hyperparameters(algorithm: str, hp: dict[str, Any]) -> None:
    """Every name is a constructor argument of the algorithm, of the type its default implies."""
    params = inspect.signature(algorithm_class(algorithm).__init__).parameters
    allowed = [k for k in params if k not in ("self", *RESERVED_HYPERPARAMETERS)]
    for key, value in hp.items():
        if key in RESERVED_HYPERPARAMETERS:
            raise ConfigError(f"hyperparameters.{key} is set by tt-train itself (use the config's own key "
                              "for policy, policy_kwargs, seed); remove it")
        if key not in params:
            raise ConfigError(f"hyperparameters: {key!r} is not an argument of {algorithm}; allowed: {sorted(allowed)}")
        default = params[key].default
        where = f"hyperparameters.{key}={value!r}"
        if isinstance(default, bool):
            _need(isinstance(value, bool), f"{where} must be true or false")
        elif _is_int(default):
            if key == "train_freq" and isinstance(value, list):
                _need(len(value) == 2 and _is_int(value[0]) and value[1] in ("step", "episode"),
                      f"{where} must be an int or [int, 'step'|'episode']")
                continue
            _need(_is_int(value) and (value >= 0 or key == "sde_sample_freq"), f"{where} must be an integer >= 0")
        elif isinstance(default, float):
            _need(_is_number(value), f"{where} must be a finite number")
        elif isinstance(default, str):  # e.g. SAC's ent_coef "auto" / "auto_0.1" or a number
            _need(isinstance(value, str) or _is_number(value), f"{where} must be a number or a string like 'auto'")
        elif value is not None:  # default None: a number (clip_range_vf, target_kl) or a value SB3 checks
            _need(_is_number(value) or isinstance(value, (str, list, dict, bool)),
                  f"{where} has an unsupported type {_type_name(value)}")
        if key in HYPERPARAMETER_RANGES and _is_number(value):
            lo, hi, lo_open, why = HYPERPARAMETER_RANGES[key]
            ok = (value > lo if lo_open else value >= lo) and value <= hi
            _need(ok, f"{where} is not allowed: must be {val.describe_range(lo, hi, lo_open=lo_open)} ({why})")


def _check_policy_kwargs(algorithm: str, pk: dict[str, Any]) -> None:
    if "activation_fn" in pk:
        _need(pk["activation_fn"] in ACTIVATIONS,
              f"policy_kwargs.activation_fn={pk['activation_fn']!r} is not allowed; choose one of {list(ACTIVATIONS)}")
    if "net_arch" in pk:
        arch = pk["net_arch"]
        ok_list = isinstance(arch, list) and all(_is_int(n) and n > 0 for n in arch)
        ok_dict = (isinstance(arch, dict) and set(arch) <= {"pi", "vf", "qf"} and
                   all(isinstance(v, list) and all(_is_int(n) and n > 0 for n in v) for v in arch.values()))
        _need(ok_list or ok_dict, f"policy_kwargs.net_arch={arch!r} must be a list of layer sizes or "
                                  "a mapping pi/vf (PPO) or pi/qf (SAC) -> list of layer sizes")
    for key in ("log_std_init",):
        if key in pk:
            _need(_is_number(pk[key]), f"policy_kwargs.{key}={pk[key]!r} must be a finite number")
    allowed = {"net_arch", "activation_fn", "log_std_init", "ortho_init", "use_expln", "squash_output",
               "full_std", "normalize_images", "share_features_extractor", "n_critics", "clip_mean",
               "optimizer_kwargs"}
    unknown = sorted(set(pk) - allowed)
    _need(not unknown, f"policy_kwargs: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    if algorithm == "SAC":
        bad = sorted({"ortho_init"} & set(pk))
        _need(not bad, f"policy_kwargs {bad} are not SAC policy arguments")


def resolve_policy_kwargs(pk: Mapping[str, Any]) -> dict[str, Any]:
    """Config policy_kwargs -> SB3's (activation names become torch classes)."""
    import torch.nn as nn

    out = dict(pk)
    if "activation_fn" in out:
        out["activation_fn"] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU,
                                "silu": nn.SiLU, "gelu": nn.GELU}[out["activation_fn"]]
    return out


def _check_env(env_id: str, env_kwargs: dict[str, Any]) -> tuple[float, float]:
    """Build the env once (cheap: no episode runs, nothing compiles) so bad keywords fail now; its
    ``(agent_dt, episode_length)``."""
    import gymnasium as gym

    import tt_envs

    _need(env_id in tt_envs.ENV_IDS, f"env_id={env_id!r} is not allowed; choose one of {sorted(tt_envs.ENV_IDS)}")
    try:
        env = gym.make(env_id, **env_kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"env_kwargs for {env_id} rejected by the environment: {exc}") from None
    try:
        return float(env.unwrapped.agent_dt), float(env.unwrapped.episode_length)
    finally:
        env.close()


def load_heldout_set(heldout: str, env_id: str):
    """``tt_envs.scenarios.load_heldout`` with a check that the set belongs to this env."""
    from tt_envs.scenarios import load_heldout

    hs = load_heldout(heldout)
    if hs.env_id != env_id:
        raise ConfigError(f"eval.heldout={heldout!r} is the held-out set of {hs.env_id}, but the config trains "
                          f"{env_id}")
    if not hs.scenarios:
        raise ConfigError(f"held-out set {heldout!r} has no scenarios")
    return hs


def _check_heldout(heldout: str, env_id: str) -> None:
    from tt_envs.scenarios import ScenarioError

    try:
        load_heldout_set(heldout, env_id)
    except ScenarioError as exc:
        raise ConfigError(f"eval.heldout={heldout!r}: {exc}") from None


def validate(raw: Mapping[str, Any], *, check_env: bool = True) -> dict[str, Any]:
    """Check every key of a raw config and return the resolved config (defaults filled in)."""
    cfg = _check_mapping("config", dict(raw), ALLOWED_KEYS)
    missing = [k for k in REQUIRED if k not in cfg]
    _need(not missing, f"config: missing required key(s) {missing}")
    for key, default in DEFAULTS.items():
        cfg.setdefault(key, copy.deepcopy(default))

    _need(isinstance(cfg["name"], str) and re.fullmatch(r"[A-Za-z0-9_.-]+", cfg["name"] or "") is not None,
          f"name={cfg['name']!r} must be a non-empty string of letters, digits, '_', '-', '.'")
    _need(isinstance(cfg["env_id"], str), f"env_id={cfg['env_id']!r} must be a string")
    cfg["env_kwargs"] = _check_mapping("env_kwargs", cfg["env_kwargs"])
    _need(cfg["algorithm"] in ALGORITHMS, f"algorithm={cfg['algorithm']!r} is not allowed; choose one of "
                                          f"{list(ALGORITHMS)}")
    _need(cfg["policy"] in POLICIES, f"policy={cfg['policy']!r} is not allowed; choose one of {list(POLICIES)}")
    for key in ("total_timesteps", "n_envs"):
        _need(_is_int(cfg[key]) and cfg[key] > 0, f"{key}={cfg[key]!r} must be a positive integer")
    _need(cfg["vec_env"] in VEC_ENV_KINDS and isinstance(cfg["vec_env"], str),
          f"vec_env={cfg['vec_env']!r} is not allowed; choose one of {list(VEC_ENV_KINDS)}")
    for key in ("seed", "checkpoint_freq"):
        _need(_is_int(cfg[key]) and cfg[key] >= 0, f"{key}={cfg[key]!r} must be an integer >= 0")

    cfg["hyperparameters"] = _check_mapping("hyperparameters", cfg["hyperparameters"] or {})
    _check_hyperparameters(cfg["algorithm"], cfg["hyperparameters"])
    cfg["policy_kwargs"] = _check_mapping("policy_kwargs", cfg["policy_kwargs"] or {})
    _check_policy_kwargs(cfg["algorithm"], cfg["policy_kwargs"])

    norm = cfg["normalize"]
    if norm is True:
        cfg["normalize"] = {}
    elif norm is not False:
        norm = _check_mapping("normalize", norm, NORMALIZE_KEYS)
        for key, value in norm.items():
            if key.startswith("norm_"):
                _need(isinstance(value, bool), f"normalize.{key}={value!r} must be true or false")
            elif key == "gamma":
                _need(_is_number(value) and 0 < value <= 1, f"normalize.gamma={value!r} must be a number in (0, 1] "
                                                            "(the discount of the reward statistics)")
            else:
                _need(_is_number(value) and value > 0, f"normalize.{key}={value!r} must be a number > 0")
        cfg["normalize"] = norm

    ev = cfg["eval"]
    if ev is not None and ev is not False:
        ev = _check_mapping("eval", ev, EVAL_KEYS)
        _need("heldout" in ev, "eval: missing 'heldout' (a robot name such as 'puma', or a held-out YAML path)")
        _need(isinstance(ev["heldout"], str) and ev["heldout"], f"eval.heldout={ev['heldout']!r} must be a string")
        ev.setdefault("eval_freq", 0)
        _need(_is_int(ev["eval_freq"]) and ev["eval_freq"] >= 0,
              f"eval.eval_freq={ev['eval_freq']!r} must be an integer >= 0 (timesteps; 0: only at the end)")
        ev.setdefault("at_start", False)
        _need(isinstance(ev["at_start"], bool),
              f"eval.at_start={ev['at_start']!r} must be true or false (evaluate the untrained policy first)")
        cfg["eval"] = ev
        if check_env:  # a typo here used to surface only after training, as a traceback
            _check_heldout(ev["heldout"], cfg["env_id"])
    else:
        cfg["eval"] = None

    rf = cfg["reward_floor"]
    _need(rf is None or (_is_number(rf) and rf < 0), f"reward_floor={rf!r} must be null or a negative number")
    if rf is not None:
        cfg["reward_floor"] = float(rf)
    rc = cfg["reward_cap"]
    _need(rc is None or (_is_number(rc) and rc > 0), f"reward_cap={rc!r} must be null or a number > 0 (cost per "
                                                     "simulated second)")
    if rc is not None:
        cfg["reward_cap"] = float(rc)
        _need(rf is None, f"reward_floor={rf!r} and reward_cap={rc!r}: choose one (reward_cap is the bounded "
                          "reward that keeps early ends dear)")
    if cfg["algorithm"] == "SAC":
        # SB3's SAC warms up with learning_starts steps of uniform actions over the whole box, which end most
        # torque- and impedance-mode episodes; tt-train starts from its safe policy instead (agents.safe_start).
        cfg["hyperparameters"].setdefault("learning_starts", 0)

    tune = _check_mapping("tune", cfg["tune"] or {}, TUNE_KEYS)
    if "episodes_per_trial" in tune:
        _need(_is_int(tune["episodes_per_trial"]) and tune["episodes_per_trial"] > 0,
              f"tune.episodes_per_trial={tune['episodes_per_trial']!r} must be a positive integer")
    if "budget_episodes" in tune:
        _need(_is_int(tune["budget_episodes"]) and tune["budget_episodes"] > 0,
              f"tune.budget_episodes={tune['budget_episodes']!r} must be a positive integer")
    if "sampler" in tune:
        _need(tune["sampler"] in SAMPLERS, f"tune.sampler={tune['sampler']!r} is not allowed; choose one of "
                                           f"{list(SAMPLERS)}")
    if "scenarios" in tune:
        _need(tune["scenarios"] in SCENARIO_MODES, f"tune.scenarios={tune['scenarios']!r} is not allowed; "
                                                   f"choose one of {list(SCENARIO_MODES)}")
    cfg["tune"] = tune

    if check_env:
        agent_dt, episode_length = _check_env(cfg["env_id"], cfg["env_kwargs"])
        # A floor on a per-step reward makes a stop cost one floored step: cheaper than finishing a poor
        # episode, the loophole the env's termination cost closes. One decision per episode it is exact:
        # the episode's one reward is floored either way, which is what reward_cap does there too.
        _need(rf is None or agent_dt >= episode_length,
              f"reward_floor={rf!r} on a per-step config (agent_dt {agent_dt:g} s < episode_length {episode_length:g} "
              "s) makes ending early cheaper than finishing; use reward_cap (a bounded reward, cost per simulated "
              "second above the running cost of the episodes to rank, that charges a stop for every second it "
              "cut off)")
    return _plain({k: cfg[k] for k in ALLOWED_KEYS})


def load_config(path: str | Path, overrides: Sequence[str] = (), *, check_env: bool = True) -> dict[str, Any]:
    """Read ``path``, apply ``dotted.key=value`` overrides, validate; raises :class:`ConfigError`.

    A ``configs/...`` path that does not exist from the working directory reads the shipped file
    (:func:`tt_envs.resources.user_path`), so ``--config configs/train/puma_gains.yaml`` works anywhere."""
    from tt_envs.resources import user_path

    doc = read_yaml_doc(user_path(path))
    raw = apply_overrides(doc.data, overrides)
    try:
        return validate(raw, check_env=check_env)
    except ConfigError as exc:
        raise ConfigError(f"{_where(doc, str(exc), overrides)}: {exc}") from None


_KEY_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z0-9_]+)*)(?:=|:|\b)")


def _where(doc: val.YamlDoc, message: str, overrides: Sequence[str]) -> str:
    """``FILE:LINE`` of the key a validation message starts with (``n_envs=0 ...``, ``eval.heldout=...``,
    ``hyperparameters: ...``), or ``FILE (override KEY=...)`` when an override set it."""
    m = _KEY_RE.match(message)
    if m is None or m.group(1) == "config":
        return str(doc.path)
    key = m.group(1)
    for text in overrides:
        name = text.partition("=")[0]
        if key == name or key.startswith(name + ".") or name.startswith(key + "."):
            return f"{doc.path} (override {text})"
    return doc.at(*key.split("."))

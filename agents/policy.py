"""A trained policy bundle (``tt-train``'s out dir) as a scripted-policy-like object.

``load_trained_policy(path)`` gives an object with SB3's ``predict`` that takes *raw* observations:
it applies the run's saved ``VecNormalize`` observation statistics itself, so an evaluator can roll
it out on a plain ``gym.make`` env exactly like ``baselines.policies.NominalPolicy``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ALGORITHMS, ConfigError, algorithm_class, read_yaml
from agents.envs import without_randomize


class TrainedPolicy:
    """``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)`` on raw
    observations (one, or a batch of them); ``env_id``, ``env_kwargs`` (the training keywords without
    ``randomize``), ``name``, ``config`` (the resolved training config), ``model`` (the SB3 model)."""

    def __init__(self, model: Any, vec_normalize: Any | None, config: dict[str, Any], path: Path):
        self.model = model
        self.vec_normalize = vec_normalize
        self.config = config
        self.path = path
        self.name: str = config["name"]
        self.env_id: str = config["env_id"]
        self.env_kwargs: dict[str, Any] = without_randomize(config["env_kwargs"])
        self.observation_space = model.observation_space
        self.action_space = model.action_space

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.vec_normalize is None or not self.vec_normalize.norm_obs:
            return obs
        return self.vec_normalize.normalize_obs(obs).astype(np.float32)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation, dtype=np.float32)
        shape = self.observation_space.shape
        if obs.shape != shape and obs.shape[1:] != shape:
            raise ValueError(f"observation has shape {obs.shape}; expected {shape} or (n, *{shape})")
        action, state = self.model.predict(self.normalize(obs), state=state, episode_start=episode_start,
                                           deterministic=deterministic)
        return action, state

    def __repr__(self) -> str:
        return f"TrainedPolicy(name={self.name!r}, env_id={self.env_id!r}, path={str(self.path)!r})"


def resolve_run_dir(path: str | Path) -> tuple[Path, Path]:
    """(run dir, model zip) for a run dir or a path to its ``model.zip`` (or a checkpoint zip)."""
    p = Path(path)
    if p.is_dir():
        return p, p / "model.zip"
    if p.suffix == ".zip":
        run = p.parent.parent if p.parent.name == "checkpoints" else p.parent
        return run, p
    raise FileNotFoundError(f"{str(p)!r} is neither a run directory nor a model .zip")


def load_trained_policy(path: str | Path) -> TrainedPolicy:
    """Load a ``tt-train`` run (its directory, its ``model.zip``, or one of its checkpoints' zips).

    Reads ``config.yaml`` for the env and the algorithm and ``vecnormalize.pkl`` (for a checkpoint,
    the checkpoint's own ``vecnormalize_N_steps.pkl``) for the observation statistics; the model
    runs on the CPU.
    """
    from agents.checkpoints import load_vecnormalize, model_space_shapes, model_zip_problem, vecnormalize_obs_shape

    run_dir, model_path = resolve_run_dir(path)
    if not model_path.is_file():
        raise FileNotFoundError(f"no model at {str(model_path)!r} (train one with tt-train)")
    cfg_path = run_dir / "config.yaml"
    if not cfg_path.is_file():
        raise FileNotFoundError(f"{str(run_dir)!r} has no config.yaml: not a tt-train run directory")
    config = read_yaml(cfg_path)
    for key in ("name", "env_id", "env_kwargs", "algorithm"):
        if key not in config:
            raise ConfigError(f"{cfg_path}: missing key {key!r}")
    if config["algorithm"] not in ALGORITHMS:
        raise ConfigError(f"{cfg_path}: algorithm={config['algorithm']!r}; expected one of {list(ALGORITHMS)}")
    if not isinstance(config["env_kwargs"], dict):
        raise ConfigError(f"{cfg_path}: env_kwargs must be a mapping, got {config['env_kwargs']!r:.80}")
    # Checked before torch loads anything: a truncated zip otherwise fails deep inside SB3.
    problem = model_zip_problem(model_path)
    if problem:
        raise ConfigError(f"{model_path}: not an intact model: {problem}")
    if model_path.parent.name == "checkpoints":
        vn_path = model_path.with_name(model_path.name.replace("model_", "vecnormalize_").replace(".zip", ".pkl"))
    else:
        vn_path = model_path.with_name("vecnormalize.pkl")
    vec_normalize = None
    if config.get("normalize") not in (False, None):
        if not vn_path.is_file():
            raise FileNotFoundError(f"the run normalises observations but {str(vn_path)!r} is missing")
        try:
            vec_normalize = load_vecnormalize(vn_path)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        vec_normalize.training = False
        obs_shape = model_space_shapes(model_path)["observation_space"]
        vn_shape = vecnormalize_obs_shape(vec_normalize)
        if obs_shape is not None and vn_shape is not None and obs_shape != vn_shape:
            raise ConfigError(f"{vn_path} normalises observations of shape {vn_shape}, but the model {model_path} "
                              f"takes {obs_shape}: the statistics are from another run or robot")
    model = algorithm_class(config["algorithm"]).load(str(model_path), device="cpu")
    return TrainedPolicy(model, vec_normalize, config, run_dir)

"""The gains file (``tt-tune`` writes it, ``tt-eval --gains`` reads it): format and strict reader.

A gains file names the robot, env id and controller and gives **absolute** gains, passed to the env
as ``gains=``. It is complete (every gain of the controller's law) or explicitly partial: the gains it
leaves at the env's nominal (paper) values are listed under ``nominal``::

    robot: puma
    env_id: TargetTrack-PUMA-v0
    controller: position
    gains: {kp: 3.1e3, ki: 150.0, kd: 210.0}
    nominal: [c1, c2]         # only if some gains are missing: the law's gains left at the env's values
    env_kwargs: {episode_length: 15.0, ...}     # what it was tuned under (no randomize, no gains)
    source: ..., budget_episodes: 8192, objective: 0.51, sampler: cmaes, seed: 0, ...

A gain missing without being listed under ``nominal`` is refused (naming the missing gains): silently
evaluating a file with the paper's value for a gain it forgot changed the cost by +51 % in one case.
Every error names the file, the line of the key, the bad value and what is allowed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from agents.config import ConfigError
from tt_envs import validation as val

GAINS_KEYS_REQUIRED = ("robot", "env_id", "controller", "gains", "env_kwargs", "source", "budget_episodes",
                       "objective", "sampler", "seed")
GAINS_KEYS_OPTIONAL = ("nominal", "log10_multipliers", "episodes_per_trial", "n_trials", "scenarios", "config",
                       "objective_nominal", "best_trial", "wall_time_s", "sampler_requested", "gain_decades")


class GainsError(ConfigError):
    """A malformed gains file; the message names the file, line, key, value and what is allowed."""


def _law_gain_names(env_id: str, env_kwargs: dict[str, Any], controller: str, where: str) -> tuple[str, ...]:
    import gymnasium as gym

    import tt_envs  # noqa: F401  (registers the ids)

    try:
        env = gym.make(env_id, **{**env_kwargs, "controller": controller})
    except (TypeError, ValueError) as exc:
        raise GainsError(f"{where}: the env rejects controller={controller!r} with env_kwargs {env_kwargs}: "
                         f"{exc}") from None
    try:
        return tuple(env.unwrapped.law.gain_names)
    finally:
        env.close()


def load_gains(path: str | Path, *, check_env: bool = True) -> dict[str, Any]:
    """Read and validate a gains YAML; returns its mapping (``nominal`` is ``[]`` when absent).

    With ``check_env`` (the default) the env is made once with the file's env_kwargs, controller and
    gains (milliseconds; nothing runs), which checks the gain names against the controller's law and
    the file's completeness. Raises :class:`GainsError` (a ``ConfigError``, a ``ValueError``).
    """
    from tt_envs.scenarios import ROBOT_ENV_IDS

    ydoc = val.read_yaml_file(path, what="gains file", error=GainsError)
    at = ydoc.at
    doc = val.check_keys(str(path), ydoc.data, required=GAINS_KEYS_REQUIRED, optional=GAINS_KEYS_OPTIONAL,
                         error=GainsError, what="a mapping (a gains file written by tt-tune)")
    robot = val.string(f"{at('robot')}: robot", doc["robot"], choices=sorted(ROBOT_ENV_IDS), error=GainsError)
    env_id = val.string(f"{at('env_id')}: env_id", doc["env_id"], error=GainsError)
    if env_id != ROBOT_ENV_IDS[robot]:
        raise GainsError(f"{at('env_id')}: env_id={env_id!r} is not robot {robot!r}'s ({ROBOT_ENV_IDS[robot]!r})")
    controller = val.string(f"{at('controller')}: controller", doc["controller"], error=GainsError)

    gains = doc["gains"]
    if not isinstance(gains, dict) or not gains:
        raise GainsError(f"{at('gains')}: gains must be a non-empty mapping name -> value, got {gains!r:.80}")
    for name, value in gains.items():
        if not isinstance(name, str):
            raise GainsError(f"{at('gains', name)}: gain names must be strings, got {name!r}")
        # The laws take gains >= 0 (0 switches a term off); absolute gains, so no upper bound but finite.
        val.real(f"{at('gains', name)}: gains.{name}", value, lo=0.0, error=GainsError)

    nominal = [] if doc.get("nominal") is None else doc["nominal"]
    if not isinstance(nominal, list) or not all(isinstance(n, str) for n in nominal):
        raise GainsError(f"{at('nominal')}: nominal={nominal!r} must be a list of gain names (those the file "
                         "leaves at the env's nominal values)")
    twice = sorted(set(nominal) & set(gains))
    if twice:
        raise GainsError(f"{at('nominal')}: gain(s) {twice} are both given under gains and listed as nominal")

    env_kwargs = doc["env_kwargs"]
    if not isinstance(env_kwargs, dict):
        raise GainsError(f"{at('env_kwargs')}: env_kwargs must be a mapping, got {env_kwargs!r:.80}")
    if "randomize" in env_kwargs or "gains" in env_kwargs:
        raise GainsError(f"{at('env_kwargs')}: env_kwargs must not contain randomize or gains (the gains are the "
                         "file's own, the scenarios the evaluator's)")
    if env_kwargs.get("controller", controller) != controller:
        raise GainsError(f"{at('env_kwargs', 'controller')}: env_kwargs.controller={env_kwargs['controller']!r} "
                         f"differs from controller={controller!r}")

    val.integer(f"{at('budget_episodes')}: budget_episodes", doc["budget_episodes"], lo=0, error=GainsError)
    val.integer(f"{at('seed')}: seed", doc["seed"], lo=0, error=GainsError)
    val.real(f"{at('objective')}: objective", doc["objective"], error=GainsError)
    for key in ("source", "sampler", "config", "sampler_requested"):
        if key in doc and not isinstance(doc[key], str):
            raise GainsError(f"{at(key)}: {key}={doc[key]!r} must be a string")
    for key in ("episodes_per_trial", "n_trials", "best_trial"):
        if key in doc:
            val.integer(f"{at(key)}: {key}", doc[key], lo=0, error=GainsError)
    for key in ("objective_nominal", "wall_time_s"):
        if key in doc:
            val.real(f"{at(key)}: {key}", doc[key], lo=-float("inf") if key == "objective_nominal" else 0.0,
                     error=GainsError)
    if "gain_decades" in doc:
        val.real(f"{at('gain_decades')}: gain_decades", doc["gain_decades"], lo=0.0, lo_open=True, error=GainsError)
    if "scenarios" in doc:
        val.string(f"{at('scenarios')}: scenarios", doc["scenarios"], choices=("fixed", "fresh"), error=GainsError)
    if "log10_multipliers" in doc:
        lm = doc["log10_multipliers"]
        if not isinstance(lm, dict):
            raise GainsError(f"{at('log10_multipliers')}: log10_multipliers must be a mapping gain -> number")
        for name, value in lm.items():
            val.real(f"{at('log10_multipliers', name)}: log10_multipliers.{name}", value, error=GainsError)

    if check_env:
        law_gains = _law_gain_names(env_id, env_kwargs, controller, at("controller"))
        unknown = sorted(set(gains) - set(law_gains))
        if unknown:
            raise GainsError(f"{at('gains')}: unknown gain(s) {unknown} for controller {controller!r}; its gains: "
                             f"{list(law_gains)}")
        bad_nominal = sorted(set(nominal) - set(law_gains))
        if bad_nominal:
            raise GainsError(f"{at('nominal')}: nominal lists {bad_nominal}, not gains of controller "
                             f"{controller!r} ({list(law_gains)})")
        missing = [g for g in law_gains if g not in gains and g not in nominal]
        if missing:
            raise GainsError(
                f"{at('gains')}: gain(s) {missing} of controller {controller!r} are missing; a gains file gives "
                f"every gain {list(law_gains)}, or lists those it leaves at the env's nominal values under "
                f"'nominal: {missing}'")
        import gymnasium as gym

        try:
            gym.make(env_id, **{**env_kwargs, "controller": controller, "gains": dict(gains)}).close()
        except (TypeError, ValueError) as exc:
            raise GainsError(f"{at('gains')}: the env rejects these gains or env_kwargs: {exc}") from None
    out = dict(doc)
    out["nominal"] = list(nominal)
    out["gains"] = {k: float(v) for k, v in gains.items()}
    return out

"""``tt-tune``: black-box search of constant controller gains (Optuna CMA-ES or TPE), the baseline
a user would try before training an agent.

    tt-tune --config configs/train/puma_gains.yaml --episodes 8192 --out runs/tuned/puma.yaml
    tt-tune --config configs/train/puma_gains.yaml --budget-from runs/puma_gains/train_summary.json

The search space is the env's ``action_gains`` as log10 multipliers ``m`` in
``[-gain_decades, +gain_decades]`` around the nominal (paper) gains, ``K = K0 * 10**m``: the same set
a ``"gains"``-mode agent reaches with a constant action ``a = m / gain_decades``, which is how each
trial runs (``agent_dt = episode_length``: one decision per episode). A trial's objective is the mean
``cost`` (= -return: combined normalised error plus penalties) over ``M`` episodes on randomised
*training* scenarios (``randomize`` from the config; seeds drawn from ``--seed``, never the held-out
set). ``--scenarios fixed`` (default) gives every trial the same ``M`` scenarios (common random
numbers: trials compare on equal terms, the search can settle); ``fresh`` gives each trial new ones
(every simulated episode a new scenario, as the agent gets). The budget is in simulated episodes:
``budget // M`` trials, so it compares one to one with a training run's ``episodes``.

Writes the gains YAML (``load_gains`` reads it; ``tt-eval --gains`` uses it) atomically, and the
trial history as JSON beside it (``FILE.trials.json``).
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ConfigError, load_config, read_yaml, yaml_dump
from agents.envs import EnvFactory, env_properties, without_randomize

DEFAULT_EPISODES_PER_TRIAL = 8
GAINS_KEYS_REQUIRED = ("robot", "env_id", "controller", "gains", "env_kwargs", "source", "budget_episodes",
                       "objective", "sampler", "seed")
GAINS_KEYS_OPTIONAL = ("log10_multipliers", "episodes_per_trial", "n_trials", "scenarios", "config",
                       "objective_nominal", "best_trial", "wall_time_s", "sampler_requested", "gain_decades")

# ------------------------------------------------------------ episode workers
_WORKER_ENV: Any = None


def _init_worker(env_id: str, env_kwargs: dict[str, Any]) -> None:
    global _WORKER_ENV
    _WORKER_ENV = EnvFactory(env_id, env_kwargs)()


def run_episode(env: Any, action: np.ndarray, seed: int) -> float:
    """One episode holding ``action``; returns its cost (``episode_metrics["cost"]``, else -return)."""
    env.reset(seed=int(seed))
    total = 0.0
    while True:
        _, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        if terminated or truncated:
            return float(info.get("episode_metrics", {}).get("cost", -total))


def _worker_episode(task: tuple[np.ndarray, int]) -> float:
    return run_episode(_WORKER_ENV, task[0], task[1])


class EpisodeRunner:
    """Runs batches of (action, seed) episodes, in this process or in a pool of worker processes."""

    def __init__(self, env_id: str, env_kwargs: dict[str, Any], workers: int):
        self.workers = workers
        if workers > 1:
            import multiprocessing as mp

            ctx = mp.get_context("forkserver")
            self.pool = ctx.Pool(workers, initializer=_init_worker, initargs=(env_id, env_kwargs))
            self.env = None
        else:
            self.pool = None
            self.env = EnvFactory(env_id, env_kwargs)()

    def costs(self, action: np.ndarray, seeds: Sequence[int]) -> list[float]:
        tasks = [(action, int(s)) for s in seeds]
        if self.pool is not None:
            return list(self.pool.map(_worker_episode, tasks, chunksize=max(1, len(tasks) // self.workers)))
        return [run_episode(self.env, a, s) for a, s in tasks]

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool.join()
        if self.env is not None:
            self.env.close()


# ------------------------------------------------------------------ helpers
def robot_of(env_id: str) -> str:
    from tt_envs.scenarios import ROBOT_ENV_IDS

    for robot, eid in ROBOT_ENV_IDS.items():
        if eid == env_id:
            return robot
    raise ConfigError(f"env_id={env_id!r} is not one of the robots' envs {sorted(ROBOT_ENV_IDS.values())}")


def training_seeds(seed: int, n: int) -> list[int]:
    """``n`` scenario seeds of the tuning stream of ``seed`` (a stream of its own, distinct from the
    training workers' ``seed + i``; held-out scenarios are fixed values, never seeds)."""
    rng = np.random.default_rng([int(seed), 0x7475_6E65])  # "tune"
    return [int(s) for s in rng.integers(1_000_000, 2**31 - 1, size=n)]


def choose_sampler(name: str, seed: int):
    """(sampler, name actually used). CMA-ES needs the ``cmaes`` package; without it, TPE."""
    import optuna

    if name == "cmaes":
        if importlib.util.find_spec("cmaes") is None:
            warnings.warn("tt-tune: the 'cmaes' package is not installed (pip install cmaes); using TPE instead",
                          stacklevel=2)
            name = "tpe"
        else:
            # Optuna's defaults start at the centre of the box, m = 0 (the paper's gains), with sigma
            # a sixth of its width (gain_decades / 3); they are what we want (x0, sigma0 are deprecated).
            return optuna.samplers.CmaEsSampler(seed=seed), "cmaes"
    return optuna.samplers.TPESampler(seed=seed, multivariate=True), "tpe"


# ------------------------------------------------------------------ search
def tune(cfg: dict[str, Any], *, budget: int, per_trial: int, sampler_name: str, seed: int, out: Path,
         workers: int = 1, scenarios: str = "fixed", quiet: bool = False, config_path: str | None = None
         ) -> dict[str, Any]:
    """Run the search and write ``out`` (gains YAML) and ``out``'s ``.trials.json``; returns the gains doc."""
    import optuna
    from tqdm import tqdm

    from baselines.io import atomic_write_json, atomic_write_text

    env_id = cfg["env_id"]
    kwargs = dict(cfg["env_kwargs"])
    if kwargs.get("action_mode", "gains") != "gains":
        raise ConfigError(f"tt-tune searches constant gains: the config's env_kwargs.action_mode must be 'gains', "
                          f"got {kwargs['action_mode']!r}")
    kwargs["action_mode"] = "gains"
    props = env_properties(env_id, kwargs)
    kwargs["agent_dt"] = props["episode_length"]  # one decision per episode
    robot = robot_of(env_id)
    n_trials = budget // per_trial
    if n_trials < 1:
        raise ConfigError(f"budget of {budget} episodes is less than one trial of {per_trial} episodes")
    names = props["action_gains"]
    decades = props["gain_decades"]
    nominal = props["nominal_gains"]
    params = [f"log10_{n}" for n in names]
    sampler, used = choose_sampler(sampler_name, seed)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    if used == "tpe":
        study.enqueue_trial({p: 0.0 for p in params})  # the paper's gains are the first point
    seeds_all = training_seeds(seed, per_trial if scenarios == "fixed" else n_trials * per_trial)

    runner = EpisodeRunner(env_id, kwargs, workers)
    history: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    bar = tqdm(total=n_trials, desc=f"tt-tune {robot}", unit="trial", disable=quiet, dynamic_ncols=True,
               mininterval=0.2 if sys.stderr.isatty() else 10.0)
    try:
        for i in range(n_trials):
            trial = study.ask({p: optuna.distributions.FloatDistribution(-decades, decades) for p in params})
            m = np.array([trial.params[p] for p in params])
            action = (m / decades).astype(np.float32)
            seeds = seeds_all[:per_trial] if scenarios == "fixed" else seeds_all[i * per_trial:(i + 1) * per_trial]
            costs = runner.costs(action, seeds)
            value = float(np.mean(costs))
            if not math.isfinite(value):
                value = 1e12
            study.tell(trial, value)
            history.append({"number": trial.number, "log10_multipliers": dict(zip(names, m.tolist(), strict=True)),
                            "gains": {n: nominal[n] * 10.0 ** m[j] for j, n in enumerate(names)},
                            "objective": value, "costs": costs, "seeds": seeds})
            bar.update(1)
            bar.set_postfix(best=f"{study.best_value:.4g}", refresh=False)
    finally:
        bar.close()
        runner.close()
    best = min(history, key=lambda h: h["objective"])
    gains_doc: dict[str, Any] = {
        "robot": robot, "env_id": env_id, "controller": props["controller"],
        "gains": {n: float(v) for n, v in best["gains"].items()},
        "env_kwargs": without_randomize(kwargs),
        "source": f"tt-tune ({used}, {n_trials} trials x {per_trial} training episodes, {scenarios} scenarios, "
                  f"seed {seed}) on {config_path or cfg['name']}",
        "budget_episodes": n_trials * per_trial,
        "objective": float(best["objective"]),
        "sampler": used, "seed": int(seed),
        "sampler_requested": sampler_name,
        "log10_multipliers": {n: float(v) for n, v in best["log10_multipliers"].items()},
        "gain_decades": decades,
        "episodes_per_trial": per_trial, "n_trials": n_trials, "scenarios": scenarios,
        "config": config_path or cfg["name"], "best_trial": int(best["number"]),
        "wall_time_s": time.perf_counter() - t0,
    }
    if used == "tpe":
        gains_doc["objective_nominal"] = float(history[0]["objective"])
    header = ("# Constant gains found by tt-tune (agents/tune.py); gains are absolute, passed as the env's gains=.\n"
              "# objective: mean cost (-return) of the best trial on its training scenarios, not the held-out set.\n")
    atomic_write_text(out, header + yaml_dump(gains_doc))
    atomic_write_json(trials_path(out), {"gains_file": out.name, "sampler": used, "seed": seed,
                                         "episodes_per_trial": per_trial, "scenarios": scenarios,
                                         "param_names": names, "nominal_gains": nominal, "trials": history})
    return gains_doc


def trials_path(out: Path) -> Path:
    return out.with_name(out.stem + ".trials.json")


# ------------------------------------------------------------------ gains file
def load_gains(path: str | Path, *, check_env: bool = True) -> dict[str, Any]:
    """Read and validate a gains YAML written by ``tt-tune``; returns its mapping.

    Checks the keys, that ``env_id`` is the robot's, that every gain is a finite positive number and,
    with ``check_env``, that the env accepts ``env_kwargs`` with these ``gains``. Raises
    :class:`~agents.config.ConfigError` (a ``ValueError``) naming the problem.
    """
    from tt_envs.scenarios import ROBOT_ENV_IDS

    doc = read_yaml(path)
    where = str(path)
    missing = [k for k in GAINS_KEYS_REQUIRED if k not in doc]
    if missing:
        raise ConfigError(f"{where}: missing key(s) {missing} (a gains file has {list(GAINS_KEYS_REQUIRED)})")
    unknown = sorted(set(doc) - set(GAINS_KEYS_REQUIRED) - set(GAINS_KEYS_OPTIONAL))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed: "
                          f"{sorted((*GAINS_KEYS_REQUIRED, *GAINS_KEYS_OPTIONAL))}")
    if doc["robot"] not in ROBOT_ENV_IDS:
        raise ConfigError(f"{where}: robot={doc['robot']!r} is not one of {sorted(ROBOT_ENV_IDS)}")
    if doc["env_id"] != ROBOT_ENV_IDS[doc["robot"]]:
        raise ConfigError(f"{where}: env_id={doc['env_id']!r} is not robot {doc['robot']!r}'s "
                          f"({ROBOT_ENV_IDS[doc['robot']]!r})")
    gains = doc["gains"]
    if not isinstance(gains, Mapping) or not gains:
        raise ConfigError(f"{where}: gains must be a non-empty mapping name -> value, got {gains!r}")
    for name, value in gains.items():
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
        if not ok:
            raise ConfigError(f"{where}: gains.{name}={value!r} must be a finite number > 0")
    if not isinstance(doc["env_kwargs"], Mapping):
        raise ConfigError(f"{where}: env_kwargs must be a mapping, got {doc['env_kwargs']!r}")
    if "randomize" in doc["env_kwargs"] or "gains" in doc["env_kwargs"]:
        raise ConfigError(f"{where}: env_kwargs must not contain randomize or gains")
    if not isinstance(doc["controller"], str):
        raise ConfigError(f"{where}: controller={doc['controller']!r} must be a string")
    if doc["env_kwargs"].get("controller", doc["controller"]) != doc["controller"]:
        raise ConfigError(f"{where}: controller={doc['controller']!r} differs from env_kwargs.controller")
    b = doc["budget_episodes"]
    if not isinstance(b, int) or isinstance(b, bool) or b < 0:
        raise ConfigError(f"{where}: budget_episodes={b!r} must be an integer >= 0")
    if check_env:
        import gymnasium as gym

        import tt_envs  # noqa: F401

        kw = {**doc["env_kwargs"], "controller": doc["controller"], "gains": dict(gains)}
        try:
            gym.make(doc["env_id"], **kw).close()
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{where}: the env rejects these gains or env_kwargs: {exc}") from None
    return dict(doc)


# ------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tt-tune", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--config", type=Path, required=True, help="a training config (configs/train/NAME.yaml), "
                                                              "action_mode gains")
    p.add_argument("--episodes", type=int, default=None, help="budget in simulated episodes")
    p.add_argument("--budget-from", type=Path, default=None, metavar="SUMMARY",
                   help="take the budget from a run's train_summary.json ('episodes')")
    p.add_argument("--episodes-per-trial", type=int, default=None, help=f"M (default: the config's tune."
                                                                        f"episodes_per_trial or "
                                                                        f"{DEFAULT_EPISODES_PER_TRIAL})")
    p.add_argument("--sampler", choices=("cmaes", "tpe"), default=None, help="default: config's tune.sampler or "
                                                                             "cmaes")
    p.add_argument("--scenarios", choices=("fixed", "fresh"), default=None,
                   help="same M training scenarios every trial (default) or new ones per trial")
    p.add_argument("--seed", type=int, default=None, help="default: the config's seed")
    p.add_argument("--workers", type=int, default=None, help="episode worker processes (default: the config's "
                                                             "n_envs)")
    p.add_argument("--env-kwargs", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="override env keywords")
    p.add_argument("--out", type=Path, default=None, help="gains YAML (default: runs/tuned/ROBOT.yaml)")
    p.add_argument("--quiet", action="store_true")
    return p


def _budget(args: argparse.Namespace, cfg: dict[str, Any]) -> int:
    if args.episodes is not None:
        budget = args.episodes
    elif args.budget_from is not None:
        import json

        try:
            budget = int(json.loads(Path(args.budget_from).read_text())["episodes"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"--budget-from {args.budget_from}: cannot read 'episodes' ({exc})") from None
    elif "budget_episodes" in cfg["tune"]:
        budget = cfg["tune"]["budget_episodes"]
    else:
        raise ConfigError("no budget: give --episodes N, --budget-from RUN/train_summary.json, or "
                          "tune.budget_episodes in the config")
    if budget < 1:
        raise ConfigError(f"budget={budget} episodes must be >= 1")
    return budget


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        cfg = load_config(args.config, [f"env_kwargs.{kv}" for kv in args.env_kwargs])
        budget = _budget(args, cfg)
        per_trial = args.episodes_per_trial or cfg["tune"].get("episodes_per_trial", DEFAULT_EPISODES_PER_TRIAL)
        if per_trial < 1:
            raise ConfigError(f"--episodes-per-trial={per_trial} must be >= 1")
        workers = args.workers or cfg["n_envs"]
        if workers < 1:
            raise ConfigError(f"--workers={workers} must be >= 1")
        out = args.out or Path("runs") / "tuned" / f"{robot_of(cfg['env_id'])}.yaml"
        doc = tune(cfg, budget=budget, per_trial=per_trial,
                   sampler_name=args.sampler or cfg["tune"].get("sampler", "cmaes"),
                   seed=cfg["seed"] if args.seed is None else args.seed, out=out, workers=workers,
                   scenarios=args.scenarios or cfg["tune"].get("scenarios", "fixed"), quiet=args.quiet,
                   config_path=str(args.config))
    except ConfigError as exc:
        print(f"tt-tune: {exc}", file=sys.stderr)
        return 2
    print(f"tt-tune: {doc['n_trials']} trials x {doc['episodes_per_trial']} episodes ({doc['sampler']}): best "
          f"objective {doc['objective']:.4g} -> {out}")
    print(yaml_dump({"gains": doc["gains"]}), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
